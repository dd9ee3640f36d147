//! VMRN's relationship metrics and the calibration of adjacency probabilities.
//!
//! As in the VMRN code (`vmrd.py`, `do_rel_single_image_eval`): detections
//! match ground truth greedily (best first) by class and IoU > 0.5; every
//! unordered pair of detections is one predicted relationship (parent, child
//! or none); it is a true positive when both detections matched and the
//! relation equals the ground truth's, otherwise a false positive. The ground
//! truth has `n(n−1)/2` relationships. OR = TP/GT, OP = TP/(TP+FP), and an
//! image is right (IA) when it has no false positive and every ground-truth
//! relationship found.

use std::collections::BTreeMap;

use duqim_shared::adjacency::{Adjacency, Relation, relation};
use duqim_shared::msg::BoundingBox;
use serde::Serialize;

/// One image's ground truth.
#[derive(Debug, Clone, PartialEq)]
pub struct TruthImage {
    /// Boxes `[x_min, y_min, x_max, y_max]` (px).
    pub boxes: Vec<[f32; 4]>,
    /// Class per box.
    pub classes: Vec<usize>,
    /// `rel[i][j]`: object i rests directly on object j.
    pub rel: Vec<Vec<bool>>,
}

/// One image's detections.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectedImage {
    /// Boxes (px), best score first.
    pub boxes: Vec<[f32; 4]>,
    /// Class per box.
    pub classes: Vec<usize>,
    /// `adj[i][j]` = P(detection i rests directly on detection j).
    pub adj: Vec<Vec<f32>>,
}

/// IoU of two `[x_min, y_min, x_max, y_max]` boxes (the data set's form), by
/// the one definition the wire type has ([`BoundingBox::iou`]).
pub fn iou(a: &[f32; 4], b: &[f32; 4]) -> f32 {
    let as_box = |c: &[f32; 4]| BoundingBox {
        x_min: c[0],
        y_min: c[1],
        x_max: c[2],
        y_max: c[3],
        score: 0.0,
    };
    as_box(a).iou(&as_box(b))
}

/// For each detection (in order), the ground-truth object it matches: same
/// class, IoU > `threshold`, not taken by an earlier detection.
pub fn match_greedy(det: &DetectedImage, gt: &TruthImage, threshold: f32) -> Vec<Option<usize>> {
    let mut taken = vec![false; gt.boxes.len()];
    det.boxes
        .iter()
        .zip(&det.classes)
        .map(|(b, &c)| {
            let best = gt
                .boxes
                .iter()
                .enumerate()
                .filter(|&(j, _)| gt.classes[j] == c && !taken[j])
                .map(|(j, g)| (j, iou(b, g)))
                .filter(|&(_, o)| o > threshold)
                .max_by(|x, y| x.1.total_cmp(&y.1));
            best.map(|(j, _)| {
                taken[j] = true;
                j
            })
        })
        .collect()
}

fn truth_relation(gt: &TruthImage, i: usize, j: usize) -> Relation {
    match (gt.rel[i][j], gt.rel[j][i]) {
        (true, false) => Relation::IOnJ,
        (false, true) => Relation::JOnI,
        (false, false) => Relation::None,
        (true, true) => Relation::Ambiguous,
    }
}

/// The counts of one image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct ImageScore {
    /// Correct relationships between matched detections.
    pub tp: usize,
    /// All other detected pairs.
    pub fp: usize,
    /// Ground-truth relationships, `n(n−1)/2`.
    pub gt: usize,
    /// Ground-truth objects.
    pub objects: usize,
    /// Matched detections.
    pub matched: usize,
    /// Detections.
    pub detections: usize,
}

impl ImageScore {
    /// Every relation right and no false positive.
    pub fn correct(&self) -> bool {
        self.fp == 0 && self.tp == self.gt
    }
}

/// Scores one image; `pairs` receives (probability, truth) of every ordered pair
/// of matched detections, for calibration.
pub fn score_image(
    det: &DetectedImage,
    gt: &TruthImage,
    pairs: &mut Vec<(f32, bool)>,
) -> ImageScore {
    let n = gt.boxes.len();
    let m = match_greedy(det, gt, 0.5);
    let mut s = ImageScore {
        gt: n * n.saturating_sub(1) / 2,
        objects: n,
        matched: m.iter().flatten().count(),
        detections: det.boxes.len(),
        ..ImageScore::default()
    };
    let k = det.boxes.len();
    for a in 0..k {
        for b in a + 1..k {
            match (m[a], m[b]) {
                (Some(ga), Some(gb)) => {
                    let predicted = relation(det.adj[a][b], det.adj[b][a]);
                    if predicted != Relation::Ambiguous && predicted == truth_relation(gt, ga, gb) {
                        s.tp += 1;
                    } else {
                        s.fp += 1;
                    }
                    pairs.push((det.adj[a][b], gt.rel[ga][gb]));
                    pairs.push((det.adj[b][a], gt.rel[gb][ga]));
                }
                _ => s.fp += 1,
            }
        }
    }
    s
}

