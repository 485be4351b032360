//! The skeleton on the shipped model: joints that follow the shape, the rest skeleton, CPU
//! skinning against a plain reference, bone lengths and ground contact over a walk cycle, and the
//! rig chunk in the model file.

use bevy_pca_body::core::vertex_errors;
use bevy_pca_body::geometry::Measurement;
use bevy_pca_body::io::{from_bytes, read_model, to_bytes};
use bevy_pca_body::model::{BodyModel, BodyModelError, RigError};
use bevy_pca_body::rig::{Clip, Motion, Pose, SkeletonError, StillPose};
use bevy_pca_body::semantic::{Target, TargetOptions};
use glam::{DMat4, DQuat, DVec3, Quat, Vec3};

fn model() -> BodyModel {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/bodies/makehuman.pcabody"
    );
    read_model(path.as_ref()).unwrap()
}

fn body_of_stature(model: &BodyModel, metres: f32) -> Vec<f32> {
    let target = [Target::new(Measurement::Stature, metres)];
    model
        .fit_targets(&[], &target, &TargetOptions::default())
        .unwrap()
}

/// The largest distance between corresponding vertices (m).
fn max_distance(a: &[[f32; 3]], b: &[[f32; 3]]) -> f32 {
    assert_eq!(a.len(), b.len());
    vertex_errors(a, b).1
}

#[test]
fn the_shipped_model_has_the_game_engine_rig() {
    let model = model();
    let rig = model.rig().expect("the shipped model is built with --rig");
    assert_eq!(rig.bones.len(), 53);
    assert_eq!(rig.bones[0].name, "Root");
    for name in [
        "pelvis", "spine_01", "thigh_l", "calf_r", "hand_l", "head", "ball_r",
    ] {
        assert!(rig.bone_index(name).is_some(), "{name}");
    }
    assert_eq!(
        rig.bone_path(rig.bone_index("calf_l").unwrap()),
        ["Root", "pelvis", "thigh_l", "calf_l"]
    );
    assert_eq!(rig.joints.source, "exact joints");
}

#[test]
fn identity_pose_reproduces_the_unposed_body_on_the_ground() {
    let model = model();
    for coefficients in [vec![], vec![2.0, -1.5, 1.0, 0.5], vec![-2.5, 2.0, -1.0]] {
        let rest = model.evaluate_to_vec(&coefficients).unwrap();
        let skeleton = model.rest_skeleton(&coefficients).unwrap();
        let lifted: Vec<[f32; 3]> = rest
            .iter()
            .map(|v| [v[0], v[1] + skeleton.ground_offset, v[2]])
            .collect();
        let posed = model
            .pose(&coefficients, &Pose::rest(model.rig().unwrap().bones.len()))
            .unwrap();
        let error = max_distance(&posed, &lifted);
        assert!(error <= 1e-5, "{coefficients:?}: {error} m");
        let lowest = posed.iter().map(|v| v[1]).fold(f32::INFINITY, f32::min);
        assert!(lowest.abs() < 1e-6, "feet at {lowest} m");
    }
}

/// A body's skeleton written from the rig's definition alone, in f64: heads and tails from the
/// regressor's raw arrays (`J = mean + Σᵢ cᵢ Jᵢ`), each bone's rest rotation by Rodrigues' formula
/// (the shortest rotation taking +Y to the mean bone's direction, then its roll about that
/// direction, in Blender's frame Z up), lifted to stand its lowest vertex on y = 0, posed by
/// explicit recursion over the parents.
struct ReferenceSkeleton {
    heads: Vec<DVec3>,
    tails: Vec<DVec3>,
    /// Rest world matrices (rotation at the head).
    rest: Vec<DMat4>,
    /// Posed world matrices.
    posed: Vec<DMat4>,
}

