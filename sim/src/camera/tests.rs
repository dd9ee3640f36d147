use super::*;
use glam::DVec3;

use crate::world::World;

fn world() -> World {
    crate::testing::stack_world()
}

fn top_down() -> DAffine3 {
    look_at(DVec3::new(0.5, 0.0, 0.6), DVec3::new(0.5, 0.0, 0.0))
}

#[test]
fn masks_agree_with_visible_fractions() {
    let w = world();
    let cfg = CameraConfig::default();
    for pose in [
        top_down(),
        look_at(DVec3::new(0.2, -0.3, 0.45), DVec3::new(0.5, 0.0, 0.05)),
    ] {
        let f = render(&w.snapshot(), &pose, &cfg, 1);
        for i in 0..w.objects().len() {
            let pixels = f.labels.iter().filter(|&&l| l == i as u8 + 1).count();
            assert_eq!(
                pixels == 0,
                f.visible_fraction[i] == 0.0,
                "object {i}: {pixels} px, {}",
                f.visible_fraction[i]
            );
            assert!((0.0..=1.0).contains(&f.visible_fraction[i]));
        }
    }
    // From above, the can hides most of the box top, the box part of the board.
    let f = render(&w.snapshot(), &top_down(), &cfg, 1);
    assert!(
        f.visible_fraction[2] > 0.99,
        "can {}",
        f.visible_fraction[2]
    );
    assert!(
        f.visible_fraction[1] < 0.9 && f.visible_fraction[1] > 0.1,
        "box {}",
        f.visible_fraction[1]
    );
    assert!(
        f.visible_fraction[0] < 1.0 && f.visible_fraction[0] > 0.3,
        "board {}",
        f.visible_fraction[0]
    );
}

#[test]
fn looking_away_sees_nothing() {
    let w = world();
    let away = look_at(DVec3::new(0.5, 0.0, 0.6), DVec3::new(0.5, 0.0, 2.0));
    let f = render(&w.snapshot(), &away, &CameraConfig::default(), 1);
    assert!(f.labels.iter().all(|&l| l == 0));
    assert!(f.visible_fraction.iter().all(|&v| v == 0.0));
    assert!(f.depth.iter().all(|&d| d == 0.0));
}

#[test]
fn depth_is_metric_and_rendering_is_deterministic() {
    let w = world();
    let mut cfg = CameraConfig::default();
    let f = render(&w.snapshot(), &top_down(), &cfg, 7);
    assert_eq!(
        f,
        render(&w.snapshot(), &top_down(), &cfg, 7),
        "same seed, same bytes"
    );
    assert_ne!(
        f.rgb,
        render(&w.snapshot(), &top_down(), &cfg, 8).rgb,
        "noise follows the seed"
    );
    // The can's top face is at z ≈ 0.128 + settle; the camera at 0.6 looks straight down.
    cfg.depth_noise = 0.0;
    let f = render(&w.snapshot(), &top_down(), &cfg, 7);
    let k = cfg.intrinsics;
    let can = w.object_position(2).unwrap();
    // Project the can's top centre into the image.
    let p_opt = top_down().inverse().transform_point3(DVec3::new(
        can.x as f64,
        can.y as f64,
        can.z as f64 + 0.03,
    ));
    let (u, v) = k.project(p_opt).unwrap();
    let d = f.depth[v as usize * cfg.width as usize + u as usize];
    assert!((f64::from(d) - p_opt.z).abs() < 0.003, "{d} vs {}", p_opt.z);
    assert_eq!(f.labels[v as usize * cfg.width as usize + u as usize], 3);
}

