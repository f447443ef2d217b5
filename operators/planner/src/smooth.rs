//! Box-blur smoothing that never leaves the traversable cells, and the segment check it relies on.

use msgs::{CostGrid, Point2};

use crate::params::Traversability;

/// Whether every cell that the segment `a`–`b` passes through is in the grid and allowed by
/// `rule`.
///
/// Exact grid traversal (Amanatides–Woo), not sampling: a segment that grazes a cell's corner
/// checks the two cells beside the corner too, so the answer errs on the safe side.
pub fn segment_clear(grid: &CostGrid, rule: Traversability, a: Point2, b: Point2) -> bool {
    let res = grid.resolution_m;
    let (w, h) = (i64::from(grid.width), i64::from(grid.height));
    let ok = |ix: i64, iy: i64| {
        ix >= 0
            && iy >= 0
            && ix < w
            && iy < h
            && grid
                .cells
                .get((iy * w + ix) as usize)
                .is_some_and(|&c| rule.allows(c))
    };
    let (ax, ay) = ((a.x - grid.origin.x) / res, (a.y - grid.origin.y) / res);
    let (bx, by) = ((b.x - grid.origin.x) / res, (b.y - grid.origin.y) / res);
    if !(ax.is_finite() && ay.is_finite() && bx.is_finite() && by.is_finite()) {
        return false;
    }
    let (mut ix, mut iy) = (ax.floor() as i64, ay.floor() as i64);
    let (ex, ey) = (bx.floor() as i64, by.floor() as i64);
    if !ok(ix, iy) || !ok(ex, ey) {
        return false;
    }
    let (dx, dy) = (bx - ax, by - ay);
    let axis = |p: f64, i: i64, d: f64| -> (i64, f64, f64) {
        if d > 0.0 {
            (1, (i as f64 + 1.0 - p) / d, 1.0 / d)
        } else if d < 0.0 {
            (-1, (p - i as f64) / -d, -1.0 / d)
        } else {
            (0, f64::INFINITY, f64::INFINITY)
        }
    };
    let (sx, mut tx, dtx) = axis(ax, ix, dx);
    let (sy, mut ty, dty) = axis(ay, iy, dy);
    // Each step moves one cell along x or y (two at a corner); this bounds the walk even if
    // rounding were to step past the end cell.
    let mut steps = (ex - ix).abs() + (ey - iy).abs();
    while (ix, iy) != (ex, ey) && steps > 0 {
        if (tx - ty).abs() <= 1e-9 {
            if !ok(ix + sx, iy) || !ok(ix, iy + sy) {
                return false;
            }
            ix += sx;
            iy += sy;
            tx += dtx;
            ty += dty;
            steps -= 2;
        } else if tx < ty {
            ix += sx;
            tx += dtx;
            steps -= 1;
        } else {
            iy += sy;
            ty += dty;
            steps -= 1;
        }
        if !ok(ix, iy) {
            return false;
        }
    }
    true
}

/// Reusable buffers of [`smooth_into`].
#[derive(Debug, Default, Clone)]
pub(crate) struct SmoothBuffers {
    /// Half-width of each point's window.
    half: Vec<usize>,
    /// Prefix sums of the raw points.
    prefix: Vec<(f64, f64)>,
    /// The blurred path, while [`relax`] moves it.
    pub(crate) relaxed: Vec<Point2>,
}

/// Rounds of local window reduction before giving up and using the raw polyline.
const MAX_ROUNDS: usize = 64;

