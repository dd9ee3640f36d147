//! The bounded hand-over from the receiving loop to the writer thread.
//!
//! The receiving loop must never wait for the writer (a slow disk, a big
//! frame being encoded): it would then read iceoryx2's buffers late and lose
//! messages there without knowing which. So the queue has a fixed capacity,
//! and frames and grasp maps (megabytes each) a smaller one of their own;
//! what does not fit is dropped at once and counted per service.

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};

use crate::inbox::Message;

/// The sending side, owned by the receiving loop.
pub struct Sender {
    tx: SyncSender<Message>,
    heavy: Arc<AtomicUsize>,
    heavy_capacity: usize,
    /// Messages dropped, per service ([`crate::inbox::Kind`] order).
    pub dropped: [u64; 9],
}

/// The receiving side, owned by the writer.
pub struct Writer {
    rx: Receiver<Message>,
    heavy: Arc<AtomicUsize>,
}

/// A queue of at most `capacity` messages, of which at most `heavy_capacity`
/// frames or grasp maps.
pub fn bounded(capacity: usize, heavy_capacity: usize) -> (Sender, Writer) {
    let (tx, rx) = sync_channel(capacity);
    let heavy = Arc::new(AtomicUsize::new(0));
    (
        Sender {
            tx,
            heavy: Arc::clone(&heavy),
            heavy_capacity,
            dropped: [0; 9],
        },
        Writer { rx, heavy },
    )
}

impl Sender {
    /// Queues `m`, or drops and counts it when the queue is full; never waits.
    /// True when queued.
    pub fn offer(&mut self, m: Message) -> bool {
        let kind = m.kind() as usize;
        let heavy = m.is_heavy();
        // Reserve a heavy place first, so that two frames never both fit in one.
        if heavy
            && self
                .heavy
                .fetch_update(Ordering::AcqRel, Ordering::Acquire, |n| {
                    (n < self.heavy_capacity).then_some(n + 1)
                })
                .is_err()
        {
            self.dropped[kind] += 1;
            return false;
        }
        match self.tx.try_send(m) {
            Ok(()) => true,
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => {
                if heavy {
                    self.heavy.fetch_sub(1, Ordering::AcqRel);
                }
                self.dropped[kind] += 1;
                false
            }
        }
    }
}

impl Writer {
    /// The next message, waiting for one; `None` once the sender is gone
    /// and everything queued was taken.
    pub fn next(&self) -> Option<Message> {
        let m = self.rx.recv().ok()?;
        if m.is_heavy() {
            self.heavy.fetch_sub(1, Ordering::AcqRel);
        }
        Some(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::inbox::Kind;
    use duqim_shared::msg::{CameraFrameHeader, JointState};
    use duqim_shared::panda::READY;

    fn frame() -> Message {
        Message::Frame(CameraFrameHeader::default(), vec![0; 16])
    }

    fn state() -> Message {
        Message::State(JointState::at_rest(READY))
    }

    #[test]
    fn a_full_queue_drops_and_counts_instead_of_waiting() {
        let (mut tx, rx) = bounded(3, 1);
        assert!(tx.offer(frame()));
        // One frame at a time: the second is dropped though the queue has room.
        assert!(!tx.offer(frame()));
        assert!(tx.offer(state()));
        assert!(tx.offer(state()));
        // Three queued: full.
        assert!(!tx.offer(state()));
        assert_eq!(tx.dropped[Kind::Frame as usize], 1);
        assert_eq!(tx.dropped[Kind::State as usize], 1);
        // The writer takes the frame: there is room for another.
        assert!(matches!(rx.next(), Some(Message::Frame(..))));
        assert!(tx.offer(frame()));
        drop(tx);
        let rest: Vec<Kind> = std::iter::from_fn(|| rx.next()).map(|m| m.kind()).collect();
        assert_eq!(rest, vec![Kind::State, Kind::State, Kind::Frame]);
    }
}
