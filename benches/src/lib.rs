//! Set-ups the benches share (the benches themselves live in
//! `benches/benches`): the episodes' observation pose, and one frame of a
//! world as perception receives it with the oracle's boxes of it.

use duqim_perception::frame::FrameView;
use duqim_perception::oracle::{Oracle, OracleConfig, OracleView};
use duqim_shared::msg::CameraFrameHeader;
use duqim_sim::camera::{CameraConfig, frame_header, render};
use duqim_sim::world::World;

pub use duqim_sim::camera::observation_pose;

/// One RGB-D frame (sequence 1) and the oracle's estimate of what it shows.
pub struct Observed {
    /// The frame's header, as the camera publishes it.
    pub header: CameraFrameHeader,
    /// The frame's RGB-D bytes.
    pub bytes: Vec<u8>,
    /// The oracle's boxes and relations (what the camera saw of the ground truth).
    pub oracle: OracleView,
}

impl Observed {
    /// Renders `world` from [`observation_pose`] with noise `seed` and runs
    /// the oracle, set up by `oracle`, on what the frame shows. Panics on a
    /// set-up a bench cannot run with.
    pub fn new(world: &mut World, cam: &CameraConfig, seed: u64, oracle: OracleConfig) -> Self {
        let pose = observation_pose();
        let f = render(&world.snapshot(), &pose, cam, seed);
        let header = frame_header(cam, 1, 0, 0, &pose);
        let truth = f.seen(world.ground_truth(), 1);
        let oracle = Oracle::new(oracle)
            .and_then(|mut o| o.estimate(&truth, &header))
            .unwrap_or_else(|e| panic!("{e}"));
        Self {
            header,
            bytes: f.rgbd_bytes(),
            oracle,
        }
    }

    /// The frame as perception reads it.
    pub fn view(&self) -> FrameView<'_> {
        FrameView::new(self.header, &self.bytes).unwrap_or_else(|e| panic!("{e}"))
    }
}
