//! Exact grid traversal (Amanatides–Woo) over a [`CostGrid`], and the free-distance query the
//! planner and the tracker ask of the grid they are given.

use std::cell::Cell;

use msgs::{CostGrid, Point2, cost};

/// The cells a segment crosses, in order, with the segment parameter at which it enters each:
/// Amanatides & Woo's traversal, clipped to the grid.
///
/// Coordinates are in cell units: cell `(i, j)` spans `[i, i + 1) × [j, j + 1)`, the grid
/// `[0, width] × [0, height]`. The walk is 4-connected (where the segment goes exactly through a
/// cell corner it visits one of the two side cells too), starts in the cell of the first point
/// inside the grid and ends exactly in the cell of the last one.
#[derive(Debug, Clone)]
pub struct CellWalk {
    ix: i64,
    iy: i64,
    end_ix: i64,
    end_iy: i64,
    t_max_x: f64,
    t_max_y: f64,
    t_delta_x: f64,
    t_delta_y: f64,
    t_enter: f64,
    t_exit: f64,
    remaining: u64,
}

impl CellWalk {
    /// The walk from `a` to `b` (cell units, `t = 0` at `a`, `t = 1` at `b`), or `None` if the
    /// segment misses the grid or is not finite.
    pub fn new(a: (f64, f64), b: (f64, f64), width: u32, height: u32) -> Option<Self> {
        let (t0, t1) = clip(a, b, width, height)?;
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let (w, h) = (f64::from(width), f64::from(height));
        // The cell of a point on the clipped segment; truncation is floor here since negative
        // coordinates (rounding at the edge) clamp to 0 either way.
        let cell = |t: f64| {
            let x = (a.0 + t * dx).clamp(0.0, w - 1.0) as i64;
            let y = (a.1 + t * dy).clamp(0.0, h - 1.0) as i64;
            (x, y)
        };
        let (ix, iy) = cell(t0);
        let (end_ix, end_iy) = cell(t1);
        let next = |i: i64, a: f64, d: f64| -> (f64, f64) {
            if d > 0.0 {
                ((i as f64 + 1.0 - a) / d, 1.0 / d)
            } else if d < 0.0 {
                ((i as f64 - a) / d, -1.0 / d)
            } else {
                (f64::INFINITY, f64::INFINITY)
            }
        };
        let (t_max_x, t_delta_x) = next(ix, a.0, dx);
        let (t_max_y, t_delta_y) = next(iy, a.1, dy);
        Some(Self {
            ix,
            iy,
            end_ix,
            end_iy,
            t_max_x,
            t_max_y,
            t_delta_x,
            t_delta_y,
            t_enter: t0,
            t_exit: t1,
            remaining: end_ix.abs_diff(ix) + end_iy.abs_diff(iy) + 1,
        })
    }

    /// The parameter at which the segment leaves the grid (1 if it ends inside).
    pub fn t_exit(&self) -> f64 {
        self.t_exit
    }
}

/// Liang–Barsky clipping of the segment from `a` to `b` (cell units) to the grid
/// `[0, width] × [0, height]`: the parameters `(t0, t1)` where it enters and leaves, or `None` if
/// it misses, is not finite, or the grid is empty.
fn clip(a: (f64, f64), b: (f64, f64), width: u32, height: u32) -> Option<(f64, f64)> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    if !(a.0.is_finite() && a.1.is_finite() && dx.is_finite() && dy.is_finite())
        || width == 0
        || height == 0
    {
        return None;
    }
    let (w, h) = (f64::from(width), f64::from(height));
    // Liang–Barsky clipping to [0, w] × [0, h].
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    // A segment from a point inside the grid (not on its edge, and not so close to it that a
    // ratio below underflows) to a point a cell or more inside it clips to [0, 1], which the
    // ratios below would find (each `q > 0`; the entering ones `< 0`, the leaving ones
    // `> 1`), so they are skipped: most probes of the free space are such segments.
    let inside = a.0 >= f64::MIN_POSITIVE
        && a.0 < w
        && a.1 >= f64::MIN_POSITIVE
        && a.1 < h
        && b.0 >= 1.0
        && b.0 <= w - 1.0
        && b.1 >= 1.0
        && b.1 <= h - 1.0;
    let clip = [(-dx, a.0), (dx, w - a.0), (-dy, a.1), (dy, h - a.1)];
    for (p, q) in clip.into_iter().filter(|_| !inside) {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                if r > t1 {
                    return None;
                }
                t0 = t0.max(r);
            } else {
                if r < t0 {
                    return None;
                }
                t1 = t1.min(r);
            }
        }
    }
    Some((t0, t1))
}

impl Iterator for CellWalk {
    /// `(ix, iy, t)`: a cell, and the segment parameter at which the walk enters it.
    type Item = (u32, u32, f64);

