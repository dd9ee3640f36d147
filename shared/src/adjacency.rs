//! The paper's adjacency-matrix algebra, allocation-free.
//!
//! `A[i][j] = P(object i rests directly on object j | I)` (eq. 2). The diagonal
//! carries no meaning (an object does not rest on itself) and every operation
//! here ignores it, so raw network outputs with a non-zero diagonal are fine.
//!
//! Two layers:
//! - [`MatrixRef`] and the free functions work on any `n × n` row-major slice
//!   (with a stride), up to [`MAX_RAW`] — e.g. Adj-Net's raw `q × q` output.
//!   The caller owns every buffer; nothing allocates.
//! - [`Adjacency`] and [`Posterior`] are bounded owned types (`n ≤ MAX_OBJECTS`)
//!   for messages and the planner.
//!
//! Probabilities are validated once, when a [`MatrixRef`] or [`Adjacency`] is
//! made: NaN, Inf and values outside [0, 1] are rejected with a clear error.

use crate::MAX_OBJECTS;
use crate::error::{Error, Result};

/// The largest raw matrix the slice functions accept (Adj-Net uses q = 300).
pub const MAX_RAW: usize = 1024;

/// Probabilities are held within `[PROB_EPS, 1 − PROB_EPS]` when they become
/// log-odds, so a view that says exactly 0 or 1 stays finite and can still be
/// outvoted by later views (log-odds bound ±13.8 per view).
pub const PROB_EPS: f32 = 1e-6;

/// Factors multiplied in `f64` before one logarithm in eq. (3). Each factor
/// `1 − A` of an `f32` probability is 0 or at least 2⁻²⁴, so a product of 32
/// is at least 2⁻⁷⁶⁸: far above `f64`'s smallest normal (2⁻¹⁰²²). The result
/// is the exact sum of logs of eq. (3), with 32× fewer logarithms.
const LOG_CHUNK: usize = 32;

/// A validated view of an `n × n` probability matrix, row-major with `stride`.
#[derive(Debug, Clone, Copy)]
pub struct MatrixRef<'a> {
    data: &'a [f32],
    n: usize,
    stride: usize,
}

impl<'a> MatrixRef<'a> {
    /// A contiguous `n × n` matrix.
    pub fn new(data: &'a [f32], n: usize) -> Result<Self> {
        Self::with_stride(data, n, n)
    }

    /// An `n × n` matrix whose rows start `stride` elements apart.
    pub fn with_stride(data: &'a [f32], n: usize, stride: usize) -> Result<Self> {
        if n > MAX_RAW {
            return Err(Error::Capacity {
                what: "adjacency matrix side",
                capacity: MAX_RAW,
                got: n,
            });
        }
        if stride < n {
            return Err(Error::Dimension {
                what: "adjacency row stride (at least n)",
                expected: n,
                got: stride,
            });
        }
        let needed = if n == 0 { 0 } else { (n - 1) * stride + n };
        if data.len() < needed {
            return Err(Error::Dimension {
                what: "adjacency buffer length",
                expected: needed,
                got: data.len(),
            });
        }
        let m = Self { data, n, stride };
        for i in 0..n {
            let row = m.row(i);
            // Branch-free scan (vectorises); the slow path names the bad value.
            let bad = row
                .iter()
                .fold(false, |bad, &p| bad | !(0.0..=1.0).contains(&p));
            if bad {
                row.iter().try_for_each(|&p| check_probability(p))?;
            }
        }
        Ok(m)
    }

    /// Side length.
    pub fn len(&self) -> usize {
        self.n
    }

    /// True for a 0 × 0 matrix.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Row `i` (its `n` valid entries).
    pub fn row(&self, i: usize) -> &'a [f32] {
        &self.data[i * self.stride..i * self.stride + self.n]
    }

    /// `A[i][j]`.
    pub fn get(&self, i: usize, j: usize) -> f32 {
        self.data[i * self.stride + j]
    }
}

fn check_probability(p: f32) -> Result<()> {
    if !p.is_finite() {
        return Err(Error::NonFinite {
            what: "adjacency entry",
            value: f64::from(p),
        });
    }
    if !(0.0..=1.0).contains(&p) {
        return Err(Error::NotAProbability {
            what: "adjacency entry",
            value: f64::from(p),
        });
    }
    Ok(())
}

fn check_out(what: &'static str, got: usize, expected: usize) -> Result<()> {
    if got < expected {
        Err(Error::Dimension {
            what,
            expected,
            got,
        })
    } else {
        Ok(())
    }
}

