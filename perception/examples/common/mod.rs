//! What the examples share: a world's first view, as an episode's perception
//! receives it, with the oracle's estimate of what it shows.

use std::error::Error;

use duqim_perception::frame::FrameView;
use duqim_perception::oracle::{Oracle, OracleConfig, OracleView};
use duqim_shared::msg::CameraFrameHeader;
use duqim_shared::panda::{self, IkConfig, PandaModel};
use duqim_sim::camera::{CameraConfig, frame_header, observation_pose, render};
use duqim_sim::world::World;

/// One 320 × 240 RGB-D frame (sequence 1) from the observation pose.
pub struct Observed {
    /// The frame's header, as the camera publishes it.
    pub header: CameraFrameHeader,
    /// The frame's RGB-D bytes.
    pub bytes: Vec<u8>,
    /// The oracle's boxes and relations of what the frame shows.
    pub seen: OracleView,
}

impl Observed {
    /// Renders `world` from [`observation_pose`] (the camera's noise seed 3,
    /// the hand closed) and runs the oracle on it.
    #[allow(dead_code)] // not every example picks the noise and the hand
    pub fn new(world: &mut World) -> Result<Self, Box<dyn Error>> {
        Self::with(world, 3, 0.0)
    }

    /// As [`Observed::new`] with the camera's noise seeded by `seed` and the
    /// hand open to `opening` (m) if the world has no arm yet.
    pub fn with(world: &mut World, seed: u64, opening: f64) -> Result<Self, Box<dyn Error>> {
        let cfg = CameraConfig::d435_like(320, 240);
        let pose = observation_pose();
        // The hand that carries the camera, where the planner's observation
        // pose puts it: its housing and fingers are in the image's edge, as in
        // an episode's views (the planner looks with the fingers closed).
        if world.arm_state().is_none() {
            let tcp = pose * panda::flange_to_camera().inverse() * panda::flange_to_tcp();
            let ik = IkConfig {
                limit_margin: 0.05,
                ..IkConfig::default()
            };
            let q = panda::solve_ik(&tcp, &panda::READY, &ik)?.q;
            world.add_arm_opened(&PandaModel::default(), &q, opening)?;
        }
        let f = render(&world.snapshot(), &pose, &cfg, seed);
        let header = frame_header(&cfg, 1, 0, 0, &pose);
        let truth = f.seen(world.ground_truth(), 1);
        let seen = Oracle::new(OracleConfig::default())?.estimate(&truth, &header)?;
        Ok(Self {
            header,
            bytes: f.rgbd_bytes(),
            seen,
        })
    }

    /// The frame as perception reads it.
    pub fn view(&self) -> Result<FrameView<'_>, Box<dyn Error>> {
        Ok(FrameView::new(self.header, &self.bytes)?)
    }
}