    #[inline]
    fn next(&mut self) -> Option<Self::Item> {
        if self.remaining == 0 {
            return None;
        }
        self.remaining -= 1;
        let out = (self.ix as u32, self.iy as u32, self.t_enter);
        if self.remaining > 0 {
            // Step along the axis whose boundary comes first, but never past the end cell's
            // column or row: that keeps the walk ending exactly in the end cell whatever the
            // rounding of the t values.
            let step_x = if self.ix == self.end_ix {
                false
            } else if self.iy == self.end_iy {
                true
            } else {
                self.t_max_x < self.t_max_y
            };
            if step_x {
                self.t_enter = self.t_max_x.min(self.t_exit);
                self.ix += (self.end_ix - self.ix).signum();
                self.t_max_x += self.t_delta_x;
            } else {
                self.t_enter = self.t_max_y.min(self.t_exit);
                self.iy += (self.end_iy - self.iy).signum();
                self.t_max_y += self.t_delta_y;
            }
        }
        Some(out)
    }
}

/// Calls `f` with the row-major index (rows of `width` cells) of every cell the segment from `a`
/// to `b` (cell units, as [`CellWalk::new`]) crosses inside a `width × height` grid, in order,
/// and returns the first and last of them (`None` if the segment misses the grid).
///
/// The same traversal as [`CellWalk`] (Amanatides–Woo: step along the axis whose next cell
/// boundary the segment reaches first), without the entry parameters, in exact integer arithmetic
/// on the end points floored to 2⁻²⁰ cell: this is the obstacle layer's inner loop
/// ([`IndexWalk`], one step at a time). Where the segment passes within 2⁻²⁰ cell of a cell
/// corner the side cell may differ from [`CellWalk`]'s; the walk is 4-connected, visits no cell
/// twice, and starts and ends in the end points' cells either way.
#[inline]
pub fn for_each_cell_index(
    a: (f64, f64),
    b: (f64, f64),
    width: u32,
    height: u32,
    mut f: impl FnMut(usize),
) -> Option<(usize, usize)> {
    let mut walk = IndexWalk::new(a, b, width, height)?;
    f(walk.first());
    for _ in 0..walk.steps() {
        f(walk.step());
    }
    Some((walk.first(), walk.last()))
}

/// The walk of [`for_each_cell_index`] as a value: its first cell, then one cell per
/// [`IndexWalk::step`], [`IndexWalk::steps`] times, ending in [`IndexWalk::last`].
///
/// Each step is a short chain of dependent integer operations (the comparison of the two
/// boundary distances is a cross-multiplication kept as one running error term, and the step is
/// chosen with masks rather than a branch: a beam's steps alternate between x and y
/// unpredictably, and a mispredicted branch per cell costs more than the rest of the step).
/// One walk waits on that chain at every cell; several walks advanced in turn overlap theirs,
/// which is how the obstacle layer clears its beams.
#[derive(Debug, Clone, Copy)]
pub struct IndexWalk {
    i: i64,
    err: i64,
    left_x: i64,
    left_y: i64,
    step_x: i64,
    step_y: i64,
    inc_x: i64,
    dec_y: i64,
    width: i64,
    first_xy: (i64, i64),
    last_xy: (i64, i64),
    steps: u64,
}

impl IndexWalk {
    /// The walk from `a` to `b` (cell units) inside a `width × height` grid, or `None` if the
    /// segment misses the grid or is not finite.
    pub fn new(a: (f64, f64), b: (f64, f64), width: u32, height: u32) -> Option<Self> {
        /// One cell in fixed point.
        const ONE: i64 = 1 << 20;
        let (t_enter, t_exit) = clip(a, b, width, height)?;
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        // The clipped segment in fixed point, kept strictly inside the grid. Truncating the
        // (non-negative, clamped) scaled value is flooring it, and scaling by a power of two is
        // exact: an end point's fixed-point cell is its `floor` cell, as everywhere else.
        let fix = |v: f64, n: u32| {
            let top = i64::from(n) * ONE - 1;
            ((v * ONE as f64).clamp(0.0, top as f64) as i64).min(top)
        };
        // The clipped end points (the given ones, bit for bit, when they are inside).
        let at = |t: f64| match t {
            0.0 => a,
            1.0 => b,
            t => (a.0 + t * dx, a.1 + t * dy),
        };
        let (pa, pb) = (at(t_enter), at(t_exit));
        let (ax, ay) = (fix(pa.0, width), fix(pa.1, height));
        let (bx, by) = (fix(pb.0, width), fix(pb.1, height));
        let (ix, iy) = (ax >> 20, ay >> 20);
        let (jx, jy) = (bx >> 20, by >> 20);
        let (adx, ady) = ((bx - ax).abs(), (by - ay).abs());
        let w = i64::from(width);
        // Distance (fixed point) from the start to the next x and y cell boundaries along the
        // direction of travel; an axis without motion never comes first.
        let next = |p: i64, i: i64, d: i64| match d.signum() {
            1 => (i + 1) * ONE - p,
            -1 => p - i * ONE,
            _ => ONE,
        };
        let (nx, ny) = (next(ax, ix, bx - ax), next(ay, iy, by - ay));
        // The x boundary comes first iff nx / adx < ny / ady, i.e. err = nx·ady − ny·adx < 0. A
        // step in x moves the x boundary one cell on (err += ONE·ady), a step in y the y one
        // (err −= ONE·adx).
        Some(Self {
            i: iy * w + ix,
            err: nx * ady - ny * adx,
            // Steps left along each axis. A segment that ends exactly on a cell corner ties its
            // last x and y boundaries at t = 1; the tie must not take the walk past the end
            // cell's column or row (out of the grid, when that corner is on its edge), so an axis
            // with no step left is never chosen.
            left_x: (ix - jx).abs(),
            left_y: (iy - jy).abs(),
            step_x: (bx - ax).signum(),
            step_y: (by - ay).signum() * w,
            inc_x: ONE * ady,
            dec_y: ONE * adx,
            width: w,
            first_xy: (ix, iy),
            last_xy: (jx, jy),
            steps: (ix - jx).unsigned_abs() + (iy - jy).unsigned_abs(),
        })
    }

