//! The peers the controller depends on, watched so that it brakes within a
//! tick or two of one disappearing, not when a heartbeat runs out.
//!
//! A heartbeat can only tell a dead planner from a slow one after its period
//! (a second here), and a missing state only after `state_timeout_ticks`. The
//! kernel knows at once: a pidfd (`pidfd_open(2)`) becomes readable the moment
//! its process ends, however it ended. A thread finds each peer's PID in
//! iceoryx2's node registry (node `process@prefix`, see
//! `duqim_shared::services::process_node`), opens a pidfd on it and sleeps in
//! `poll(2)`; when one becomes readable it marks that peer gone in an atomic
//! word, which the process loop reads once a cycle: no lock, no allocation,
//! no system call on the 1 kHz path.
//!
//! A peer is found again after it went (a restarted planner is watched
//! anew). Only peers on this machine can be watched so: on a real Franka the
//! states come from the robot over FCI, whose own link watchdog stops it.

use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::time::Duration;

use duqim_shared::clock::monotonic_ns;
use duqim_shared::services;

use crate::controller::Source;
use crate::wait::{self, Woken};
use crate::{ControllerError, Result};

/// A process the controller depends on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Peer {
    /// Its process name, as it names its node (`duqim-planner`).
    pub process: &'static str,
    /// What it gives the controller.
    pub source: Source,
}

/// The planner: motion requests and their heartbeats.
pub const PLANNER: Peer = Peer {
    process: "duqim-planner",
    source: Source::Commands,
};

/// The simulator: joint states (when the robot link is the simulator).
pub const SIMULATOR: Peer = Peer {
    process: "duqim-sim",
    source: Source::States,
};

/// At most this many peers are watched.
pub const MAX_PEERS: usize = 4;

/// A peer that went.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Gone {
    /// Which.
    pub peer: Peer,
    /// The PID it had.
    pub pid: u32,
    /// `CLOCK_MONOTONIC` (ns) when the watch saw it go.
    pub at_ns: u64,
}

/// What the watching thread and the process loop share, one slot a peer.
struct Shared {
    /// Bit `i`: peer `i` went and the loop has not taken it yet.
    gone: AtomicU32,
    /// Bit `i`: peer `i` is watched now.
    watching: AtomicU32,
    pid: [AtomicU32; MAX_PEERS],
    at_ns: [AtomicU64; MAX_PEERS],
    stop: AtomicBool,
}

/// The watch: a thread that lives as long as this value.
pub struct PeerWatch {
    peers: Vec<Peer>,
    shared: Arc<Shared>,
    thread: Option<std::thread::JoinHandle<()>>,
}

/// How often the registry is read for a peer not yet watched, and how long
/// one `poll` may sleep before the thread looks at its stop flag.
const LOOK: Duration = Duration::from_millis(50);

impl PeerWatch {
    /// Starts watching `peers` of the system under `prefix`.
    pub fn start(prefix: &str, peers: &[Peer]) -> Result<Self> {
        if peers.len() > MAX_PEERS {
            return Err(ControllerError::Config(format!(
                "{} peers to watch, at most {MAX_PEERS}",
                peers.len()
            )));
        }
        let shared = Arc::new(Shared {
            gone: AtomicU32::new(0),
            watching: AtomicU32::new(0),
            pid: Default::default(),
            at_ns: Default::default(),
            stop: AtomicBool::new(false),
        });
        let processes: Vec<&'static str> = peers.iter().map(|p| p.process).collect();
        let prefix = prefix.to_owned();
        let theirs = shared.clone();
        let thread = std::thread::Builder::new()
            .name("peer-watch".into())
            .spawn(move || {
                // It sleeps in poll; at the loop's priority it would only
                // steal its core when a registry read takes long.
                duqim_shared::sched::normal();
                watch(&prefix, &processes, &theirs)
            })
            .map_err(|e| ControllerError::Process(format!("cannot start the peer watch: {e}")))?;
        Ok(Self {
            peers: peers.to_vec(),
            shared,
            thread: Some(thread),
        })
    }

    /// A peer gone since the last call, oldest slot first; each is reported
    /// once. Lock- and allocation-free: two atomic operations.
    pub fn take_gone(&self) -> Option<Gone> {
        let bits = self.shared.gone.load(Ordering::Acquire);
        if bits == 0 {
            return None;
        }
        let i = bits.trailing_zeros() as usize;
        self.shared.gone.fetch_and(!(1 << i), Ordering::AcqRel);
        Some(Gone {
            peer: self.peers[i],
            pid: self.shared.pid[i].load(Ordering::Acquire),
            at_ns: self.shared.at_ns[i].load(Ordering::Acquire),
        })
    }