/// Eq. (3): `log P(¬ε|I) = log(1 − Aᵀ) · 1`, i.e. for each object `i`,
/// `out[i] = Σ_{j≠i} log(1 − A[j][i])`: the log-probability that nothing rests on `i`.
/// `A = 1` gives `−∞` (certainly unsafe), never NaN. `out` needs `n` elements.
pub fn safe_grasp_log_probs(a: MatrixRef<'_>, out: &mut [f32]) -> Result<()> {
    let n = a.len();
    check_out("safe-grasp output length", out.len(), n)?;
    // Columns in blocks of COL_BLOCK, rows streamed: cache-friendly, and the
    // small accumulators stay in registers and vectorise.
    const COL_BLOCK: usize = 64;
    for c0 in (0..n).step_by(COL_BLOCK) {
        let width = COL_BLOCK.min(n - c0);
        let mut prod = [1.0f64; COL_BLOCK];
        let mut logs = [0.0f64; COL_BLOCK];
        for j in 0..n {
            let row = &a.row(j)[c0..c0 + width];
            for (k, &p) in row.iter().enumerate() {
                prod[k] *= f64::from(1.0 - p);
            }
            // Undo the diagonal factor: an object does not rest on itself.
            if (c0..c0 + width).contains(&j) {
                let d = f64::from(1.0 - row[j - c0]);
                prod[j - c0] = if d > 0.0 {
                    prod[j - c0] / d
                } else {
                    diag_free(a, j, j)
                };
            }
            if (j + 1) % LOG_CHUNK == 0 || j + 1 == n {
                for k in 0..width {
                    logs[k] += prod[k].ln();
                    prod[k] = 1.0;
                }
            }
        }
        for k in 0..width {
            out[c0 + k] = logs[k] as f32;
        }
    }
    Ok(())
}

/// The chunk product of column `i` without its diagonal factor, recomputed when
/// that factor was exactly 0 (a diagonal of 1) and cannot be divided out.
#[cold]
fn diag_free(a: MatrixRef<'_>, i: usize, j_end: usize) -> f64 {
    let chunk_start = j_end - j_end % LOG_CHUNK;
    (chunk_start..=j_end)
        .filter(|&j| j != i)
        .map(|j| f64::from(1.0 - a.get(j, i)))
        .product()
}

/// `P(¬ε_i|I)` for every object (the exponential of eq. 3). `out` needs `n` elements.
pub fn safe_grasp_probs(a: MatrixRef<'_>, out: &mut [f32]) -> Result<()> {
    safe_grasp_log_probs(a, out)?;
    for v in &mut out[..a.len()] {
        *v = v.exp();
    }
    Ok(())
}

/// Binary entropy (nats) of a probability given by its logarithm `log_p ≤ 0`.
pub fn binary_entropy_from_log(log_p: f32) -> f32 {
    let log_p = f64::from(log_p.min(0.0));
    let p = log_p.exp();
    // log(1 − p) = log(−expm1(log p)) keeps precision for p near 1.
    let log_q = (-log_p.exp_m1()).ln();
    let h =
        -(if p > 0.0 { p * log_p } else { 0.0 }) - (if p < 1.0 { (1.0 - p) * log_q } else { 0.0 });
    h.max(0.0) as f32
}

/// Eq. (7): `H_max = max_i H(P(¬ε_i|I))` and the object that attains it, from
/// the log-probabilities of eq. (3). `None` for no objects. Entropy is in nats,
/// so `H_max ≤ ln 2 ≈ 0.693`; the paper's threshold is 0.45.
pub fn max_entropy_from_log(log_probs: &[f32]) -> Option<(usize, f32)> {
    let mut best: Option<(usize, f32)> = None;
    for (i, &lp) in log_probs.iter().enumerate() {
        let h = binary_entropy_from_log(lp);
        if best.is_none_or(|(_, b)| h > b) {
            best = Some((i, h));
        }
    }
    best
}

/// Eq. (3) and eq. (7) together: fills `log_out` and returns `(arg max, H_max)`.
pub fn max_entropy(a: MatrixRef<'_>, log_out: &mut [f32]) -> Result<Option<(usize, f32)>> {
    safe_grasp_log_probs(a, log_out)?;
    Ok(max_entropy_from_log(&log_out[..a.len()]))
}

/// The log-odds of [`PROB_EPS`]: ln((1 − ε)/ε) ≈ 13.8155.
pub const LOGIT_MAX: f32 = 13.815_51;

/// Log-odds of a probability, clamped to `±LOGIT_MAX` (symmetric, so a certain
/// 1 and a certain 0 cancel exactly).
#[inline]
pub fn logit(p: f32) -> f32 {
    // Clamping the odds first keeps ln's argument positive and finite.
    let odds = (p / (1.0 - p)).clamp(ODDS_MIN, ODDS_MAX);
    ln_positive(odds).clamp(-LOGIT_MAX, LOGIT_MAX)
}

const ODDS_MIN: f32 = 1.0e-6 / (1.0 - 1.0e-6);
const ODDS_MAX: f32 = (1.0 - 1.0e-6) / 1.0e-6;

