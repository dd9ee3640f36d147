//! Labels on hand-built scenes whose right answers are known.

use super::*;
use crate::camera::{look_at, render};
use crate::world::World;

fn labelled(scene: &str, eye: DVec3) -> (GraspLabels, Frame, DAffine3) {
    labelled_in(scene, eye, LabelScope::Scene)
}

fn labelled_in(scene: &str, eye: DVec3, scope: LabelScope) -> (GraspLabels, Frame, DAffine3) {
    let world = World::from_toml(scene, "labels").unwrap();
    let cfg = CameraConfig::d435_like(320, 240);
    let pose = look_at(eye, DVec3::new(0.5, 0.0, 0.0));
    let frame = render(&world.snapshot(), &pose, &cfg, 1);
    let n = world.objects().len();
    (
        grasp_labels(
            &world.snapshot(),
            &duqim_shared::workcell::BIN,
            &pose,
            &cfg,
            &frame,
            n,
            scope,
        ),
        frame,
        pose,
    )
}

const EYES: [DVec3; 2] = [DVec3::new(0.5, 0.0, 0.55), DVec3::new(0.32, -0.18, 0.45)];

/// Base-frame point of a labelled pixel.
fn point(frame: &Frame, pose: &DAffine3, px: usize) -> DVec3 {
    let k = CameraConfig::d435_like(320, 240).intrinsics;
    let (u, v) = (px % frame.width as usize, px / frame.width as usize);
    pose.transform_point3(k.unproject(u as f64 + 0.5, v as f64 + 0.5, f64::from(frame.depth[px])))
}

/// Asserts that every labelled pixel `keep` selects closes along the base
/// frame's horizontal `dir`; returns how many there are.
fn closing_along(
    l: &GraspLabels,
    frame: &Frame,
    pose: &DAffine3,
    dir: DVec2,
    keep: impl Fn(usize) -> bool,
) -> usize {
    let k = CameraConfig::d435_like(320, 240).intrinsics;
    let mut n = 0;
    for i in (0..l.quality.len()).filter(|&i| l.quality[i] > 0.0 && keep(i)) {
        n += 1;
        let want = image_angle(pose, &k, point(frame, pose, i), dir).unwrap();
        let diff = duqim_shared::grasp::wrap_half_turn(f64::from(l.angle[i]) - want).abs();
        assert!(
            diff < 1e-3,
            "pixel {i} closes at {} rad, not along {dir}",
            l.angle[i]
        );
    }
    n
}

const BAR: &str = r#"
[[objects]]
name = "bar"
shape = "box"
half_extents = [0.03, 0.02, 0.02]
position = [0.5, 0.0, 0.031]
rpy = [0.0, 0.0, 0.5]
"#;

#[test]
fn a_lone_box_is_grasped_across_its_narrow_side_on_its_centre_line() {
    for eye in EYES {
        let (l, frame, pose) = labelled(BAR, eye);
        let k = CameraConfig::d435_like(320, 240).intrinsics;
        // Across the 40 mm side (opening 52 mm) or, nearer the ends, across
        // the 60 mm length (72 mm, still inside the stroke).
        let narrow = DVec2::from_angle(0.5).perp();
        let long = DVec2::from_angle(0.5);
        let on: Vec<usize> = (0..l.quality.len())
            .filter(|&i| l.quality[i] > 0.0)
            .collect();
        assert!(on.len() > 20, "{} labelled pixels from {eye}", on.len());
        let mut best = (0.0f32, 0usize);
        let mut across_narrow = 0;
        for &i in &on {
            assert_eq!(frame.labels[i], 1, "labels only on the object");
            let p = point(&frame, &pose, i);
            let off = (p - DVec3::new(0.5, 0.0, 0.0)).truncate();
            let opening = f64::from(l.opening[i]);
            let (axis, width) = if (opening - 0.052).abs() < 1e-4 {
                across_narrow += 1;
                (narrow, 0.052)
            } else {
                assert!((opening - 0.072).abs() < 1e-4, "opening {opening}");
                (long, 0.072)
            };
            let want = image_angle(&pose, &k, p, axis).unwrap();
            let diff = duqim_shared::grasp::wrap_half_turn(f64::from(l.angle[i]) - want).abs();
            assert!(diff < 1e-3, "angle {} vs {want} from {eye}", l.angle[i]);
            // Within the middle third of the opening along the closing direction.
            assert!(off.dot(axis).abs() <= width / 6.0 + 0.002, "{off}");
            if l.quality[i] > best.0 {
                best = (l.quality[i], i);
            }
        }
        assert!(
            across_narrow * 2 > on.len(),
            "mostly across the narrow side"
        );
        assert!(
            (f64::from(l.opening[best.1]) - 0.052).abs() < 1e-4,
            "the best closes across it"
        );
        let peak = point(&frame, &pose, best.1);
        assert!(
            peak.truncate().distance(DVec2::new(0.5, 0.0)) < 0.006,
            "peak at {peak}"
        );
        assert!(best.0 > 0.9);
        // Rectangles: along the centre line, on the object, the right angle.
        assert!(!l.rectangles.is_empty());
        for r in &l.rectangles {
            let px = r.rect.v as usize * 320 + r.rect.u as usize;
            assert_eq!(frame.labels[px], 1);
            assert!((r.width - 0.052).abs() < 1e-4 || (r.width - 0.072).abs() < 1e-4);
        }
    }
}

