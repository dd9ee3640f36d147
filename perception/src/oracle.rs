//! The ORACLE backend: scene estimates built from the simulator's ground truth.
//!
//! Only for testing the planner and as an upper bound in experiments; every
//! estimate it makes is labelled [`PerceptionBackend::Oracle`]. A real robot
//! has no such input. Noise, each drawn independently per frame:
//! - `miss`: each visible object is dropped with this probability;
//! - `jitter_px`: each box coordinate moves by N(0, σ²) pixels;
//! - `blur`: a true relation reads 1 − ε, a false one ε, with ε ~ U(0, blur);
//! - `flip`: each relation probability is replaced by 1 − p with this probability.

use duqim_shared::MAX_OBJECTS;
use duqim_shared::adjacency::Adjacency;
use duqim_shared::msg::{BoundingBox, CameraFrameHeader, GroundTruth, object_flags};
use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::error::{PerceptionError, Result};

/// Noise levels of the oracle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OracleConfig {
    /// Probability that a visible object goes undetected.
    pub miss: f64,
    /// Standard deviation of box-coordinate jitter (px).
    pub jitter_px: f64,
    /// Probability that a relation probability is flipped (p → 1 − p).
    pub flip: f64,
    /// Largest distance of a relation probability from its true 0/1 value, [0, 0.5].
    pub blur: f64,
    /// Smallest visible fraction for an object to be seen at all.
    pub min_visible: f32,
    /// Smallest box area inside the image (px²).
    pub min_area: f32,
    /// Noise seed.
    pub seed: u64,
}

impl Default for OracleConfig {
    fn default() -> Self {
        Self {
            miss: 0.0,
            jitter_px: 0.0,
            flip: 0.0,
            blur: 0.0,
            min_visible: 0.15,
            min_area: 30.0,
            seed: 0,
        }
    }
}

impl OracleConfig {
    /// Rejects probabilities outside [0, 1], blur outside [0, 0.5] and non-finite values.
    pub fn validate(&self) -> Result<()> {
        let bad = |what: &str, v: f64, lo: f64, hi: f64| {
            Err(PerceptionError::Config(format!(
                "oracle {what} = {v} must be a number in [{lo}, {hi}]"
            )))
        };
        for (what, v) in [("miss", self.miss), ("flip", self.flip)] {
            if !(0.0..=1.0).contains(&v) {
                return bad(what, v, 0.0, 1.0);
            }
        }
        if !(0.0..=0.5).contains(&self.blur) {
            return bad("blur", self.blur, 0.0, 0.5);
        }
        if !(0.0..=1000.0).contains(&self.jitter_px) {
            return bad("jitter_px", self.jitter_px, 0.0, 1000.0);
        }
        if !(0.0..=1.0).contains(&self.min_visible) {
            return bad("min_visible", f64::from(self.min_visible), 0.0, 1.0);
        }
        if !(self.min_area >= 0.0 && self.min_area.is_finite()) {
            return bad("min_area", f64::from(self.min_area), 0.0, f64::MAX);
        }
        Ok(())
    }
}

/// One oracle estimate: boxes and the adjacency among them.
#[derive(Debug, Clone, PartialEq)]
pub struct OracleView {
    /// Boxes (px), score 1.
    pub boxes: Vec<BoundingBox>,
    /// Ground-truth index of each box's object.
    pub truth_index: Vec<usize>,
    /// Relation probabilities with noise.
    pub adjacency: Adjacency,
}

/// Builds noisy estimates from ground truth.
#[derive(Debug, Clone)]
pub struct Oracle {
    cfg: OracleConfig,
    rng: ChaCha8Rng,
}

/// The image box of an object's bounding cuboid, clipped to the image; `None`
/// if any corner is behind the camera or nothing is left inside.
pub fn project_box(
    truth: &duqim_shared::msg::ObjectTruth,
    header: &CameraFrameHeader,
) -> Option<BoundingBox> {
    let object = truth.pose.to_affine();
    let camera_inv = header.camera_pose.to_affine().inverse();
    let h = truth.half_extents;
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for k in 0..8 {
        let corner = DVec3::new(
            if k & 1 == 0 { -h[0] } else { h[0] },
            if k & 2 == 0 { -h[1] } else { h[1] },
            if k & 4 == 0 { -h[2] } else { h[2] },
        );
        let p = camera_inv.transform_point3(object.transform_point3(corner));
        let (u, v) = header.intrinsics.project(p)?;
        x0 = x0.min(u);
        y0 = y0.min(v);
        x1 = x1.max(u);
        y1 = y1.max(v);
    }
    let (w, hgt) = (f64::from(header.width), f64::from(header.height));
    let b = BoundingBox {
        x_min: x0.clamp(0.0, w) as f32,
        y_min: y0.clamp(0.0, hgt) as f32,
        x_max: x1.clamp(0.0, w) as f32,
        y_max: y1.clamp(0.0, hgt) as f32,
        score: 1.0,
    };
    (b.x_max > b.x_min && b.y_max > b.y_min).then_some(b)
}

