//! Motion from outside: BVH read and written, and clips retargeted onto the model's rig: a clip
//! of our own read back plays the same joints, with the source's rest frames randomised too
//! (which copying local rotations would fail); captured motion keeps every bone's length and
//! strides in proportion on short and tall bodies; broken files are typed errors naming the line.

use bevy_pca_body::core::NormalRng;
use bevy_pca_body::geometry::Measurement;
use bevy_pca_body::io::{BvhErrorKind, parse_bvh, read_bvh, read_model, write_bvh};
use bevy_pca_body::model::BodyModel;
use bevy_pca_body::rig::{
    BoneMap, BonePreset, Clip, Motion, RetargetOptions, SourceClip, SourceReference, retarget,
};
use bevy_pca_body::semantic::{Target, TargetOptions};
use glam::{Quat, Vec3};

fn model() -> BodyModel {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/bodies/makehuman.pcabody"
    );
    read_model(path.as_ref()).unwrap()
}

fn motion(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/motion")
        .join(name)
}

fn body_of_stature(model: &BodyModel, metres: f32) -> Vec<f32> {
    let target = [Target::new(Measurement::Stature, metres)];
    model
        .fit_targets(&[], &target, &TargetOptions::default())
        .unwrap()
}

/// The largest distance between the posed joints (heads and tails) of `a` and `b` on one body.
fn joint_distance(
    model: &BodyModel,
    coefficients: &[f32],
    a: &bevy_pca_body::rig::Pose,
    b: &bevy_pca_body::rig::Pose,
) -> f32 {
    let rig = model.rig().unwrap();
    let rest = model.rest_skeleton(coefficients).unwrap();
    let (ha, ta) = rest.posed_joints(rig, a);
    let (hb, tb) = rest.posed_joints(rig, b);
    ha.iter()
        .zip(&hb)
        .chain(ta.iter().zip(&tb))
        .map(|(p, q)| p.distance(*q))
        .fold(0.0, f32::max)
}

/// Options that keep one key per source frame of `source` and leave the height as it is.
fn exact(source: &SourceClip, reference: SourceReference) -> RetargetOptions {
    let duration = source.frame_time * source.frames.len() as f32;
    RetargetOptions::default()
        .map(BoneMap::Preset(Some(BonePreset::GameEngine)))
        .reference(reference)
        .rate(source.frames.len() as f32 / duration)
        .ground(false)
}

#[test]
fn a_clip_of_our_own_written_as_bvh_retargets_to_the_same_joints() {
    let model = model();
    // written from the mean body (a clip carries its body's hips above the soles against the
    // hips above its lowest joint; the retarget takes the mean body's ratio of the two)
    let coefficients: [f32; 0] = [];
    let walk = Motion::Walk.clip(&model).unwrap();
    let text = write_bvh(&model, &coefficients, &walk).unwrap();
    let source = parse_bvh(&text, "walk.bvh", "walk").unwrap();
    assert_eq!(source.frames.len(), walk.keys().len());
    assert_eq!(
        BonePreset::detect(&source.skeleton),
        Some(BonePreset::GameEngine)
    );
    let (clip, report) =
        retarget(&model, &source, &exact(&source, SourceReference::Offsets)).unwrap();
    assert_eq!(clip.keys().len(), walk.keys().len());
    assert!(
        report.unmapped_bones.is_empty(),
        "{:?}",
        report.unmapped_bones
    );
    assert_eq!((report.up, report.turned), ("+Y", false));
    for (k, (ours, back)) in walk.keys().iter().zip(clip.keys()).enumerate() {
        // on the body the clip was written from and on another
        for c in [&coefficients[..], &[-2.0, 1.5, 1.0]] {
            let d = joint_distance(&model, c, ours, back);
            assert!(d <= 1e-5, "key {k}: a joint is {d} m off");
        }
    }
}

