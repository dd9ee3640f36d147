//! `duqim-planner table`: the bin-clearing results in the layout of the paper's Table III.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::error::{PlannerError, Result};

/// What the table needs of one episode (every field is in its JSON).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Episode {
    /// Grasp attempts.
    pub attempts: f64,
    /// Grasps that put an object in the drop-off box.
    pub successes: f64,
    /// Views added.
    pub views: f64,
    /// Pushes.
    pub pushes: f64,
    /// Grasps of an object that supported another.
    pub order_errors: f64,
    /// Pushes of an object that supported another (0 in files written before pushes were scored).
    pub push_order_errors: f64,
    /// The bin was emptied.
    pub completed: bool,
    /// Objects spilled.
    pub spilled: f64,
    /// Of them, objects that had been delivered and left the drop-off box
    /// later (`None` in files written before the scorer told them apart).
    pub spilled_delivered: Option<f64>,
    /// Objects broken.
    pub broken: f64,
    /// The scene's seed (the `seed=` label; `None` in files without it).
    pub scene: Option<u64>,
}

impl Episode {
    /// Grasp success (%); `None` without an attempt.
    pub fn grasp_success(&self) -> Option<f64> {
        ratio(self.successes, self.attempts)
    }
    /// Action efficiency (%): successes over grasps, pushes and views.
    pub fn action_efficiency(&self) -> Option<f64> {
        ratio(self.successes, self.attempts + self.pushes + self.views)
    }
    /// Object order error (%) over grasping and pushing attempts (the paper's definition).
    pub fn order_error(&self) -> Option<f64> {
        ratio(
            self.order_errors + self.push_order_errors,
            self.attempts + self.pushes,
        )
    }
}

fn ratio(a: f64, b: f64) -> Option<f64> {
    (b > 0.0).then(|| 100.0 * a / b)
}

/// A percentage two ways, each with its 95 % bootstrap interval over episodes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Mean of the episodes' own percentages (the paper's reading).
    pub mean: f64,
    /// 95 % interval of the mean.
    pub mean_ci: (f64, f64),
    /// All numerators over all denominators.
    pub pooled: f64,
    /// 95 % interval of the pooled figure.
    pub pooled_ci: (f64, f64),
    /// 95 % interval of the mean when whole scenes are resampled, each with
    /// all its runs; `None` with fewer than two scenes or a file without its
    /// seed. A lockstep episode repeats nearly exactly when its scene is run
    /// again, so runs of one scene are not independent draws: the interval
    /// over episodes says how sure the figure is for these scenes, this one
    /// what another set of scenes of the family could give.
    pub mean_ci_scenes: Option<(f64, f64)>,
}

/// Bootstrap resamples per interval; fixed seed, so the table is a function of the files.
const RESAMPLES: usize = 2000;

/// The episodes of one (perception, family, policy, grasp map) cell.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Cell {
    /// Every episode, in file order.
    pub episodes: Vec<Episode>,
    /// H_max (nats) at every decision that computed it (views and grasps).
    pub h_max: Vec<f64>,
    /// The same decisions as (views already taken for this decision, H_max):
    /// how certain Alg. 1 was after 0, 1, 2, … extra views.
    pub h_max_by_views: Vec<(u32, f64)>,
    /// Grasps taken because the view budget was spent, not because H_max ≤ H_th.
    pub forced: f64,
    /// Failed grasp attempts per reason (the scorer's `failure`; `unrecorded`
    /// for files written before it was).
    pub failures: BTreeMap<String, u32>,
}

