//! The height map both grasp detectors search: the highest surface seen in each
//! cell of a horizontal grid, from the frame's depth, and the masked windows
//! that keep one object's work off the rest of the map.

use std::collections::VecDeque;

use glam::{DVec2, DVec3};

use crate::frame::FrameView;

/// Largest height map side (cells); a frame seeing more is cropped around its centre.
const MAX_CELLS: usize = 400;

/// The highest surface seen in each cell of a horizontal grid (base frame).
#[derive(Debug, Clone)]
pub struct HeightMap {
    origin: DVec2,
    pub(super) cell: f64,
    pub(super) nx: usize,
    ny: usize,
    z: Vec<f32>,
}

impl HeightMap {
    /// Bins every depth reading of `frame` into cells of `cell` metres; `None`
    /// if the frame has no depth.
    pub fn from_frame(frame: &FrameView<'_>, cell: f64) -> Option<Self> {
        let pts: Vec<DVec3> = (0..frame.height())
            .flat_map(|v| (0..frame.width()).map(move |u| (u, v)))
            .filter_map(|(u, v)| frame.point(u, v))
            .collect();
        if pts.is_empty() || !cell.is_finite() || cell <= 0.0 {
            return None;
        }
        let (mut lo, mut hi) = (DVec2::splat(f64::MAX), DVec2::splat(f64::MIN));
        for p in &pts {
            lo = lo.min(p.truncate());
            hi = hi.max(p.truncate());
        }
        let span = MAX_CELLS as f64 * cell;
        let mid = 0.5 * (lo + hi);
        let lo = lo.max(mid - DVec2::splat(0.5 * span));
        let hi = hi.min(mid + DVec2::splat(0.5 * span));
        let nx = (((hi.x - lo.x) / cell) as usize + 1).min(MAX_CELLS);
        let ny = (((hi.y - lo.y) / cell) as usize + 1).min(MAX_CELLS);
        let mut map = Self {
            origin: lo,
            cell,
            nx,
            ny,
            z: vec![f32::NEG_INFINITY; nx * ny],
        };
        for p in &pts {
            if let Some(i) = map.index(p.truncate()) {
                map.z[i] = map.z[i].max(p.z as f32);
            }
        }
        Some(map)
    }

    /// A map of `nx` × `ny` cells from `origin` whose heights `height(x, y)`
    /// gives at each cell centre (`-inf`: nothing seen there), for tests.
    #[cfg(test)]
    pub(crate) fn from_fn(
        origin: DVec2,
        cell: f64,
        (nx, ny): (usize, usize),
        height: impl Fn(DVec2) -> f64,
    ) -> Self {
        let mut map = Self {
            origin,
            cell,
            nx,
            ny,
            z: vec![f32::NEG_INFINITY; nx * ny],
        };
        for i in 0..nx * ny {
            map.z[i] = height(map.centre(i)) as f32;
        }
        map
    }

    pub(crate) fn index(&self, p: DVec2) -> Option<usize> {
        let c = (p - self.origin) / self.cell;
        if c.x < 0.0 || c.y < 0.0 {
            return None;
        }
        let (i, j) = (c.x as usize, c.y as usize);
        (i < self.nx && j < self.ny).then_some(j * self.nx + i)
    }

    pub(super) fn centre(&self, i: usize) -> DVec2 {
        self.origin + (DVec2::new((i % self.nx) as f64, (i / self.nx) as f64) + 0.5) * self.cell
    }

    /// Highest reading (m) at `p`, `None` where nothing was seen.
    pub fn height(&self, p: DVec2) -> Option<f64> {
        let z = self.z[self.index(p)?];
        z.is_finite().then_some(f64::from(z))
    }