/// Natural logarithm of a positive, finite, normal `f32`, branch-free so that
/// loops over whole matrices vectorise (libm's `logf` does not). Relative error
/// below 1e-7: `x = m·2ᵉ` with `m ∈ [√½, √2)`, then the atanh series of
/// `ln m = 2 atanh((m − 1)/(m + 1))` to the 9th power (|t| ≤ 0.172).
#[inline]
fn ln_positive(x: f32) -> f32 {
    let bits = x.to_bits();
    // Exponent relative to [√½, √2): offset the mantissa by √½'s bits.
    let offset = bits.wrapping_sub(0x3f35_04f3);
    let e = (offset as i32) >> 23;
    let m = f32::from_bits(bits.wrapping_sub((e as u32) << 23));
    let t = (m - 1.0) / (m + 1.0);
    let t2 = t * t;
    let series =
        t * (2.0 + t2 * (2.0 / 3.0 + t2 * (2.0 / 5.0 + t2 * (2.0 / 7.0 + t2 * (2.0 / 9.0)))));
    e as f32 * core::f32::consts::LN_2 + series
}

/// The logistic function, the inverse of [`logit`].
pub fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

/// Checks that `assoc` maps each current object to a distinct previous object `< n_prev`.
fn check_association(assoc: &[Option<u16>], n_prev: usize) -> Result<()> {
    let mut seen = [0u64; MAX_RAW / 64];
    for &p in assoc.iter().flatten() {
        let p = usize::from(p);
        if p >= n_prev {
            return Err(Error::Association(
                "a current object maps to a previous index beyond the previous matrix",
            ));
        }
        let (word, bit) = (p / 64, 1u64 << (p % 64));
        if seen[word] & bit != 0 {
            return Err(Error::Association(
                "two current objects map to the same previous object; associations must be one-to-one",
            ));
        }
        seen[word] |= bit;
    }
    Ok(())
}

/// Eq. (4) in log-odds, one view at a time: the posterior after `view` given
/// the posterior log-odds `prev` (`n_prev × n_prev`, row stride `prev_stride`).
///
/// `assoc[i] = Some(k)` says current object `i` is previous object `k`. The
/// posterior takes the latest view's size and order; an entry `(i, j)` is
/// updated only when both `i` and `j` are associated, otherwise it starts
/// fresh from the view (the paper's rule). With a uniform prior, eq. (4) is
/// `logit A_post = Σ_views logit A(I)`, so fusion order does not matter.
/// `out` (row stride `out_stride`) receives log-odds; it must not alias `prev`.
pub fn fuse_logits(
    prev: &[f32],
    n_prev: usize,
    prev_stride: usize,
    view: MatrixRef<'_>,
    assoc: &[Option<u16>],
    out: &mut [f32],
    out_stride: usize,
) -> Result<()> {
    let n = view.len();
    check_out(
        "association length (one entry per current object)",
        assoc.len(),
        n,
    )?;
    if assoc.len() > n {
        return Err(Error::Dimension {
            what: "association length (one entry per current object)",
            expected: n,
            got: assoc.len(),
        });
    }
    check_association(assoc, n_prev)?;
    if n_prev > 0 {
        check_out(
            "previous posterior length",
            prev.len(),
            (n_prev - 1) * prev_stride + n_prev,
        )?;
    }
    if n > 0 {
        if out_stride < n {
            return Err(Error::Dimension {
                what: "posterior row stride (at least n)",
                expected: n,
                got: out_stride,
            });
        }
        check_out(
            "posterior output length",
            out.len(),
            (n - 1) * out_stride + n,
        )?;
    }
    for i in 0..n {
        let row = view.row(i);
        let out_row = &mut out[i * out_stride..i * out_stride + n];
        // A plain map first, so the logarithms vectorise.
        for (o, &p) in out_row.iter_mut().zip(row) {
            *o = logit(p);
        }
        if let Some(pi) = assoc[i] {
            let prev_row = &prev[usize::from(pi) * prev_stride..];
            for (o, a) in out_row.iter_mut().zip(assoc) {
                if let Some(pj) = a {
                    *o += prev_row[usize::from(*pj)];
                }
            }
        }
        out_row[i] = f32::NEG_INFINITY;
    }
    Ok(())
}

/// How a pair of objects relates, by the paper's rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Relation {
    /// `i` rests on `j`: `A_ij > 0.5` and `A_ij > A_ji`.
    IOnJ,
    /// `j` rests on `i`.
    JOnI,
    /// Neither: both `A_ij < 0.5` and `A_ji < 0.5`.
    None,
    /// Neither rule applies (e.g. both exactly 0.5, or both above 0.5 and equal).
    Ambiguous,
}

/// The paper's relation rule for one pair.
pub fn relation(a_ij: f32, a_ji: f32) -> Relation {
    if a_ij > 0.5 && a_ij > a_ji {
        Relation::IOnJ
    } else if a_ji > 0.5 && a_ji > a_ij {
        Relation::JOnI
    } else if a_ij < 0.5 && a_ji < 0.5 {
        Relation::None
    } else {
        Relation::Ambiguous
    }
}