impl Cell {
    fn sum(&self, f: impl Fn(&Episode) -> f64) -> f64 {
        self.episodes.iter().map(f).sum()
    }
    fn per(&self, f: impl Fn(&Episode) -> f64) -> f64 {
        if self.episodes.is_empty() {
            0.0
        } else {
            self.sum(f) / self.episodes.len() as f64
        }
    }
    /// Spilled objects that had been delivered, over the episodes; `None`
    /// when a file does not tell.
    fn spilled_delivered(&self) -> Option<f64> {
        self.episodes.iter().map(|e| e.spilled_delivered).sum()
    }
    fn pct(a: f64, b: f64) -> f64 {
        ratio(a, b).unwrap_or(0.0)
    }
    /// Grasp attempts over all episodes.
    pub fn attempts(&self) -> f64 {
        self.sum(|e| e.attempts)
    }
    /// Grasp success (%), pooled over all attempts.
    pub fn grasp_success(&self) -> f64 {
        Self::pct(self.sum(|e| e.successes), self.attempts())
    }
    /// Action efficiency (%), pooled: successes over grasps + pushes + views.
    pub fn action_efficiency(&self) -> f64 {
        Self::pct(
            self.sum(|e| e.successes),
            self.sum(|e| e.attempts + e.pushes + e.views),
        )
    }
    /// Object order error (%), pooled over grasping and pushing attempts.
    pub fn order_error(&self) -> f64 {
        Self::pct(
            self.sum(|e| e.order_errors + e.push_order_errors),
            self.sum(|e| e.attempts + e.pushes),
        )
    }
    /// Mean and pooled percentage with 95 % bootstrap intervals; `rate` is
    /// one episode's (numerator, denominator).
    pub fn estimate(&self, rate: impl Fn(&Episode) -> (f64, f64)) -> Estimate {
        use rand::{Rng, SeedableRng};
        let rows: Vec<(f64, f64)> = self.episodes.iter().map(&rate).collect();
        // Mean and pooled figure of the episodes `picks` names (with repeats).
        let figures = |picks: &mut dyn Iterator<Item = usize>| {
            let (mut num, mut den, mut sum, mut n) = (0.0, 0.0, 0.0, 0usize);
            for i in picks {
                let (a, b) = rows[i];
                num += a;
                den += b;
                if let Some(r) = ratio(a, b) {
                    sum += r;
                    n += 1;
                }
            }
            (
                if n == 0 { 0.0 } else { sum / n as f64 },
                Self::pct(num, den),
            )
        };
        let (mean, pooled) = figures(&mut (0..rows.len()));
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let (mut means, mut pools) = (Vec::new(), Vec::new());
        if !rows.is_empty() {
            for _ in 0..RESAMPLES {
                let n = rows.len();
                let (m, p) = figures(&mut (0..n).map(|_| rng.random_range(0..n)));
                means.push(m);
                pools.push(p);
            }
        }
        // Whole scenes resampled: as many draws of a scene as there are
        // scenes, each bringing every run of it.
        let scenes: Option<Vec<u64>> = self.episodes.iter().map(|e| e.scene).collect();
        let clusters: Vec<Vec<usize>> = scenes.map_or_else(Vec::new, |seeds| {
            let mut by: BTreeMap<u64, Vec<usize>> = BTreeMap::new();
            for (i, seed) in seeds.into_iter().enumerate() {
                by.entry(seed).or_default().push(i);
            }
            by.into_values().collect()
        });
        let mut scene_means = Vec::new();
        if clusters.len() >= 2 {
            let k = clusters.len();
            for _ in 0..RESAMPLES {
                let mut picks =
                    (0..k).flat_map(|_| clusters[rng.random_range(0..k)].iter().copied());
                scene_means.push(figures(&mut picks).0);
            }
        }
        let interval = |mut v: Vec<f64>| {
            v.sort_by(f64::total_cmp);
            let at = |q: f64| {
                v.get(((v.len() as f64 - 1.0) * q).round() as usize)
                    .copied()
            };
            (at(0.025).unwrap_or(0.0), at(0.975).unwrap_or(0.0))
        };
        Estimate {
            mean,
            mean_ci: interval(means),
            pooled,
            pooled_ci: interval(pools),
            mean_ci_scenes: (!scene_means.is_empty()).then(|| interval(scene_means)),
        }
    }
    /// The table's three percentages: grasp success, action efficiency and
    /// order error, each as [`Cell::estimate`] gives it.
    pub fn rates(&self) -> [Estimate; 3] {
        [
            self.estimate(|e| (e.successes, e.attempts)),
            self.estimate(|e| (e.successes, e.attempts + e.pushes + e.views)),
            self.estimate(|e| (e.order_errors + e.push_order_errors, e.attempts + e.pushes)),
        ]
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

/// A cell's key: perception, family, policy, grasp network (file name; `–`
/// for episodes recorded before the launcher named it).
pub type Key = (String, String, String, String);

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

/// Reads every episode JSON under each of `dirs` into cells keyed by
/// [`Key`]. An episode file name found twice (the same episode under two
/// folders) is refused rather than counted twice.
pub fn collect(dirs: &[PathBuf]) -> Result<BTreeMap<Key, Cell>> {
    let mut files = Vec::new();
    for dir in dirs {
        let before = files.len();
        episode_files(dir, &mut files);
        if files.len() == before {
            return Err(PlannerError::Config(format!(
                "no episode-*.json under {}; run scripts/experiment.sh first",
                dir.display()
            )));
        }
    }
    let mut seen: BTreeMap<&std::ffi::OsStr, &Path> = BTreeMap::new();
    for f in &files {
        if let Some(name) = f.file_name()
            && let Some(other) = seen.insert(name, f)
        {
            return Err(PlannerError::Config(format!(
                "{} and {} hold the same episode; give folders that do not overlap",
                other.display(),
                f.display()
            )));
        }
    }
    let mut cells: BTreeMap<Key, Cell> = BTreeMap::new();
    for f in files {
        let text = std::fs::read_to_string(&f)
            .map_err(|e| PlannerError::Config(format!("cannot read {}: {e}", f.display())))?;
        let v: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| PlannerError::Config(format!("{}: {e}", f.display())))?;
        let label = |key: &str| -> Option<String> {
            v["labels"].as_array().and_then(|ls| {
                ls.iter().filter_map(|l| l.as_str()).find_map(|l| {
                    l.strip_prefix(key)
                        .and_then(|r| r.strip_prefix('='))
                        .map(str::to_owned)
                })
            })
        };
        let key = (
            label("perception").unwrap_or_else(|| "?".into()),
            label("family").unwrap_or_else(|| "?".into()),
            v["policy"].as_str().unwrap_or("?").to_owned(),
            label("grasp_model").unwrap_or_else(|| "–".into()),
        );
        let num = |k: &str| v[k].as_f64().unwrap_or(0.0);
        let c = cells.entry(key).or_default();
        c.episodes.push(Episode {
            attempts: num("grasp_attempts"),
            successes: num("grasp_successes"),
            views: num("views_added"),
            pushes: num("pushes"),
            order_errors: num("order_errors"),
            push_order_errors: num("push_order_errors"),
            completed: v["completed"].as_bool().unwrap_or(false),
            spilled: num("spilled"),
            spilled_delivered: v["spilled_delivered"].as_f64(),
            broken: num("broken"),
            scene: label("seed").and_then(|s| s.parse().ok()),
        });
        // Views taken since the last grasp or push: one decision's views.
        let mut round_views = 0u32;
        for a in v["actions"].as_array().into_iter().flatten() {
            if let Some(h) = a["h_max"].as_f64() {
                c.h_max.push(h);
                c.h_max_by_views.push((round_views, h));
            }
            round_views = if a["kind"] == "view" {
                round_views + 1
            } else {
                0
            };
            if a["kind"] == "grasp" && a["success"] == false {
                let why = a["failure"].as_str().unwrap_or(UNRECORDED).to_owned();
                *c.failures.entry(why).or_default() += 1;
            }
            c.forced += f64::from(u8::from(a["forced"].as_bool().unwrap_or(false)));
        }
    }
    Ok(cells)
}

/// The decisions behind DUQIM-Net's rows: how often Alg. 1 found the
/// hierarchy certain enough (H_max ≤ `h_th`) and how many grasps the view
/// budget forced.
pub fn decisions_markdown(cells: &BTreeMap<Key, Cell>, h_th: f64) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| perception | scenario | rule | grasp map | decisions | median H_max (nats) | H_max ≤ {h_th:.2} % | grasps | forced by the view budget % |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
    for ((perception, family, policy, grasps), c) in cells {
        if !policy.starts_with("duqim") {
            continue;
        }
        let _ = writeln!(
            s,
            "| {perception} | {family} | {policy} | {grasps} | {} | {} | {:.1} | {} | {:.1} |",
            c.h_max.len(),
            c.median_h_max()
                .map_or_else(|| "–".to_owned(), |h| format!("{h:.3}")),
            c.certain_share(h_th),
            c.attempts(),
            Cell::pct(c.forced, c.attempts())
        );
    }
    s
}