impl ReferenceSkeleton {
    fn new(model: &BodyModel, coefficients: &[f32], pose: &Pose) -> Self {
        let rig = model.rig().unwrap();
        let joints = &rig.joints;
        let p = joints.mean.len();
        let point = |k: usize, c: &[f32]| -> DVec3 {
            let mut v = DVec3::from_array(joints.mean[k].map(f64::from));
            for (i, &ci) in c.iter().enumerate() {
                let at = (i * p + k) * 3;
                v += f64::from(ci)
                    * DVec3::new(
                        joints.directions[at].into(),
                        joints.directions[at + 1].into(),
                        joints.directions[at + 2].into(),
                    );
            }
            v
        };
        let b = rig.bones.len();
        let heads: Vec<DVec3> = (0..b).map(|i| point(2 * i, coefficients)).collect();
        let tails: Vec<DVec3> = (0..b).map(|i| point(2 * i + 1, coefficients)).collect();
        // model frame → Blender's: a quarter turn about +X ((x, y, z) ↦ (x, −z, y))
        let to_blender = DMat4::from_rotation_x(std::f64::consts::FRAC_PI_2);
        let rotations: Vec<DMat4> = (0..b)
            .map(|i| {
                let d = to_blender
                    .transform_vector3(point(2 * i + 1, &[]) - point(2 * i, &[]))
                    .normalize();
                let axis = DVec3::Y.cross(d);
                let arc = if axis.length() < 1e-9 {
                    if d.y > 0.0 {
                        DMat4::IDENTITY
                    } else {
                        DMat4::from_rotation_z(std::f64::consts::PI)
                    }
                } else {
                    DMat4::from_axis_angle(axis.normalize(), d.y.clamp(-1.0, 1.0).acos())
                };
                let roll = DMat4::from_axis_angle(d, rig.bones[i].roll.into());
                to_blender.inverse() * roll * arc
            })
            .collect();
        let rest_vertices = model.evaluate_to_vec(coefficients).unwrap();
        let ground = -rest_vertices
            .iter()
            .map(|v| f64::from(v[1]))
            .fold(f64::INFINITY, f64::min);
        let pelvis = rig.bones.iter().position(|b| b.parent == Some(0)).unwrap();
        let hip_height = heads[pelvis].y + ground;
        let rest: Vec<DMat4> = (0..b)
            .map(|i| DMat4::from_translation(heads[i]) * rotations[i])
            .collect();
        let dq = |q: Quat| DQuat::from_xyzw(q.x.into(), q.y.into(), q.z.into(), q.w.into());
        let local = |i: usize| -> DMat4 {
            let rotation = DMat4::from_quat(dq(pose.rotations[i]));
            match rig.bones[i].parent {
                None => {
                    let lift = DVec3::new(0.0, ground, 0.0)
                        + DVec3::from_array(pose.root_translation.to_array().map(f64::from))
                            * hip_height;
                    DMat4::from_translation(lift) * rest[i] * rotation
                }
                Some(parent) => rest[usize::from(parent)].inverse() * rest[i] * rotation,
            }
        };
        fn world(
            rig: &bevy_pca_body::model::Rig,
            local: &dyn Fn(usize) -> DMat4,
            i: usize,
        ) -> DMat4 {
            match rig.bones[i].parent {
                None => local(i),
                Some(p) => world(rig, local, usize::from(p)) * local(i),
            }
        }
        let posed = (0..b).map(|i| world(rig, &local, i)).collect();
        Self {
            heads,
            tails,
            rest,
            posed,
        }
    }

    /// Bone `i`'s posed head and tail.
    fn posed_joint(&self, i: usize) -> (DVec3, DVec3) {
        let to_posed = self.posed[i] * self.rest[i].inverse();
        (
            to_posed.transform_point3(self.heads[i]),
            to_posed.transform_point3(self.tails[i]),
        )
    }
}

/// The plain reference skinning: the reference skeleton's posed × inverse rest matrices (general
/// 4 × 4 inversion), a weighted sum of transformed points in f64.
fn reference_skinning(model: &BodyModel, coefficients: &[f32], pose: &Pose) -> Vec<[f32; 3]> {
    let rig = model.rig().unwrap();
    let skeleton = ReferenceSkeleton::new(model, coefficients, pose);
    let matrices: Vec<DMat4> = skeleton
        .posed
        .iter()
        .zip(&skeleton.rest)
        .map(|(posed, rest)| *posed * rest.inverse())
        .collect();
    let rest = model.evaluate_to_vec(coefficients).unwrap();
    rest.iter()
        .zip(&rig.skin)
        .map(|(v, influences)| {
            let mut p = DVec3::ZERO;
            for k in 0..4 {
                let w = f64::from(influences.weights[k]);
                p += w * matrices[usize::from(influences.bones[k])]
                    .transform_point3(DVec3::from_array(v.map(f64::from)));
            }
            [p.x as f32, p.y as f32, p.z as f32]
        })
        .collect()
}

