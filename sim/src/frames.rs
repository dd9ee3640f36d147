//! Camera frames out: each one rendered straight into an uninitialised loan
//! of the camera service (`duqim/v1/camera/frame`), so the 2 MB of RGB-D are
//! written once, by the renderer, and never zero-filled or copied after.
//!
//! In lockstep the frame renders on the simulator's loop (simulated time
//! waits for it). In realtime it renders on a camera thread of its own, which
//! holds its own node and publisher: iceoryx2 ports belong to the thread that
//! made them, and neither the render nor a 2 MB copy may sit on the 1 kHz
//! loop. The loop hands the thread a snapshot and takes back the frame's
//! ground truth (visible fractions) for the scorer's topic.

use std::sync::mpsc;

use duqim_shared::msg::{CameraFrameHeader, FrameLayout};
use duqim_shared::services::{self, Ipc, ipc};
use glam::DAffine3;
use iceoryx2::port::publisher::Publisher;

use crate::camera::{self, CameraConfig, FrameTruth};
use crate::error::{Result, SimError};
use crate::world::Snapshot;

/// The camera service's publisher.
pub(crate) type FramePublisher = Publisher<Ipc, [u8], CameraFrameHeader>;

/// Renders the frame `header` describes of `snap` into a loan of `publisher`
/// and sends it; the frame's ground truth back.
pub(crate) fn render_and_send(
    publisher: &FramePublisher,
    snap: &Snapshot,
    header: &CameraFrameHeader,
    cam: &CameraConfig,
) -> Result<FrameTruth> {
    let layout = FrameLayout::rgbd(cam.width as usize, cam.height as usize);
    let mut sample = publisher
        .loan_slice_uninit(layout.len())
        .map_err(ipc("loan camera frame"))?;
    *sample.user_header_mut() = *header;
    let pose: DAffine3 = header.camera_pose.to_affine();
    let truth = camera::render_into(snap, &pose, cam, header.seq, sample.payload_mut())
        .ok_or_else(|| {
            SimError::Config(format!(
                "a {}×{} camera frame does not fit the loan of {} bytes",
                cam.width,
                cam.height,
                layout.len()
            ))
        })?;
    // SAFETY: `render_into` wrote every byte of the slice (RGB, padding and
    // depth cover 0..layout.len(), which it checked is the slice's length).
    let sample = unsafe { sample.assume_init() };
    sample.send().map_err(ipc("send camera frame"))?;
    Ok(truth)
}

/// Realtime: the thread that renders and publishes frames.
pub(crate) struct CameraThread {
    jobs: Option<mpsc::SyncSender<(Snapshot, CameraFrameHeader)>>,
    done: mpsc::Receiver<Result<(CameraFrameHeader, FrameTruth)>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl CameraThread {
    /// Starts it with its own node (`duqim-sim-camera@prefix`) and camera
    /// publisher under `prefix`; returns once they are open, or their error.
    pub(crate) fn start(prefix: &str, cam: CameraConfig) -> Result<Self> {
        // A rendezvous: a frame is handed over only to a thread waiting for one.
        let (jobs, inbox) = mpsc::sync_channel::<(Snapshot, CameraFrameHeader)>(0);
        let (out, done) = mpsc::channel();
        let (opened, ready) = mpsc::channel::<Result<()>>();
        let prefix = prefix.to_owned();
        let thread = std::thread::Builder::new()
            .name("camera".into())
            .spawn(move || {
                let ports = services::process_node("duqim-sim-camera", &prefix).and_then(|node| {
                    let publisher =
                        services::slice_publisher(&node, &prefix, &services::CAMERA_FRAME)?;
                    Ok((node, publisher))
                });
                let (_node, publisher) = match ports {
                    Ok(p) => {
                        let _ = opened.send(Ok(()));
                        p
                    }
                    Err(e) => {
                        let _ = opened.send(Err(e.into()));
                        return;
                    }
                };
                // Ends when the loop drops its sender.
                for (snap, header) in inbox {
                    let result =
                        render_and_send(&publisher, &snap, &header, &cam).map(|t| (header, t));
                    if out.send(result).is_err() {
                        break;
                    }
                }
            })
            .map_err(|e| SimError::Config(format!("cannot start the camera thread: {e}")))?;
        match ready.recv() {
            Ok(Ok(())) => Ok(Self {
                jobs: Some(jobs),
                done,
                thread: Some(thread),
            }),
            Ok(Err(e)) => Err(e),
            Err(_) => Err(SimError::Config(
                "the camera thread ended before its ports were open".into(),
            )),
        }
    }

    /// Hands over a frame to render; false (and nothing queued) while the
    /// previous one is still in flight: one frame at a time.
    pub(crate) fn request(&self, snap: Snapshot, header: CameraFrameHeader) -> bool {
        self.jobs
            .as_ref()
            .is_some_and(|j| j.try_send((snap, header)).is_ok())
    }

    /// A frame sent since the last call, with its ground truth, or the
    /// error that kept it from going out.
    pub(crate) fn finished(&self) -> Option<Result<(CameraFrameHeader, FrameTruth)>> {
        match self.done.try_recv() {
            Ok(r) => Some(r),
            Err(mpsc::TryRecvError::Empty) => None,
            Err(mpsc::TryRecvError::Disconnected) => Some(Err(SimError::Config(
                "the camera thread ended; see the log above".into(),
            ))),
        }
    }
}

impl Drop for CameraThread {
    fn drop(&mut self) {
        // Closing the queue ends the thread after the frame in hand.
        self.jobs.take();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
