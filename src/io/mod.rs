//! Files: the `.pcabody` model format, BVH motion (in, and a model's clips out), glTF animations in, OBJ meshes (registered sets in, bodies out) and rig
//! descriptions in MakeHuman's JSON in; MakeHuman's items (`.mhclo`, `.mhmat`) in and out; glTF 2.0 (GLB) bodies with skeleton, skin and live shape keys
//! out; everything written atomically. Builds on [`crate::model`]. OBJ needs the feature `obj`
//! (tobj), glTF the feature `gltf` (gltf-json); both are on by default.

mod bvh;
mod format;
#[cfg(feature = "gltf")]
mod gltf;
#[cfg(feature = "gltf")]
mod gltf_clips;
#[cfg(feature = "obj")]
mod mhclo;
#[cfg(feature = "obj")]
mod obj;
mod rig_json;

pub use bvh::{BvhError, BvhErrorKind, BvhWriteError, parse_bvh, read_bvh, save_bvh, write_bvh};
pub use format::{
    ChunkDamage, FORMAT_VERSION, FormatError, MAGIC, from_bytes, read_model, to_bytes, write_model,
};
#[cfg(feature = "gltf")]
pub use gltf::{
    GltfExportError, GltfExportOptions, GltfItem, SHIPPED_MODEL_COPYRIGHT, export_dressed_gltf,
    export_gltf, write_dressed_gltf, write_gltf,
};
#[cfg(feature = "gltf")]
pub use gltf_clips::{GltfClipError, GltfClipErrorKind, parse_gltf_clips, read_gltf_clips};
#[cfg(feature = "obj")]
pub use mhclo::{
    MhcloFile, ProxyFileError, beside, mhclo_text, parse_mhclo, parse_mhmat, proxy_from_parts,
    read_proxy, write_proxy,
};
#[cfg(feature = "obj")]
pub use obj::{
    ObjError, ObjMesh, collect_obj_paths, read_obj, read_obj_bytes, read_obj_points,
    read_registered_set, write_obj, write_obj_to,
};
pub use rig_json::{RigFileError, read_bone_weights, read_exact_joints, read_rig_source};