/// Totals over a set of images.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct RelationTotals {
    /// Images.
    pub images: usize,
    /// Images with every relation right and no false positive.
    pub images_correct: usize,
    /// True positives.
    pub tp: usize,
    /// False positives.
    pub fp: usize,
    /// Ground-truth relationships.
    pub gt: usize,
    /// Ground-truth objects.
    pub objects: usize,
    /// Matched detections.
    pub matched: usize,
    /// Detections.
    pub detections: usize,
}

impl RelationTotals {
    /// Adds one image.
    pub fn add(&mut self, s: &ImageScore) {
        self.images += 1;
        self.images_correct += usize::from(s.correct());
        self.tp += s.tp;
        self.fp += s.fp;
        self.gt += s.gt;
        self.objects += s.objects;
        self.matched += s.matched;
        self.detections += s.detections;
    }

    /// Object-relationship recall (%).
    pub fn or(&self) -> f64 {
        pct(self.tp, self.gt)
    }

    /// Object-relationship precision (%).
    pub fn op(&self) -> f64 {
        pct(self.tp, self.tp + self.fp)
    }

    /// Image accuracy (%).
    pub fn ia(&self) -> f64 {
        pct(self.images_correct, self.images)
    }

    /// Detection recall at IoU 0.5 (%).
    pub fn detection_recall(&self) -> f64 {
        pct(self.matched, self.objects)
    }

    /// Detection precision at IoU 0.5 (%).
    pub fn detection_precision(&self) -> f64 {
        pct(self.matched, self.detections)
    }
}

fn pct(a: usize, b: usize) -> f64 {
    if b == 0 {
        0.0
    } else {
        100.0 * a as f64 / b as f64
    }
}

/// The IA bucket of an image with `n` ground-truth objects: "≤1", "2" … "5", "6+".
pub fn bucket(n: usize) -> &'static str {
    match n {
        0 | 1 => "<=1",
        2 => "2",
        3 => "3",
        4 => "4",
        5 => "5",
        _ => "6+",
    }
}

/// Totals overall, per object-count bucket and per family.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Report {
    /// All images.
    pub overall: RelationTotals,
    /// By ground-truth object count.
    pub by_count: BTreeMap<&'static str, RelationTotals>,
    /// By scene family.
    pub by_family: BTreeMap<String, RelationTotals>,
    /// Calibration of the adjacency probabilities over matched pairs.
    pub calibration: Calibration,
}

impl Report {
    /// Adds one scored image of `family`.
    pub fn add(&mut self, family: &str, s: &ImageScore, pairs: &[(f32, bool)]) {
        self.overall.add(s);
        self.by_count.entry(bucket(s.objects)).or_default().add(s);
        self.by_family.entry(family.to_owned()).or_default().add(s);
        for &(p, y) in pairs {
            self.calibration.add(p, y);
        }
    }
}

/// Reliability bins for binary probabilities.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    count: [u64; Self::BINS],
    sum_p: [f64; Self::BINS],
    sum_y: [f64; Self::BINS],
}

impl Default for Calibration {
    fn default() -> Self {
        Self {
            count: [0; Self::BINS],
            sum_p: [0.0; Self::BINS],
            sum_y: [0.0; Self::BINS],
        }
    }
}

impl Calibration {
    /// Equal-width bins over [0, 1].
    pub const BINS: usize = 10;

    /// Adds one predicted probability and its outcome.
    pub fn add(&mut self, p: f32, y: bool) {
        let p = f64::from(p.clamp(0.0, 1.0));
        let k = ((p * Self::BINS as f64) as usize).min(Self::BINS - 1);
        self.count[k] += 1;
        self.sum_p[k] += p;
        self.sum_y[k] += f64::from(u8::from(y));
    }

    /// Samples added.
    pub fn samples(&self) -> u64 {
        self.count.iter().sum()
    }

    /// Expected calibration error: Σ_b |B|/N · |mean p − frequency of 1| (0 without samples).
    pub fn ece(&self) -> f64 {
        let n = self.samples();
        if n == 0 {
            return 0.0;
        }
        (0..Self::BINS)
            .filter(|&k| self.count[k] > 0)
            .map(|k| {
                let c = self.count[k] as f64;
                c / n as f64 * (self.sum_p[k] / c - self.sum_y[k] / c).abs()
            })
            .sum()
    }
}