/// A failed grasp whose file has no `failure` field.
pub const UNRECORDED: &str = "unrecorded";

/// Why grasps failed, per cell: failed attempts and the count of each reason
/// (every failed attempt has exactly one, so the reasons add up to the total).
pub fn failures_markdown(cells: &BTreeMap<Key, Cell>) -> String {
    use crate::score::Failure;
    let mut names: Vec<&str> = Failure::ALL.iter().map(|f| f.name()).collect();
    names.push(UNRECORDED);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| perception | scenario | method | grasp map | attempts | failed | {} |",
        names.join(" | ").replace('_', " ")
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|{}", "---|".repeat(names.len()));
    for ((perception, family, policy, grasps), c) in cells {
        // Whole counts: an f64 sum of none is -0.0, and printed "-0".
        let failed: u32 = c.failures.values().sum();
        let counts: Vec<String> = names
            .iter()
            .map(|n| c.failures.get(*n).copied().unwrap_or(0).to_string())
            .collect();
        let _ = writeln!(
            s,
            "| {perception} | {family} | {policy} | {grasps} | {:.0} | {failed} | {} |",
            c.attempts(),
            counts.join(" | ")
        );
    }
    s
}

/// How sure each row's means are for another set of scenes of its family:
/// the mean over episodes, as in [`markdown`], with the 95 % interval over
/// resampled scenes ([`Estimate::mean_ci_scenes`]).
pub fn scenes_markdown(cells: &BTreeMap<Key, Cell>) -> String {
    let text = |e: Estimate| match e.mean_ci_scenes {
        Some((lo, hi)) => format!("{:.1} [{lo:.1}, {hi:.1}]", e.mean),
        None => format!("{:.1} –", e.mean),
    };
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| perception | scenario | method | grasp map | scenes | episodes | grasp suc. % ↑ | action eff. % ↑ | OOE % ↓ |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
    for ((perception, family, policy, grasps), c) in cells {
        let scenes: std::collections::BTreeSet<u64> =
            c.episodes.iter().filter_map(|e| e.scene).collect();
        let [success, efficiency, order] = c.rates();
        let _ = writeln!(
            s,
            "| {perception} | {family} | {policy} | {grasps} | {} | {} | {} | {} | {} |",
            scenes.len(),
            c.episodes.len(),
            text(success),
            text(efficiency),
            text(order)
        );
    }
    s
}