/// A bounded adjacency matrix (`n ≤ MAX_OBJECTS`) whose entries are validated
/// probabilities, with a zero diagonal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Adjacency {
    n: usize,
    a: [[f32; MAX_OBJECTS]; MAX_OBJECTS],
}

impl Default for Adjacency {
    fn default() -> Self {
        Self {
            n: 0,
            a: [[0.0; MAX_OBJECTS]; MAX_OBJECTS],
        }
    }
}

impl Adjacency {
    /// Builds from `f(i, j)` for `i ≠ j`; the diagonal is 0.
    pub fn from_fn(n: usize, mut f: impl FnMut(usize, usize) -> f32) -> Result<Self> {
        if n > MAX_OBJECTS {
            return Err(Error::Capacity {
                what: "objects in an adjacency matrix",
                capacity: MAX_OBJECTS,
                got: n,
            });
        }
        let mut m = Self {
            n,
            ..Self::default()
        };
        for i in 0..n {
            for j in 0..n {
                if i != j {
                    let p = f(i, j);
                    check_probability(p)?;
                    m.a[i][j] = p;
                }
            }
        }
        Ok(m)
    }

    /// From the top-left `n × n` of fixed-size rows (the message layout).
    pub fn from_rows(n: usize, rows: &[[f32; MAX_OBJECTS]; MAX_OBJECTS]) -> Result<Self> {
        Self::from_fn(n, |i, j| rows[i][j])
    }

    /// From a validated slice matrix (`n ≤ MAX_OBJECTS`).
    pub fn from_matrix(m: MatrixRef<'_>) -> Result<Self> {
        Self::from_fn(m.len(), |i, j| m.get(i, j))
    }

    /// From a row-major `n × n` slice.
    pub fn from_slice(n: usize, data: &[f32]) -> Result<Self> {
        Self::from_matrix(MatrixRef::new(data, n)?)
    }

    /// Number of objects.
    pub fn len(&self) -> usize {
        self.n
    }

    /// True with no objects.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// `P(i rests directly on j)`.
    pub fn get(&self, i: usize, j: usize) -> f32 {
        self.a[i][j]
    }

    /// Row `i`, `n` entries.
    pub fn row(&self, i: usize) -> &[f32] {
        &self.a[i][..self.n]
    }

    /// The slice view (row stride `MAX_OBJECTS`).
    pub fn as_matrix(&self) -> MatrixRef<'_> {
        MatrixRef {
            data: self.a.as_flattened(),
            n: self.n,
            stride: MAX_OBJECTS,
        }
    }

    /// Eq. (3) as log-probabilities; the first `len()` entries are valid.
    pub fn safe_grasp_log_probs(&self) -> [f32; MAX_OBJECTS] {
        let mut out = [0.0; MAX_OBJECTS];
        // Dimensions are right by construction.
        let _ = safe_grasp_log_probs(self.as_matrix(), &mut out);
        out
    }

    /// `P(¬ε_i|I)`, the probability that nothing rests on object `i`.
    pub fn safe_grasp_probs(&self) -> [f32; MAX_OBJECTS] {
        let mut out = self.safe_grasp_log_probs();
        out.iter_mut().for_each(|v| *v = v.exp());
        out
    }

    /// Eq. (7): `(object, H_max)`, `None` without objects.
    pub fn max_entropy(&self) -> Option<(usize, f32)> {
        max_entropy_from_log(&self.safe_grasp_log_probs()[..self.n])
    }

    /// The paper's relation between objects `i` and `j`.
    pub fn relation(&self, i: usize, j: usize) -> Relation {
        relation(self.a[i][j], self.a[j][i])
    }

    /// Matrix product `self · other` (same size), diagonal kept as computed.
    fn mul(&self, other: &Self) -> Self {
        Self {
            n: self.n,
            a: matmul(self.n, &self.a, &other.a),
        }
    }

    /// The `k`-th moment `Aᵏ` (`k ≥ 1`): entry `(i, j)` is the (expected number of)
    /// chains of exactly `k` direct supports from `i` down to `j`. `k = 0` gives `A`.
    /// The result is a plain matrix, not clamped to [0, 1].
    pub fn power(&self, k: u32) -> [[f32; MAX_OBJECTS]; MAX_OBJECTS] {
        let mut acc = *self;
        for _ in 1..k.max(1) {
            acc = acc.mul(self);
        }
        acc.a
    }

    /// For each object `j`, how many objects it supports directly or indirectly:
    /// `Σ_i min(1, Σ_{k=1}^{K} (Aᵏ)_ij)`, K the first power of two ≥ n − 1.
    /// An acyclic hierarchy has no chain longer than n − 1, so its higher powers
    /// vanish: exact for a certain (0/1) hierarchy, an expected count capped per
    /// object for a probabilistic one.
    pub fn support_counts(&self) -> [f32; MAX_OBJECTS] {
        let n = self.n;
        // Doubling: with S = A + … + Aᵐ and P = Aᵐ, S + P·S sums up to A²ᵐ.
        // Stops early when P vanishes (a certain hierarchy is nilpotent) or
        // when every pair is already saturated at 1.
        let mut sum = self.a;
        let mut power = self.a;
        let mut covered = 1;
        let saturated = |sum: &[[f32; MAX_OBJECTS]; MAX_OBJECTS]| {
            (0..n).all(|i| (0..n).all(|j| i == j || sum[i][j] >= 1.0))
        };
        while covered + 1 < n
            && !power.iter().all(|row| row.iter().all(|&v| v == 0.0))
            && !saturated(&sum)
        {
            let next = matmul(n, &power, &sum);
            for i in 0..n {
                for j in 0..MAX_OBJECTS {
                    sum[i][j] += next[i][j];
                }
            }
            covered *= 2;
            // The next power only if another round will use it.
            if covered + 1 >= n || saturated(&sum) {
                break;
            }
            power = matmul(n, &power, &power);
        }
        let mut counts = [0.0; MAX_OBJECTS];
        for (j, c) in counts.iter_mut().enumerate().take(n) {
            *c = (0..n).filter(|&i| i != j).map(|i| sum[i][j].min(1.0)).sum();
        }
        counts
    }
}