    /// The first cell's index.
    pub fn first(&self) -> usize {
        (self.first_xy.1 * self.width + self.first_xy.0) as usize
    }

    /// The last cell's index (where the walk ends after all its steps).
    pub fn last(&self) -> usize {
        (self.last_xy.1 * self.width + self.last_xy.0) as usize
    }

    /// The first cell's column and row.
    pub fn first_cell(&self) -> (u32, u32) {
        (self.first_xy.0 as u32, self.first_xy.1 as u32)
    }

    /// The last cell's column and row.
    pub fn last_cell(&self) -> (u32, u32) {
        (self.last_xy.0 as u32, self.last_xy.1 as u32)
    }

    /// How many steps follow the first cell.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Moves to the next cell and gives its index. Called more than [`IndexWalk::steps`] times,
    /// it goes on along the same line (the indices are then meaningless).
    #[inline(always)]
    pub fn step(&mut self) -> usize {
        // −1 when stepping x, 0 when stepping y.
        let x_mask = if self.left_y == 0 {
            -1
        } else if self.left_x == 0 {
            0
        } else {
            self.err >> 63
        };
        self.left_x += x_mask;
        self.left_y -= 1 + x_mask;
        self.i += self.step_y + (x_mask & (self.step_x - self.step_y));
        self.err += -self.dec_y + (x_mask & (self.inc_x + self.dec_y));
        self.i as usize
    }
}

/// Free distance along a ray, m: how far from `from` in direction `dir` the ray goes before it
/// enters the first [`LETHAL`](cost::LETHAL) cell of `grid`, at most `max_m`.
///
/// `dir` need not be normalised (a zero or non-finite `dir` gives 0). The walk is exact
/// (Amanatides–Woo): the answer is the distance to the boundary of the first lethal cell the ray
/// crosses. What lies outside the grid is not known to be free, so a ray that leaves the grid
/// stops there: the answer is then the distance to the grid's edge. `from` outside the grid, or in
/// a lethal cell, gives 0. [`UNKNOWN`](cost::UNKNOWN) cells do not stop the ray; use
/// [`free_distance_until`] for another rule.
pub fn free_distance(grid: &CostGrid, from: Point2, dir: Point2, max_m: f64) -> f64 {
    free_distance_until(grid, from, dir, max_m, lethal)
}

/// [`free_distance`] for a caller that only needs to know distances under `stop_m`: the same
/// answer, bit for bit, where it is less than `stop_m`; otherwise some value at least `stop_m`
/// (the walk ends at the first cell it enters `stop_m` or more from `from`). The ray is the same
/// as [`free_distance`]'s — the same segment, the same crossings — so taking the minimum of
/// several probes through it, each stopped at the smallest answer so far, gives exactly the
/// minimum of the full probes ([`crate::side_clearance`]).
pub fn free_distance_within(
    grid: &CostGrid,
    from: Point2,
    dir: Point2,
    max_m: f64,
    stop_m: f64,
) -> f64 {
    let norm = dir.x.hypot(dir.y);
    walk_until(grid, from, dir, norm, max_m, stop_m, lethal)
}

/// [`free_distance_within`] on one grid, bit for bit, remembering the length of the last two
/// directions asked: the probes beside a body ([`crate::side_clearance`]) are bundles of
/// parallel rays, one direction per side, and `hypot` is a good part of a short probe's cost.
#[derive(Debug)]
pub struct Probes<'g> {
    grid: &'g CostGrid,
    /// `(dir.x bits, dir.y bits, hypot)`, the latest first; a NaN direction to begin with, whose
    /// length is NaN too.
    norms: Cell<[(u64, u64, f64); 2]>,
}

impl<'g> Probes<'g> {
    /// Probes of `grid`.
    pub fn new(grid: &'g CostGrid) -> Self {
        let nan = f64::NAN;
        let none = (nan.to_bits(), nan.to_bits(), nan.hypot(nan));
        Self {
            grid,
            norms: Cell::new([none; 2]),
        }
    }

