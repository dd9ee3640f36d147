//! Depth-based grasps and the oracle on frames rendered by the simulator.

use duqim_perception::frame::FrameView;
use duqim_perception::grasp::{GraspConfig, HeightMap, fill_in, grasp_in_box};
use duqim_perception::grasp_net::{MapGraspConfig, grasps_from_maps};
use duqim_perception::oracle::{Oracle, OracleConfig, OracleView};
use duqim_shared::msg::{CameraFrameHeader, GraspCandidate, GroundTruth};
use duqim_sim::camera::{CameraConfig, frame_header, look_at, observation_pose, render};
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
    let mut world = World::from_toml(scene, "grasp").unwrap();
    let cfg = CameraConfig::d435_like(320, 240);
    let f = render(&world.snapshot(), &pose, &cfg, 3);
    let bytes = f.rgbd_bytes();
    let header = frame_header(&cfg, 1, 0, 0, &pose);
    let truth = f.seen(world.ground_truth(), 1);
    Rendered {
        header,
        bytes,
        truth,
    }
}

impl Rendered {
    /// The frame as perception reads it.
    fn view(&self) -> FrameView<'_> {
        FrameView::new(self.header, &self.bytes).unwrap()
    }

    /// The oracle's boxes and relations of what the frame shows.
    fn seen(&self) -> OracleView {
        Oracle::new(OracleConfig::default())
            .unwrap()
            .estimate(&self.truth, &self.header)
            .unwrap()
    }

    /// The pixel where base-frame point `p` appears.
    fn project(&self, p: DVec3) -> (f64, f64) {
        let cam = self.header.camera_pose.to_affine();
        self.header
            .intrinsics
            .project(cam.inverse().transform_point3(p))
            .expect("the point is in front of the camera")
    }

    /// The network path's grasps from output `maps` (default configurations):
    /// poses read off the maps, vetted against the height map and the boxes.
    fn network_grasps(&self, maps: &[f32]) -> Vec<GraspCandidate> {
        let view = self.view();
        let cfg = GraspConfig::default();
        let map = HeightMap::from_frame(&view, cfg.cell).unwrap();
        grasps_from_maps(
            &view,
            &map,
            maps,
            &self.seen().boxes,
            &cfg,
            &MapGraspConfig::default(),
        )
    }

    /// `grasps` with the analytic detector's fill-in (default configuration).
    fn fill_in(&self, grasps: &mut Vec<GraspCandidate>) {
        let view = self.view();
        let cfg = GraspConfig::default();
        let map = HeightMap::from_frame(&view, cfg.cell).unwrap();
        fill_in(&view, &map, &self.seen().boxes, &cfg, grasps);
    }

    /// The image angle along which the base frame's x runs at `at`.
    fn image_angle_of_x(&self, at: DVec3) -> f32 {
        let (pu, pv) = self.project(at);
        let (qu, qv) = self.project(at + DVec3::new(0.02, 0.0, 0.0));
        (qv - pv).atan2(qu - pu) as f32
    }
}

/// Grasp-network output maps (quality, cos 2θ, sin 2θ, width) for a
/// `w` × `h` frame: quality peaks at 0.9 on each pixel of `peaks` and falls
/// off by 0.01 a pixel; every pixel closes at image angle `closing` with a
/// grasp width of `width` (m).
fn peaked_maps(w: usize, h: usize, peaks: &[(f64, f64)], closing: f32, width: f64) -> Vec<f32> {
    use duqim_shared::grasp::WIDTH_SCALE;
    let n = w * h;
    let mut maps = vec![0.0f32; 4 * n];
    for i in 0..n {
        let (u, v) = ((i % w) as f64 + 0.5, (i / w) as f64 + 0.5);
        let d = peaks
            .iter()
            .map(|&(tu, tv)| (u - tu).hypot(v - tv))
            .fold(f64::MAX, f64::min);
        maps[i] = (0.9 - 0.01 * d).max(0.0) as f32;
        maps[n + i] = (2.0 * closing).cos();
        maps[2 * n + i] = (2.0 * closing).sin();
        maps[3 * n + i] = (width / WIDTH_SCALE) as f32;
    }
    maps
}

