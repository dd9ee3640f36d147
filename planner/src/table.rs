//! `duqim-planner table`: the bin-clearing results in the layout of the paper's Table III.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::error::{PlannerError, Result};

/// Sums over the episodes of one (perception, family, policy) cell.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Cell {
    /// Episodes.
    pub episodes: usize,
    /// Episodes that emptied the bin.
    pub completed: usize,
    /// Grasp attempts.
    pub attempts: f64,
    /// Successful grasps.
    pub successes: f64,
    /// Views added.
    pub views: f64,
    /// Pushes.
    pub pushes: f64,
    /// Order errors.
    pub order_errors: f64,
    /// Objects spilled.
    pub spilled: f64,
    /// Objects broken.
    pub broken: f64,
    /// H_max (nats) at every decision that computed it (views and grasps).
    pub h_max: Vec<f64>,
    /// Grasps taken because the view budget was spent, not because H_max ≤ H_th.
    pub forced: f64,
}

impl Cell {
    fn per(&self, x: f64) -> f64 {
        if self.episodes == 0 {
            0.0
        } else {
            x / self.episodes as f64
        }
    }
    fn pct(a: f64, b: f64) -> f64 {
        if b == 0.0 { 0.0 } else { 100.0 * a / b }
    }
    /// Grasp success (%), over all attempts.
    pub fn grasp_success(&self) -> f64 {
        Self::pct(self.successes, self.attempts)
    }
    /// Action efficiency (%): successes over attempts + pushes + views.
    pub fn action_efficiency(&self) -> f64 {
        Self::pct(self.successes, self.attempts + self.pushes + self.views)
    }
    /// Object order error (%), over attempts.
    pub fn order_error(&self) -> f64 {
        Self::pct(self.order_errors, self.attempts)
    }
    /// The median H_max over decisions (`None` without any).
    pub fn median_h_max(&self) -> Option<f64> {
        let mut h = self.h_max.clone();
        h.sort_by(f64::total_cmp);
        h.get(h.len() / 2).copied()
    }
    /// Share of decisions (%) whose H_max is at most `h_th`.
    pub fn certain_share(&self, h_th: f64) -> f64 {
        let certain = self.h_max.iter().filter(|&&h| h <= h_th).count();
        Self::pct(certain as f64, self.h_max.len() as f64)
    }
}

fn episode_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            episode_files(&p, out);
        } else if p
            .file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| n.starts_with("episode-") && n.ends_with(".json"))
        {
            out.push(p);
        }
    }
}

/// Reads every episode JSON under `dir` into cells keyed by (perception, family, policy).
pub fn collect(dir: &Path) -> Result<BTreeMap<(String, String, String), Cell>> {
    let mut files = Vec::new();
    episode_files(dir, &mut files);
    if files.is_empty() {
        return Err(PlannerError::Config(format!(
            "no episode-*.json under {}; run scripts/experiment.sh first",
            dir.display()
        )));
    }
    let mut cells: BTreeMap<(String, String, String), Cell> = BTreeMap::new();
    for f in files {
        let text = std::fs::read_to_string(&f).map_err(|e| PlannerError::Write {
            path: f.display().to_string(),
            source: e,
        })?;
        let v: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| PlannerError::Config(format!("{}: {e}", f.display())))?;
        let label = |key: &str| -> String {
            v["labels"]
                .as_array()
                .and_then(|ls| {
                    ls.iter().filter_map(|l| l.as_str()).find_map(|l| {
                        l.strip_prefix(key)
                            .and_then(|r| r.strip_prefix('='))
                            .map(str::to_owned)
                    })
                })
                .unwrap_or_else(|| "?".into())
        };
        let key = (
            label("perception"),
            label("family"),
            v["policy"].as_str().unwrap_or("?").to_owned(),
        );
        let num = |k: &str| v[k].as_f64().unwrap_or(0.0);
        let c = cells.entry(key).or_default();
        c.episodes += 1;
        c.completed += usize::from(v["completed"].as_bool().unwrap_or(false));
        c.attempts += num("grasp_attempts");
        c.successes += num("grasp_successes");
        c.views += num("views_added");
        c.pushes += num("pushes");
        c.order_errors += num("order_errors");
        c.spilled += num("spilled");
        c.broken += num("broken");
        for a in v["actions"].as_array().into_iter().flatten() {
            if let Some(h) = a["h_max"].as_f64() {
                c.h_max.push(h);
            }
            c.forced += f64::from(u8::from(a["forced"].as_bool().unwrap_or(false)));
        }
    }
    Ok(cells)
}

/// The decisions behind DUQIM-Net's rows: how often Alg. 1 found the
/// hierarchy certain enough (H_max ≤ `h_th`) and how many grasps the view
/// budget forced.
pub fn decisions_markdown(cells: &BTreeMap<(String, String, String), Cell>, h_th: f64) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| perception | scenario | decisions | median H_max (nats) | H_max ≤ {h_th:.2} % | grasps | forced by the view budget % |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    for ((perception, family, policy), c) in cells {
        if policy != "duqim" {
            continue;
        }
        let _ = writeln!(
            s,
            "| {perception} | {family} | {} | {} | {:.1} | {} | {:.1} |",
            c.h_max.len(),
            c.median_h_max()
                .map_or_else(|| "–".to_owned(), |h| format!("{h:.3}")),
            c.certain_share(h_th),
            c.attempts,
            Cell::pct(c.forced, c.attempts)
        );
    }
    s
}