    /// The grid probed.
    pub fn grid(&self) -> &'g CostGrid {
        self.grid
    }

    /// [`free_distance_within`] on the grid.
    pub fn within(&self, from: Point2, dir: Point2, max_m: f64, stop_m: f64) -> f64 {
        let norm = self.norm(dir);
        walk_until(self.grid, from, dir, norm, max_m, stop_m, lethal)
    }

    /// [`Probes::within`] along two directions from one point (the two sides of a body), the
    /// two walks advanced in turn: the same answers, in less time than one after the other.
    pub fn within_pair(
        &self,
        from: Point2,
        dirs: [Point2; 2],
        max_m: f64,
        stops: [f64; 2],
    ) -> [f64; 2] {
        let dirs = dirs.map(|d| (d, self.norm(d)));
        walk_pair(self.grid, from, dirs, max_m, stops)
    }

    /// `dir.x.hypot(dir.y)`, remembered.
    fn norm(&self, dir: Point2) -> f64 {
        let (x, y) = (dir.x.to_bits(), dir.y.to_bits());
        let norms = self.norms.get();
        match norms {
            [(a, b, n), _] if (a, b) == (x, y) => n,
            [_, (a, b, n)] if (a, b) == (x, y) => n,
            _ => {
                let n = dir.x.hypot(dir.y);
                self.norms.set([(x, y, n), norms[0]]);
                n
            }
        }
    }
}

/// Like [`free_distance`], but the ray stops at the first cell whose cost `blocks` (for example
/// `|c| c >= cost::INSCRIBED` to keep the inscribed band too). A cell missing from a malformed
/// grid (fewer cells than `width × height`) blocks.
pub fn free_distance_until(
    grid: &CostGrid,
    from: Point2,
    dir: Point2,
    max_m: f64,
    blocks: impl FnMut(u8) -> bool,
) -> f64 {
    let norm = dir.x.hypot(dir.y);
    walk_until(grid, from, dir, norm, max_m, f64::INFINITY, blocks)
}

/// The walk of [`free_distance_until`], ending early (with `stop_m`) at the first cell entered
/// `stop_m` or more along the ray; `norm` is `dir.x.hypot(dir.y)`.
fn walk_until(
    grid: &CostGrid,
    from: Point2,
    dir: Point2,
    norm: f64,
    max_m: f64,
    stop_m: f64,
    mut blocks: impl FnMut(u8) -> bool,
) -> f64 {
    match RayWalk::start(grid, from, dir, norm, max_m, stop_m) {
        Err(done) => done,
        Ok(walk) => walk.run(&grid.cells, &mut blocks),
    }
}

/// What stops the free-distance probes.
fn lethal(c: u8) -> bool {
    c == cost::LETHAL
}

/// Two walks of [`walk_until`] (through lethal cells) from one point, advanced in turn so that
/// their steps — each a chain of dependent comparisons and additions — overlap.
fn walk_pair(
    grid: &CostGrid,
    from: Point2,
    dirs: [(Point2, f64); 2],
    max_m: f64,
    stops: [f64; 2],
) -> [f64; 2] {
    let cells = &grid.cells[..];
    let start = |k: usize| RayWalk::start(grid, from, dirs[k].0, dirs[k].1, max_m, stops[k]);
    let finish = |walk: RayWalk| walk.run(cells, &mut lethal);
    match (start(0), start(1)) {
        (Err(a), Err(b)) => [a, b],
        (Err(a), Ok(b)) => [a, finish(b)],
        (Ok(a), Err(b)) => [finish(a), b],
        (Ok(mut a), Ok(mut b)) => loop {
            match (a.visit(cells, &mut lethal), b.visit(cells, &mut lethal)) {
                (None, None) => {}
                (Some(x), None) => return [x, finish(b)],
                (None, Some(y)) => return [finish(a), y],
                (Some(x), Some(y)) => return [x, y],
            }
        },
    }
}

/// [`walk_until`]'s walk as a value: `CellWalk`'s iteration written out, the same values in the
/// same order, with a running cell index instead of the coordinates and the step chosen by
/// selecting values rather than by a branch (a slanted ray's steps alternate unpredictably).
#[derive(Debug, Clone, Copy)]
struct RayWalk {
    t: f64,
    t_max_x: f64,
    t_max_y: f64,
    t_delta_x: f64,
    t_delta_y: f64,
    t_exit: f64,
    len_m: f64,
    stop_m: f64,
    left_x: i64,
    left_y: i64,
    step_x: i64,
    step_y: i64,
    i: usize,
}

