//! Each message as Rerun entities, on the `robot_time` timeline (the joint
//! states' clock: simulated time in lockstep, `CLOCK_MONOTONIC` on a robot).
//!
//! Entity tree:
//! - `world/camera` the camera's pose and pinhole; under it, in the image:
//!   `rgb`, `depth`, `detections` (boxes, P(object), P(¬ε)), `support` (this
//!   view's A_ij as arrows between boxes) and `fused_support` (the planner's
//!   fused matrix when it acted);
//! - `world/objects` and `world/support`: the estimate in 3-D (points on the
//!   objects' tops, A_ij as arrows between them);
//! - `world/arm/chain`, `world/arm/tcp`, `world/arm/tcp_path/<motion>`: the
//!   Panda from its joint states;
//! - `world/planner/grasp` and `world/planner/target`: the grasp executed,
//!   where an action aimed;
//! - `world/truth/objects` and `world/truth/support`: the simulator's ground
//!   truth, labelled as truth;
//! - `belief/h_max`, `belief/fused`, `belief/p_not_eps`: H_max of each
//!   decision, the fused matrix, P(¬ε) per object; `planner/actions` one
//!   line per action; `maps/quality` the grasp network's quality map;
//!   `motion/*` and `gripper/*` the commands and reports, one line each.
//!
//! Actions are on the `action` timeline too (the episode record's index).

use std::collections::VecDeque;

use duqim_shared::MAX_OBJECTS;
use duqim_shared::msg::{
    ActionKind, CameraFrameHeader, FrameLayout, GraspMapHeader, GraspPlane, GripperAction,
    GripperCommand, GroundTruth, JointState, MotionError, MotionKind, MotionRequest, MotionState,
    MotionStatus, PlannerAction, SceneEstimate, action_flags, object_flags,
};
use rerun::RecordingStream;

use crate::geometry::{
    arm_chain, arrow_between, centre, edge_colour, edges, gripper_outline, safe_colour,
};
use crate::inbox::Message;

/// Scenes kept to draw a later action's matrix on the boxes it indexes.
const SCENES_KEPT: usize = 16;

fn colour([r, g, b]: [u8; 3]) -> rerun::Color {
    rerun::Color::from_rgb(r, g, b)
}

/// Writes messages into one recording.
pub struct Painter {
    rec: RecordingStream,
    scenes: VecDeque<SceneEstimate>,
    /// The TCP's path since the last motion request, and that motion's id.
    path: Vec<[f32; 3]>,
    motion: Option<u64>,
    /// Log calls Rerun refused (bad data; it says why in its own log).
    pub failed: u64,
}