/// Box blur of `raw` into `out`: point `i` becomes the mean of `raw[i − k_i ..= i + k_i]`, with
/// `k_i = min(half_window, i, n − 1 − i)` so that both endpoints stay fixed.
///
/// The first `context` points of `raw` are context only (where the robot came from): later
/// windows reach into them, so the path's start is blurred with full windows instead of keeping
/// the staircase of its first cells, but they are not checked and not part of `out`.
///
/// Then every segment of `out` is checked with `clear`; the two ends of a segment that fails get
/// their windows halved and are recomputed, until every segment passes (a window of 0 is the raw
/// point, and the raw polyline passes). So the blur is reduced only where it would cut into a
/// blocked cell. After [`MAX_ROUNDS`] rounds the raw polyline is returned as it is.
pub(crate) fn smooth_into(
    raw: &[Point2],
    context: usize,
    half_window: usize,
    clear: impl Fn(Point2, Point2) -> bool,
    buf: &mut SmoothBuffers,
    out: &mut Vec<Point2>,
) {
    out.clear();
    let n = raw.len();
    let context = context.min(n);
    if half_window == 0 || n < 3 {
        out.extend_from_slice(&raw[context..]);
        return;
    }
    // Sums relative to the first point keep the prefix sums small.
    let o = raw[0];
    buf.prefix.clear();
    buf.prefix.push((0.0, 0.0));
    let (mut sx, mut sy) = (0.0, 0.0);
    for p in raw {
        sx += p.x - o.x;
        sy += p.y - o.y;
        buf.prefix.push((sx, sy));
    }
    let prefix = &buf.prefix;
    let mean = |i: usize, k: usize| {
        if k == 0 {
            return raw[i];
        }
        let (lo, hi) = (prefix[i - k], prefix[i + k + 1]);
        let m = (2 * k + 1) as f64;
        Point2::new(o.x + (hi.0 - lo.0) / m, o.y + (hi.1 - lo.1) / m)
    };
    buf.half.clear();
    buf.half
        .extend((0..n).map(|i| half_window.min(i).min(n - 1 - i)));
    out.extend((0..n).map(|i| mean(i, buf.half[i])));
    for _ in 0..MAX_ROUNDS {
        let mut changed = false;
        for i in context..n - 1 {
            if clear(out[i], out[i + 1]) {
                continue;
            }
            for j in [i, i + 1] {
                if buf.half[j] > 0 {
                    buf.half[j] /= 2;
                    out[j] = mean(j, buf.half[j]);
                    changed = true;
                }
            }
        }
        if !changed {
            out.drain(..context);
            return;
        }
    }
    out.clear();
    out.extend_from_slice(&raw[context..]);
}

/// Weight of the pull towards the neighbours' midpoint in one round of [`relax`].
const RELAX_SMOOTH: f64 = 0.3;
/// Weight of the pull back towards the blurred point in one round of [`relax`].
const RELAX_DATA: f64 = 0.05;
/// Rounds of [`relax`].
pub(crate) const RELAX_ROUNDS: usize = 60;

