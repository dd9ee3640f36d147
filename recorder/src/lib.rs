//! `duqim-recorder`: writes what the system publishes into a Rerun recording
//! (`.rrd`), for a person to look at afterwards (`rerun episode.rrd`).
//!
//! No other process knows the recorder exists: it only subscribes, and
//! iceoryx2 overwrites what it has not read rather than wait for it. A
//! receiving loop copies each sample out at once and hands it to a writer
//! thread through a bounded queue; when the writer (a slow disk, a big
//! frame) falls behind, the queue drops and counts messages instead of
//! growing. The recording holds only what was published.
//!
//! Rooms: [`inbox`] (the subscriptions, validation, counts), [`queue`] (the
//! bounded hand-over to the writer), [`geometry`] (what the pictures are
//! made of), [`paint`] (messages as Rerun entities).

pub mod error;
pub mod geometry;
pub mod inbox;
pub mod paint;
pub mod queue;

use std::path::PathBuf;
use std::time::Duration;

use duqim_shared::services;

pub use error::{RecorderError, Result};
use inbox::{Counts, Inbox, Kind, Message};
use paint::Painter;

/// What to record and where.
#[derive(Debug, Clone)]
pub struct Options {
    /// Service-name prefix of the system to record.
    pub prefix: String,
    /// The `.rrd` file written.
    pub out: PathBuf,
    /// Robot time between two joint states recorded (ns).
    pub state_period_ns: u64,
    /// Messages waiting for the writer at most.
    pub queue: usize,
    /// Of those, frames and grasp maps (megabytes each) at most.
    pub heavy_queue: usize,
    /// How long the receiving loop sleeps when nothing is waiting.
    pub poll: Duration,
    /// The recording's name in the viewer.
    pub name: String,
}

/// What a recording holds and what it missed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Summary {
    /// Per service: taken, refused, lost (see [`Counts`]).
    pub counts: Counts,
    /// Messages Rerun refused to log.
    pub paint_failures: u64,
}

impl Summary {
    /// One line per service that saw anything.
    pub fn table(&self) -> String {
        let mut s = String::from("service            taken  refused  lost\n");
        for k in Kind::ALL {
            let (t, r, l) = (
                Counts::get(&self.counts.taken, k),
                Counts::get(&self.counts.refused, k),
                Counts::get(&self.counts.lost, k),
            );
            if t + r + l > 0 {
                s.push_str(&format!("{:<18} {t:>6} {r:>8} {l:>5}\n", k.name()));
            }
        }
        s
    }
}

/// Checks the options a user gave.
pub fn validate(o: &Options) -> Result<()> {
    let usage = |e: duqim_shared::Error| RecorderError::Usage(e.to_string());
    duqim_shared::validate::count("--state-period-ms", o.state_period_ns / 1_000_000, 1, 1000)
        .map_err(usage)?;
    duqim_shared::validate::count("--queue", o.queue as u64, 1, 1 << 20).map_err(usage)?;
    duqim_shared::validate::count("--frame-queue", o.heavy_queue as u64, 1, 1024).map_err(usage)?;
    if o.heavy_queue > o.queue {
        return Err(RecorderError::Usage(format!(
            "--frame-queue {} exceeds --queue {}: frames and maps are part of the queue",
            o.heavy_queue, o.queue
        )));
    }
    if o.out.extension().is_none_or(|e| e != "rrd") {
        return Err(RecorderError::Usage(format!(
            "--out {}: a Rerun recording ends in .rrd",
            o.out.display()
        )));
    }
    Ok(())
}

/// Records the system under `o.prefix` into `o.out` until SIGINT or SIGTERM;
/// `ready` is called once every subscription is open.
pub fn record(o: &Options, ready: impl FnOnce()) -> Result<Summary> {
    validate(o)?;
    let rec = rerun::RecordingStreamBuilder::new("duqim")
        .recording_name(o.name.clone())
        .save(&o.out)
        .map_err(|e| RecorderError::Output {
            path: o.out.clone(),
            detail: e.to_string(),
        })?;
    let node = services::process_node("duqim-recorder", &o.prefix)?;
    let mut inbox = Inbox::open(&node, &o.prefix, o.state_period_ns)?;

    let (mut tx, rx) = queue::bounded(o.queue, o.heavy_queue);
    let writer = std::thread::Builder::new()
        .name("rrd-writer".into())
        .spawn(move || {
            let mut painter = Painter::new(rec);
            while let Some(m) = rx.next() {
                painter.paint(&m);
            }
            let flushed = painter.recording().flush_blocking();
            (painter.failed, flushed.is_ok())
        })
        .map_err(|_| RecorderError::Writer("could not be started"))?;
    ready();

    let mut offer = |m: Message| {
        tx.offer(m);
    };
    loop {
        let got = inbox.drain(&mut offer)?;
        // Sleep only when nothing came; look at the stop flag every time
        // (states arrive without pause in lockstep).
        let sleep = if got == 0 { o.poll } else { Duration::ZERO };
        if !services::keep_running(&node, sleep) {
            break;
        }
    }
    // What arrived with the stop signal still goes in.
    inbox.drain(&mut offer)?;
    let dropped = tx.dropped;
    drop(tx);
    let (paint_failures, flushed) = writer
        .join()
        .map_err(|_| RecorderError::Writer("panicked"))?;
    if !flushed {
        return Err(RecorderError::Output {
            path: o.out.clone(),
            detail: "the last messages could not be flushed to disk".into(),
        });
    }
    let mut counts = inbox.counts();
    for (lost, d) in counts.lost.iter_mut().zip(dropped) {
        *lost += d;
    }
    for (taken, d) in counts.taken.iter_mut().zip(dropped) {
        *taken -= d;
    }
    Ok(Summary {
        counts,
        paint_failures,
    })
}