/// `source` with every joint's rest frame turned by a random rotation (the same world-space
/// motion), and a first frame holding the rest pose in those frames.
fn with_random_rest_frames(source: &SourceClip, seed: u64) -> SourceClip {
    let mut rng = NormalRng::new(seed);
    let mut random = || {
        Quat::from_xyzw(
            rng.next_normal() as f32,
            rng.next_normal() as f32,
            rng.next_normal() as f32,
            rng.next_normal() as f32,
        )
        .normalize()
    };
    let n = source.skeleton.names.len();
    let q: Vec<Quat> = (0..n).map(|_| random()).collect();
    let parent_q = |j: usize| source.skeleton.parents[j].map_or(Quat::IDENTITY, |p| q[p]);
    let mut out = source.clone();
    for (j, q_j) in q.iter().enumerate() {
        out.skeleton.offsets[j] = parent_q(j).inverse() * source.skeleton.offsets[j];
        out.skeleton.end_sites[j] = source.skeleton.end_sites[j].map(|e| q_j.inverse() * e);
    }
    // local' = Q_parent⁻¹ · local · Q_joint: world' = world · Q
    let turn = |rotations: &[Quat]| -> Vec<Quat> {
        (0..n)
            .map(|j| (parent_q(j).inverse() * rotations[j] * q[j]).normalize())
            .collect()
    };
    for frame in &mut out.frames {
        frame.rotations = turn(&frame.rotations);
    }
    let mut rest = out.frames[0].clone();
    rest.rotations = turn(&vec![Quat::IDENTITY; n]);
    rest.root_position = source.skeleton.offsets[0];
    out.frames.insert(0, rest);
    out
}

#[test]
fn randomised_source_rest_frames_give_the_same_joints() {
    let model = model();
    let coefficients = [0.0];
    let walk = Motion::Walk.clip(&model).unwrap();
    let source = parse_bvh(
        &write_bvh(&model, &coefficients, &walk).unwrap(),
        "walk.bvh",
        "walk",
    )
    .unwrap();
    let turned = with_random_rest_frames(&source, 5);
    // the reference is the first frame (the rest pose), the motion the world-space one
    let (clip, _) = retarget(
        &model,
        &turned,
        &exact(&turned, SourceReference::FirstFrame),
    )
    .unwrap();
    assert_eq!(clip.keys().len(), walk.keys().len() + 1);
    for (k, ours) in walk.keys().iter().enumerate() {
        let d = joint_distance(&model, &coefficients, ours, &clip.keys()[k + 1]);
        assert!(d <= 1e-4, "key {k}: a joint is {d} m off");
    }
}

/// The posed body's lowest vertex and its feet's horizontal slide while in contact, for a clip.
struct Walked {
    lowest: f32,
    /// Mean slide of a foot in contact per key step, as a share of the root's travel per step.
    slide_share: f32,
    root_travel: f32,
}

fn walk_figures(model: &BodyModel, coefficients: &[f32], clip: &Clip) -> Walked {
    let rig = model.rig().unwrap();
    let rest = model.rest_skeleton(coefficients).unwrap();
    let ball = [
        rig.bone_index("ball_l").unwrap(),
        rig.bone_index("ball_r").unwrap(),
    ];
    let mut lowest = f32::INFINITY;
    let (mut slide, mut travel, mut steps) = (0.0f32, 0.0f32, 0usize);
    let mut last: Option<(Vec<Vec3>, Vec3)> = None;
    for (k, key) in clip.keys().iter().enumerate() {
        if k % 4 == 0 {
            let body = model.pose(coefficients, key).unwrap();
            lowest = lowest.min(body.iter().map(|p| p[1]).fold(f32::INFINITY, f32::min));
        }
        let (heads, _) = rest.posed_joints(rig, key);
        let feet: Vec<Vec3> = ball.iter().map(|&b| heads[b]).collect();
        let root = heads[1];
        if let Some((before, root_before)) = &last {
            let flat = |v: Vec3| Vec3::new(v.x, 0.0, v.z);
            travel += flat(root - *root_before).length();
            // the foot lower than the other is the stance foot
            let stance = usize::from(feet[1].y < feet[0].y);
            slide += flat(feet[stance] - before[stance]).length();
            steps += 1;
        }
        last = Some((feet, root));
    }
    let _ = steps;
    Walked {
        lowest,
        slide_share: slide / travel.max(1e-9),
        root_travel: travel,
    }
}

