//! Real-time scheduling for the 1 kHz loops (the controller's, and the
//! simulator's stand-in for the robot), where the system allows it.
//!
//! Both ask for `SCHED_FIFO` for the calling thread only: threads it starts
//! afterwards inherit the policy, so a helper that must not preempt other
//! processes (a log writer, a peer watch, the gripper's client) calls
//! [`normal`] first. A refusal is not an error: the loop runs best-effort
//! and says so.

/// `SCHED_FIFO` at `priority` (1–99) for the calling thread; `Err` says why
/// not and what would allow it.
pub fn fifo(priority: i32) -> Result<(), String> {
    if !(1..=99).contains(&priority) {
        return Err(format!(
            "SCHED_FIFO priority {priority} must be within 1..=99"
        ));
    }
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: sched_setscheduler(2) on the calling thread (0) with a valid,
    // initialised parameter.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0 {
        Ok(())
    } else {
        Err(format!(
            "SCHED_FIFO {priority} refused ({}): needs CAP_SYS_NICE or an rtprio limit (ulimit -r, /etc/security/limits.conf)",
            std::io::Error::last_os_error()
        ))
    }
}

/// Locks the process's pages, now and future, so that no page fault stalls
/// a tick; `Err` says why not.
pub fn lock_memory() -> Result<(), String> {
    // SAFETY: mlockall(2) with valid flags.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
        Ok(())
    } else {
        Err(format!(
            "memory locking refused ({}): needs CAP_IPC_LOCK or a memlock limit (ulimit -l)",
            std::io::Error::last_os_error()
        ))
    }
}

/// Puts the calling thread back to the default time-sharing policy
/// (`SCHED_OTHER`): for helper threads started by a real-time loop, which
/// would otherwise inherit its priority and preempt everything else on the
/// machine (the loop's own core included) while they log or wait on a socket.
/// Always allowed; a no-op on a thread that is not real-time.
pub fn normal() {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: sched_setscheduler(2) on the calling thread (0) with a valid,
    // initialised parameter; lowering a thread's own policy needs no privilege.
    unsafe {
        libc::sched_setscheduler(0, libc::SCHED_OTHER, &param);
    }
}

/// Whether the kernel is a PREEMPT_RT one (`/sys/kernel/realtime` reads 1),
/// as a robot PC running FCI should be.
pub fn preempt_rt() -> bool {
    std::fs::read_to_string("/sys/kernel/realtime").is_ok_and(|s| s.trim() == "1")
}

/// The calling thread's scheduling policy is `SCHED_FIFO`.
pub fn is_fifo() -> bool {
    // SAFETY: sched_getscheduler(2) on the calling thread.
    unsafe { libc::sched_getscheduler(0) == libc::SCHED_FIFO }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_priority_outside_1_to_99_is_refused_before_the_kernel_is_asked() {
        let e = fifo(0).unwrap_err();
        assert!(e.contains("1..=99"), "{e}");
        assert!(fifo(100).is_err());
        assert!(!is_fifo(), "the refusals changed nothing");
    }

    #[test]
    fn granted_or_refused_the_answer_matches_the_threads_policy() {
        // On its own thread: a granted request must not leave the test
        // harness's threads at real-time priority.
        std::thread::spawn(|| match fifo(1) {
            Ok(()) => assert!(is_fifo()),
            Err(e) => {
                assert!(e.contains("refused"), "{e}");
                assert!(!is_fifo());
            }
        })
        .join()
        .unwrap();
        assert!(!is_fifo());
    }

    #[test]
    fn a_helper_started_by_a_real_time_thread_goes_back_to_normal() {
        std::thread::spawn(|| {
            if fifo(1).is_err() {
                return; // not allowed here: nothing to undo
            }
            let helper = std::thread::spawn(|| {
                let inherited = is_fifo();
                normal();
                (inherited, is_fifo())
            });
            let (inherited, after) = helper.join().unwrap();
            assert!(inherited, "a thread inherits its parent's SCHED_FIFO");
            assert!(!after, "normal() put it back to SCHED_OTHER");
            assert!(is_fifo(), "the parent keeps its own policy");
        })
        .join()
        .unwrap();
    }
}