#[test]
fn cpu_skinning_equals_the_plain_reference_loop() {
    let model = model();
    let walk = Motion::Walk.clip(&model).unwrap();
    let wave = Motion::Wave.clip(&model).unwrap();
    let t_pose = StillPose::TPose.pose(&model).unwrap();
    for (coefficients, pose) in [
        (vec![1.0, -0.5, 0.25], walk.at_phase(0.3)),
        (vec![-1.5, 1.0], wave.at_phase(0.7)),
        (vec![0.5; 10], t_pose),
    ] {
        let fast = model.pose(&coefficients, &pose).unwrap();
        let reference = reference_skinning(&model, &coefficients, &pose);
        let error = max_distance(&fast, &reference);
        assert!(error <= 1e-5, "{error} m");
        // the skeleton itself: rest joints, rest rotations and posed joints
        let rig = model.rig().unwrap();
        let skeleton = model.rest_skeleton(&coefficients).unwrap();
        let expected = ReferenceSkeleton::new(&model, &coefficients, &pose);
        let (heads, tails) = skeleton.posed_joints(rig, &pose);
        let near = |a: Vec3, b: DVec3| a.as_dvec3().distance(b) <= 1e-5;
        for (i, bone) in rig.bones.iter().enumerate() {
            assert!(
                near(skeleton.heads[i], expected.heads[i]),
                "{} head",
                bone.name
            );
            assert!(
                near(skeleton.tails[i], expected.tails[i]),
                "{} tail",
                bone.name
            );
            let rotation = DMat4::from_mat3(glam::DMat3::from_quat(
                skeleton.world[i]
                    .to_scale_rotation_translation()
                    .1
                    .as_dquat(),
            ));
            let reference_rotation = DMat4::from_mat3(glam::DMat3::from_mat4(expected.rest[i]));
            assert!(
                rotation.abs_diff_eq(reference_rotation, 1e-5),
                "{} rest rotation",
                bone.name
            );
            let (head, tail) = expected.posed_joint(i);
            assert!(near(heads[i], head), "{} posed head", bone.name);
            assert!(near(tails[i], tail), "{} posed tail", bone.name);
        }
    }
}

#[test]
fn every_bone_keeps_its_length_over_a_walk_cycle_on_short_and_tall_bodies() {
    let model = model();
    let rig = model.rig().unwrap();
    let walk = Motion::Walk.clip(&model).unwrap();
    let short = body_of_stature(&model, 1.50);
    let tall = body_of_stature(&model, 1.95);
    let thigh = rig.bone_index("thigh_l").unwrap();
    let mut thigh_lengths = Vec::new();
    for coefficients in [&short, &tall] {
        let skeleton = model.rest_skeleton(coefficients).unwrap();
        let lengths: Vec<f32> = (0..rig.bones.len())
            .map(|b| skeleton.heads[b].distance(skeleton.tails[b]))
            .collect();
        // offsets from each parent's head, i.e. the bones as the joints see them
        let offsets: Vec<f32> = skeleton
            .local_translation
            .iter()
            .map(|t| t.length())
            .collect();
        // bones joined at rest (a tail on a child's head) stay joined in every pose
        let joined: Vec<(usize, usize)> = rig
            .bones
            .iter()
            .enumerate()
            .filter_map(|(c, bone)| {
                let p = usize::from(bone.parent?);
                (skeleton.tails[p].distance(skeleton.heads[c]) < 1e-6).then_some((p, c))
            })
            .collect();
        assert!(joined.len() > 20, "{} joined bones", joined.len());
        for k in 0..64 {
            let pose = walk.at_phase(k as f32 / 64.0);
            let (heads, tails) = skeleton.posed_joints(rig, &pose);
            for &(p, c) in &joined {
                assert!(
                    tails[p].distance(heads[c]) <= 1e-5,
                    "{} comes off {} at key {k}",
                    rig.bones[c].name,
                    rig.bones[p].name
                );
            }
            for (b, bone) in rig.bones.iter().enumerate() {
                let length = heads[b].distance(tails[b]);
                assert!(
                    (length - lengths[b]).abs() <= 1e-4,
                    "{} at key {k}",
                    bone.name
                );
                if let Some(p) = bone.parent {
                    let offset = heads[b].distance(heads[usize::from(p)]);
                    assert!((offset - offsets[b]).abs() <= 1e-4, "{} offset", bone.name);
                }
            }
        }
        thigh_lengths.push(lengths[thigh]);
    }
    // the skeleton follows the shape: the tall body's thigh is longer
    assert!(
        thigh_lengths[1] > thigh_lengths[0] * 1.15,
        "thighs {thigh_lengths:?}"
    );
}