/// What the intervals over scenes mean; printed under their table.
pub const SCENE_DEFINITIONS: &str = "Means over episodes, as in the first table, with their 95 % bootstrap \
interval over scenes: each resample draws as many scenes as the row has, with replacement, and takes every \
run of each (2000 resamples). In lockstep a scene's runs repeat nearly exactly, so they are not independent \
draws: the first table's intervals say how sure a figure is for these scenes, these how far another set of \
scenes of the family could move it (–: fewer than two scenes, or files without their seed).";

/// The paper's Table III rows: (family, policy) → (attempts, successes, views, success %, efficiency %, OOE %).
const PAPER: [(&str, &str, [f64; 6]); 4] = [
    ("orderly", "baseline", [6.14, 5.0, 0.0, 85.2, 85.2, 24.6]),
    ("orderly", "duqim", [5.76, 5.10, 2.08, 91.1, 71.5, 10.0]),
    ("random", "baseline", [13.4, 10.2, 0.0, 77.5, 77.5, 27.0]),
    ("random", "duqim", [11.6, 10.2, 7.80, 88.6, 53.5, 15.3]),
];

fn estimate_text(e: &Estimate) -> String {
    format!(
        "{:.1} [{:.1}, {:.1}] · {:.1} [{:.1}, {:.1}]",
        e.mean, e.mean_ci.0, e.mean_ci.1, e.pooled, e.pooled_ci.0, e.pooled_ci.1
    )
}