/// What one view leaves Algorithm 1 with: eq. (7) over every detection, and
/// over the detections that match a real object only.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImageEntropy {
    /// H_max over every detection (nats; 0 without detections).
    pub h_max: f32,
    /// H_max over the matched detections only (the false ones removed).
    pub h_max_matched: f32,
}

/// H_max (eq. 3 and 7, the shared [`Adjacency`]) over the detections that
/// `keep` selects (0 for none).
fn h_max_over(det: &DetectedImage, keep: &[bool]) -> f32 {
    let kept: Vec<usize> = (0..det.adj.len()).filter(|&i| keep[i]).collect();
    Adjacency::from_fn(kept.len(), |i, j| {
        if i == j {
            0.0
        } else {
            det.adj[kept[i]][kept[j]]
        }
    })
    .ok()
    .and_then(|a| a.max_entropy())
    .map_or(0.0, |(_, h)| h)
}

/// The entropy figures of one image whose detections matched as `matches`
/// (see [`match_greedy`]).
pub fn image_entropy(det: &DetectedImage, matches: &[Option<usize>]) -> ImageEntropy {
    let all = vec![true; det.adj.len()];
    let matched: Vec<bool> = matches.iter().map(Option::is_some).collect();
    ImageEntropy {
        h_max: h_max_over(det, &all),
        h_max_matched: h_max_over(det, &matched),
    }
}

/// [`ImageEntropy`] over a set of images, against Algorithm 1's threshold.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct EntropyTotals {
    /// Images.
    pub images: u64,
    /// Images with H_max ≤ H_th: Alg. 1 would grasp on this view alone.
    pub certain: u64,
    /// Images with H_max ≤ H_th once the false detections are removed.
    pub certain_matched: u64,
    /// Sum of H_max (for the mean).
    pub sum_h_max: f64,
}

impl EntropyTotals {
    /// Adds one image against threshold `h_th` (nats).
    pub fn add(&mut self, e: &ImageEntropy, h_th: f32) {
        self.images += 1;
        self.certain += u64::from(e.h_max <= h_th);
        self.certain_matched += u64::from(e.h_max_matched <= h_th);
        self.sum_h_max += f64::from(e.h_max);
    }

    /// Per cent of images (0 without images).
    pub fn percent(&self, count: u64) -> f64 {
        if self.images == 0 {
            0.0
        } else {
            100.0 * count as f64 / self.images as f64
        }
    }