impl RayWalk {
    /// The walk of a probe, or its answer when there is nothing to walk.
    fn start(
        grid: &CostGrid,
        from: Point2,
        dir: Point2,
        norm: f64,
        max_m: f64,
        stop_m: f64,
    ) -> Result<Self, f64> {
        let res = grid.resolution_m;
        if !(norm > 0.0 && norm.is_finite() && res > 0.0 && res.is_finite() && max_m > 0.0) {
            return Err(0.0);
        }
        let a = (
            (from.x - grid.origin.x) / res,
            (from.y - grid.origin.y) / res,
        );
        if grid.cell_at(a).is_none() {
            return Err(0.0);
        }
        // No ray inside the grid is longer than its diagonal (a bound: `sqrt` of the exact
        // integer sum, not the slower `hypot`, which guards against overflow that u32 sides
        // cannot reach).
        let (w, h) = (f64::from(grid.width), f64::from(grid.height));
        let diagonal_m = (w * w + h * h).sqrt() * res;
        let len_m = max_m.min(diagonal_m + res);
        let cells = len_m / res;
        let b = (a.0 + dir.x / norm * cells, a.1 + dir.y / norm * cells);
        let walk = CellWalk::new(a, b, grid.width, grid.height).ok_or(0.0)?;
        let width = grid.width as usize;
        let CellWalk {
            ix,
            iy,
            end_ix,
            end_iy,
            ..
        } = walk;
        Ok(Self {
            t: walk.t_enter,
            t_max_x: walk.t_max_x,
            t_max_y: walk.t_max_y,
            t_delta_x: walk.t_delta_x,
            t_delta_y: walk.t_delta_y,
            t_exit: walk.t_exit,
            len_m,
            stop_m,
            left_x: (end_ix - ix).abs(),
            left_y: (end_iy - iy).abs(),
            step_x: (end_ix - ix).signum(),
            step_y: (end_iy - iy).signum() * width as i64,
            // Inside the grid: `CellWalk` keeps to it.
            i: iy as usize * width + ix as usize,
        })
    }

    /// Walks to the end: the answer.
    fn run(mut self, cells: &[u8], blocks: &mut impl FnMut(u8) -> bool) -> f64 {
        loop {
            if let Some(done) = self.visit(cells, blocks) {
                return done;
            }
        }
    }

