//! The one clock stamps are taken from: `CLOCK_MONOTONIC`, in nanoseconds.
//! Every process on the machine reads the same clock, so a stamp taken in one
//! process can be compared with `monotonic_ns()` in another (latency).

/// Nanoseconds of `CLOCK_MONOTONIC`.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes into the timespec we own; CLOCK_MONOTONIC
    // always exists on Linux, so the call cannot fail.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

#[cfg(test)]
mod tests {
    #[test]
    fn is_monotonic_and_in_nanoseconds() {
        let a = super::monotonic_ns();
        std::thread::sleep(std::time::Duration::from_millis(2));
        let b = super::monotonic_ns();
        assert!(
            b > a && b - a >= 2_000_000 && b - a < 1_000_000_000,
            "{a} {b}"
        );
    }
}