impl Painter {
    /// A painter on `rec`; logs the static parts (the world's axes).
    pub fn new(rec: RecordingStream) -> Self {
        let mut p = Self {
            rec,
            scenes: VecDeque::new(),
            path: Vec::new(),
            motion: None,
            failed: 0,
        };
        // The robot's base frame: z up, as the simulator and FK use it.
        let up = p
            .rec
            .log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP());
        p.check(up);
        p
    }

    /// The recording (to flush it).
    pub fn recording(&self) -> &RecordingStream {
        &self.rec
    }

    fn check(&mut self, r: rerun::RecordingStreamResult<()>) {
        if let Err(e) = r {
            if self.failed == 0 {
                tracing::warn!("rerun refused an entity: {e}");
            }
            self.failed += 1;
        }
    }

    fn log(&mut self, path: &str, what: &impl rerun::AsComponents) {
        let r = self.rec.log(path, what);
        self.check(r);
    }

    fn at(&self, ns: u64) {
        self.rec.set_duration_secs("robot_time", ns as f64 * 1e-9);
    }

    /// Records one message.
    pub fn paint(&mut self, m: &Message) {
        match m {
            Message::Frame(h, bytes) => self.frame(h, bytes),
            Message::Scene(s) => self.scene(s),
            Message::Maps(h, v) => self.maps(h, v),
            Message::State(s) => self.state(s),
            Message::Request(r) => self.request(r),
            Message::Status(s) => self.status(s),
            Message::Gripper(g) => self.gripper(g),
            Message::Truth(t) => self.truth(t),
            Message::Action(a) => self.action(a),
        }
    }

    fn camera(
        &mut self,
        pose: &duqim_shared::msg::Pose,
        k: &duqim_shared::msg::Intrinsics,
        w: u32,
        h: u32,
    ) {
        let q = pose.orientation;
        let t = rerun::Transform3D::from_translation(pose.position.map(|x| x as f32))
            .with_quaternion(rerun::Quaternion::from_xyzw(q.map(|x| x as f32)));
        self.log("world/camera", &t);
        let pin = rerun::Pinhole::from_focal_length_and_resolution(
            [k.fx as f32, k.fy as f32],
            [w as f32, h as f32],
        )
        .with_principal_point([k.cx as f32, k.cy as f32]);
        self.log("world/camera", &pin);
    }

    fn frame(&mut self, h: &CameraFrameHeader, bytes: &[u8]) {
        self.at(h.stamp_ns);
        self.camera(&h.camera_pose, &h.intrinsics, h.width, h.height);
        let layout = FrameLayout::rgbd(h.width as usize, h.height as usize);
        let size = [h.width, h.height];
        // Validated by the inbox: both ranges lie inside the slice.
        let rgb = rerun::Image::from_rgb24(bytes[layout.rgb.clone()].to_vec(), size);
        self.log("world/camera/rgb", &rgb);
        let depth = rerun::DepthImage::from_data_type_and_bytes(
            bytes[layout.depth.clone()].to_vec(),
            size,
            rerun::ChannelDatatype::F32,
        )
        .with_meter(1.0);
        self.log("world/camera/depth", &depth);
    }

    fn scene(&mut self, s: &SceneEstimate) {
        self.at(s.source_stamp_ns);
        let n = s.n_objects as usize;
        let safe = s
            .adjacency()
            .map(|a| a.safe_grasp_probs())
            .unwrap_or([1.0; MAX_OBJECTS]);
        let boxes = s.boxes();
        let labels: Vec<String> = boxes
            .iter()
            .enumerate()
            .map(|(i, b)| format!("#{i} P(obj) {:.2} P(¬ε) {:.2}", b.score, safe[i]))
            .collect();
        let b2 = rerun::Boxes2D::from_mins_and_sizes(
            boxes.iter().map(|b| [b.x_min, b.y_min]),
            boxes.iter().map(|b| [b.x_max - b.x_min, b.y_max - b.y_min]),
        )
        .with_labels(labels.clone())
        .with_colors((0..n).map(|i| colour(safe_colour(safe[i]))));
        self.log("world/camera/detections", &b2);
        self.support_2d("world/camera/support", boxes, &s.adjacency, n);
        // 3-D: a point on each object's top, and the same arrows between them.
        let pts: Vec<(usize, [f32; 3])> = (0..n)
            .filter_map(|i| s.position(i).map(|p| (i, p)))
            .collect();
        let points = rerun::Points3D::new(pts.iter().map(|(_, p)| *p))
            .with_labels(pts.iter().map(|(i, _)| labels[*i].clone()))
            .with_colors(pts.iter().map(|(i, _)| colour(safe_colour(safe[*i]))))
            .with_radii([0.008]);
        self.log("world/objects", &points);
        let mut origins = Vec::new();
        let mut vectors = Vec::new();
        let mut colours = Vec::new();
        for e in edges(&s.adjacency, n) {
            if let (Some(a), Some(b)) = (s.position(e.from), s.position(e.to)) {
                let (o, v) = arrow_between(a, b);
                origins.push(o);
                vectors.push(v);
                colours.push(colour(edge_colour(e.p)));
            }
        }
        let arrows = rerun::Arrows3D::from_vectors(vectors)
            .with_origins(origins)
            .with_colors(colours);
        self.log("world/support", &arrows);
        if self.scenes.len() == SCENES_KEPT {
            self.scenes.pop_front();
        }
        self.scenes.push_back(*s);
    }

    fn support_2d(
        &mut self,
        path: &str,
        boxes: &[duqim_shared::msg::BoundingBox],
        a: &[[f32; MAX_OBJECTS]; MAX_OBJECTS],
        n: usize,
    ) {
        let n = n.min(boxes.len());
        let es = edges(a, n);
        let arrows = rerun::Arrows2D::from_vectors(es.iter().map(|e| {
            let (f, t) = (centre(&boxes[e.from]), centre(&boxes[e.to]));
            [t[0] - f[0], t[1] - f[1]]
        }))
        .with_origins(es.iter().map(|e| centre(&boxes[e.from])))
        .with_colors(es.iter().map(|e| colour(edge_colour(e.p))))
        .with_radii(es.iter().map(|e| 1.0 + 3.0 * e.p))
        .with_labels(es.iter().map(|e| format!("{:.2}", e.p)));
        self.log(path, &arrows);
    }

    fn maps(&mut self, h: &GraspMapHeader, values: &[f32]) {
        self.at(h.source_stamp_ns);
        let q = h.plane(values, GraspPlane::Quality);
        let img = rerun::Image::from_elements(q, [h.width, h.height], rerun::ColorModel::L);
        self.log("maps/quality", &img);
    }

    fn state(&mut self, s: &JointState) {
        self.at(s.stamp_ns);
        let chain = arm_chain(&s.q);
        // The chain ends at the TCP: one forward kinematics per state.
        let p = chain.last().copied().unwrap_or_default();
        self.log(
            "world/arm/chain",
            &rerun::LineStrips3D::new([chain.clone()]).with_radii([0.02]),
        );
        self.log(
            "world/arm/joints",
            &rerun::Points3D::new(chain).with_radii([0.025]),
        );
        self.log(
            "world/arm/tcp",
            &rerun::Points3D::new([p]).with_radii([0.01]),
        );
        self.path.push(p);
        self.log("gripper/width", &rerun::Scalars::single(s.gripper_width));
    }

    /// The path of the motion that just ended, kept as its own entity.
    fn close_path(&mut self) {
        if let Some(id) = self.motion.take()
            && self.path.len() > 1
        {
            let strip =
                rerun::LineStrips3D::new([std::mem::take(&mut self.path)]).with_radii([0.004]);
            self.log(&format!("world/arm/tcp_path/{id}"), &strip);
        }
        self.path.clear();
    }

    fn request(&mut self, r: &MotionRequest) {
        self.close_path();
        self.motion = Some(r.id);
        let what = match MotionKind::try_from(r.kind) {
            Ok(MotionKind::JointTarget) => format!(
                "motion {}: joint target (velocity ×{:.2}, acceleration ×{:.2})",
                r.id, r.velocity_scale, r.acceleration_scale
            ),
            Ok(MotionKind::Stop) => format!("motion {}: stop", r.id),
            Err(_) => format!("motion {}: kind {}", r.id, r.kind),
        };
        self.log("motion/requests", &rerun::TextLog::new(what));
    }

    fn status(&mut self, s: &MotionStatus) {
        self.at(s.stamp_ns);
        let state = MotionState::try_from(s.state).ok();
        let name = state.map_or("unknown", |st| match st {
            MotionState::Idle => "idle",
            MotionState::Running => "running",
            MotionState::Finished => "finished",
            MotionState::Failed => "failed",
            MotionState::Aborted => "aborted",
        });
        let error =
            MotionError::try_from(s.error).map_or("unknown".to_owned(), |e| format!("{e:?}"));
        let line = if s.error == MotionError::None.code() {
            format!("motion {}: {name}", s.request_id)
        } else {
            format!("motion {}: {name} ({error})", s.request_id)
        };
        let mut log = rerun::TextLog::new(line);
        if matches!(state, Some(MotionState::Failed | MotionState::Aborted)) {
            log = log.with_level(rerun::TextLogLevel::WARN);
        }
        self.log("motion/status", &log);
        if matches!(
            state,
            Some(MotionState::Finished | MotionState::Failed | MotionState::Aborted)
        ) {
            self.close_path();
        }
    }

    fn gripper(&mut self, g: &GripperCommand) {
        let action =
            GripperAction::try_from(g.action).map_or("unknown".to_owned(), |a| format!("{a:?}"));
        let line = format!(
            "gripper {}: {action} to {:.3} m at {:.2} m/s, force {:.0} N",
            g.seq, g.width, g.speed, g.force
        );
        self.log("gripper/commands", &rerun::TextLog::new(line));
    }

    fn truth(&mut self, t: &GroundTruth) {
        self.at(t.stamp_ns);
        let objs = t.objects();
        let labels = objs.iter().map(|o| {
            let mut l = format!("truth {}", o.id);
            for (bit, name) in [
                (object_flags::HELD, "held"),
                (object_flags::CLEARED, "cleared"),
                (object_flags::BROKEN, "broken"),
                (object_flags::FELL, "fell"),
            ] {
                if o.flags & bit != 0 {
                    l.push(' ');
                    l.push_str(name);
                }
            }
            l
        });
        let colours = objs.iter().map(|o| {
            colour(
                if o.flags & (object_flags::BROKEN | object_flags::FELL) != 0 {
                    [220, 40, 40]
                } else if o.flags & object_flags::CLEARED != 0 {
                    [80, 160, 240]
                } else {
                    [200, 200, 200]
                },
            )
        });
        let boxes = rerun::Boxes3D::from_centers_and_half_sizes(
            objs.iter().map(|o| o.pose.position.map(|x| x as f32)),
            objs.iter().map(|o| o.half_extents.map(|x| x as f32)),
        )
        .with_quaternions(
            objs.iter()
                .map(|o| rerun::Quaternion::from_xyzw(o.pose.orientation.map(|x| x as f32))),
        )
        .with_labels(labels.collect::<Vec<_>>())
        .with_colors(colours.collect::<Vec<_>>());
        self.log("world/truth/objects", &boxes);
        let n = objs.len();
        let mut origins = Vec::new();
        let mut vectors = Vec::new();
        for i in 0..n {
            for j in 0..n {
                if i != j && t.rests_on(i, j) {
                    let (o, v) = arrow_between(
                        objs[i].pose.position.map(|x| x as f32),
                        objs[j].pose.position.map(|x| x as f32),
                    );
                    origins.push(o);
                    vectors.push(v);
                }
            }
        }
        self.log(
            "world/truth/support",
            &rerun::Arrows3D::from_vectors(vectors)
                .with_origins(origins)
                .with_colors([colour([60, 120, 255])]),
        );
    }

    fn action(&mut self, a: &PlannerAction) {
        self.rec.set_time_sequence("action", a.seq as i64);
        self.at(a.decided_ns);
        let kind = a.action_kind().unwrap_or(ActionKind::View);
        let belief = a.flags & action_flags::BELIEF_USED != 0;
        self.log("belief/h_max", &rerun::Scalars::single(f64::from(a.h_max)));
        let line = match kind {
            ActionKind::View => format!(
                "action {}: view {} (H_max {:.3} nats; {} views fused after it)",
                a.seq, a.view, a.h_max, a.views
            ),
            ActionKind::Grasp => format!(
                "action {}: grasp object {} (quality {:.2}, P(¬ε) {:.2}, H_max {:.3}{}{}){}",
                a.seq,
                a.object,
                a.grasp.quality,
                a.p_safe,
                a.h_max,
                if belief {
                    ""
                } else {
                    "; baseline: belief not used"
                },
                if a.flags & action_flags::FORCED != 0 {
                    "; view budget spent"
                } else {
                    ""
                },
                if a.flags & action_flags::HELD != 0 {
                    ": held"
                } else {
                    ": nothing held"
                },
            ),
            ActionKind::Push => format!(
                "action {}: push object {} along ({:.2}, {:.2})",
                a.seq, a.object, a.direction[0], a.direction[1]
            ),
        };
        self.log("planner/actions", &rerun::TextLog::new(line));
        let target = a.target.map(|x| x as f32);
        self.log(
            "world/planner/target",
            &rerun::Points3D::new([target])
                .with_radii([0.012])
                .with_colors([colour([255, 200, 0])]),
        );
        if kind == ActionKind::Grasp {
            self.log(
                "world/planner/grasp",
                &rerun::LineStrips3D::new(gripper_outline(&a.grasp))
                    .with_radii([0.003])
                    .with_colors([colour([255, 200, 0])]),
            );
        }
        // The belief after a view belongs to the view's new frame.
        if kind == ActionKind::View {
            self.at(a.ended_ns);
        }
        let n = a.n_objects as usize;
        let flat: Vec<f32> = (0..n).flat_map(|i| a.adjacency[i][..n].to_vec()).collect();
        let tensor = rerun::Tensor::new(rerun::TensorData::new(
            vec![n as u64, n as u64],
            rerun::TensorBuffer::F32(flat.into()),
        ));
        self.log("belief/fused", &tensor);
        self.log("belief/p_not_eps", &rerun::BarChart::new(a.safe().to_vec()));
        if let Some(s) = self
            .scenes
            .iter()
            .rev()
            .find(|s| s.seq == a.scene_seq)
            .copied()
        {
            self.support_2d("world/camera/fused_support", s.boxes(), &a.adjacency, n);
        }
        self.rec.disable_timeline("action");
    }
}
