//! Names of enum values as they appear in files and on command lines, parsed with one typed
//! error.

use thiserror::Error;

/// A name that is none of the accepted ones (a sampling method, a weight scheme, a measurement).
#[derive(Debug, Error, Clone, PartialEq, Eq)]
#[error("unknown {kind} {given:?} (expected one of: {})", expected.join(", "))]
pub struct UnknownName {
    /// What was being named (`sampling method`, `weight scheme`, `measurement`).
    pub kind: &'static str,
    /// The name given.
    pub given: String,
    /// The accepted names.
    pub expected: &'static [&'static str],
}

/// The value of `table` named `given` (aliases allowed), or an [`UnknownName`] that lists
/// `expected`.
pub(crate) fn parse_name<T: Copy>(
    kind: &'static str,
    given: &str,
    table: &[(&str, T)],
    expected: &'static [&'static str],
) -> Result<T, UnknownName> {
    table
        .iter()
        .find(|(name, _)| *name == given)
        .map(|&(_, value)| value)
        .ok_or_else(|| UnknownName {
            kind,
            given: given.into(),
            expected,
        })
}