/// `a · b` of the top-left `n × n` blocks (entries beyond `n` must be 0). The
/// inner loop always runs the full fixed width so it vectorises.
fn matmul(
    n: usize,
    a: &[[f32; MAX_OBJECTS]; MAX_OBJECTS],
    b: &[[f32; MAX_OBJECTS]; MAX_OBJECTS],
) -> [[f32; MAX_OBJECTS]; MAX_OBJECTS] {
    let mut out = [[0.0f32; MAX_OBJECTS]; MAX_OBJECTS];
    for i in 0..n {
        for k in 0..n {
            let aik = a[i][k];
            let (row, b_row) = (&mut out[i], &b[k]);
            for j in 0..MAX_OBJECTS {
                row[j] += aik * b_row[j];
            }
        }
    }
    out
}

/// A multi-view posterior adjacency matrix (eq. 4), kept in log-odds so that
/// fusing views one by one equals fusing them all at once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Posterior {
    n: usize,
    logits: [[f32; MAX_OBJECTS]; MAX_OBJECTS],
}

/// Object association between two views: `map[i] = Some(k)` when current object
/// `i` is previous object `k`; validated one-to-one on construction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Association {
    n: usize,
    map: [Option<u16>; MAX_OBJECTS],
}

impl Association {
    /// Validates `map` (one entry per current object) against `n_prev` previous objects.
    pub fn new(map: &[Option<usize>], n_prev: usize) -> Result<Self> {
        if map.len() > MAX_OBJECTS {
            return Err(Error::Capacity {
                what: "objects in an association",
                capacity: MAX_OBJECTS,
                got: map.len(),
            });
        }
        let mut out = Self {
            n: map.len(),
            map: [None; MAX_OBJECTS],
        };
        for (slot, &m) in out.map.iter_mut().zip(map) {
            *slot = m.map(|k| u16::try_from(k).unwrap_or(u16::MAX));
        }
        check_association(&out.map[..out.n], n_prev)?;
        Ok(out)
    }

    /// The previous index of current object `i`.
    pub fn get(&self, i: usize) -> Option<usize> {
        self.map.get(i).copied().flatten().map(usize::from)
    }

    /// Number of current objects.
    pub fn len(&self) -> usize {
        self.n
    }

    /// True with no current objects.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }
}

impl Posterior {
    /// The posterior after one view.
    pub fn from_view(view: &Adjacency) -> Self {
        let mut logits = [[f32::NEG_INFINITY; MAX_OBJECTS]; MAX_OBJECTS];
        for (i, row) in logits.iter_mut().enumerate().take(view.len()) {
            for (j, l) in row.iter_mut().enumerate().take(view.len()) {
                if i != j {
                    *l = logit(view.get(i, j));
                }
            }
        }
        Self {
            n: view.len(),
            logits,
        }
    }

    /// Fuses the next view (eq. 4). The posterior takes the view's size and order.
    pub fn fuse(&mut self, view: &Adjacency, assoc: &Association) -> Result<()> {
        if assoc.len() != view.len() {
            return Err(Error::Dimension {
                what: "association entries (one per object of the new view)",
                expected: view.len(),
                got: assoc.len(),
            });
        }
        let prev = self.logits;
        fuse_logits(
            prev.as_flattened(),
            self.n,
            MAX_OBJECTS,
            view.as_matrix(),
            &assoc.map[..assoc.n],
            self.logits.as_flattened_mut(),
            MAX_OBJECTS,
        )?;
        self.n = view.len();
        Ok(())
    }

    /// Number of objects (that of the latest view).
    pub fn len(&self) -> usize {
        self.n
    }