    /// Mean H_max (nats).
    pub fn mean_h_max(&self) -> f64 {
        if self.images == 0 {
            0.0
        } else {
            self.sum_h_max / self.images as f64
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gt3() -> TruthImage {
        // 0 rests on 1, 1 rests on 2; 2 is on the floor.
        TruthImage {
            boxes: vec![
                [0.0, 0.0, 10.0, 10.0],
                [20.0, 0.0, 30.0, 10.0],
                [40.0, 0.0, 50.0, 10.0],
            ],
            classes: vec![0; 3],
            rel: vec![
                vec![false, true, false],
                vec![false, false, true],
                vec![false, false, false],
            ],
        }
    }

    fn adj(n: usize, on: &[(usize, usize)]) -> Vec<Vec<f32>> {
        let mut a = vec![vec![0.1; n]; n];
        for &(i, j) in on {
            a[i][j] = 0.9;
        }
        a
    }

    #[test]
    fn a_perfect_image_scores_everything() {
        let gt = gt3();
        let det = DetectedImage {
            boxes: gt.boxes.clone(),
            classes: vec![0; 3],
            adj: adj(3, &[(0, 1), (1, 2)]),
        };
        let mut pairs = Vec::new();
        let s = score_image(&det, &gt, &mut pairs);
        assert_eq!((s.tp, s.fp, s.gt), (3, 0, 3));
        assert!(s.correct());
        assert_eq!(pairs.len(), 6);
    }

    #[test]
    fn hand_computed_mixed_image() {
        // Detections: the three objects (one relation wrong: 1-2 predicted none)
        // plus a false box; greedy matching gives 3 matches.
        let gt = gt3();
        let det = DetectedImage {
            boxes: vec![
                [0.0, 0.0, 10.0, 10.0],
                [21.0, 0.0, 30.0, 10.0],
                [40.0, 1.0, 50.0, 10.0],
                [100.0, 100.0, 110.0, 110.0],
            ],
            classes: vec![0; 4],
            adj: adj(4, &[(0, 1)]),
        };
        let mut pairs = Vec::new();
        let s = score_image(&det, &gt, &mut pairs);
        // Pairs: (0,1) right, (0,2) right (none), (1,2) wrong, 3 pairs with the false box.
        assert_eq!((s.tp, s.fp, s.gt, s.matched, s.detections), (2, 4, 3, 3, 4));
        assert!(!s.correct());
        let mut r = RelationTotals::default();
        r.add(&s);
        assert!((r.or() - 200.0 / 3.0).abs() < 1e-9);
        assert!((r.op() - 100.0 * 2.0 / 6.0).abs() < 1e-9);
        assert_eq!(r.ia(), 0.0);
    }

    #[test]
    fn a_duplicate_detection_takes_no_second_match_and_is_a_false_positive() {
        let gt = gt3();
        let det = DetectedImage {
            boxes: vec![gt.boxes[0], gt.boxes[0], gt.boxes[1], gt.boxes[2]],
            classes: vec![0; 4],
            adj: adj(4, &[(0, 2), (2, 3)]),
        };
        let m = match_greedy(&det, &gt, 0.5);
        assert_eq!(m, vec![Some(0), None, Some(1), Some(2)]);
        let s = score_image(&det, &gt, &mut Vec::new());
        assert_eq!((s.tp, s.fp), (3, 3));
    }

    #[test]
    fn class_and_iou_gate_the_match() {
        let gt = gt3();
        let det = DetectedImage {
            boxes: vec![[0.0, 0.0, 10.0, 10.0], [24.0, 0.0, 34.0, 10.0]],
            classes: vec![1, 0],
            adj: adj(2, &[]),
        };
        // Wrong class; IoU of [24,34] with [20,30] is 6/14 < 0.5.
        assert_eq!(match_greedy(&det, &gt, 0.5), vec![None, None]);
        assert!((iou(&det.boxes[1], &gt.boxes[1]) - 6.0 / 14.0).abs() < 1e-6);
    }

    #[test]
    fn no_detections_means_no_tp_and_no_fp() {
        let gt = gt3();
        let det = DetectedImage {
            boxes: vec![],
            classes: vec![],
            adj: vec![],
        };
        let s = score_image(&det, &gt, &mut Vec::new());
        assert_eq!((s.tp, s.fp, s.gt), (0, 0, 3));
        assert!(!s.correct());
        assert_eq!(bucket(3), "3");
        assert_eq!(bucket(9), "6+");
    }

    #[test]
    fn ece_of_known_bins() {
        let mut c = Calibration::default();
        // Bin 0.9–1.0: p = 0.95 four times, three of them true → |0.95 − 0.75| = 0.2.
        for y in [true, true, true, false] {
            c.add(0.95, y);
        }
        // Bin 0.0–0.1: p = 0.05 four times, none true → 0.05.
        for _ in 0..4 {
            c.add(0.05, false);
        }
        assert!((c.ece() - (0.5 * 0.2 + 0.5 * 0.05)).abs() < 1e-6);
        let mut perfect = Calibration::default();
        perfect.add(1.0, true);
        perfect.add(0.0, false);
        assert!(perfect.ece() < 1e-12);
    }

    #[test]
    fn entropy_of_a_view_names_a_false_detection_and_drops_it() {
        // 0 rests on 1 (certain); 2 is a false detection half believed to rest on 1.
        let det = DetectedImage {
            boxes: vec![[0.0; 4]; 3],
            classes: vec![0; 3],
            adj: vec![
                vec![0.0, 0.99, 0.0],
                vec![0.0, 0.0, 0.0],
                vec![0.0, 0.5, 0.0],
            ],
        };
        let e = image_entropy(&det, &[Some(0), Some(1), None]);
        // Object 1 supports 0 (0.99) and maybe 2 (0.5): P(¬ε_1) = 0.01 · 0.5.
        let p = 0.01f64 * 0.5;
        let h1 = -(p * p.ln() + (1.0 - p) * (1.0 - p).ln()) as f32;
        assert!((e.h_max - h1).abs() < 1e-4, "{e:?}");
        // Without detection 2: P(¬ε_1) = 0.01.
        let q = 0.01f64;
        let h = -(q * q.ln() + (1.0 - q) * (1.0 - q).ln()) as f32;
        assert!((e.h_max_matched - h).abs() < 1e-4, "{e:?}");

        // A false detection half believed to rest on a real object makes that
        // object's P(¬ε) 0.5; without it the view is certain.
        let det = DetectedImage {
            boxes: vec![[0.0; 4]; 2],
            classes: vec![0; 2],
            adj: vec![vec![0.0, 0.0], vec![0.5, 0.0]],
        };
        let e = image_entropy(&det, &[Some(0), None]);
        assert!((e.h_max - std::f32::consts::LN_2).abs() < 1e-4, "{e:?}");
        assert_eq!(e.h_max_matched, 0.0);
        let mut t = EntropyTotals::default();
        t.add(&e, 0.45);
        assert_eq!((t.images, t.certain, t.certain_matched), (1, 0, 1));
    }
}
