//! What the examples share: a world's first view, as an episode's perception
//! receives it, with the oracle's estimate of what it shows.

use std::error::Error;

use duqim_perception::frame::FrameView;
use duqim_perception::oracle::{Oracle, OracleConfig, OracleView};
use duqim_shared::msg::CameraFrameHeader;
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
    /// Renders `world` from [`observation_pose`] (the camera's noise seed 3)
    /// and runs the oracle on it.
    #[allow(dead_code)] // not every example picks the noise
    pub fn new(world: &mut World) -> Result<Self, Box<dyn Error>> {
        Self::with_noise(world, 3)
    }

    /// As [`Observed::new`] with the camera's noise seeded by `seed`.
    pub fn with_noise(world: &mut World, seed: u64) -> Result<Self, Box<dyn Error>> {
        let cfg = CameraConfig::d435_like(320, 240);
        let pose = observation_pose();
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