/// Takes the kinks out of a blurred path: `rounds` Gauss–Seidel rounds in which every inner point
/// moves a little towards the midpoint of its neighbours and a little back towards where the
/// blur put it (the "simple smoother" of Nav2's smoother server), a move being kept only if
/// both segments it touches stay `clear`.
///
/// The box blur has to shrink its window wherever a full window would cut a blocked cell (at
/// the corner of an obstacle beside a gap, typically), and the shrunk windows leave kinks: a
/// few centimetres of path turning by a radian within a tenth of a metre, which no truck can
/// follow and which a tracker's corner constraints read as a swerve. Relaxing spreads such a
/// turn over the points around it while every segment stays in the traversable cells (the
/// segments start clear and a move that would not keep them so is refused). The first and last
/// points stay where they are.
pub(crate) fn relax(
    path: &mut [Point2],
    rounds: usize,
    clear: impl Fn(Point2, Point2) -> bool,
    blurred: &mut Vec<Point2>,
) {
    let n = path.len();
    if n < 3 {
        return;
    }
    blurred.clear();
    blurred.extend_from_slice(path);
    for _ in 0..rounds {
        let mut moved = 0.0_f64;
        for i in 1..n - 1 {
            let (a, p, b, o) = (path[i - 1], path[i], path[i + 1], blurred[i]);
            let q = Point2::new(
                p.x + RELAX_SMOOTH * (a.x + b.x - 2.0 * p.x) + RELAX_DATA * (o.x - p.x),
                p.y + RELAX_SMOOTH * (a.y + b.y - 2.0 * p.y) + RELAX_DATA * (o.y - p.y),
            );
            if clear(a, q) && clear(q, b) {
                moved = moved.max(q.dist(p));
                path[i] = q;
            }
        }
        if moved < 1e-4 {
            break;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::cost;

    fn grid(w: u32, h: u32, blocked: &[(u32, u32)]) -> Box<CostGrid> {
        let mut g = msgs::zeroed_box::<CostGrid>();
        g.resolution_m = 1.0;
        g.width = w;
        g.height = h;
        g.cells.resize((w * h) as usize, 0).unwrap();
        for &(x, y) in blocked {
            g.cells[(y * w + x) as usize] = cost::LETHAL;
        }
        g
    }

    const RULE: Traversability = Traversability {
        threshold: 200,
        allow_unknown: false,
    };

    #[test]
    fn segment_check_finds_a_grazed_cell() {
        let g = grid(4, 4, &[(1, 1)]);
        let p = Point2::new;
        // Passes through cell (1, 1) for a short stretch near its corner.
        assert!(!segment_clear(&g, RULE, p(0.8, 1.5), p(1.5, 0.8)));
        assert!(segment_clear(&g, RULE, p(0.5, 1.2), p(1.2, 0.5)));
        // Through the corner between (0,0)/(1,1): the side cell (1, 1) counts as touched.
        assert!(!segment_clear(&g, RULE, p(0.5, 0.5), p(1.5, 1.5)));
        assert!(!segment_clear(&g, RULE, p(1.5, 0.5), p(0.5, 1.5)));
        // Clear of it.
        assert!(segment_clear(&g, RULE, p(0.5, 0.5), p(3.5, 0.5)));
        assert!(segment_clear(&g, RULE, p(2.5, 0.5), p(3.5, 3.5)));
        // Leaves the grid.
        assert!(!segment_clear(&g, RULE, p(0.5, 0.5), p(4.5, 0.5)));
    }

    #[test]
    fn blur_keeps_endpoints_and_averages_inside() {
        let raw: Vec<Point2> = (0..7)
            .map(|i| Point2::new(f64::from(i), if i == 3 { 1.0 } else { 0.0 }))
            .collect();
        let mut out = Vec::new();
        smooth_into(
            &raw,
            0,
            1,
            |_, _| true,
            &mut SmoothBuffers::default(),
            &mut out,
        );
        assert_eq!(out[0], raw[0]);
        assert_eq!(out[6], raw[6]);
        // Points 2, 3, 4 see the bump: 1/3 each.
        for i in [2, 3, 4] {
            assert!((out[i].y - 1.0 / 3.0).abs() < 1e-12, "{i}: {:?}", out[i]);
        }
        assert!((out[1].y).abs() < 1e-12);
    }

    #[test]
    fn blur_is_reduced_only_where_it_would_collide() {
        // An L-shaped path around a blocked cell at (1, 1) on a 1 m grid: full blur cuts the
        // corner through the blocked cell; the reduced blur must not, but still smooths elsewhere.
        let g = grid(6, 6, &[(1, 1)]);
        let p = Point2::new;
        let raw = vec![
            p(0.5, 0.5),
            p(0.5, 1.5),
            p(0.5, 2.5),
            p(1.5, 2.5),
            p(2.5, 2.5),
            p(2.5, 1.5),
            p(2.5, 0.5),
        ];
        let mut naive = Vec::new();
        smooth_into(
            &raw,
            0,
            2,
            |_, _| true,
            &mut SmoothBuffers::default(),
            &mut naive,
        );
        let hits = |path: &[Point2]| {
            path.windows(2)
                .any(|s| !segment_clear(&g, RULE, s[0], s[1]))
        };
        assert!(
            hits(&naive),
            "the naive blur must cut through (1, 1) for this test to mean anything"
        );
        let mut out = Vec::new();
        smooth_into(
            &raw,
            0,
            2,
            |a, b| segment_clear(&g, RULE, a, b),
            &mut SmoothBuffers::default(),
            &mut out,
        );
        assert!(!hits(&out));
        assert_ne!(out, raw, "the blur was dropped everywhere");
    }

    #[test]
    fn relaxing_spreads_a_kink_and_keeps_every_segment_clear() {
        // A path along y = 0.5 that steps up to y = 1.5 within one point beside the blocked
        // cell (3, 0) on a 1 m grid: a 45° kink either side of the step.
        let g = grid(8, 4, &[(3, 0)]);
        let p = Point2::new;
        let mut path: Vec<Point2> = (0..=3).map(|i| p(f64::from(i) * 0.5, 0.5)).collect();
        path.extend((0..=9).map(|i| p(2.0 + f64::from(i) * 0.5, 1.5)));
        let turn = |path: &[Point2]| {
            path.windows(3)
                .map(|w| {
                    let a = (w[1].y - w[0].y).atan2(w[1].x - w[0].x);
                    let b = (w[2].y - w[1].y).atan2(w[2].x - w[1].x);
                    (b - a).abs()
                })
                .fold(0.0_f64, f64::max)
        };
        let clear = |a, b| segment_clear(&g, RULE, a, b);
        assert!(path.windows(2).all(|s| clear(s[0], s[1])));
        let before = turn(&path);
        let (first, last) = (path[0], *path.last().unwrap());
        relax(&mut path, RELAX_ROUNDS, clear, &mut Vec::new());
        assert!(path.windows(2).all(|s| clear(s[0], s[1])));
        assert!(turn(&path) < 0.5 * before, "{} → {}", before, turn(&path));
        assert_eq!((path[0], *path.last().unwrap()), (first, last));
    }
}