#[test]
fn objects_wider_than_the_stroke_or_boxed_in_get_no_grasp() {
    // 100 mm square: no pair of faces fits 80 mm.
    let wide = r#"
[[objects]]
name = "slab"
shape = "box"
half_extents = [0.05, 0.05, 0.02]
position = [0.5, 0.0, 0.031]
"#;
    let (l, _, _) = labelled(wide, EYES[0]);
    assert!(l.quality.iter().all(|&q| q == 0.0));
    assert!(l.rectangles.is_empty());
    // A 40 mm cube with blocks 2 mm from two opposite faces, higher than
    // the fingertips go but lower than the housing: closing along x is
    // blocked; along y it still fits.
    let boxed = r#"
[[objects]]
name = "cube"
shape = "box"
half_extents = [0.02, 0.02, 0.02]
position = [0.5, 0.0, 0.031]
[[objects]]
name = "left"
shape = "box"
half_extents = [0.01, 0.04, 0.025]
position = [0.468, 0.0, 0.036]
[[objects]]
name = "right"
shape = "box"
half_extents = [0.01, 0.04, 0.025]
position = [0.532, 0.0, 0.036]
"#;
    let (l, frame, pose) = labelled(boxed, EYES[0]);
    let cube = closing_along(&l, &frame, &pose, DVec2::Y, |i| frame.labels[i] == 1);
    assert!(cube > 10, "the free direction is labelled ({cube} px)");
}

#[test]
fn an_upright_can_is_grasped_near_its_axis_in_the_image_horizontal() {
    let can = r#"
[[objects]]
name = "can"
shape = "cylinder"
half_extents = [0.025, 0.025, 0.04]
position = [0.5, 0.0, 0.051]
"#;
    for eye in EYES {
        let (l, frame, pose) = labelled(can, eye);
        let on: Vec<usize> = (0..l.quality.len())
            .filter(|&i| l.quality[i] > 0.0)
            .collect();
        assert!(on.len() > 5, "{eye}");
        for &i in &on {
            assert!(l.angle[i].abs() < 1e-3, "image horizontal");
            assert!((f64::from(l.opening[i]) - 0.062).abs() < 1e-6);
            let p = point(&frame, &pose, i);
            assert!(p.truncate().distance(DVec2::new(0.5, 0.0)) < 0.05 / 6.0 + 0.002);
        }
        // Six directions through the axis, where visible.
        assert!(l.rectangles.len() == 6, "{:?}", l.rectangles.len());
    }
}

#[test]
fn a_low_box_by_a_wall_is_grasped_along_the_wall_where_the_housing_clears_the_rim() {
    // 20 mm tall, 50 mm from the +y wall: closing along y puts the housing
    // over the wall below its rim; along x it stays inside the bin.
    let low = r#"
[[objects]]
name = "low"
shape = "box"
half_extents = [0.02, 0.02, 0.01]
position = [0.5, 0.17, 0.021]
"#;
    let (l, frame, pose) = labelled(low, DVec3::new(0.5, 0.1, 0.5));
    let on = closing_along(&l, &frame, &pose, DVec2::X, |_| true);
    assert!(on > 10, "{on} px");
}

#[test]
fn a_short_lying_can_closes_across_its_axis_or_between_its_flat_ends() {
    // r = 25 mm, 60 mm long, lying along x: across it 50 mm, end to end 60 mm.
    let can = r#"
[[objects]]
name = "can"
shape = "cylinder"
half_extents = [0.025, 0.025, 0.03]
position = [0.5, 0.0, 0.036]
rpy = [0.0, 1.5708, 0.0]
"#;
    let (l, _, _) = labelled(can, EYES[0]);
    let mut widths: Vec<i64> = l
        .opening
        .iter()
        .zip(&l.quality)
        .filter(|(_, q)| **q > 0.0)
        .map(|(w, _)| (f64::from(*w) * 1000.0).round() as i64)
        .collect();
    widths.sort_unstable();
    widths.dedup();
    assert_eq!(widths, vec![62, 72], "openings (mm)");
}

/// A package with a tall box standing on its middle, and a lone box beside it.
const LOADED: &str = r#"
[[objects]]
name = "package"
shape = "box"
half_extents = [0.07, 0.03, 0.02]
position = [0.5, -0.06, 0.031]

[[objects]]
name = "tall"
shape = "box"
half_extents = [0.02, 0.02, 0.04]
position = [0.5, -0.06, 0.0915]

[[objects]]
name = "lone"
shape = "box"
half_extents = [0.025, 0.02, 0.02]
position = [0.5, 0.1, 0.031]
"#;

#[test]
fn object_scope_labels_ignore_what_rests_on_an_object_and_nothing_else() {
    for eye in EYES {
        let (scene, frame, _) = labelled_in(LOADED, eye, LabelScope::Scene);
        let (own, frame2, _) = labelled_in(LOADED, eye, LabelScope::Object);
        assert_eq!(frame.labels, frame2.labels);
        let count = |l: &GraspLabels, id: u16| {
            (0..l.quality.len())
                .filter(|&i| l.quality[i] > 0.0 && u16::from(frame.labels[i]) == id)
                .count()
        };
        // The tall box blocks the housing over the package's middle in the
        // scene's labels; the object's own labels see a free package.
        let (package_scene, package_own) = (count(&scene, 1), count(&own, 1));
        assert!(
            package_own > package_scene + 10,
            "package: {package_own} own vs {package_scene} scene pixels from {eye}"
        );
        // A lone box is labelled alike in both scopes (its neighbours are far).
        assert_eq!(count(&scene, 3), count(&own, 3), "lone box from {eye}");
        assert!(count(&own, 3) > 20);
        // Whole rectangles follow the maps: more on the package in object scope.
        let rects = |l: &GraspLabels| l.rectangles.iter().filter(|g| g.object == 0).count();
        assert!(
            rects(&own) > rects(&scene),
            "{} vs {}",
            rects(&own),
            rects(&scene)
        );
    }
}