#[test]
fn feet_touch_the_ground_at_the_walks_contact_phases() {
    let model = model();
    let rig = model.rig().unwrap();
    let walk = Motion::Walk.clip(&model).unwrap();
    let foot_vertices = |side: &str| -> Vec<usize> {
        let bones = [
            rig.bone_index(&format!("foot_{side}")).unwrap() as u16,
            rig.bone_index(&format!("ball_{side}")).unwrap() as u16,
        ];
        rig.skin
            .iter()
            .enumerate()
            .filter(|(_, s)| bones.contains(&s.bones[0]))
            .map(|(v, _)| v)
            .collect()
    };
    for stature in [1.50, 1.95] {
        let coefficients = body_of_stature(&model, stature);
        for (phase, side) in [(0.0, "l"), (0.5, "r")] {
            let posed = model.pose(&coefficients, &walk.at_phase(phase)).unwrap();
            let lowest = foot_vertices(side)
                .into_iter()
                .map(|v| posed[v][1])
                .fold(f32::INFINITY, f32::min);
            assert!(
                lowest.abs() <= 0.01,
                "{stature} m body, phase {phase}: foot_{side} lowest at {lowest} m"
            );
            println!("{stature} m body, phase {phase}: foot_{side} lowest at {lowest:.4} m");
            let everything = posed.iter().map(|v| v[1]).fold(f32::INFINITY, f32::min);
            assert!(
                everything >= -0.01,
                "{stature} m: a vertex {everything} m below the ground"
            );
        }
    }
}

#[test]
fn still_poses_and_clips_move_the_arms_and_legs() {
    let model = model();
    let rig = model.rig().unwrap();
    let skeleton = model.rest_skeleton(&[]).unwrap();
    let hand = rig.bone_index("hand_l").unwrap();
    let (heads, _) = skeleton.posed_joints(rig, &StillPose::TPose.pose(&model).unwrap());
    let shoulder = rig.bone_index("upperarm_l").unwrap();
    // in the T-pose the left hand is level with the shoulder and out to the left (+X)
    assert!(
        (heads[hand].y - heads[shoulder].y).abs() < 0.02,
        "{:?}",
        heads[hand]
    );
    assert!(heads[hand].x > heads[shoulder].x + 0.45);
    let wave = Motion::Wave.clip(&model).unwrap();
    let (heads, _) = skeleton.posed_joints(rig, &wave.at_phase(0.25));
    let head = rig.bone_index("head").unwrap();
    let right_hand = rig.bone_index("hand_r").unwrap();
    assert!(
        heads[right_hand].y > heads[head].y,
        "the waving hand is above the head"
    );
    for motion in Motion::ALL {
        let clip = motion.clip(&model).unwrap();
        assert_eq!(motion.name().parse::<Motion>().unwrap(), motion);
        assert!(
            clip.keys()
                .iter()
                .all(|pose| pose.check(rig.bones.len()).is_ok())
        );
        // looping: the end blends into the start
        let end = clip.sample(clip.duration() - 1e-4);
        let start = clip.sample(0.0);
        for (a, b) in end.rotations.iter().zip(&start.rotations) {
            assert!(a.angle_between(*b) < 0.01);
        }
    }
    assert!("dance".parse::<Motion>().is_err());
}