impl Oracle {
    /// An oracle with `cfg` (validated).
    pub fn new(cfg: OracleConfig) -> Result<Self> {
        cfg.validate()?;
        Ok(Self {
            rng: ChaCha8Rng::seed_from_u64(cfg.seed),
            cfg,
        })
    }

    /// The estimate for the frame `header` describes, from the truth published with it.
    pub fn estimate(
        &mut self,
        truth: &GroundTruth,
        header: &CameraFrameHeader,
    ) -> Result<OracleView> {
        truth.validate()?;
        let cfg = self.cfg;
        let jitter = Normal::new(0.0, cfg.jitter_px.max(1e-12))
            .map_err(|e| PerceptionError::Config(format!("oracle jitter: {e}")))?;
        let (w, h) = (header.width as f32, header.height as f32);
        let mut boxes = Vec::new();
        let mut index = Vec::new();
        for (i, o) in truth.objects().iter().enumerate() {
            let present = o.flags & object_flags::IN_BIN != 0
                && o.flags & (object_flags::CLEARED | object_flags::HELD) == 0;
            if !present || o.visible_fraction < cfg.min_visible {
                continue;
            }
            let Some(mut b) = project_box(o, header) else {
                continue;
            };
            if b.area() < cfg.min_area || self.rng.random_bool(cfg.miss) {
                continue;
            }
            if cfg.jitter_px > 0.0 {
                let mut j = || jitter.sample(&mut self.rng) as f32;
                let (a, c) = (b.x_min + j(), b.x_max + j());
                let (d, e) = (b.y_min + j(), b.y_max + j());
                b.x_min = a.min(c).clamp(0.0, w);
                b.x_max = a.max(c).clamp(0.0, w);
                b.y_min = d.min(e).clamp(0.0, h);
                b.y_max = d.max(e).clamp(0.0, h);
            }
            boxes.push(b);
            index.push(i);
            if boxes.len() == MAX_OBJECTS {
                break;
            }
        }
        let n = boxes.len();
        let mut values = [[0.0f32; MAX_OBJECTS]; MAX_OBJECTS];
        for a in 0..n {
            for b in 0..n {
                if a == b {
                    continue;
                }
                let eps = if cfg.blur > 0.0 {
                    self.rng.random_range(0.0..=cfg.blur)
                } else {
                    0.0
                };
                let mut p = if truth.rests_on(index[a], index[b]) {
                    1.0 - eps
                } else {
                    eps
                };
                if self.rng.random_bool(cfg.flip) {
                    p = 1.0 - p;
                }
                values[a][b] = p as f32;
            }
        }
        Ok(OracleView {
            adjacency: Adjacency::from_rows(n, &values)?,
            boxes,
            truth_index: index,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use duqim_shared::msg::{Intrinsics, ObjectTruth, Pose, ShapeKind};

    /// A camera at the origin looking along +z (base frame = optical frame).
    fn header() -> CameraFrameHeader {
        CameraFrameHeader {
            seq: 1,
            ..CameraFrameHeader::rgbd(320, 240, Intrinsics::d435_like(320, 240), Pose::IDENTITY)
        }
    }

    /// A 3 × 3 grid of boxes 1 m in front of the camera; k + 1 rests on k for even k.
    fn truth() -> GroundTruth {
        let mut t = GroundTruth::empty();
        for k in 0..9 {
            let (x, y) = ((k % 3) as f64 * 0.12 - 0.12, (k / 3) as f64 * 0.12 - 0.12);
            t.objects[k] = ObjectTruth {
                pose: Pose {
                    position: [x, y, 1.0],
                    orientation: [0.0, 0.0, 0.0, 1.0],
                },
                half_extents: [0.04, 0.03, 0.02],
                id: k as u32,
                shape: ShapeKind::Box.code(),
                visible_fraction: 0.9,
                flags: object_flags::IN_BIN,
                _pad: [0; 3],
            };
        }
        for k in (0..8).step_by(2) {
            t.support[k + 1][k] = 1;
        }
        t.n_objects = 9;
        t
    }

    fn oracle(cfg: OracleConfig) -> Oracle {
        Oracle::new(cfg).unwrap()
    }

    #[test]
    fn without_noise_it_sees_every_visible_object_with_the_true_matrix() {
        let mut t = truth();
        t.objects[8].flags = object_flags::CLEARED;
        t.objects[7].visible_fraction = 0.05;
        let v = oracle(OracleConfig::default())
            .estimate(&t, &header())
            .unwrap();
        assert_eq!(v.truth_index, (0..7).collect::<Vec<_>>());
        for (a, &i) in v.truth_index.iter().enumerate() {
            for (b, &j) in v.truth_index.iter().enumerate() {
                if a != b {
                    let want = if t.rests_on(i, j) { 1.0 } else { 0.0 };
                    assert_eq!(v.adjacency.row(a)[b], want);
                }
            }
        }
        // The box of object 4 (centre of the grid) is centred in the image.
        let b = v.boxes[4];
        assert!(((b.x_min + b.x_max) / 2.0 - 160.0).abs() < 0.5);
        assert!(((b.y_min + b.y_max) / 2.0 - 120.0).abs() < 0.5);
    }

    #[test]
    fn miss_rate_is_what_it_says() {
        let mut o = oracle(OracleConfig {
            miss: 0.3,
            ..OracleConfig::default()
        });
        let (t, h) = (truth(), header());
        let seen: usize = (0..400)
            .map(|_| o.estimate(&t, &h).unwrap().boxes.len())
            .sum();
        let rate = 1.0 - seen as f64 / (400.0 * 9.0);
        assert!((rate - 0.3).abs() < 0.03, "miss rate {rate}");
    }

    #[test]
    fn box_jitter_has_the_configured_spread() {
        let (t, h) = (truth(), header());
        let clean = oracle(OracleConfig::default()).estimate(&t, &h).unwrap();
        let mut o = oracle(OracleConfig {
            jitter_px: 2.0,
            ..OracleConfig::default()
        });
        let mut sq = 0.0f64;
        let mut n = 0usize;
        for _ in 0..300 {
            let v = o.estimate(&t, &h).unwrap();
            for (a, b) in v.boxes.iter().zip(&clean.boxes) {
                for (x, y) in [
                    (a.x_min, b.x_min),
                    (a.x_max, b.x_max),
                    (a.y_min, b.y_min),
                    (a.y_max, b.y_max),
                ] {
                    sq += f64::from(x - y).powi(2);
                    n += 1;
                }
            }
        }
        let sigma = (sq / n as f64).sqrt();
        assert!((sigma - 2.0).abs() < 0.1, "jitter σ {sigma}");
    }

    #[test]
    fn blur_and_flip_move_relation_probabilities_as_configured() {
        let (t, h) = (truth(), header());
        let mut o = oracle(OracleConfig {
            blur: 0.2,
            ..OracleConfig::default()
        });
        let mut dist = Vec::new();
        for _ in 0..100 {
            let v = o.estimate(&t, &h).unwrap();
            for a in 0..9 {
                for b in 0..9 {
                    if a != b {
                        let p = f64::from(v.adjacency.row(a)[b]);
                        let truth = if t.rests_on(a, b) { 1.0 } else { 0.0 };
                        let d = (p - truth).abs();
                        assert!(d <= 0.2 + 1e-6, "blurred too far: {d}");
                        dist.push(d);
                    }
                }
            }
        }
        let mean = dist.iter().sum::<f64>() / dist.len() as f64;
        assert!((mean - 0.1).abs() < 0.01, "mean blur {mean}");

        let mut o = oracle(OracleConfig {
            flip: 0.25,
            ..OracleConfig::default()
        });
        let mut flipped = 0usize;
        let mut total = 0usize;
        for _ in 0..100 {
            let v = o.estimate(&t, &h).unwrap();
            for a in 0..9 {
                for b in 0..9 {
                    if a != b {
                        let truth = if t.rests_on(a, b) { 1.0 } else { 0.0 };
                        flipped += usize::from(v.adjacency.row(a)[b] != truth);
                        total += 1;
                    }
                }
            }
        }
        let rate = flipped as f64 / total as f64;
        assert!((rate - 0.25).abs() < 0.02, "flip rate {rate}");
    }

    #[test]
    fn bad_noise_levels_are_refused() {
        for cfg in [
            OracleConfig {
                miss: 1.5,
                ..OracleConfig::default()
            },
            OracleConfig {
                flip: -0.1,
                ..OracleConfig::default()
            },
            OracleConfig {
                blur: 0.7,
                ..OracleConfig::default()
            },
            OracleConfig {
                jitter_px: f64::NAN,
                ..OracleConfig::default()
            },
        ] {
            let err = Oracle::new(cfg).unwrap_err();
            assert!(matches!(err, PerceptionError::Config(_)), "{err}");
        }
    }
}
