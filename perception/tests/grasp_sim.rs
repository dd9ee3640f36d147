//! Depth-based grasps and the oracle on frames rendered by the simulator.

use duqim_perception::frame::FrameView;
use duqim_perception::grasp::{GraspConfig, grasp_in_box};
use duqim_perception::oracle::{Oracle, OracleConfig};
use duqim_shared::msg::{CameraFrameHeader, GroundTruth, PixelEncoding, Pose};
use duqim_sim::camera::{CameraConfig, look_at, render};
use duqim_sim::scene::SceneFile;
use duqim_sim::world::World;
use glam::{DAffine3, DVec3};

const SCENE: &str = r#"
[[objects]]
name = "cube"
shape = "box"
half_extents = [0.02, 0.02, 0.02]
position = [0.45, 0.08, 0.031]
colour = [230, 190, 40]
[[objects]]
name = "bar"
shape = "box"
half_extents = [0.05, 0.015, 0.02]
position = [0.55, -0.08, 0.031]
rpy = [0.0, 0.0, 0.5236]
colour = [40, 150, 70]
"#;

struct Rendered {
    header: CameraFrameHeader,
    bytes: Vec<u8>,
    truth: GroundTruth,
}

const WIDE: &str = r#"
[[objects]]
name = "tray"
shape = "plate"
half_extents = [0.06, 0.05, 0.01]
position = [0.5, 0.0, 0.021]
"#;

fn rendered(scene: &str, pose: DAffine3) -> Rendered {
    let mut world =
        World::new(&SceneFile::parse(scene, "grasp").unwrap().build().unwrap()).unwrap();
    let cfg = CameraConfig::d435_like(320, 240);
    let f = render(&world, &pose, &cfg, 3);
    let bytes = f.rgbd_bytes();
    let header = CameraFrameHeader {
        seq: 1,
        width: 320,
        height: 240,
        encoding: PixelEncoding::Rgb8Depth32.code(),
        intrinsics: cfg.intrinsics,
        camera_pose: Pose::from_affine(&pose),
        depth_min: cfg.depth_min,
        depth_max: cfg.depth_max,
        ..CameraFrameHeader::default()
    };
    let mut truth = world.ground_truth();
    truth.frame_seq = 1;
    for (o, &v) in truth.objects.iter_mut().zip(&f.visible_fraction) {
        o.visible_fraction = v;
    }
    Rendered {
        header,
        bytes,
        truth,
    }
}

#[test]
fn top_down_grasps_centre_on_the_object_and_close_across_its_narrow_side() {
    for eye in [DVec3::new(0.5, 0.0, 0.55), DVec3::new(0.3, -0.15, 0.5)] {
        let r = rendered(SCENE, look_at(eye, DVec3::new(0.5, 0.0, 0.0)));
        let view = FrameView::new(r.header, &r.bytes).unwrap();
        let seen = Oracle::new(OracleConfig::default())
            .unwrap()
            .estimate(&r.truth, &r.header)
            .unwrap();
        assert_eq!(
            seen.truth_index,
            vec![0, 1],
            "both objects in view from {eye}"
        );
        let cfg = GraspConfig::default();
        for (k, b) in seen.boxes.iter().enumerate() {
            let g = grasp_in_box(&view, b, k as i32, &cfg).expect("a grasp fits");
            let object = r.truth.objects[seen.truth_index[k]];
            let pose = g.pose.to_affine();
            let at = pose.translation;
            let centre = DVec3::from_array(object.pose.position);
            let off = ((at.x - centre.x).powi(2) + (at.y - centre.y).powi(2)).sqrt();
            assert!(
                off < 0.008,
                "object {k}: grasp {off:.4} m from the centre (eye {eye})"
            );
            // Below the top face (z = 0.051), above the bin floor.
            assert!(at.z < 0.05 && at.z > 0.02, "grasp height {}", at.z);
            // TCP z points down; fingers close across the narrow side (local y).
            assert!(pose.matrix3.z_axis.dot(DVec3::NEG_Z) > 0.999);
            let narrow = object.pose.to_affine().matrix3.y_axis;
            assert!(
                pose.matrix3.y_axis.dot(narrow).abs() > 0.95,
                "object {k}: closing direction {:?} vs narrow side {narrow:?}",
                pose.matrix3.y_axis
            );
            let want = 2.0 * object.half_extents[1] + cfg.width_margin;
            assert!(
                (f64::from(g.width) - want).abs() < 0.01,
                "width {} vs {want}",
                g.width
            );
            assert!(g.quality > 0.3, "quality {}", g.quality);
        }
    }
}

#[test]
fn nothing_fits_an_object_wider_than_the_hand() {
    let r = rendered(
        WIDE,
        look_at(DVec3::new(0.5, 0.0, 0.55), DVec3::new(0.5, 0.0, 0.0)),
    );
    let view = FrameView::new(r.header, &r.bytes).unwrap();
    let seen = Oracle::new(OracleConfig::default())
        .unwrap()
        .estimate(&r.truth, &r.header)
        .unwrap();
    assert_eq!(seen.boxes.len(), 1);
    // 12 × 10 cm: no side fits the 8 cm stroke.
    let g = grasp_in_box(&view, &seen.boxes[0], 0, &GraspConfig::default());
    assert!(g.is_none(), "{g:?}");
}

#[test]
fn a_frame_whose_slice_does_not_match_its_header_is_refused() {
    let r = rendered(
        SCENE,
        look_at(DVec3::new(0.5, 0.0, 0.55), DVec3::new(0.5, 0.0, 0.0)),
    );
    assert!(FrameView::new(r.header, &r.bytes[..r.bytes.len() - 4]).is_err());
    let mut h = r.header;
    h.camera_pose.position[0] = f64::NAN;
    assert!(FrameView::new(h, &r.bytes).is_err());
}