/// The paper's Table III rows: (family, policy) → (attempts, successes, views, success %, efficiency %, OOE %).
const PAPER: [(&str, &str, [f64; 6]); 4] = [
    ("orderly", "baseline", [6.14, 5.0, 0.0, 85.2, 85.2, 24.6]),
    ("orderly", "duqim", [5.76, 5.10, 2.08, 91.1, 71.5, 10.0]),
    ("random", "baseline", [13.4, 10.2, 0.0, 77.5, 77.5, 27.0]),
    ("random", "duqim", [11.6, 10.2, 7.80, 88.6, 53.5, 15.3]),
];

/// The Markdown table: per perception, our rows beside the paper's.
pub fn markdown(cells: &BTreeMap<(String, String, String), Cell>) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| perception | scenario | method | episodes | grasp att. ↓ | grasp suc. | views added | pushes | grasp suc. % ↑ | action eff. % ↑ | OOE % ↓ | cleared % | spilled | broken |"
    );
    let _ = writeln!(
        s,
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for ((perception, family, policy), c) in cells {
        let name = if policy == "duqim" {
            "DUQIM-Net (ours)"
        } else {
            "grasp quality only"
        };
        let _ = writeln!(
            s,
            "| {perception} | {family} | {name} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.1} | {:.1} | {:.1} | {:.0} | {} | {} |",
            c.episodes,
            c.per(c.attempts),
            c.per(c.successes),
            c.per(c.views),
            c.per(c.pushes),
            c.grasp_success(),
            c.action_efficiency(),
            c.order_error(),
            Cell::pct(c.completed as f64, c.episodes as f64),
            c.spilled,
            c.broken
        );
    }
    for (family, policy, p) in PAPER {
        let name = if policy == "duqim" {
            "paper: DUQIM-Net"
        } else {
            "paper: GR-ConvNet"
        };
        let _ = writeln!(
            s,
            "| (real robot) | {family} | {name} | – | {:.2} | {:.2} | {:.2} | – | {:.1} | {:.1} | {:.1} | – | – | – |",
            p[0], p[1], p[2], p[3], p[4], p[5]
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_aggregate_over_episodes_not_over_rates() {
        let dir = std::env::temp_dir().join(format!("duqim-table-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("a")).unwrap();
        let ep = |attempts: u32, successes: u32, views: u32, errors: u32, completed: bool| {
            let actions = if completed {
                serde_json::json!([
                    {"kind": "view", "h_max": 0.6, "forced": false},
                    {"kind": "grasp", "h_max": 0.5, "forced": true},
                    {"kind": "grasp", "h_max": 0.1, "forced": false},
                    {"kind": "push", "h_max": null, "forced": false},
                ])
            } else {
                serde_json::json!([{"kind": "grasp", "h_max": 0.4, "forced": false}])
            };
            serde_json::json!({
                "policy": "duqim", "labels": ["family=orderly", "seed=1", "perception=oracle"],
                "actions": actions,
                "grasp_attempts": attempts, "grasp_successes": successes, "views_added": views,
                "pushes": if completed { 2 } else { 0 },
                "order_errors": errors, "completed": completed, "spilled": 0, "broken": 0,
            })
            .to_string()
        };
        std::fs::write(dir.join("a/episode-1.json"), ep(4, 4, 2, 0, true)).unwrap();
        std::fs::write(dir.join("episode-2.json"), ep(6, 3, 0, 3, false)).unwrap();
        std::fs::write(dir.join("other.json"), "not an episode").unwrap();
        let cells = collect(&dir).unwrap();
        let c = &cells[&("oracle".into(), "orderly".into(), "duqim".into())];
        assert_eq!(c.episodes, 2);
        assert!((c.grasp_success() - 70.0).abs() < 1e-9); // 7 / 10
        assert!((c.action_efficiency() - 700.0 / 14.0).abs() < 1e-9); // 7 / (10 + 2 + 2)
        assert!((c.order_error() - 30.0).abs() < 1e-9);
        let md = markdown(&cells);
        assert!(md.contains("| oracle | orderly | DUQIM-Net (ours) | 2 | 5.00 | 3.50 | 1.00 | 1.00 | 70.0 | 50.0 | 30.0 | 50 |"), "{md}");
        assert!(md.contains("paper: GR-ConvNet"));
        // H_max 0.1, 0.4, 0.5, 0.6: median (upper) 0.5, half at most 0.45; one of ten grasps forced.
        assert_eq!(c.median_h_max(), Some(0.5));
        let d = decisions_markdown(&cells, 0.45);
        assert!(
            d.contains("| oracle | orderly | 4 | 0.500 | 50.0 | 10 | 10.0 |"),
            "{d}"
        );
        let _ = std::fs::remove_dir_all(&dir);
        assert!(collect(&dir).is_err());
    }
}
