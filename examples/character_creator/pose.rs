//! The pose picker and the skeleton overlay: still poses written to the joints, clips played
//! through an `AnimationPlayer` (the built-in ones, and the captured clips and poses shipped in
//! `assets/motion`, retargeted onto the model as they load), and the bones drawn as gizmos over
//! the body.

use bevy::prelude::*;
use bevy_pca_body::model::BodyModel;
use bevy_pca_body::plugin::{BodyRootMotion, BodySkeletonJoints, RetargetSettings, animation_clip};
use bevy_pca_body::rig::{Motion, StillPose};

use crate::state::Creator;

/// The pose picker's entries: still poses, the built-in clips, then the shipped motion files
/// ([`CAPTURED`]).
pub const POSES: [&str; 11] = [
    "rest", "t-pose", "a-pose", "idle", "walk", "wave", "cmu-walk", "run", "sit", "fight",
    "standing",
];

/// The files of the captured entries of [`POSES`], in order (CMU's capture and MakeHuman's CC0
/// poses).
const CAPTURED: [&str; 5] = [
    "motion/cmu_131_01_walk.bvh",
    "motion/makehuman_run01.bvh",
    "motion/makehuman_sit01.bvh",
    "motion/makehuman_fight01.bvh",
    "motion/makehuman_standing01.bvh",
];

/// Shows the picked pose: a clip through the body's `AnimationPlayer`, a still pose written to
/// the joints (the clips' graph is made once the model has loaded).
#[expect(
    clippy::too_many_arguments,
    reason = "a system's parameters are its data access"
)]
pub fn apply_pose(
    mut commands: Commands,
    mut creator: ResMut<Creator>,
    asset_server: Res<AssetServer>,
    models: Res<Assets<BodyModel>>,
    mut clips: ResMut<Assets<AnimationClip>>,
    mut graphs: ResMut<Assets<AnimationGraph>>,
    skeletons: Query<&BodySkeletonJoints>,
    mut joints: Query<(&mut Transform, Option<&mut BodyRootMotion>)>,
    mut graph: Local<Option<(Handle<AnimationGraph>, Vec<AnimationNodeIndex>)>>,
) {
    let (Some(entity), Some(model)) = (creator.body, models.get(&creator.model)) else {
        return;
    };
    let Ok(skeleton) = skeletons.get(entity) else {
        return;
    };
    if creator.shown_pose == Some(creator.pose) {
        return;
    }
    let (handle, nodes) = graph.get_or_insert_with(|| {
        let mut made: Vec<Handle<AnimationClip>> = Motion::ALL
            .iter()
            .map(|m| {
                let clip = m.clip(model).expect("a rigged model");
                clips.add(animation_clip(model, &clip).expect("a valid clip"))
            })
            .collect();
        // retargeted onto the model shown, on the loader's thread (a model read from a file
        // has no asset path: onto the embedded shipped model, whose rig the shipped files fit)
        let model_path = creator.model.path().map(|p| p.to_string());
        made.extend(CAPTURED.iter().map(|file| {
            let model_path = model_path.clone();
            asset_server
                .load_builder()
                .with_settings(move |s: &mut RetargetSettings| {
                    if let Some(path) = &model_path {
                        s.model.clone_from(path);
                    }
                })
                .load(*file)
        }));
        let (g, nodes) = AnimationGraph::from_clips(made);
        (graphs.add(g), nodes)
    });
    let pose = creator.pose;
    if pose >= StillPose::ALL.len() {
        let mut player = AnimationPlayer::default();
        player.play(nodes[pose - StillPose::ALL.len()]).repeat();
        commands
            .entity(entity)
            .insert((player, AnimationGraphHandle(handle.clone())));
    } else {
        commands.entity(entity).remove::<AnimationPlayer>();
        let Ok(still) = StillPose::ALL[pose].pose(model) else {
            return;
        };
        let rest = skeleton.rest();
        for (b, &joint) in skeleton.joints().iter().enumerate() {
            if let Ok((mut transform, motion)) = joints.get_mut(joint) {
                transform.rotation = rest.local_rotation[b] * still.rotations[b];
                if let Some(mut motion) = motion {
                    motion.offset = still.root_translation;
                }
            }
        }
    }
    creator.shown_pose = Some(pose);
}

/// Gizmos drawn in front of the body.
pub fn skeleton_overlay_on_top(mut store: ResMut<GizmoConfigStore>) {
    store.config_mut::<DefaultGizmoConfigGroup>().0.depth_bias = -1.0;
}

/// The skeleton overlay: a line from every joint to each child joint, drawn over the body.
pub fn draw_skeleton(
    creator: Res<Creator>,
    skeletons: Query<&BodySkeletonJoints>,
    globals: Query<(&GlobalTransform, &ChildOf)>,
    mut gizmos: Gizmos,
) {
    let Some(skeleton) = creator.body.and_then(|e| skeletons.get(e).ok()) else {
        return;
    };
    if !creator.skeleton_overlay {
        return;
    }
    for &joint in skeleton.joints() {
        let Ok((global, parent)) = globals.get(joint) else {
            continue;
        };
        if let Ok((parent_global, _)) = globals.get(parent.parent()) {
            gizmos.line(
                parent_global.translation(),
                global.translation(),
                Color::srgb(1.0, 0.85, 0.1),
            );
        }
        gizmos.sphere(global.translation(), 0.008, Color::srgb(0.1, 0.9, 1.0));
    }
}