    /// True with no objects.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Posterior log-odds of `i` resting on `j`.
    pub fn logit(&self, i: usize, j: usize) -> f32 {
        self.logits[i][j]
    }

    /// The posterior as probabilities.
    pub fn adjacency(&self) -> Adjacency {
        let mut a = Adjacency {
            n: self.n,
            ..Adjacency::default()
        };
        for i in 0..self.n {
            for j in 0..self.n {
                if i != j {
                    a.a[i][j] = sigmoid(self.logits[i][j]);
                }
            }
        }
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Brute force: enumerate every edge configuration, weight it by its
    /// probability, and add up those where nothing rests on `i`.
    fn brute_force_safe(a: &Adjacency) -> Vec<f64> {
        let n = a.len();
        let edges: Vec<(usize, usize)> = (0..n)
            .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .collect();
        let mut safe = vec![0.0; n];
        for mask in 0u32..(1 << edges.len()) {
            let mut p = 1.0f64;
            let mut supports = vec![false; n];
            for (e, &(i, j)) in edges.iter().enumerate() {
                let aij = f64::from(a.get(i, j));
                if mask & (1 << e) != 0 {
                    p *= aij;
                    supports[j] = true;
                } else {
                    p *= 1.0 - aij;
                }
            }
            for (k, s) in supports.iter().enumerate() {
                if !s {
                    safe[k] += p;
                }
            }
        }
        safe
    }

    #[test]
    fn eq3_matches_brute_force_enumeration() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let edge_values = [0.0, 1.0, 0.5, 0.999, 0.001];
        for n in 1..=4 {
            for trial in 0..30 {
                let a = Adjacency::from_fn(n, |_, _| {
                    if trial % 3 == 0 {
                        edge_values[rng.random_range(0..edge_values.len())]
                    } else {
                        rng.random::<f32>()
                    }
                })
                .unwrap();
                let brute = brute_force_safe(&a);
                let fast = a.safe_grasp_probs();
                for i in 0..n {
                    assert!(
                        (f64::from(fast[i]) - brute[i]).abs() < 1e-6,
                        "n={n} i={i}: {} vs {}",
                        fast[i],
                        brute[i]
                    );
                }
            }
        }
    }

    #[test]
    fn eq3_is_robust_to_certain_edges() {
        // 0 on 1 with certainty; 2 alone.
        let a = Adjacency::from_fn(3, |i, j| if (i, j) == (0, 1) { 1.0 } else { 0.0 }).unwrap();
        let log_p = a.safe_grasp_log_probs();
        assert_eq!(log_p[0], 0.0);
        assert_eq!(log_p[1], f32::NEG_INFINITY);
        assert_eq!(log_p[2], 0.0);
        let p = a.safe_grasp_probs();
        assert_eq!(&p[..3], &[1.0, 0.0, 1.0]);
        // A certain hierarchy has zero entropy: grasp without another view.
        assert_eq!(a.max_entropy().unwrap().1, 0.0);
    }

    #[test]
    fn eq3_slice_path_handles_large_raw_matrices_without_underflow() {
        // 300 queries, each column full of near-certain 0.9 edges: the exact
        // answer is 299·log(0.1), far below f32's smallest exp.
        let n = 300;
        let data = vec![0.9f32; n * n];
        let m = MatrixRef::new(&data, n).unwrap();
        let mut out = vec![0.0; n];
        safe_grasp_log_probs(m, &mut out).unwrap();
        let expected = 299.0 * (1.0f64 - f64::from(0.9f32)).ln();
        for v in out {
            assert!(
                (f64::from(v) - expected).abs() < 1e-3 * expected.abs(),
                "{v}"
            );
        }
    }

    #[test]
    fn max_entropy_is_eq7() {
        // One uncertain support: P(¬ε_1) = 0.5 → H = ln 2.
        let a = Adjacency::from_fn(2, |i, j| if (i, j) == (0, 1) { 0.5 } else { 0.0 }).unwrap();
        let (i, h) = a.max_entropy().unwrap();
        assert_eq!(i, 1);
        assert!((h - std::f32::consts::LN_2).abs() < 1e-6);
        // P = 0.1 → H = −0.1 ln 0.1 − 0.9 ln 0.9 = 0.3251.
        let a = Adjacency::from_fn(2, |i, j| if (i, j) == (0, 1) { 0.9 } else { 0.0 }).unwrap();
        let (_, h) = a.max_entropy().unwrap();
        assert!((h - 0.325_083).abs() < 1e-5, "{h}");
        assert!(Adjacency::default().max_entropy().is_none());
    }

    fn random_adjacency(rng: &mut ChaCha8Rng, n: usize) -> Adjacency {
        Adjacency::from_fn(n, |_, _| rng.random_range(0.01f32..0.99)).unwrap()
    }

