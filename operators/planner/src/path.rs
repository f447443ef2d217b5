//! Filling a [`msgs::Path`] for the tracker from a [`PlanResult`].

use msgs::{CapacityError, CostGrid, MAX_PATH_POINTS, Point2};

use crate::planner::PlanResult;
use crate::smooth::segment_clear;

/// The spacing the tracker expects between path points, m.
pub const DEFAULT_PATH_SPACING_M: f64 = 0.05;

/// A [`msgs::Path`] could not be filled.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum PathFillError {
    /// The spacing is not a finite positive length.
    #[error("path spacing {0} m must be finite and > 0")]
    Spacing(f64),
    /// The path needs more points than a [`msgs::Path`] holds.
    #[error(transparent)]
    Capacity(#[from] CapacityError),
}

/// Fills `out` (status, expansions, target, points; the header is left to the caller) from
/// `result`, planned on `grid`.
///
/// The smoothed path is resampled at `spacing_m` along its length (first and last points kept;
/// the last gap is at most the spacing). If the path is too long for [`MAX_PATH_POINTS`] at that
/// spacing, the spacing is widened to fit in half the capacity; the spacing used is returned.
/// A chord between two resampled points that would touch a cell the plan's rule forbids (it can
/// cut a bend of the path) is replaced by the path's own vertices in between, so the resampled
/// path stays collision-free too.
pub fn fill_path(
    out: &mut msgs::Path,
    result: &PlanResult,
    grid: &CostGrid,
    spacing_m: f64,
) -> Result<f64, PathFillError> {
    if !(spacing_m.is_finite() && spacing_m > 0.0) {
        return Err(PathFillError::Spacing(spacing_m));
    }
    out.status = result.status;
    out.expansions = result.expansions;
    out.target = result.target;
    out.points.clear();
    let pts = &result.path[..];
    let (Some(&first), Some(&end)) = (pts.first(), pts.last()) else {
        return Ok(spacing_m);
    };
    let total: f64 = pts.windows(2).map(|s| s[0].dist(s[1])).sum();
    let spacing = spacing_m.max(total / (MAX_PATH_POINTS / 2) as f64);
    let clear = |a: Point2, b: Point2| segment_clear(grid, result.rule, a, b);

    out.points.push(first)?;
    let mut last = first;
    // Index of the first vertex of `pts` beyond `last` along the path.
    let mut pending = 1;
    let mut emit = |p: Point2, upto: usize, last: &mut Point2| -> Result<(), CapacityError> {
        if !clear(*last, p) {
            for &v in &pts[pending.min(upto)..upto] {
                out.points.push(v)?;
            }
        }
        out.points.push(p)?;
        *last = p;
        pending = upto;
        Ok(())
    };
    let mut next = spacing;
    let mut along = 0.0;
    for (j, seg) in pts.windows(2).enumerate() {
        let (a, b) = (seg[0], seg[1]);
        let len = a.dist(b);
        while next <= along + len && next < total - 1e-9 {
            let t = (next - along) / len;
            let p = Point2::new(a.x + t * (b.x - a.x), a.y + t * (b.y - a.y));
            // Vertices up to `j` (inclusive) lie between `last` and `p`.
            emit(p, j + 1, &mut last)?;
            next += spacing;
        }
        along += len;
    }
    if last != end {
        emit(end, pts.len() - 1, &mut last)?;
    }
    Ok(spacing)
}