#[test]
fn top_down_grasps_centre_on_the_object_and_close_across_its_narrow_side() {
    for eye in [DVec3::new(0.5, 0.0, 0.55), DVec3::new(0.3, -0.15, 0.5)] {
        let r = rendered(SCENE, look_at(eye, DVec3::new(0.5, 0.0, 0.0)));
        let view = r.view();
        let seen = r.seen();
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
            // Either side of the square cube; the bar's narrow side.
            let m = object.pose.to_affine().matrix3;
            let narrow = m.y_axis;
            let along = pose.matrix3.y_axis;
            let square = object.half_extents[0] == object.half_extents[1];
            assert!(
                along.dot(narrow).abs() > 0.95 || (square && along.dot(m.x_axis).abs() > 0.95),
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
    let view = r.view();
    let seen = r.seen();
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

/// The best grasp on each object of `scene` that has one, seen top-down from
/// above the bin.
fn top_grasps(scene: &str) -> (Vec<GraspCandidate>, GroundTruth, Vec<usize>) {
    let r = rendered(
        scene,
        look_at(DVec3::new(0.48, 0.0, 0.55), DVec3::new(0.5, 0.0, 0.0)),
    );
    let view = r.view();
    let seen = r.seen();
    let g = seen
        .boxes
        .iter()
        .enumerate()
        .filter_map(|(k, b)| grasp_in_box(&view, b, k as i32, &GraspConfig::default()))
        .collect();
    (g, r.truth, seen.truth_index)
}

#[test]
fn a_box_against_a_bin_wall_is_grasped_along_the_wall() {
    // The bin's inner wall is at x = 0.33: no room for a finger on that side.
    let (g, _, _) = top_grasps(
        r#"
[[objects]]
name = "cube"
shape = "box"
half_extents = [0.02, 0.02, 0.02]
position = [0.368, 0.0, 0.031]
"#,
    );
    let closing = g[0].pose.to_affine().matrix3.y_axis;
    assert!(closing.y.abs() > 0.95, "closing direction {closing:?}");
}

#[test]
fn fingertips_stay_above_the_support_under_a_small_box() {
    // A 3 cm box on a 1.6 cm board: the board's top is at z = 0.026.
    let (g, truth, index) = top_grasps(
        r#"
[[objects]]
name = "board"
shape = "plate"
half_extents = [0.1, 0.03, 0.008]
position = [0.5, 0.0, 0.018]
[[objects]]
name = "cube"
shape = "box"
half_extents = [0.02, 0.02, 0.015]
position = [0.5, 0.0, 0.0415]
"#,
    );
    let k = index
        .iter()
        .position(|&t| t == 1)
        .expect("the cube is seen");
    let cube = g.iter().find(|c| c.object == k as i32).unwrap();
    let at = cube.pose.to_affine().translation;
    let tip = at.z - duqim_shared::panda::limits::FINGERTIP_BELOW_TCP;
    assert!(
        tip > 0.026 + 0.002,
        "fingertips at {tip:.4} reach the board"
    );
    assert!(tip < 0.056 - 0.006, "fingertips at {tip:.4}: no contact");
    let centre = DVec3::from_array(truth.objects[1].pose.position);
    assert!(((at.x - centre.x).powi(2) + (at.y - centre.y).powi(2)).sqrt() < 0.008);
}

#[test]
fn touching_neighbours_are_not_grasped_together() {
    // Two 4 cm cubes side by side along x: each is grasped across y alone.
    let (g, truth, index) = top_grasps(
        r#"
[[objects]]
name = "a"
shape = "box"
half_extents = [0.02, 0.02, 0.02]
position = [0.48, 0.0, 0.031]
[[objects]]
name = "b"
shape = "box"
half_extents = [0.02, 0.02, 0.02]
position = [0.5205, 0.0, 0.031]
colour = [40, 150, 70]
"#,
    );
    assert_eq!(g.len(), 2);
    for c in &g {
        let pose = c.pose.to_affine();
        let centre = DVec3::from_array(truth.objects[index[c.object as usize]].pose.position);
        let at = pose.translation;
        assert!(
            ((at.x - centre.x).powi(2) + (at.y - centre.y).powi(2)).sqrt() < 0.008,
            "grasp at {at:?} for the cube at {centre:?}"
        );
        assert!(
            pose.matrix3.y_axis.y.abs() > 0.95,
            "{:?}",
            pose.matrix3.y_axis
        );
        assert!(c.width < 0.06, "width {}", c.width);
    }
}

/// The network's path with perfect maps: the simulator's own labels,
/// encoded as the network's output, must give grasps on each object's
/// centre line across its narrow side once turned into poses and vetted.
#[test]
fn grasps_read_off_true_label_maps_close_across_each_objects_narrow_side() {
    use duqim_shared::grasp::WIDTH_SCALE;
    use duqim_sim::grasp_labels::{LabelScope, grasp_labels};

    for eye in [DVec3::new(0.5, 0.0, 0.55), DVec3::new(0.3, -0.15, 0.5)] {
        let pose = look_at(eye, DVec3::new(0.5, 0.0, 0.0));
        let mut world = World::from_toml(SCENE, "grasp").unwrap();
        let cam = CameraConfig::d435_like(320, 240);
        let f = render(&world.snapshot(), &pose, &cam, 3);
        let labels = grasp_labels(
            &world.snapshot(),
            &duqim_shared::workcell::BIN,
            &pose,
            &cam,
            &f,
            world.objects().len(),
            LabelScope::Scene,
        );
        let n = 320 * 240;
        let mut maps = vec![0.0f32; 4 * n];
        for i in 0..n {
            maps[i] = labels.quality[i];
            maps[n + i] = (2.0 * labels.angle[i]).cos();
            maps[2 * n + i] = (2.0 * labels.angle[i]).sin();
            maps[3 * n + i] = labels.opening[i] / WIDTH_SCALE as f32;
        }
        let bytes = f.rgbd_bytes();
        let header = frame_header(&cam, 1, 0, 0, &pose);
        let truth = f.seen(world.ground_truth(), 1);
        let view = FrameView::new(header, &bytes).unwrap();
        let seen = Oracle::new(OracleConfig::default())
            .unwrap()
            .estimate(&truth, &header)
            .unwrap();
        let cfg = GraspConfig::default();
        let map = HeightMap::from_frame(&view, cfg.cell).unwrap();
        let all = grasps_from_maps(
            &view,
            &map,
            &maps,
            &seen.boxes,
            &cfg,
            &MapGraspConfig::default(),
        );
        for (k, &ti) in seen.truth_index.iter().enumerate() {
            let g = all
                .iter()
                .find(|g| g.object == k as i32)
                .unwrap_or_else(|| panic!("no grasp on object {k} from {eye}"));
            let object = truth.objects[ti];
            let p = g.pose.to_affine();
            let centre = DVec3::from_array(object.pose.position);
            let off = ((p.translation.x - centre.x).powi(2) + (p.translation.y - centre.y).powi(2))
                .sqrt();
            assert!(off < 0.01, "object {k}: {off:.4} m off centre from {eye}");
            assert!(p.matrix3.z_axis.dot(DVec3::NEG_Z) > 0.999);
            let m = object.pose.to_affine().matrix3;
            let along = p.matrix3.y_axis;
            let square = object.half_extents[0] == object.half_extents[1];
            assert!(
                along.dot(m.y_axis).abs() > 0.99 || (square && along.dot(m.x_axis).abs() > 0.99),
                "object {k}: closing {along:?}"
            );
            let want = 2.0 * object.half_extents[1] + 0.012;
            assert!(
                (f64::from(g.width) - want).abs() < 0.002,
                "width {} vs {want}",
                g.width
            );
            // Below the top, above the floor: the hand-fit check chose the depth.
            assert!(
                p.translation.z < 0.05 && p.translation.z > 0.02,
                "TCP z {}",
                p.translation.z
            );
        }
    }
}

/// A detection of the bin itself (its wall, its bare floor) has no object
/// position, so nothing is pushed or associated there; a real object keeps its own.
#[test]
fn detections_of_the_bin_itself_have_no_object_position() {
    use duqim_perception::position::object_position;
    use duqim_shared::msg::BoundingBox;

    let pose = look_at(DVec3::new(0.5, 0.0, 0.55), DVec3::new(0.5, 0.0, 0.0));
    let r = rendered(SCENE, pose);
    let view = r.view();
    let k = r.header.intrinsics;
    let inv = pose.inverse();
    // The image box of a base-frame block.
    let box_of = |lo: DVec3, hi: DVec3| {
        let (mut b0, mut b1) = ((f64::MAX, f64::MAX), (f64::MIN, f64::MIN));
        for x in [lo.x, hi.x] {
            for y in [lo.y, hi.y] {
                for z in [lo.z, hi.z] {
                    let (u, v) = k
                        .project(inv.transform_point3(DVec3::new(x, y, z)))
                        .unwrap();
                    b0 = (b0.0.min(u), b0.1.min(v));
                    b1 = (b1.0.max(u), b1.1.max(v));
                }
            }
        }
        BoundingBox {
            x_min: b0.0 as f32,
            y_min: b0.1 as f32,
            x_max: b1.0 as f32,
            y_max: b1.1 as f32,
            score: 1.0,
        }
    };
    // The +y wall (inner face at y = 0.22) and the bare floor beside the cube.
    let wall = box_of(DVec3::new(0.40, 0.20, 0.01), DVec3::new(0.46, 0.24, 0.07));
    let floor = box_of(DVec3::new(0.60, 0.10, 0.01), DVec3::new(0.64, 0.14, 0.012));
    let bin = duqim_shared::workcell::BIN;
    assert_eq!(object_position(&view, &wall, &bin), None);
    assert_eq!(object_position(&view, &floor, &bin), None);
    // The cube at (0.45, 0.08), top at 0.051.
    let cube = box_of(DVec3::new(0.43, 0.06, 0.011), DVec3::new(0.47, 0.10, 0.051));
    // The cell's description, not a constant, says where the bin is: in a
    // cell whose bin ends at y = 0.05 the cube lies outside it.
    let narrow = duqim_shared::workcell::Container {
        centre: DVec3::new(0.5, -0.1, 0.01),
        half_inner: [0.17, 0.15],
        ..bin
    };
    assert_eq!(object_position(&view, &cube, &narrow), None);
    let p = object_position(&view, &cube, &bin).expect("the cube has a position");
    assert!(
        (p.x - 0.45).abs() < 0.01 && (p.y - 0.08).abs() < 0.01,
        "{p}"
    );
    assert!((p.z - 0.051).abs() < 0.006, "{p}");
}

/// A lying bottle: 46 mm across, its axis along x at z = 0.033.
const LYING_BOTTLE: &str = r#"
[[objects]]
name = "bottle"
shape = "cylinder"
half_extents = [0.023, 0.023, 0.06]
position = [0.5, 0.0, 0.033]
rpy = [0.0, 1.5708, 0.0]
colour = [40, 170, 90]
"#;

#[test]
fn a_lying_bottle_is_grasped_at_its_widest_section() {
    let (g, _, index) = top_grasps(LYING_BOTTLE);
    let k = index
        .iter()
        .position(|&t| t == 0)
        .expect("the bottle is seen");
    let bottle = g
        .iter()
        .find(|c| c.object == k as i32)
        .expect("a grasp on the lying bottle");
    let tip =
        bottle.pose.to_affine().translation.z - duqim_shared::panda::limits::FINGERTIP_BELOW_TCP;
    // Closed above the axis the pads squeeze a round object out.
    assert!(
        tip <= 0.033 + 0.004,
        "fingertips at {tip:.4}, the axis at 0.033"
    );
}

#[test]
fn a_lying_bottle_between_taller_neighbours_is_offered_only_at_shoulder_quality() {
    let (alone, _, index) = top_grasps(LYING_BOTTLE);
    let k = index
        .iter()
        .position(|&t| t == 0)
        .expect("the bottle is seen");
    let free = alone
        .iter()
        .find(|c| c.object == k as i32)
        .expect("a grasp alone");
    // Boxes either side, their tops (z = 0.04) 7 mm above the bottle's axis:
    // the pads stop on them, above the widest section. The bottle may still be
    // offered there, but only well below its quality alone.
    let scene = format!(
        "{LYING_BOTTLE}{}",
        r#"
[[objects]]
name = "left"
shape = "box"
half_extents = [0.05, 0.015, 0.015]
position = [0.5, 0.046, 0.025]
[[objects]]
name = "right"
shape = "box"
half_extents = [0.05, 0.015, 0.015]
position = [0.5, -0.046, 0.025]
"#
    );
    let (g, _, index) = top_grasps(&scene);
    let k = index
        .iter()
        .position(|&t| t == 0)
        .expect("the bottle is seen");
    for c in g.iter().filter(|c| c.object == k as i32) {
        let tip =
            c.pose.to_affine().translation.z - duqim_shared::panda::limits::FINGERTIP_BELOW_TCP;
        assert!(
            tip < 0.033 + 0.004 || c.quality < 0.3 * free.quality,
            "a shoulder grasp (tips at {tip:.4}) at quality {} beside {} alone",
            c.quality,
            free.quality
        );
    }
    // (The boxes, 10 cm long and 7 mm from the bottle, fit no grasp.)
}

/// An upright can against the near wall, its top below the rim, and network
/// maps whose every pixel closes towards that wall: the hand fits none of the
/// network's peaks there (a pad would come down on the wall; a taller can's
/// top, above the rim, could be closed on over it), and the analytic detector
/// fills in a grasp along the wall; an object the network already grasps gets
/// nothing added.
#[test]
fn where_the_hand_fits_none_of_the_networks_grasps_the_analytic_detector_fills_in() {
    let scene = r#"
[[objects]]
name = "can"
shape = "cylinder"
half_extents = [0.027, 0.027, 0.028]
position = [0.3575, 0.0, 0.039]
[[objects]]
name = "cube"
shape = "box"
half_extents = [0.02, 0.02, 0.02]
position = [0.5, 0.1, 0.031]
"#;
    let pose = look_at(DVec3::new(0.5, 0.0, 0.55), DVec3::new(0.5, 0.0, 0.0));
    let r = rendered(scene, pose);
    let view = r.view();
    let seen = r.seen();
    // Peaks at the objects' tops, closing along the base frame's x (towards
    // the wall) with a 6 cm opening.
    let tops = [DVec3::new(0.3575, 0.0, 0.067), DVec3::new(0.5, 0.1, 0.051)].map(|p| r.project(p));
    let closing_x = r.image_angle_of_x(DVec3::new(0.5, 0.0, 0.05));
    let maps = peaked_maps(view.width(), view.height(), &tops, closing_x, 0.06);
    let mut g = r.network_grasps(&maps);
    let can = seen
        .truth_index
        .iter()
        .position(|&t| t == 0)
        .expect("the can is detected") as i32;
    assert!(
        g.iter().all(|c| c.object != can),
        "the network's grasps on the can close towards the wall and cannot fit"
    );
    let before: Vec<_> = g
        .iter()
        .filter(|c| c.object != can)
        .map(|c| c.pose)
        .collect();
    assert!(!before.is_empty(), "the cube has the network's grasps");
    r.fill_in(&mut g);
    let on_can: Vec<_> = g.iter().filter(|c| c.object == can).collect();
    assert!(!on_can.is_empty(), "the analytic detector grasps the can");
    for c in &on_can {
        let closing = c.pose.to_affine().matrix3.y_axis;
        assert!(closing.y.abs() > 0.9, "along the wall: closing {closing:?}");
    }
    let after: Vec<_> = g
        .iter()
        .filter(|c| c.object != can)
        .map(|c| c.pose)
        .collect();
    assert_eq!(
        before.len(),
        after.len(),
        "nothing added where the network has grasps"
    );
    assert!(
        g.windows(2).all(|p| p[0].quality >= p[1].quality),
        "best first"
    );
    // Where the network's grasps on the cube all rate below what the planner
    // acts on, the detector's are added beside them.
    let mut weak: Vec<_> = g.iter().filter(|c| c.object != can).copied().collect();
    let cube = weak[0].object;
    for c in &mut weak {
        c.quality = 0.5 * duqim_shared::grasp::Q_TH;
    }
    let n_weak = weak.len();
    r.fill_in(&mut weak);
    let strong = weak
        .iter()
        .filter(|c| c.object == cube && c.quality >= duqim_shared::grasp::Q_TH)
        .count();
    assert!(strong > 0, "the detector fills in the weakly rated cube");
    assert!(
        weak.iter()
            .filter(|c| c.quality == 0.5 * duqim_shared::grasp::Q_TH)
            .count()
            == n_weak,
        "the network's weak grasps stay"
    );
}

/// A grasp-map peak on the support beside a standing bottle, where the
/// height window's top is the bottle's edge, is not offered: the pads would
/// close on the bottle's side off its axis (hierarchy scene 100). The same
/// closing direction at the bottle's own top is.
#[test]
fn a_peak_beside_a_taller_object_is_not_grasped_there() {
    let scene = r#"
[[objects]]
name = "package"
shape = "box"
half_extents = [0.06, 0.03, 0.027]
position = [0.5, 0.1, 0.037]
[[objects]]
name = "bottle"
shape = "cylinder"
half_extents = [0.023, 0.023, 0.055]
position = [0.5, 0.11, 0.1195]
"#;
    let pose = observation_pose();
    let r = rendered(scene, pose);
    let view = r.view();
    // The image angle of the base frame's x at the bottle.
    let closing_x = r.image_angle_of_x(DVec3::new(0.5, 0.11, 0.17));
    // One peak at `at`; 6 cm opening along x.
    let grasps_peaked_at = |at: DVec3| {
        let maps = peaked_maps(
            view.width(),
            view.height(),
            &[r.project(at)],
            closing_x,
            0.06,
        );
        r.network_grasps(&maps)
    };
    let near = |g: &GraspCandidate, x: f64, y: f64| {
        let t = g.pose.to_affine().translation;
        (t.x - x).hypot(t.y - y) < 0.006
    };
    let on_top = grasps_peaked_at(DVec3::new(0.5, 0.11, 0.175));
    assert!(
        on_top.iter().any(|g| near(g, 0.5, 0.11)),
        "the bottle's own top is grasped: {on_top:?}"
    );
    // On the package's top, 2.6 cm from the bottle's axis (3 mm from its side).
    let beside = grasps_peaked_at(DVec3::new(0.5, 0.084, 0.064));
    assert!(
        !beside.iter().any(|g| near(g, 0.5, 0.084)),
        "no grasp centred beside the bottle: {beside:?}"
    );
}

/// A tall box by a wall whose network grasps fit only over the wall (the
/// fingertips above the rim, a shallow hold) also gets the analytic
/// detector's grasps inside the walls, deeper.
#[test]
fn where_the_networks_grasps_fit_only_over_a_wall_the_analytic_detector_fills_in() {
    use duqim_shared::panda::limits::opening;
    use duqim_shared::workcell::BIN;

    let scene = r#"
[[objects]]
name = "box"
shape = "box"
half_extents = [0.02, 0.02, 0.04]
position = [0.625, 0.0, 0.051]
"#;
    let pose = observation_pose();
    let r = rendered(scene, pose);
    let view = r.view();
    // Closing along the base frame's x (towards the wall), 6 cm opening, one
    // peak at the box's top.
    let top = DVec3::new(0.625, 0.0, 0.09);
    let closing_x = r.image_angle_of_x(top);
    let maps = peaked_maps(
        view.width(),
        view.height(),
        &[r.project(top)],
        closing_x,
        0.06,
    );
    let mut g = r.network_grasps(&maps);
    let inside = |c: &GraspCandidate| {
        let t = c.pose.to_affine();
        let opening = opening(f64::from(c.width));
        BIN.pads_inside(
            t.translation.truncate(),
            t.matrix3.y_axis.truncate().normalize(),
            opening,
        )
    };
    assert!(!g.is_empty(), "the network's grasp fits over the wall");
    assert!(
        g.iter()
            .all(|c| !inside(c) && c.quality >= duqim_shared::grasp::Q_TH),
        "every network grasp passes over the wall: {g:?}"
    );
    let shallowest = g
        .iter()
        .map(|c| c.pose.position[2])
        .fold(f64::MAX, f64::min);
    let n_net = g.len();
    r.fill_in(&mut g);
    assert!(g.len() > n_net, "the analytic detector adds grasps");
    let added: Vec<_> = g.iter().filter(|c| inside(c)).collect();
    assert!(!added.is_empty(), "some inside the walls: {g:?}");
    for c in &added {
        assert!(
            c.pose.position[2] < shallowest,
            "deeper than the network's grasp over the wall"
        );
    }
}