#[test]
fn bad_poses_and_rigless_models_are_typed_errors() {
    let model = model();
    let b = model.rig().unwrap().bones.len();
    assert_eq!(
        model.pose(&[], &Pose::rest(b - 1)).unwrap_err(),
        SkeletonError::PoseLength {
            found: b - 1,
            expected: b
        }
    );
    let mut nan = Pose::rest(b);
    nan.rotations[3] = Quat::from_xyzw(f32::NAN, 0.0, 0.0, 1.0);
    assert_eq!(
        model.pose(&[], &nan).unwrap_err(),
        SkeletonError::NonFinitePose("rotation")
    );
    assert!(matches!(
        model.joints(&[f32::INFINITY]).unwrap_err(),
        SkeletonError::Model(BodyModelError::NonFiniteCoefficient { .. })
    ));
    // clips are validated when made, so playing one never panics
    let invalid = |r: Result<Clip, SkeletonError>| matches!(r, Err(SkeletonError::InvalidClip(_)));
    assert!(invalid(Clip::new("empty", 1.0, vec![])));
    for duration in [0.0, -1.0, f32::NAN, f32::INFINITY] {
        assert!(invalid(Clip::new("d", duration, vec![Pose::rest(b)])));
    }
    assert!(invalid(Clip::new(
        "mixed",
        1.0,
        vec![Pose::rest(b), Pose::rest(b - 1)]
    )));
    assert_eq!(
        Clip::new("nan", 1.0, vec![Pose::rest(b), nan.clone()]).unwrap_err(),
        SkeletonError::NonFinitePose("rotation")
    );
    let still = Clip::new(String::from("still"), 2.0, vec![Pose::rest(b)]).unwrap();
    assert_eq!(
        (still.name(), still.duration(), still.keys().len()),
        ("still", 2.0, 1)
    );
    assert_eq!(still.sample(-7.3), Pose::rest(b));
    let rigless = model.clone().with_rig(None).unwrap();
    assert_eq!(rigless.joints(&[]).unwrap_err(), SkeletonError::NoRig);
    assert_eq!(
        Motion::Walk.clip(&rigless).unwrap_err(),
        SkeletonError::NoRig
    );
}

#[test]
fn the_rig_chunk_round_trips_and_is_validated() {
    let model = model();
    let bytes = to_bytes(&model);
    assert_eq!(from_bytes(&bytes).unwrap(), model);
    // a model without a rig still writes and reads (older files have no RIG chunk)
    let rigless = model.clone().with_rig(None).unwrap();
    assert!(from_bytes(&to_bytes(&rigless)).unwrap().rig().is_none());
    // damaged rigs are refused by name
    let mut rig = model.rig().unwrap().clone();
    rig.bones[5].parent = Some(40);
    assert!(matches!(
        model.clone().with_rig(Some(rig)).unwrap_err(),
        BodyModelError::Rig(RigError::BadParent { index: 5, .. })
    ));
    // a rig of other bone names (Mixamo's) builds, but the built-in motions refuse it: they
    // would play the rest pose
    let mut rig = model.rig().unwrap().clone();
    for bone in &mut rig.bones {
        bone.name = format!("mixamorig:{}", bone.name);
    }
    let renamed = model.clone().with_rig(Some(rig)).unwrap();
    for motion in [Motion::Idle, Motion::Walk, Motion::Wave] {
        assert!(matches!(
            motion.clip(&renamed).unwrap_err(),
            SkeletonError::MissingBones {
                missing: "pelvis",
                more: 16,
                ..
            }
        ));
    }
    assert!(matches!(
        StillPose::TPose.pose(&renamed).unwrap_err(),
        SkeletonError::MissingBones {
            missing: "upperarm_l",
            ..
        }
    ));
    assert!(StillPose::Rest.pose(&renamed).is_ok());
    // a name with a terminal escape (it would reach `pcabody info`'s output raw)
    let mut rig = model.rig().unwrap().clone();
    rig.bones[3].name = "\u{1b}[31mfoot_r".into();
    assert!(matches!(
        model.clone().with_rig(Some(rig)).unwrap_err(),
        BodyModelError::Rig(RigError::BadName { index: 3, .. })
    ));
    let mut rig = model.rig().unwrap().clone();
    rig.skin[7].weights = [0.5, 0.1, 0.0, 0.0];
    assert!(matches!(
        model.clone().with_rig(Some(rig)).unwrap_err(),
        BodyModelError::Rig(RigError::BadSkin { vertex: 7, .. })
    ));
    let mut rig = model.rig().unwrap().clone();
    rig.joints.directions.pop();
    assert!(matches!(
        model.clone().with_rig(Some(rig)).unwrap_err(),
        BodyModelError::Rig(RigError::RegressorLength {
            array: "directions",
            ..
        })
    ));
}