    #[test]
    fn eq4_matches_the_direct_product_formula() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let n = 6;
        let views: Vec<Adjacency> = (0..4).map(|_| random_adjacency(&mut rng, n)).collect();
        let same = Association::new(&(0..n).map(Some).collect::<Vec<_>>(), n).unwrap();
        let mut post = Posterior::from_view(&views[0]);
        for v in &views[1..] {
            post.fuse(v, &same).unwrap();
        }
        let fused = post.adjacency();
        for i in 0..n {
            for j in 0..n {
                if i == j {
                    continue;
                }
                let num: f64 = views.iter().map(|v| f64::from(v.get(i, j))).product();
                let den: f64 = views.iter().map(|v| 1.0 - f64::from(v.get(i, j))).product();
                let direct = num / (num + den);
                assert!((f64::from(fused.get(i, j)) - direct).abs() < 1e-5);
            }
        }
    }

    #[test]
    fn eq4_is_associative_one_by_one_equals_all_at_once() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let n = 5;
        let views: Vec<Adjacency> = (0..5).map(|_| random_adjacency(&mut rng, n)).collect();
        let same = Association::new(&(0..n).map(Some).collect::<Vec<_>>(), n).unwrap();
        // One by one.
        let mut seq = Posterior::from_view(&views[0]);
        for v in &views[1..] {
            seq.fuse(v, &same).unwrap();
        }
        // All at once: sum the log-odds of every view.
        for i in 0..n {
            for j in 0..n {
                if i != j {
                    let all: f32 = views.iter().map(|v| logit(v.get(i, j))).sum();
                    assert!((seq.logit(i, j) - all).abs() < 1e-4);
                }
            }
        }
        // And grouping does not matter: (v0 v1)(v2 v3 v4) = v0 (v1 ... v4).
        let mut tail = Posterior::from_view(&views[2]);
        for v in &views[3..] {
            tail.fuse(v, &same).unwrap();
        }
        let mut head = Posterior::from_view(&views[0]);
        head.fuse(&views[1], &same).unwrap();
        let tail_probs = tail.adjacency();
        head.fuse(&tail_probs, &same).unwrap();
        for i in 0..n {
            for j in 0..n {
                if i != j {
                    assert!((head.adjacency().get(i, j) - seq.adjacency().get(i, j)).abs() < 1e-4);
                }
            }
        }
    }

    #[test]
    fn fusion_follows_the_latest_view_and_updates_only_associated_pairs() {
        let prev = Adjacency::from_fn(2, |i, j| if (i, j) == (0, 1) { 0.8 } else { 0.2 }).unwrap();
        // New view: 3 objects; its object 2 is old 0, its object 0 is old 1, object 1 is new.
        let cur = Adjacency::from_fn(3, |_, _| 0.6).unwrap();
        let assoc = Association::new(&[Some(1), None, Some(0)], 2).unwrap();
        let mut post = Posterior::from_view(&prev);
        post.fuse(&cur, &assoc).unwrap();
        assert_eq!(post.len(), 3);
        let a = post.adjacency();
        // (2, 0) is old (0, 1): 0.8 fused with 0.6.
        let expect = 0.8 * 0.6 / (0.8 * 0.6 + 0.2 * 0.4);
        assert!((a.get(2, 0) - expect).abs() < 1e-5);
        // (0, 2) is old (1, 0): 0.2 with 0.6.
        let expect = 0.2 * 0.6 / (0.2 * 0.6 + 0.8 * 0.4);
        assert!((a.get(0, 2) - expect).abs() < 1e-5);
        // Pairs with the new object are the view's own.
        assert!((a.get(1, 2) - 0.6).abs() < 1e-5 && (a.get(0, 1) - 0.6).abs() < 1e-5);
    }

    #[test]
    fn fusion_of_certain_views_stays_finite_and_can_be_outvoted() {
        let one = Adjacency::from_fn(2, |_, _| 1.0).unwrap();
        let zero = Adjacency::from_fn(2, |_, _| 0.0).unwrap();
        let same = Association::new(&[Some(0), Some(1)], 2).unwrap();
        let mut post = Posterior::from_view(&one);
        post.fuse(&zero, &same).unwrap();
        assert!((post.adjacency().get(0, 1) - 0.5).abs() < 1e-6);
        post.fuse(&zero, &same).unwrap();
        let p = post.adjacency().get(0, 1);
        assert!(p.is_finite() && p < 1e-5);
    }

    #[test]
    fn bad_associations_and_inputs_are_rejected() {
        assert!(matches!(
            Association::new(&[Some(0), Some(0)], 2),
            Err(Error::Association(_))
        ));
        assert!(Association::new(&[Some(2)], 2).is_err());
        let v = Adjacency::from_fn(2, |_, _| 0.5).unwrap();
        let short = Association::new(&[Some(0)], 2).unwrap();
        let mut post = Posterior::from_view(&v);
        assert!(matches!(
            post.fuse(&v, &short),
            Err(Error::Dimension { .. })
        ));

        assert!(matches!(
            Adjacency::from_fn(2, |_, _| f32::NAN),
            Err(Error::NonFinite { .. })
        ));
        assert!(matches!(
            Adjacency::from_fn(2, |_, _| 1.2),
            Err(Error::NotAProbability { .. })
        ));
        assert!(matches!(
            Adjacency::from_fn(33, |_, _| 0.0),
            Err(Error::Capacity { .. })
        ));
        assert!(MatrixRef::new(&[0.0; 3], 2).is_err());
        assert!(MatrixRef::new(&[0.0, f32::INFINITY, 0.0, 0.0], 2).is_err());
        let m = MatrixRef::new(&[0.0; 4], 2).unwrap();
        assert!(safe_grasp_log_probs(m, &mut [0.0; 1]).is_err());
    }

    #[test]
    fn moments_and_support_counts_on_a_chain() {
        // a(0) on b(1) on c(2), d(3) beside.
        let a = Adjacency::from_fn(4, |i, j| {
            if (i, j) == (0, 1) || (i, j) == (1, 2) {
                1.0
            } else {
                0.0
            }
        })
        .unwrap();
        let a2 = a.power(2);
        assert_eq!(a2[0][2], 1.0);
        assert_eq!(a2[0][1], 0.0);
        assert_eq!(a.power(3)[0][2], 0.0);
        let c = a.support_counts();
        assert_eq!(&c[..4], &[0.0, 1.0, 2.0, 0.0]);
        // A diamond counts objects, not paths: 0 on 1 and 2, both on 3.
        let d = Adjacency::from_fn(4, |i, j| {
            if [(0, 1), (0, 2), (1, 3), (2, 3)].contains(&(i, j)) {
                1.0
            } else {
                0.0
            }
        })
        .unwrap();
        assert_eq!(d.support_counts()[3], 3.0);
    }

    #[test]
    fn fast_ln_matches_std() {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        for _ in 0..100_000 {
            let x = 10f32.powf(rng.random_range(-7.0f32..7.0));
            let (fast, std) = (ln_positive(x), x.ln());
            assert!(
                (fast - std).abs() <= 2e-7 * std.abs().max(1.0),
                "{x}: {fast} vs {std}"
            );
        }
        for x in [ODDS_MIN, ODDS_MAX, 1.0, 0.5, 2.0, core::f32::consts::SQRT_2] {
            assert!((ln_positive(x) - x.ln()).abs() <= 2e-6, "{x}");
        }
    }

    #[test]
    fn eq3_ignores_the_diagonal_even_when_it_is_one() {
        let mut data = vec![0.0f32; 9];
        data[0] = 1.0; // A[0][0]
        data[3] = 0.5; // A[1][0]
        let mut out = [0.0; 3];
        safe_grasp_log_probs(MatrixRef::new(&data, 3).unwrap(), &mut out).unwrap();
        assert!((out[0] - 0.5f32.ln()).abs() < 1e-7, "{}", out[0]);
        assert_eq!(out[1], 0.0);
    }

    #[test]
    fn logit_clamp_is_symmetric_and_matches_eps() {
        assert_eq!(logit(1.0), -logit(0.0));
        assert!((logit(1.0) - ((1.0f64 - 1e-6) / 1e-6).ln() as f32).abs() < 1e-4);
        assert!((sigmoid(logit(0.3)) - 0.3).abs() < 1e-6);
    }

    #[test]
    fn support_counts_match_the_plain_power_sum_on_acyclic_matrices() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        for n in [2usize, 5, 9, 17, 32] {
            // Strictly "lower" objects support "higher" ones only: acyclic.
            let a = Adjacency::from_fn(n, |i, j| {
                if i < j {
                    rng.random_range(0.0..0.3)
                } else {
                    0.0
                }
            })
            .unwrap();
            let mut reach = vec![vec![0.0f64; n]; n];
            for k in 1..n {
                let p = a.power(k as u32);
                for i in 0..n {
                    for j in 0..n {
                        reach[i][j] += f64::from(p[i][j]);
                    }
                }
            }
            let fast = a.support_counts();
            for j in 0..n {
                let naive: f64 = (0..n)
                    .filter(|&i| i != j)
                    .map(|i| reach[i][j].min(1.0))
                    .sum();
                assert!((f64::from(fast[j]) - naive).abs() < 1e-4, "n={n} j={j}");
            }
        }
    }

    #[test]
    fn relation_rule() {
        assert_eq!(relation(0.9, 0.1), Relation::IOnJ);
        assert_eq!(relation(0.1, 0.9), Relation::JOnI);
        assert_eq!(relation(0.2, 0.3), Relation::None);
        assert_eq!(relation(0.5, 0.5), Relation::Ambiguous);
        assert_eq!(relation(0.7, 0.7), Relation::Ambiguous);
        assert_eq!(relation(0.8, 0.6), Relation::IOnJ);
    }
}
