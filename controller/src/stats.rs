//! Loop instrumentation: histograms that record without allocating.

use hdrhistogram::Histogram;

/// Percentiles reported everywhere: p50, p90, p99, p99.9 and the maximum.
pub const PERCENTILES: [f64; 4] = [50.0, 90.0, 99.0, 99.9];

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
        let mut out = [0; 5];
        for (o, p) in out.iter_mut().zip(PERCENTILES) {
            *o = h.value_at_quantile(p / 100.0);
        }
        out[4] = h.max();
        out
    }

    /// A percentile table in microseconds.
    pub fn table(&self) -> String {
        let row = |name: &str, h: &Histogram<u64>| {
            let s = Self::summary(h);
            format!(
                "| {name} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} |\n",
                h.len(),
                s[0] as f64 / 1e3,
                s[1] as f64 / 1e3,
                s[2] as f64 / 1e3,
                s[3] as f64 / 1e3,
                s[4] as f64 / 1e3
            )
        };
        let mut t = String::from(
            "| µs | samples | p50 | p90 | p99 | p99.9 | max |\n|---|---|---|---|---|---|---|\n",
        );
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