/// What the percentages mean; printed under the table.
pub const DEFINITIONS: &str = "Percentages: the mean of the episodes' own figures (the paper's reading), \
then · the pooled figure (all episodes' numerators over all denominators), each with its 95 % bootstrap \
interval over episodes (2000 resamples). Grasp success: grasps that put an object in the drop-off box over \
grasp attempts. Action efficiency: those successes over grasps, pushes and views. OOE (object order error): \
grasps and pushes of an object that supported another when the action began, over grasping and pushing \
attempts. The object of a grasp is the one that entered the drop-off box during it, else the one the \
gripper carried furthest, else the one under the fingers when it began. Spilled: objects that ended outside \
both containers, over all episodes; in brackets those of them that had been delivered and left the drop-off \
box later (–: files written before the scorer told them apart).";

/// The Markdown table: per perception, our rows beside the paper's.
pub fn markdown(cells: &BTreeMap<Key, Cell>) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| perception | scenario | method | grasp map | episodes | grasp att. ↓ | grasp suc. | views added | pushes | grasp suc. % ↑ | action eff. % ↑ | OOE % ↓ | cleared % | spilled (delivered) | broken |"
    );
    let _ = writeln!(
        s,
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for ((perception, family, policy, grasps), c) in cells {
        let name = match policy.as_str() {
            "duqim" => "DUQIM-Net (ours)",
            "duqim-target" => "DUQIM-Net, target rule (ours)",
            _ => "grasp quality only",
        };
        let [success, efficiency, order] = c.rates();
        let _ = writeln!(
            s,
            "| {perception} | {family} | {name} | {grasps} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {} | {} | {} | {:.0} | {} ({}) | {} |",
            c.episodes.len(),
            c.per(|e| e.attempts),
            c.per(|e| e.successes),
            c.per(|e| e.views),
            c.per(|e| e.pushes),
            estimate_text(&success),
            estimate_text(&efficiency),
            estimate_text(&order),
            Cell::pct(
                c.episodes.iter().filter(|e| e.completed).count() as f64,
                c.episodes.len() as f64
            ),
            c.sum(|e| e.spilled),
            c.spilled_delivered()
                .map_or_else(|| "–".to_owned(), |d| d.to_string()),
            c.sum(|e| e.broken)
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
            "| (real robot) | {family} | {name} | – | – | {:.2} | {:.2} | {:.2} | – | {:.1} | {:.1} | {:.1} | – | – | – |",
            p[0], p[1], p[2], p[3], p[4], p[5]
        );
    }
    let _ = writeln!(s, "\n{DEFINITIONS}");
    s
}