/// Joint data that is finite but not bounded (a joints file with one value of 3e38, a RIG chunk
/// holding f32::MAX) or not where a body is (joints in millimetres, a 1 km outlier, joint rules
/// ×1000), and skins that list a bone twice, are refused by name; whatever is accepted poses to
/// finite bodies at every size of value up to f32::MAX.
#[test]
fn unbounded_or_misplaced_joints_and_repeated_bones_are_refused() {
    let model = model();
    let rig = model.rig().unwrap();
    let b = rig.bones.len();
    let with = |edit: &dyn Fn(&mut bevy_pca_body::model::Rig)| {
        let mut rig = rig.clone();
        edit(&mut rig);
        model.clone().with_rig(Some(rig))
    };
    let refused = |r: Result<BodyModel, BodyModelError>| match r {
        Err(BodyModelError::Rig(e)) => e,
        Err(other) => panic!("expected a rig error, got {other}"),
        Ok(_) => panic!("expected a rig error, got a model"),
    };
    // every size of one regressor value, in the mean and in the directions
    let m = model.component_count();
    for exponent in -3..=38 {
        let value = 3.0 * 10f32.powi(exponent).min(f32::MAX / 3.0);
        for target in ["mean", "directions"] {
            let result = with(&|rig| match target {
                "mean" => rig.joints.mean[9][1] += value,
                _ => rig.joints.directions[3 * 9 + 1] += value,
            });
            match result {
                Ok(accepted) => {
                    let far = vec![1000.0; m];
                    let pose = Pose::rest(b);
                    for c in [vec![], far.clone(), far.iter().map(|c| -c).collect()] {
                        let joints = accepted.joints(&c).unwrap();
                        assert!(joints.as_flattened().iter().all(|v| v.is_finite()));
                        let body = accepted.pose(&c, &pose).unwrap();
                        assert!(body.as_flattened().iter().all(|v| v.is_finite()));
                    }
                }
                Err(BodyModelError::Rig(
                    RigError::UnboundedJoints { .. } | RigError::JointOutsideBody { .. },
                )) => {}
                Err(other) => panic!("{target} + {value:e}: {other:?}"),
            }
        }
    }
    assert!(matches!(
        refused(with(&|rig| rig.joints.mean[9][1] = 3e38)),
        RigError::UnboundedJoints { .. }
    ));
    assert!(matches!(
        refused(with(&|rig| rig.joints.directions[5] = f32::MAX)),
        RigError::UnboundedJoints { .. }
    ));
    // joints in millimetres
    match refused(with(&|rig| {
        for p in &mut rig.joints.mean {
            *p = p.map(|c| c * 1000.0);
        }
    })) {
        RigError::JointOutsideBody {
            distance, limit, ..
        } => assert!(distance > limit),
        other => panic!("{other:?}"),
    }
    // one outlier a kilometre up, named
    let spine = rig.bone_index("spine_03").unwrap();
    match refused(with(&|rig| rig.joints.mean[2 * spine + 1][1] = 1000.0)) {
        RigError::JointOutsideBody { bone, end, .. } => {
            assert_eq!((bone.as_str(), end), ("spine_03", "tail"));
        }
        other => panic!("{other:?}"),
    }
    // a bone listed twice for a vertex (the weights still sum to one)
    match refused(with(&|rig| {
        rig.skin[11].bones = [3, 3, 0, 0];
        rig.skin[11].weights = [0.5, 0.5, 0.0, 0.0];
    })) {
        RigError::BadSkin { vertex: 11, reason } => assert!(reason.contains("twice"), "{reason}"),
        other => panic!("{other:?}"),
    }
}