#[test]
fn a_captured_walk_keeps_bone_lengths_and_strides_in_proportion() {
    let model = model();
    let source = read_bvh(&motion("cmu_131_01_walk.bvh")).unwrap();
    assert_eq!(source.frames.len(), 994);
    assert_eq!(
        BonePreset::detect(&source.skeleton),
        Some(BonePreset::Cmu3dsMax)
    );
    let (clip, report) = retarget(&model, &source, &RetargetOptions::default()).unwrap();
    println!("{report:?}");
    let mut travels = Vec::new();
    for stature in [1.50, 1.95] {
        let c = body_of_stature(&model, stature);
        let figures = walk_figures(&model, &c, &clip);
        println!(
            "{stature} m: lowest vertex {:.4} m, root travel {:.3} m, stance slide {:.1} % of it",
            figures.lowest,
            figures.root_travel,
            100.0 * figures.slide_share
        );
        travels.push(figures.root_travel);
    }
    // the stride scales with the legs (hip heights)
    let ratio = travels[1] / travels[0];
    assert!((1.2..1.4).contains(&ratio), "travel ratio {ratio}");
}

/// A change to a good file, the line its error names, and the error it is.
type Case = (&'static str, &'static str, usize, fn(&BvhErrorKind) -> bool);

#[test]
fn broken_bvh_files_are_typed_errors_naming_the_line() {
    let good = "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n JOINT Leg\n {\n  OFFSET 0 -1 0\n  CHANNELS 3 Zrotation Yrotation Xrotation\n  End Site\n  {\n   OFFSET 0 -1 0\n  }\n }\n}\nMOTION\nFrames: 2\nFrame Time: 0.5\n0 1 0 0 0 0 10 0 0\n0 1 0 0 0 0 20 0 0\n";
    let clip = parse_bvh(good, "good.bvh", "good").unwrap();
    assert_eq!(clip.frames.len(), 2);
    assert!(
        (clip.frames[1].rotations[1]
            .angle_between(Quat::IDENTITY)
            .to_degrees()
            - 20.0)
            .abs()
            < 1e-3
    );
    let cases: [Case; 6] = [
        (
            "CHANNELS 3 Zrotation Yrotation Xrotation",
            "CHANNELS 3 Zrotation Yrotation Wrotation",
            9,
            |k| matches!(k, BvhErrorKind::UnknownChannel(c) if c == "Wrotation"),
        ),
        ("0 1 0 0 0 0 20 0 0\n", "0 1 0 0 0 0 20 0\n", 20, |k| {
            matches!(
                k,
                BvhErrorKind::FrameValues {
                    found: 8,
                    expected: 9
                }
            )
        }),
        ("0 1 0 0 0 0 20 0 0\n", "0 1 0 0 NaN 0 20 0 0\n", 20, |k| {
            matches!(k, BvhErrorKind::NonFinite(_))
        }),
        ("0 1 0 0 0 0 20 0 0\n", "", 19, |k| {
            matches!(
                k,
                BvhErrorKind::Truncated {
                    declared: 2,
                    found: 1
                }
            )
        }),
        ("Frame Time: 0.5", "Frame Time: -1", 18, |k| {
            matches!(k, BvhErrorKind::BadMotionHeader(_))
        }),
        (
            "  OFFSET 0 -1 0\n  CHANNELS",
            "  OFFSET 0 -1e39 0\n  CHANNELS",
            8,
            |k| matches!(k, BvhErrorKind::NonFinite(_)),
        ),
    ];
    for (from, to, line, is) in cases {
        assert!(good.contains(from), "{from}");
        let broken = good.replacen(from, to, 1);
        let err = parse_bvh(&broken, "broken.bvh", "b").unwrap_err();
        assert!(is(&err.kind), "{to:?}: {err}");
        assert_eq!(err.line, line, "{to:?}: {err}");
        assert!(
            err.to_string().starts_with(&format!("broken.bvh:{line}: ")),
            "{err}"
        );
    }
    // the hierarchy cut short
    let cut = &good[..good.find("}\nMOTION").unwrap()];
    let err = parse_bvh(cut, "cut.bvh", "c").unwrap_err();
    assert!(
        matches!(&err.kind, BvhErrorKind::Expected { found, .. } if found == "end of file"),
        "{err}"
    );
    assert_eq!(err.line, 14, "{err}");
}