/// The table as data, for plots (`scripts/plots.py`): each cell's
/// percentages with their intervals, its decisions' H_max by views taken,
/// and the paper's rows.
pub fn json(cells: &BTreeMap<Key, Cell>) -> serde_json::Value {
    let est = |e: Estimate| {
        serde_json::json!({
            "mean": e.mean, "mean_ci": [e.mean_ci.0, e.mean_ci.1],
            "pooled": e.pooled, "pooled_ci": [e.pooled_ci.0, e.pooled_ci.1],
            "mean_ci_scenes": e.mean_ci_scenes.map(|(lo, hi)| [lo, hi]),
        })
    };
    let rows: Vec<serde_json::Value> = cells
        .iter()
        .map(|((perception, family, policy, grasps), c)| {
            let [success, efficiency, order] = c.rates();
            serde_json::json!({
                "perception": perception, "family": family, "policy": policy, "grasp_model": grasps,
                "episodes": c.episodes.len(),
                "grasp_success_pct": est(success),
                "action_efficiency_pct": est(efficiency),
                "order_error_pct": est(order),
                "h_max_by_views": c.h_max_by_views,
                "spilled": c.sum(|e| e.spilled),
                "spilled_delivered": c.spilled_delivered(),
                "broken": c.sum(|e| e.broken),
            })
        })
        .collect();
    let paper: Vec<serde_json::Value> = PAPER
        .iter()
        .map(|(family, policy, p)| {
            serde_json::json!({
                "family": family, "policy": policy,
                "grasp_success_pct": p[3], "action_efficiency_pct": p[4], "order_error_pct": p[5],
            })
        })
        .collect();
    serde_json::json!({ "rows": rows, "paper": paper })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An oracle episode of `family` by `policy` as the planner writes it:
    /// one grasp, which succeeded, and the bin cleared. Tests change what
    /// they need.
    fn episode(policy: &str, family: &str) -> serde_json::Value {
        serde_json::json!({
            "policy": policy, "labels": [format!("family={family}"), "seed=1", "perception=oracle"],
            "actions": [{"kind": "grasp", "h_max": null, "forced": false, "success": true, "failure": null}],
            "grasp_attempts": 1, "grasp_successes": 1, "views_added": 0, "pushes": 0,
            "order_errors": 0, "completed": true, "spilled": 0, "broken": 0, "push_order_errors": 0,
        })
    }

    /// A fresh temporary folder `name` holding `files` (path under it,
    /// text); the caller removes it.
    fn folder(name: &str, files: &[(&str, String)]) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("duqim-table-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        for (file, text) in files {
            let path = dir.join(file);
            std::fs::create_dir_all(path.parent().expect("a file under the folder")).unwrap();
            std::fs::write(&path, text).unwrap();
        }
        dir
    }

    #[test]
    fn a_cell_without_a_failed_grasp_counts_zero_failures_not_minus_zero() {
        let ep = episode("baseline", "hierarchy");
        let dir = folder("none", &[("episode-1.json", ep.to_string())]);
        let f = failures_markdown(&collect(std::slice::from_ref(&dir)).unwrap());
        let _ = std::fs::remove_dir_all(&dir);
        assert!(
            f.contains("| oracle | hierarchy | baseline | – | 1 | 0 | 0 | 0 |"),
            "{f}"
        );
        assert!(!f.contains("-0"), "{f}");
    }

    /// Spills that had been delivered are counted apart, and a file that
    /// does not tell makes the cell's count unknown, not zero.
    #[test]
    fn spills_from_the_drop_off_box_are_counted_apart_and_unknown_when_a_file_does_not_tell() {
        let ep = |family: &str, spilled: u32, delivered: Option<u32>| {
            let mut e = episode("baseline", family);
            e["spilled"] = spilled.into();
            if let Some(d) = delivered {
                e["spilled_delivered"] = d.into();
            }
            e.to_string()
        };
        let dir = folder(
            "spills",
            &[
                ("episode-a.json", ep("random", 2, Some(1))),
                ("episode-b.json", ep("random", 1, Some(0))),
                ("episode-c.json", ep("hierarchy", 1, Some(1))),
                ("episode-d.json", ep("hierarchy", 2, None)),
            ],
        );
        let md = markdown(&collect(std::slice::from_ref(&dir)).unwrap());
        let _ = std::fs::remove_dir_all(&dir);
        let row = |family: &str| {
            md.lines()
                .find(|l| l.starts_with(&format!("| oracle | {family} |")))
                .unwrap_or_else(|| panic!("no {family} row in {md}"))
                .to_owned()
        };
        assert!(row("random").ends_with("| 3 (1) | 0 |"), "{md}");
        assert!(row("hierarchy").ends_with("| 3 (–) | 0 |"), "{md}");
    }

    #[test]
    fn cells_aggregate_over_episodes_not_over_rates() {
        let ep = |attempts: u32, successes: u32, views: u32, errors: u32, completed: bool| {
            let actions = if completed {
                serde_json::json!([
                    {"kind": "view", "h_max": 0.6, "forced": false},
                    {"kind": "grasp", "h_max": 0.5, "forced": true, "success": false, "failure": "slipped_in_lift"},
                    {"kind": "grasp", "h_max": 0.1, "forced": false, "success": true, "failure": null},
                    {"kind": "push", "h_max": null, "forced": false, "success": false},
                ])
            } else {
                serde_json::json!([{"kind": "grasp", "h_max": 0.4, "forced": false, "success": false}])
            };
            let mut e = episode("duqim", "orderly");
            e["actions"] = actions;
            e["grasp_attempts"] = attempts.into();
            e["grasp_successes"] = successes.into();
            e["views_added"] = views.into();
            e["pushes"] = (if completed { 2 } else { 0 }).into();
            e["order_errors"] = errors.into();
            e["completed"] = completed.into();
            e["push_order_errors"] = (if completed { 1 } else { 0 }).into();
            e.to_string()
        };
        let dir = folder(
            "cells",
            &[
                ("a/episode-1.json", ep(4, 4, 2, 0, true)),
                ("episode-2.json", ep(6, 3, 0, 3, false)),
                ("other.json", "not an episode".into()),
            ],
        );
        let cells = collect(std::slice::from_ref(&dir)).unwrap();
        let c = &cells[&(
            "oracle".into(),
            "orderly".into(),
            "duqim".into(),
            "–".into(),
        )];
        assert_eq!(c.episodes.len(), 2);
        assert!((c.grasp_success() - 70.0).abs() < 1e-9); // 7 / 10
        assert!((c.action_efficiency() - 700.0 / 14.0).abs() < 1e-9); // 7 / (10 + 2 + 2)
        // Grasps and pushes: (0 + 3 + 1 push) / (10 + 2).
        assert!((c.order_error() - 400.0 / 12.0).abs() < 1e-9);
        // Means over episodes: success (100 + 50) / 2; OOE (1/6 of the first, 3/6 of the second).
        let success = c.estimate(|e| (e.successes, e.attempts));
        assert!((success.mean - 75.0).abs() < 1e-9 && (success.pooled - 70.0).abs() < 1e-9);
        assert!(
            success.mean_ci.0 >= 50.0
                && success.mean_ci.1 <= 100.0
                && success.mean_ci.0 < success.mean_ci.1
        );
        let order = c.estimate(|e| (e.order_errors + e.push_order_errors, e.attempts + e.pushes));
        assert!((order.mean - 100.0 / 3.0).abs() < 1e-9, "{order:?}");
        let md = markdown(&cells);
        assert!(
            md.contains(
                "| oracle | orderly | DUQIM-Net (ours) | – | 2 | 5.00 | 3.50 | 1.00 | 1.00 | 75.0 ["
            ),
            "{md}"
        );
        assert!(md.contains("· 70.0 ["), "{md}");
        assert!(md.contains("OOE (object order error)"), "{md}");
        assert!(md.contains("paper: GR-ConvNet"));
        // H_max 0.1, 0.4, 0.5, 0.6: median (upper) 0.5, half at most 0.45; one of ten grasps forced.
        assert_eq!(c.median_h_max(), Some(0.5));
        let d = decisions_markdown(&cells, 0.45);
        assert!(
            d.contains("| oracle | orderly | duqim | – | 4 | 0.500 | 50.0 | 10 | 10.0 |"),
            "{d}"
        );
        // One failure per failed grasp: a recorded reason, and one from a file without the field.
        assert_eq!(c.failures.get("slipped_in_lift"), Some(&1));
        assert_eq!(c.failures.get(UNRECORDED), Some(&1));
        let f = failures_markdown(&cells);
        assert!(
            f.contains("| oracle | orderly | duqim | – | 10 | 2 | 0 | 0 | 0 | 0 | 1 | 0 | 0 | 1 |"),
            "{f}"
        );
        // Per decision, the views already taken: the completed episode's
        // view (0 before it), then its grasps (1, then 0 after the first).
        let mut by = c.h_max_by_views.clone();
        by.sort_by(|a, b| a.partial_cmp(b).unwrap());
        assert_eq!(by, vec![(0, 0.1), (0, 0.4), (0, 0.6), (1, 0.5)]);
        let j = json(&cells);
        let row = &j["rows"][0];
        assert_eq!(row["episodes"], 2);
        assert!((row["grasp_success_pct"]["mean"].as_f64().unwrap() - success.mean).abs() < 1e-9);
        assert_eq!(
            row["order_error_pct"]["mean_ci"].as_array().map(Vec::len),
            Some(2)
        );
        assert_eq!(j["paper"].as_array().map(Vec::len), Some(4));
        // Two folders: the same episode under both is refused, not counted twice.
        let twice = dir.with_extension("twice");
        std::fs::create_dir_all(&twice).unwrap();
        std::fs::copy(dir.join("episode-2.json"), twice.join("episode-2.json")).unwrap();
        let e = collect(&[dir.clone(), twice.clone()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("hold the same episode"), "{e}");
        std::fs::rename(twice.join("episode-2.json"), twice.join("episode-3.json")).unwrap();
        let both = collect(&[dir.clone(), twice.clone()]).unwrap();
        assert_eq!(both.values().map(|c| c.episodes.len()).sum::<usize>(), 3);
        let _ = std::fs::remove_dir_all(&twice);
        let _ = std::fs::remove_dir_all(&dir);
        assert!(collect(std::slice::from_ref(&dir)).is_err());
    }

    #[test]
    fn intervals_over_scenes_take_every_run_of_a_scene_together() {
        // Six scenes run five times each; every run of a scene repeats its
        // figure exactly, as lockstep episodes nearly do: half the scenes
        // 0 % order errors, half 50 %.
        let mut files = Vec::new();
        for scene in 0..6u32 {
            for run in 0..5 {
                let mut e = episode("baseline", "hierarchy");
                e["labels"] = serde_json::json!([
                    "perception=oracle",
                    "family=hierarchy",
                    format!("seed={}", 100 + scene)
                ]);
                e["grasp_attempts"] = 4.into();
                e["grasp_successes"] = 4.into();
                e["order_errors"] = (if scene % 2 == 0 { 0 } else { 2 }).into();
                files.push((format!("episode-{scene}-{run}.json"), e.to_string()));
            }
        }
        let named: Vec<(&str, String)> =
            files.iter().map(|(n, t)| (n.as_str(), t.clone())).collect();
        let dir = folder("scenes", &named);
        let cells = collect(std::slice::from_ref(&dir)).unwrap();
        let c = cells.values().next().unwrap();
        assert_eq!(
            c.episodes.iter().filter(|e| e.scene == Some(103)).count(),
            5
        );
        let order = c.estimate(|e| (e.order_errors + e.push_order_errors, e.attempts + e.pushes));
        assert!((order.mean - 25.0).abs() < 1e-9, "{order:?}");
        let (lo, hi) = order.mean_ci_scenes.expect("six scenes with seeds");
        // Over 30 episodes as if independent the interval is narrow; over six
        // scenes it is wider, and still holds the mean.
        assert!(lo < order.mean && order.mean < hi, "{order:?}");
        assert!(
            hi - lo > order.mean_ci.1 - order.mean_ci.0 + 5.0,
            "{order:?}"
        );
        // Whole scenes only: every resample's mean is a multiple of 50 / 6.
        assert!(
            ((lo * 6.0 / 50.0) - (lo * 6.0 / 50.0).round()).abs() < 1e-9,
            "{lo}"
        );
        let md = scenes_markdown(&cells);
        assert!(
            md.contains("| oracle | hierarchy | baseline | – | 6 | 30 | 100.0 ["),
            "{md}"
        );
        assert!(md.contains(&format!("| 25.0 [{lo:.1}, {hi:.1}] |")), "{md}");
        let j = json(&cells);
        assert_eq!(
            j["rows"][0]["order_error_pct"]["mean_ci_scenes"]
                .as_array()
                .map(Vec::len),
            Some(2)
        );
        // A file without its seed leaves the row without an interval over scenes.
        let mut bare = episode("baseline", "hierarchy");
        bare["labels"] = serde_json::json!(["perception=oracle", "family=hierarchy"]);
        std::fs::write(dir.join("episode-bare.json"), bare.to_string()).unwrap();
        let cells = collect(std::slice::from_ref(&dir)).unwrap();
        let c = cells.values().next().unwrap();
        assert_eq!(
            c.estimate(|e| (e.successes, e.attempts)).mean_ci_scenes,
            None
        );
        assert!(scenes_markdown(&cells).contains("| 100.0 – |"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