    /// Enters the current cell: the answer if the walk ends there, else `None` and the walk
    /// moves on to the next cell.
    #[inline(always)]
    fn visit(&mut self, cells: &[u8], blocks: &mut impl FnMut(u8) -> bool) -> Option<f64> {
        let entry_m = self.t * self.len_m;
        if entry_m >= self.stop_m {
            return Some(self.stop_m);
        }
        match cells.get(self.i) {
            Some(&c) if !blocks(c) => {}
            _ => return Some(entry_m),
        }
        if self.left_x + self.left_y == 0 {
            return Some(self.t_exit * self.len_m);
        }
        let x = self.left_y == 0 || (self.left_x != 0 && self.t_max_x < self.t_max_y);
        self.t = if x { self.t_max_x } else { self.t_max_y }.min(self.t_exit);
        self.t_max_x = if x {
            self.t_max_x + self.t_delta_x
        } else {
            self.t_max_x
        };
        self.t_max_y = if x {
            self.t_max_y
        } else {
            self.t_max_y + self.t_delta_y
        };
        self.left_x -= i64::from(x);
        self.left_y -= i64::from(!x);
        let step = if x { self.step_x } else { self.step_y };
        self.i = self.i.wrapping_add_signed(step as isize);
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use std::collections::HashSet;

    fn cells(a: (f64, f64), b: (f64, f64), w: u32, h: u32) -> Vec<(u32, u32, f64)> {
        CellWalk::new(a, b, w, h)
            .map(|w| w.collect())
            .unwrap_or_default()
    }

    #[test]
    fn walk_by_hand() {
        // Horizontal, inside one row.
        let c: Vec<_> = cells((0.5, 0.5), (3.5, 0.5), 10, 10)
            .iter()
            .map(|c| (c.0, c.1))
            .collect();
        assert_eq!(c, [(0, 0), (1, 0), (2, 0), (3, 0)]);
        // Diagonal through the corners: 4-connected.
        let c: Vec<_> = cells((0.5, 0.5), (2.5, 2.5), 10, 10)
            .iter()
            .map(|c| (c.0, c.1))
            .collect();
        assert_eq!(c.len(), 5);
        assert_eq!(c.first(), Some(&(0, 0)));
        assert_eq!(c.last(), Some(&(2, 2)));
        // Entry parameters: (0.5, 0.2) → (4.5, 0.2): enters cell 1 at t = 0.125.
        let c = cells((0.5, 0.2), (4.5, 0.2), 10, 10);
        assert!((c[1].2 - 0.125).abs() < 1e-12 && (c[2].2 - 0.375).abs() < 1e-12);
        // Going backwards.
        let c: Vec<_> = cells((3.5, 2.5), (0.5, 2.5), 10, 10)
            .iter()
            .map(|c| c.0)
            .collect();
        assert_eq!(c, [3, 2, 1, 0]);
        // Clipped at both ends: from (−2, 1.5) to (12, 1.5) in a 10-wide grid.
        let w = CellWalk::new((-2.0, 1.5), (12.0, 1.5), 10, 10).unwrap();
        assert!((w.t_exit() - 12.0 / 14.0).abs() < 1e-12);
        let c: Vec<_> = w.collect();
        assert_eq!(c.len(), 10);
        assert!((c[0].2 - 2.0 / 14.0).abs() < 1e-12);
        // Misses.
        assert!(CellWalk::new((-2.0, -1.0), (-1.0, 20.0), 10, 10).is_none());
        assert!(CellWalk::new((f64::NAN, 0.0), (1.0, 1.0), 10, 10).is_none());
        // A point.
        assert_eq!(cells((4.2, 4.2), (4.2, 4.2), 10, 10).len(), 1);
    }

    /// Whether the segment passes within `tol` of cell `(ix, iy)`'s square.
    fn touches(a: (f64, f64), b: (f64, f64), ix: u32, iy: u32, tol: f64) -> bool {
        // CellWalk::new clips to the unit square: map the widened cell onto it.
        let (x0, y0) = (ix as f64 - tol, iy as f64 - tol);
        let side = 1.0 + 2.0 * tol;
        let s = |p: (f64, f64)| ((p.0 - x0) / side, (p.1 - y0) / side);
        CellWalk::new(s(a), s(b), 1, 1).is_some()
    }

    /// The properties every walk must have: no cell twice, 4-connected, every cell touches the
    /// segment, every point of the segment away from cell boundaries is in a visited cell, and the
    /// walk starts and ends in the end points' cells when they are inside.
    fn check_walk(a: (f64, f64), b: (f64, f64), w: u32, h: u32, walk: &[(u32, u32)]) {
        let set: HashSet<(u32, u32)> = walk.iter().copied().collect();
        assert_eq!(set.len(), walk.len(), "{a:?} → {b:?}: a cell visited twice");
        for pair in walk.windows(2) {
            let d = pair[0].0.abs_diff(pair[1].0) + pair[0].1.abs_diff(pair[1].1);
            assert_eq!(d, 1, "{a:?} → {b:?}: not 4-connected");
        }
        for &(ix, iy) in walk {
            assert!(
                touches(a, b, ix, iy, 1e-5),
                "{a:?} → {b:?}: ({ix}, {iy}) is off the segment"
            );
        }
        let n = 1500;
        for k in 0..=n {
            let t = k as f64 / n as f64;
            let (x, y) = (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
            let near_edge = (x - x.round()).abs() < 1e-5 || (y - y.round()).abs() < 1e-5;
            if x < 0.0 || y < 0.0 || x >= w as f64 || y >= h as f64 || near_edge {
                continue;
            }
            assert!(
                set.contains(&(x as u32, y as u32)),
                "{a:?} → {b:?} misses ({x}, {y})"
            );
        }
        let inside = |p: (f64, f64)| p.0 >= 0.0 && p.1 >= 0.0 && p.0 < w as f64 && p.1 < h as f64;
        let cell = |p: (f64, f64)| (p.0 as u32, p.1 as u32);
        if inside(a) {
            assert_eq!(
                walk.first(),
                Some(&cell(a)),
                "{a:?} → {b:?}: wrong first cell"
            );
        }
        if inside(b) {
            assert_eq!(
                walk.last(),
                Some(&cell(b)),
                "{a:?} → {b:?}: wrong last cell"
            );
        }
    }

    /// Both traversals (the iterator with entry parameters, the integer one of the obstacle
    /// layer) on random segments, in and across a 23 × 17 grid.
    #[test]
    fn walks_are_exact_on_random_segments() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        let (w, h) = (23u32, 17u32);
        let mut differ = 0;
        let trials = 3000;
        for _ in 0..trials {
            let a = (rng.random_range(-3.0..26.0), rng.random_range(-3.0..20.0));
            let b = (rng.random_range(-3.0..26.0), rng.random_range(-3.0..20.0));
            let walk = cells(a, b, w, h);
            let xy: Vec<(u32, u32)> = walk.iter().map(|c| (c.0, c.1)).collect();
            check_walk(a, b, w, h, &xy);
            for pair in walk.windows(2) {
                assert!(pair[1].2 >= pair[0].2, "t decreases");
            }
            // The entry point of each cell lies in the cell.
            for &(ix, iy, t) in &walk {
                let (x, y) = (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
                let tol = 1e-9;
                assert!(
                    x >= ix as f64 - tol
                        && x <= ix as f64 + 1.0 + tol
                        && y >= iy as f64 - tol
                        && y <= iy as f64 + 1.0 + tol,
                    "{a:?} → {b:?}: entry ({x}, {y}) not in cell ({ix}, {iy})"
                );
            }
            let mut fixed = Vec::new();
            for_each_cell_index(a, b, w, h, |i| {
                fixed.push(((i % w as usize) as u32, (i / w as usize) as u32))
            });
            check_walk(a, b, w, h, &fixed);
            if fixed != xy {
                differ += 1;
            }
        }
        // Flooring to 2⁻²⁰ cell changes a side cell only when a segment passes that close to a
        // corner: almost never with random end points.
        assert!(differ <= trials / 500, "{differ} of {trials} walks differ");
    }

    #[test]
    fn integer_walk_by_hand() {
        let walk = |a, b| {
            let mut v = Vec::new();
            let ends = for_each_cell_index(a, b, 10, 10, |i| v.push((i % 10, i / 10)));
            assert_eq!(
                ends.map(|(f, l)| ((f % 10, f / 10), (l % 10, l / 10))),
                v.first().zip(v.last()).map(|(f, l)| (*f, *l))
            );
            v
        };
        assert_eq!(
            walk((0.5, 0.5), (3.5, 0.5)),
            [(0, 0), (1, 0), (2, 0), (3, 0)]
        );
        assert_eq!(walk((3.5, 2.5), (3.5, 0.2)), [(3, 2), (3, 1), (3, 0)]);
        // Exactly through the corners: like the iterator, y first at a tie.
        assert_eq!(
            walk((0.5, 0.5), (2.5, 2.5)),
            [(0, 0), (0, 1), (1, 1), (1, 2), (2, 2)]
        );
        let it: Vec<_> = cells((0.5, 0.5), (2.5, 2.5), 10, 10)
            .iter()
            .map(|c| (c.0 as usize, c.1 as usize))
            .collect();
        assert_eq!(walk((0.5, 0.5), (2.5, 2.5)), it);
        // Clipped: from outside to outside, and ending exactly on the far edge.
        assert_eq!(walk((-5.0, 9.5), (15.0, 9.5)).len(), 10);
        assert_eq!(walk((9.5, 5.5), (10.0, 5.5)), [(9, 5)]);
        assert!(walk((-5.0, -1.0), (15.0, -1.0)).is_empty());
        assert_eq!(walk((4.2, 4.7), (4.2, 4.7)), [(4, 4)]);
    }

    #[test]
    fn a_walk_ending_on_a_corner_of_the_grid_edge_stays_inside() {
        // Each ends exactly on a cell corner of the bottom or top edge (or is clipped to it):
        // the last x and y boundaries tie at the end, and the walk once stepped out of the grid
        // there (the costmap then panicked on the dirty bounds).
        for (a, b) in [
            ((150.5, 5.0), (189.5, -1.0)),
            ((6.062683944280295, 114.25), (91.0, -0.0)),
            ((79.57277211644231, 31.217329095721084), (183.0, -0.0)),
            ((36.95628529928007, 17.25), (156.0, 0.0)),
            ((20.5, 190.25), (60.0, 200.0)),
        ] {
            let mut v = Vec::new();
            let ends = for_each_cell_index(a, b, 200, 200, |i| v.push(i));
            assert!(
                v.iter().all(|&i| i < 200 * 200),
                "{a:?} → {b:?} left the grid"
            );
            let it: Vec<usize> = cells(a, b, 200, 200)
                .iter()
                .map(|c| c.1 as usize * 200 + c.0 as usize)
                .collect();
            assert_eq!(ends.map(|e| e.1), it.last().copied(), "{a:?} → {b:?}");
            assert_eq!(v.len(), it.len(), "{a:?} → {b:?}");
        }
    }

    fn grid(w: u32, h: u32, res: f64, origin: Point2) -> Box<CostGrid> {
        let mut g = msgs::zeroed_box::<CostGrid>();
        g.width = w;
        g.height = h;
        g.resolution_m = res;
        g.origin = origin;
        g.cells.resize((w * h) as usize, cost::FREE).unwrap();
        g
    }

    #[test]
    fn free_distance_by_hand() {
        // 40 × 40 cells of 0.1 m from (−2, −2); a lethal column at ix = 30 (x ∈ [1.0, 1.1)).
        let mut g = grid(40, 40, 0.1, Point2::new(-2.0, -2.0));
        for iy in 0..40 {
            g.cells[iy * 40 + 30] = cost::LETHAL;
        }
        g.cells[5 * 40 + 5] = cost::INSCRIBED;
        let o = Point2::new(0.0, 0.0);
        // Straight ahead: the wall's face is 1.0 m away.
        assert!((free_distance(&g, o, Point2::new(1.0, 0.0), 5.0) - 1.0).abs() < 1e-9);
        // Not normalised: same answer.
        assert!((free_distance(&g, o, Point2::new(3.0, 0.0), 5.0) - 1.0).abs() < 1e-9);
        // At 60°: 1.0 / cos 60° = 2.0 m.
        let d60 = Point2::new(0.5, 3f64.sqrt() / 2.0);
        assert!((free_distance(&g, o, d60, 5.0) - 2.0).abs() < 1e-9);
        // Capped by max_m.
        assert!((free_distance(&g, o, Point2::new(1.0, 0.0), 0.7) - 0.7).abs() < 1e-12);
        // Backwards: no wall, the grid's edge at x = −2 is 2 m away.
        assert!((free_distance(&g, o, Point2::new(-1.0, 0.0), 5.0) - 2.0).abs() < 1e-9);
        assert!((free_distance(&g, o, Point2::new(-1.0, 0.0), f64::INFINITY) - 2.0).abs() < 1e-9);
        // Inscribed does not stop free_distance, but can stop free_distance_until.
        // (−1.45, −1.05) straight down crosses the inscribed cell (5, 5), y ∈ [−1.5, −1.4), 0.35 m
        // away, and reaches the grid's edge 0.95 m away.
        let p = Point2::new(-1.45, -1.05);
        let down = Point2::new(0.0, -1.0);
        assert!((free_distance(&g, p, down, 5.0) - 0.95).abs() < 1e-9);
        let until = free_distance_until(&g, p, down, 5.0, |c| c >= cost::INSCRIBED);
        assert!((until - 0.35).abs() < 1e-9, "{until}");
        // Starting in the wall, outside the grid, or with no direction: 0.
        assert_eq!(
            free_distance(&g, Point2::new(1.05, 0.0), Point2::new(1.0, 0.0), 5.0),
            0.0
        );
        assert_eq!(
            free_distance(&g, Point2::new(5.0, 0.0), Point2::new(-1.0, 0.0), 5.0),
            0.0
        );
        assert_eq!(free_distance(&g, o, Point2::new(0.0, 0.0), 5.0), 0.0);
        assert_eq!(free_distance(&g, o, Point2::new(f64::NAN, 0.0), 5.0), 0.0);
        // A malformed grid (cells missing) blocks where the data ends.
        let mut short = grid(40, 40, 0.1, Point2::new(-2.0, -2.0));
        short.cells.resize(20 * 40, cost::FREE).unwrap();
        assert!(
            (free_distance(&short, Point2::new(0.05, -0.5), Point2::new(0.0, 1.0), 5.0) - 0.5)
                .abs()
                < 1e-9
        );
    }

    /// The walk of [`free_distance_within`] as [`CellWalk`] iterates it: the reference the
    /// written-out loop must match bit for bit.
    fn reference_within(g: &CostGrid, from: Point2, dir: Point2, max_m: f64, stop_m: f64) -> f64 {
        let res = g.resolution_m;
        let norm = dir.x.hypot(dir.y);
        if !(norm > 0.0 && norm.is_finite() && max_m > 0.0) || g.cell_of(from).is_none() {
            return 0.0;
        }
        let (w, h) = (f64::from(g.width), f64::from(g.height));
        let len_m = max_m.min((w * w + h * h).sqrt() * res + res);
        let a = ((from.x - g.origin.x) / res, (from.y - g.origin.y) / res);
        let cells = len_m / res;
        let b = (a.0 + dir.x / norm * cells, a.1 + dir.y / norm * cells);
        let Some(mut walk) = CellWalk::new(a, b, g.width, g.height) else {
            return 0.0;
        };
        for (ix, iy, t) in walk.by_ref() {
            let entry_m = t * len_m;
            if entry_m >= stop_m {
                return stop_m;
            }
            match g.cost(ix, iy) {
                Some(c) if c != cost::LETHAL => {}
                _ => return entry_m,
            }
        }
        walk.t_exit() * len_m
    }

    /// Random grids, rays from anywhere (on cell edges and corners too, in and out of the grid,
    /// along the axes and the diagonals, leaving the grid), random stops, and a malformed grid:
    /// the same bits as the walk by `CellWalk`.
    #[test]
    fn free_distance_is_the_cell_walks() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(20);
        for case in 0..4000 {
            let (w, h) = (rng.random_range(1..40), rng.random_range(1..40));
            let mut g = grid(w, h, 0.1, Point2::new(-1.0, -0.5));
            let p = rng.random_range(0.0..0.3);
            for c in g.cells.iter_mut() {
                if rng.random_bool(p) {
                    *c = cost::LETHAL;
                }
            }
            if case % 10 == 0 {
                let keep = rng.random_range(0..(w * h) as usize);
                g.cells.resize(keep, cost::FREE).unwrap();
            }
            let probes = Probes::new(&g);
            for _ in 0..20 {
                let mut coord = |n: u32, o: f64| {
                    let v = rng.random_range(-2.0..f64::from(n) + 2.0);
                    let v = if rng.random_bool(0.3) { v.round() } else { v };
                    o + v * 0.1
                };
                let from = Point2::new(coord(w, -1.0), coord(h, -0.5));
                let dir = match rng.random_range(0..4) {
                    0 => Point2::new(rng.random_range(-1.0..1.0), 0.0),
                    1 => {
                        let s = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
                        Point2::new(s, if rng.random_bool(0.5) { s } else { -s })
                    }
                    _ => Point2::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)),
                };
                let max_m = rng.random_range(0.0..5.0);
                let stop_m = if rng.random_bool(0.3) {
                    f64::INFINITY
                } else {
                    rng.random_range(0.0..3.0)
                };
                let got = free_distance_within(&g, from, dir, max_m, stop_m);
                let want = reference_within(&g, from, dir, max_m, stop_m);
                let other = Point2::new(dir.y, -dir.x);
                let stop2 = rng.random_range(0.0..3.0);
                let want2 = reference_within(&g, from, other, max_m, stop2);
                let pair = probes.within_pair(from, [dir, other], max_m, [stop_m, stop2]);
                assert_eq!(
                    pair.map(f64::to_bits),
                    [want.to_bits(), want2.to_bits()],
                    "case {case}: the pair"
                );
                // Through the remembered lengths too: a few directions in turn, NaN among them.
                let dirs = [
                    dir,
                    Point2::new(-dir.y, dir.x),
                    dir,
                    Point2::new(f64::NAN, 1.0),
                ];
                for (k, d) in dirs.into_iter().enumerate() {
                    let want = reference_within(&g, from, d, max_m, stop_m);
                    let got = probes.within(from, d, max_m, stop_m);
                    assert_eq!(got.to_bits(), want.to_bits(), "case {case}, probe {k}");
                }
                assert_eq!(
                    got.to_bits(),
                    want.to_bits(),
                    "case {case}: {from:?} along {dir:?}, max {max_m}, stop {stop_m}: {got} vs {want}"
                );
            }
        }
    }
}
