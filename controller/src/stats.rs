//! Loop instrumentation: histograms that record without allocating.

use duqim_shared::report;
use hdrhistogram::Histogram;

/// Tick compute time, state→command latency and tick-interval jitter (ns).
pub struct LoopStats {
    /// Time inside `Controller::tick`.
    pub compute: Histogram<u64>,
    /// State stamp → command sent (same monotonic clock, realtime only).
    pub latency: Histogram<u64>,
    /// |interval between states − 1 ms|.
    pub jitter: Histogram<u64>,
    /// Commands sent after the cycle's deadline (latency > 1 ms).
    pub missed_deadlines: u64,
}

impl Default for LoopStats {
    fn default() -> Self {
        let h =
            || Histogram::new_with_bounds(1, 10_000_000_000, 3).expect("static bounds are valid");
        Self {
            compute: h(),
            latency: h(),
            jitter: h(),
            missed_deadlines: 0,
        }
    }
}

impl LoopStats {
    /// Records one value (clamped into range; never allocates).
    pub fn record(h: &mut Histogram<u64>, ns: u64) {
        h.saturating_record(ns.max(1));
    }

    /// `[p50, p90, p99, p99.9, max]` of `h` in ns.
    pub fn summary(h: &Histogram<u64>) -> [u64; 5] {
        report::summary(h)
    }

    /// A percentile table in microseconds.
    pub fn table(&self) -> String {
        let row = |name: &str, h: &Histogram<u64>| report::row(name, h, 1e3, 1);
        let mut t = report::header("µs", "samples");
        t += &row("tick compute", &self.compute);
        t += &row("state → command", &self.latency);
        t += &row("tick jitter", &self.jitter);
        t += &format!(
            "\nmissed deadlines (state → command > 1 ms): {}\n",
            self.missed_deadlines
        );
        t
    }
}