    /// Highest reading inside the rectangle centred at `c` with half sizes
    /// `half_a` along `a` and `half_b` across it, and the fraction of its
    /// cells that saw anything.
    pub(crate) fn max_in(&self, c: DVec2, a: DVec2, half_a: f64, half_b: f64) -> (f64, f64) {
        let b = a.perp();
        // Samples one cell apart in the rectangle's own axes.
        let (na, nb) = ((half_a / self.cell) as i64, (half_b / self.cell) as i64);
        let (mut top, mut known, mut all) = (f64::MIN, 0usize, 0usize);
        for j in -nb..=nb {
            for i in -na..=na {
                let p = c + a * (i as f64 * self.cell) + b * (j as f64 * self.cell);
                all += 1;
                if let Some(z) = self.height(p) {
                    known += 1;
                    top = top.max(z);
                }
            }
        }
        (top, known as f64 / all.max(1) as f64)
    }

    /// Whether every reading in the rectangle centred at `c` (half sizes
    /// `half.0` along `a`, `half.1` across) is at most `limit`; stops at the
    /// first one above.
    pub(super) fn all_below(&self, c: DVec2, a: DVec2, half: (f64, f64), limit: f64) -> bool {
        let b = a.perp();
        let (na, nb) = ((half.0 / self.cell) as i64, (half.1 / self.cell) as i64);
        (-nb..=nb).all(|j| {
            (-na..=na).all(|i| {
                let p = c + a * (i as f64 * self.cell) + b * (j as f64 * self.cell);
                self.height(p).is_none_or(|z| z <= limit)
            })
        })
    }

    /// Cells connected to `seeds` (4-neighbours) with heights in `z`, among
    /// the window's allowed ones, no farther than `reach` from the first seed.
    pub(super) fn region(
        &self,
        seeds: &[usize],
        win: &Window,
        z: core::ops::Range<f64>,
        reach: f64,
    ) -> Vec<usize> {
        let Some(&first) = seeds.first() else {
            return Vec::new();
        };
        let origin = self.centre(first);
        let mut seen = vec![false; win.allowed.len()];
        let mut queue: VecDeque<usize> = VecDeque::new();
        let mut out = Vec::new();
        let mut visit = |i: usize, queue: &mut VecDeque<usize>| {
            if let Some(l) = win.local(i, self.nx)
                && !seen[l]
                && win.allowed[l]
                && z.contains(&f64::from(self.z[i]))
                && self.centre(i).distance(origin) <= reach
            {
                seen[l] = true;
                queue.push_back(i);
            }
        };
        for &s in seeds {
            visit(s, &mut queue);
        }
        while let Some(i) = queue.pop_front() {
            out.push(i);
            let (x, y) = (i % self.nx, i / self.nx);
            if x > 0 {
                visit(i - 1, &mut queue);
            }
            if x + 1 < self.nx {
                visit(i + 1, &mut queue);
            }
            if y > 0 {
                visit(i - self.nx, &mut queue);
            }
            if y + 1 < self.ny {
                visit(i + self.nx, &mut queue);
            }
        }
        out
    }
}

/// The cells of the map seen through one box: a rectangle of the grid with
/// a mask, so per-object work does not touch the whole map.
pub(super) struct Window {
    i0: usize,
    j0: usize,
    w: usize,
    h: usize,
    allowed: Vec<bool>,
}

impl Window {
    /// The window around `cells` (global indices), each allowed.
    pub(super) fn around(cells: &[usize], nx: usize) -> Self {
        let (mut i0, mut j0, mut i1, mut j1) = (usize::MAX, usize::MAX, 0, 0);
        for &c in cells {
            let (i, j) = (c % nx, c / nx);
            (i0, j0, i1, j1) = (i0.min(i), j0.min(j), i1.max(i), j1.max(j));
        }
        if cells.is_empty() {
            (i0, j0) = (0, 0);
        }
        let (w, h) = (i1 + 1 - i0.min(i1 + 1), j1 + 1 - j0.min(j1 + 1));
        let mut win = Self {
            i0,
            j0,
            w,
            h,
            allowed: vec![false; w * h],
        };
        for &c in cells {
            if let Some(l) = win.local(c, nx) {
                win.allowed[l] = true;
            }
        }
        win
    }

    fn local(&self, global: usize, nx: usize) -> Option<usize> {
        let (i, j) = (global % nx, global / nx);
        let (li, lj) = (i.checked_sub(self.i0)?, j.checked_sub(self.j0)?);
        (li < self.w && lj < self.h).then_some(lj * self.w + li)
    }
}
