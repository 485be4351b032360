//! Foundations every other layer builds on: mesh topology, point helpers, the seeded random
//! source, atomic file writes, a parallel map, and the vectors and AVX choice of the hot loops.
//! Imports nothing from the crate.

mod atomic;
mod crc32;
mod lanes;
mod names;
mod parallel;
mod points;
mod random;
mod setters;
mod topology;
mod vex;

#[cfg(feature = "cli")]
pub use atomic::exit_removing_temporary_files;
pub use atomic::write_atomically;
pub use crc32::crc32;
pub use lanes::LanePair;
pub(crate) use lanes::Lanes;
pub use names::UnknownName;
pub(crate) use names::parse_name;
pub use parallel::parallel_map;
pub(crate) use points::position_key;
pub use points::{first_non_finite, vertex_errors};
pub use random::{InvalidClip, NormalRng, check_clip};
pub(crate) use setters::setters;
pub(crate) use topology::Rows;
pub use topology::{MeshTopology, TopologyError};
pub(crate) use vex::vex;
