//! Skeletons that follow the shape: the joint regressor `J(c)` fitted at build time, a body's
//! rest skeleton, rotation-only poses and clips, and linear blend skinning on the CPU. The data a
//! model stores is [`crate::model::Rig`]; this layer builds and uses it. Builds on
//! [`crate::model`].

mod feet;
mod fit;
mod ground;
mod motion;
mod pose;
mod retarget;
mod skeleton;
mod skinning;

pub use feet::{CONTACT_HEIGHT, CONTACT_SPEED, FootReport, plant_feet};
pub use fit::{
    BoneSource, JointRule, RigFitError, RigSource, TrainingJoints, fit_rig, skin_influences,
};
pub use ground::{BodyContacts, ClipGround, ContactPoints, DIRECTIONS, LiftScratch};
pub use motion::{Clip, Motion, StillPose};
pub use pose::Pose;
pub use retarget::{
    BoneMap, BonePreset, RetargetError, RetargetOptions, RetargetReport, SourceClip, SourceFrame,
    SourceReference, SourceSkeleton, SourceUp, retarget,
};
pub use skeleton::{RestSkeleton, SkeletonError, bone_rest_rotation, lowest_y};
pub use skinning::skin_vertices;