#[test]
fn shading_and_shadows_make_stacking_visible() {
    // A shadow: the floor next to the can, away from the light, is darker than
    // the open floor far from every object.
    let w = world();
    let cfg = CameraConfig {
        rgb_noise: 0.0,
        ..Default::default()
    };
    let f = render(&w.snapshot(), &top_down(), &cfg, 1);
    let lum = |x: f64, y: f64, z: f64| {
        let p = top_down().inverse().transform_point3(DVec3::new(x, y, z));
        let (u, v) = cfg.intrinsics.project(p).unwrap();
        let i = 3 * (v as usize * cfg.width as usize + u as usize);
        f.rgb[i] as u32 + f.rgb[i + 1] as u32 + f.rgb[i + 2] as u32
    };
    // The light comes from +x, −y, above: the can (0.1 m above the board)
    // throws its shadow about (−0.035, +0.025) onto the board.
    let shadowed = lum(0.462, -0.028, 0.0185 + 0.008);
    let open = lum(0.57, -0.05, 0.0185 + 0.008);
    assert!(
        shadowed * 10 < open * 7,
        "shadowed {shadowed} vs open {open}"
    );
}

#[test]
fn a_frame_rendered_into_a_loan_is_byte_for_byte_the_rendered_frame() {
    let mut w = world();
    let cfg = CameraConfig::d435_like(64, 48);
    let pose = look_at(DVec3::new(0.2, -0.3, 0.45), DVec3::new(0.5, 0.0, 0.05));
    let frame = render(&w.snapshot(), &pose, &cfg, 5);
    let layout = duqim_shared::msg::FrameLayout::rgbd(64, 48);
    // Garbage first, as a reused shared-memory sample holds: every byte must
    // be overwritten.
    let mut out = vec![core::mem::MaybeUninit::new(0xAAu8); layout.len()];
    let truth = render_into(&w.snapshot(), &pose, &cfg, 5, &mut out).expect("the layout's length");
    // SAFETY: `out` was initialised (0xAA) when made.
    let bytes: Vec<u8> = out.iter().map(|b| unsafe { b.assume_init() }).collect();
    assert_eq!(bytes, frame.rgbd_bytes());
    assert_eq!(truth.labels, frame.labels);
    assert_eq!(truth.visible_fraction, frame.visible_fraction);
    let gt = w.ground_truth();
    assert_eq!(truth.seen(gt, 9), frame.seen(gt, 9));
    // A slice of another length is refused, not overrun.
    let mut short = vec![core::mem::MaybeUninit::new(0u8); layout.len() - 1];
    assert!(render_into(&w.snapshot(), &pose, &cfg, 5, &mut short).is_none());
}

/// The hand camera's mount (`panda::CAMERA_IN_TCP`) keeps the robot out of
/// its images: the depth with the arm at the pose that puts the camera there
/// is the depth without it, at every opening of the hand, from above and
/// from a slanted view like the planner's ring.
#[test]
fn the_robot_stays_out_of_its_hand_cameras_view_at_any_opening() {
    use duqim_shared::panda::{self, IkConfig, PandaModel};
    let cfg = CameraConfig::d435_like(320, 240);
    let ik = IkConfig {
        limit_margin: 0.05,
        ..IkConfig::default()
    };
    for pose in [
        observation_pose(),
        look_at(DVec3::new(0.32, -0.2, 0.42), DVec3::new(0.5, 0.0, 0.03)),
    ] {
        let tcp = pose * panda::flange_to_camera().inverse() * panda::flange_to_tcp();
        let q = panda::solve_ik(&tcp, &panda::READY, &ik).unwrap().q;
        let bare = render(&world().snapshot(), &pose, &cfg, 1);
        for opening in [0.0, 0.04, 0.08] {
            let mut w = world();
            w.add_arm_opened(&PandaModel::default(), &q, opening)
                .unwrap();
            let f = render(&w.snapshot(), &pose, &cfg, 1);
            let changed = f
                .depth
                .iter()
                .zip(&bare.depth)
                .filter(|(a, b)| a != b)
                .count();
            assert_eq!(
                changed, 0,
                "camera at {:?}, hand open {opening} m: the robot is in {changed} pixels",
                pose.translation
            );
        }
    }
}
