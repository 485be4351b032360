//! Files: the `.pcabody` model format and OBJ meshes (registered sets in, bodies out), all
//! written atomically. Builds on [`crate::model`].

mod format;
mod obj;

pub use format::{
    ChunkDamage, FORMAT_VERSION, FormatError, MAGIC, from_bytes, read_model, to_bytes, write_model,
};
pub use obj::{
    ObjError, ObjMesh, collect_obj_paths, read_obj, read_obj_bytes, read_registered_set, write_obj,
    write_obj_to,
};
