//! How every latency figure is reported: the same percentiles and table rows
//! for the controller's loop statistics and the planner's end-to-end probe.

use hdrhistogram::Histogram;

/// Percentiles reported everywhere: p50, p90, p99, p99.9 (then the maximum).
pub const PERCENTILES: [f64; 4] = [50.0, 90.0, 99.0, 99.9];

/// `[p50, p90, p99, p99.9, max]` of `h`, in its own unit.
pub fn summary(h: &Histogram<u64>) -> [u64; 5] {
    let mut out = [0; 5];
    for (o, p) in out.iter_mut().zip(PERCENTILES) {
        *o = h.value_at_quantile(p / 100.0);
    }
    out[4] = h.max();
    out
}

/// The Markdown header of a percentile table: `unit` names the values,
/// `count` the samples column.
pub fn header(unit: &str, count: &str) -> String {
    format!("| {unit} | {count} | p50 | p90 | p99 | p99.9 | max |\n|---|---|---|---|---|---|---|\n")
}

/// One Markdown row: the sample count, then [`summary`] divided by `scale`
/// with `decimals` decimals (e.g. ns histograms in µs: 1e3 and 1).
pub fn row(name: &str, h: &Histogram<u64>, scale: f64, decimals: usize) -> String {
    let cells: Vec<String> = summary(h)
        .iter()
        .map(|&v| format!("{:.*}", decimals, v as f64 / scale))
        .collect();
    format!("| {name} | {} | {} |\n", h.len(), cells.join(" | "))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_hold_the_count_and_scaled_percentiles() {
        let mut h = Histogram::<u64>::new_with_bounds(1, 1_000_000_000, 3).unwrap();
        for v in 1..=1000u64 {
            h.record(v * 1000).unwrap();
        }
        let s = summary(&h);
        assert!((s[0] as f64 - 500_000.0).abs() < 1000.0, "{s:?}");
        assert_eq!(s[4], h.max());
        let r = row("x", &h, 1e3, 1);
        assert!(r.starts_with("| x | 1000 | 50"), "{r}");
        assert!(
            r.trim_end()
                .ends_with(&format!("{:.1} |", h.max() as f64 / 1e3)),
            "{r}"
        );
        assert_eq!(header("µs", "samples").lines().count(), 2);
    }
}