    /// The PID of `peer` if it is watched now (found alive, not gone since).
    pub fn watching(&self, peer: Peer) -> Option<u32> {
        let i = self.peers.iter().position(|p| *p == peer)?;
        (self.shared.watching.load(Ordering::Acquire) & (1 << i) != 0)
            .then(|| self.shared.pid[i].load(Ordering::Acquire))
    }
}

impl Drop for PeerWatch {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The thread: find, open, poll, mark.
fn watch(prefix: &str, processes: &[&'static str], shared: &Shared) {
    let own = std::process::id();
    let mut fds: [Option<OwnedFd>; MAX_PEERS] = std::array::from_fn(|_| None);
    while !shared.stop.load(Ordering::Acquire) {
        if fds[..processes.len()].iter().any(Option::is_none) {
            // A registry that cannot be read now is read again next look.
            let pids = services::alive_pids(prefix, processes).unwrap_or_default();
            for (i, pid) in pids.into_iter().enumerate() {
                let Some(pid) = pid.filter(|&p| p != own && fds[i].is_none()) else {
                    continue;
                };
                shared.pid[i].store(pid, Ordering::Release);
                match pidfd_open(pid) {
                    Some(fd) => {
                        tracing::info!("watching {}@{prefix} (pid {pid})", processes[i]);
                        fds[i] = Some(fd);
                        shared.watching.fetch_or(1 << i, Ordering::AcqRel);
                    }
                    // Gone between the registry and here.
                    None => mark_gone(shared, i),
                }
            }
        }
        // Fixed arrays: the thread looks 20 times a second for as long as
        // the controller runs, and allocates nothing to do so.
        let mut slots = [0usize; MAX_PEERS];
        let mut raw = [libc::pollfd {
            fd: -1,
            events: 0,
            revents: 0,
        }; MAX_PEERS];
        let mut n = 0;
        for (i, fd) in fds.iter().enumerate() {
            if let Some(fd) = fd {
                slots[n] = i;
                raw[n] = wait::readable(fd.as_raw_fd());
                n += 1;
            }
        }
        if n == 0 {
            std::thread::sleep(LOOK);
            continue;
        }
        // The fds stay open (owned by `fds`) until after the wait. A timeout,
        // a signal or a failed wait: look again (the stop flag, new peers).
        if !matches!(wait::wait(&mut raw[..n], LOOK), Ok(Woken::Ready(_))) {
            continue;
        }
        for (&i, p) in slots[..n].iter().zip(&raw[..n]) {
            if p.revents != 0 {
                fds[i] = None;
                mark_gone(shared, i);
            }
        }
    }
}

fn mark_gone(shared: &Shared, i: usize) {
    shared.at_ns[i].store(monotonic_ns(), Ordering::Release);
    shared.watching.fetch_and(!(1 << i), Ordering::AcqRel);
    shared.gone.fetch_or(1 << i, Ordering::AcqRel);
}

/// A pidfd on `pid`, `None` when no such process runs.
fn pidfd_open(pid: u32) -> Option<OwnedFd> {
    // SAFETY: pidfd_open(2) takes a PID and flags and returns a new fd or -1.
    let fd = unsafe { libc::syscall(libc::SYS_pidfd_open, pid as libc::pid_t, 0) };
    if fd < 0 {
        return None;
    }
    // SAFETY: the call returned a new fd that nothing else owns.
    Some(unsafe { OwnedFd::from_raw_fd(fd as libc::c_int) })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_peer_never_started_is_neither_watched_nor_gone() {
        let watch = PeerWatch::start("test-liveness-none/", &[PLANNER, SIMULATOR]).unwrap();
        std::thread::sleep(LOOK * 3);
        assert_eq!(watch.take_gone(), None);
        assert_eq!(watch.watching(PLANNER), None);
    }

    #[test]
    fn more_peers_than_slots_is_a_clear_error() {
        let Err(e) = PeerWatch::start("x/", &[PLANNER; MAX_PEERS + 1]) else {
            panic!("accepted {} peers", MAX_PEERS + 1);
        };
        assert!(e.to_string().contains("at most"), "{e}");
    }

    #[test]
    fn a_pidfd_opens_on_a_live_process_and_not_on_a_reaped_one() {
        assert!(pidfd_open(std::process::id()).is_some());
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let pid = child.id();
        child.wait().unwrap();
        assert!(pidfd_open(pid).is_none());
    }
}
