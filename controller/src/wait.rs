//! Sleeping until descriptors are readable: one `ppoll(2)` for the state
//! listener's socket (`link.rs`) and the peers' pidfds (`liveness.rs`).
//!
//! `ppoll` sleeps on a high-resolution timer, unlike a socket's
//! `SO_RCVTIMEO`, which the kernel counts in jiffies (4 ms at HZ 250). It
//! neither allocates nor locks, so the control loop may call it.

use std::os::fd::RawFd;
use std::time::Duration;

/// How a wait ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Woken {
    /// This many descriptors are readable, hung up or in error (their
    /// `revents` say which).
    Ready(usize),
    /// The timeout passed with none ready.
    TimedOut,
    /// A signal cut the sleep short (EINTR): the caller looks again or
    /// returns to see what the signal asked.
    Interrupted,
}

/// A descriptor to wait on for input.
pub(crate) fn readable(fd: RawFd) -> libc::pollfd {
    libc::pollfd {
        fd,
        events: libc::POLLIN,
        revents: 0,
    }
}

/// Sleeps until one of `fds` is ready or `timeout` passes. The descriptors
/// must stay open for the call (the caller owns them).
pub(crate) fn wait(fds: &mut [libc::pollfd], timeout: Duration) -> std::io::Result<Woken> {
    let ts = libc::timespec {
        tv_sec: timeout.as_secs().min(i32::MAX as u64) as libc::time_t,
        tv_nsec: libc::c_long::from(timeout.subsec_nanos() as i32),
    };
    // SAFETY: `fds` is a valid array of `fds.len()` pollfds that lives across
    // the call, `ts` a valid timespec; no signal mask is changed.
    let n = unsafe {
        libc::ppoll(
            fds.as_mut_ptr(),
            fds.len() as libc::nfds_t,
            &ts,
            core::ptr::null(),
        )
    };
    match n {
        0 => Ok(Woken::TimedOut),
        n if n > 0 => Ok(Woken::Ready(n as usize)),
        _ => {
            let e = std::io::Error::last_os_error();
            if e.raw_os_error() == Some(libc::EINTR) {
                Ok(Woken::Interrupted)
            } else {
                Err(e)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::fd::AsRawFd;
    use std::os::unix::net::UnixDatagram;
    use std::time::Instant;

    #[test]
    fn a_quiet_socket_times_out_on_time_and_a_written_one_is_ready_at_once() {
        let (a, b) = UnixDatagram::pair().unwrap();
        let mut fds = [readable(b.as_raw_fd())];
        let t = Instant::now();
        assert_eq!(
            wait(&mut fds, Duration::from_millis(20)).unwrap(),
            Woken::TimedOut
        );
        // Not a jiffy-rounded or a zero sleep.
        let slept = t.elapsed();
        assert!(slept >= Duration::from_millis(20), "{slept:?}");
        a.send(b"x").unwrap();
        assert_eq!(
            wait(&mut fds, Duration::from_secs(5)).unwrap(),
            Woken::Ready(1)
        );
        assert_ne!(fds[0].revents & libc::POLLIN, 0);
    }

    #[test]
    fn of_several_descriptors_only_the_ready_one_is_marked() {
        let (a, b) = UnixDatagram::pair().unwrap();
        let (_c, d) = UnixDatagram::pair().unwrap();
        let mut fds = [readable(d.as_raw_fd()), readable(b.as_raw_fd())];
        a.send(b"x").unwrap();
        assert_eq!(
            wait(&mut fds, Duration::from_secs(5)).unwrap(),
            Woken::Ready(1)
        );
        assert_eq!(fds[0].revents, 0);
        assert_ne!(fds[1].revents, 0);
    }

    #[test]
    fn a_slot_without_a_descriptor_is_left_out() {
        // poll(2) skips negative descriptors: nothing is ready, the wait times out.
        let mut fds = [readable(-1)];
        assert_eq!(
            wait(&mut fds, Duration::from_millis(1)).unwrap(),
            Woken::TimedOut
        );
    }
}
