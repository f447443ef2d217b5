//! The reference path: a polyline with arc length, projection and step curvatures.

use crate::ClmpcError;
use std::f64::consts::PI;

/// Wraps an angle to (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let mut r = a % (2.0 * PI);
    if r <= -PI {
        r += 2.0 * PI;
    } else if r > PI {
        r -= 2.0 * PI;
    }
    r
}

/// A reference path (the corridor centre line in Move, the smoothed A* path in Avoid): a
/// polyline of `(x, y)` points in metres, in the order of travel — also when driving in
/// reverse. Built once per path message; beyond its ends it is extended straight along its
/// first and last segments.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferencePath {
    points: Vec<(f64, f64)>,
    /// Arc length at each point; `cum[0] = 0`.
    cum: Vec<f64>,
    /// Unit tangent and heading of each segment.
    tangents: Vec<(f64, f64)>,
    headings: Vec<f64>,
}

/// The pose projected on the path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Projection {
    /// Arc length of the foot point (may be < 0 before the start, > length past the end).
    pub s_m: f64,
    /// Signed distance to the path, left positive.
    pub lateral_m: f64,
    /// Heading of the path at the foot point.
    pub path_heading_rad: f64,
}

impl ReferencePath {
    /// Builds a path from its points; repeated points are dropped. Refuses non-finite
    /// coordinates and fewer than two distinct points.
    pub fn new(points: &[(f64, f64)]) -> Result<Self, ClmpcError> {
        let mut pts: Vec<(f64, f64)> = Vec::with_capacity(points.len());
        for &(x, y) in points {
            if !(x.is_finite() && y.is_finite()) {
                return Err(ClmpcError::InvalidPath("non-finite coordinate"));
            }
            if let Some(&(px, py)) = pts.last()
                && (x - px).hypot(y - py) < 1e-9
            {
                continue;
            }
            pts.push((x, y));
        }
        if pts.len() < 2 {
            return Err(ClmpcError::InvalidPath("fewer than two distinct points"));
        }
        let mut cum = Vec::with_capacity(pts.len());
        let mut tangents = Vec::with_capacity(pts.len() - 1);
        let mut headings = Vec::with_capacity(pts.len() - 1);
        cum.push(0.0);
        for w in pts.windows(2) {
            let (dx, dy) = (w[1].0 - w[0].0, w[1].1 - w[0].1);
            let len = dx.hypot(dy);
            let last = cum.last().copied().unwrap_or(0.0);
            cum.push(last + len);
            tangents.push((dx / len, dy / len));
            headings.push(dy.atan2(dx));
        }
        Ok(Self {
            points: pts,
            cum,
            tangents,
            headings,
        })
    }

    /// Total arc length, metres.
    pub fn length_m(&self) -> f64 {
        self.cum[self.cum.len() - 1]
    }

    /// The points kept (repeated ones dropped).
    pub fn points(&self) -> &[(f64, f64)] {
        &self.points
    }

    /// Index of the segment holding arc length `s` (the first / last one beyond the ends).
    fn segment_at(&self, s: f64) -> usize {
        let nseg = self.tangents.len();
        // partition_point: first point index with cum > s.
        let i = self.cum.partition_point(|&c| c <= s);
        i.saturating_sub(1).min(nseg - 1)
    }

    /// Point and unit tangent at arc length `s` (extended straight beyond the ends).
    pub fn frame_at(&self, s_m: f64) -> ((f64, f64), (f64, f64)) {
        let i = self.segment_at(s_m);
        let t = self.tangents[i];
        let ds = s_m - self.cum[i];
        let p = self.points[i];
        ((p.0 + ds * t.0, p.1 + ds * t.1), t)
    }

    /// Heading of the path (rad) at arc length `s`: piecewise constant, the segment's.
    pub fn heading_at(&self, s_m: f64) -> f64 {
        self.headings[self.segment_at(s_m)]
    }

    /// Mean curvature over `[s, s + ds]`: the path's heading change across the interval over
    /// its length. Exactly 0 on a straight line; a vertex inside the interval contributes its
    /// whole turn. This is the `c_k` held over step k in the discrete model (eq. 3).
    pub fn mean_curvature(&self, s_m: f64, ds_m: f64) -> f64 {
        wrap_angle(self.heading_at(s_m + ds_m) - self.heading_at(s_m)) / ds_m
    }

    /// Projects a point on the path (nearest point; the first and last segments extended).
    pub(crate) fn project(&self, x: f64, y: f64) -> Projection {
        let nseg = self.tangents.len();
        let mut best = (f64::INFINITY, 0usize, 0.0f64);
        for i in 0..nseg {
            let p = self.points[i];
            let t = self.tangents[i];
            let len = self.cum[i + 1] - self.cum[i];
            let mut tau = (x - p.0) * t.0 + (y - p.1) * t.1;
            let lo = if i == 0 { f64::NEG_INFINITY } else { 0.0 };
            let hi = if i == nseg - 1 { f64::INFINITY } else { len };
            tau = tau.clamp(lo, hi);
            let (fx, fy) = (p.0 + tau * t.0, p.1 + tau * t.1);
            let d2 = (x - fx).powi(2) + (y - fy).powi(2);
            if d2 < best.0 - 1e-12 {
                best = (d2, i, tau);
            }
        }
        let (d2, i, tau) = best;
        let t = self.tangents[i];
        let p = self.points[i];
        let (fx, fy) = (p.0 + tau * t.0, p.1 + tau * t.1);
        let cross = t.0 * (y - fy) - t.1 * (x - fx);
        Projection {
            s_m: self.cum[i] + tau,
            lateral_m: d2.sqrt().copysign(cross),
            path_heading_rad: self.headings[i],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_degenerate_paths() {
        assert!(ReferencePath::new(&[]).is_err());
        assert!(ReferencePath::new(&[(1.0, 1.0), (1.0, 1.0)]).is_err());
        assert!(ReferencePath::new(&[(0.0, 0.0), (f64::NAN, 1.0)]).is_err());
        assert!(ReferencePath::new(&[(0.0, 0.0), (0.0, 0.0), (1.0, 0.0)]).is_ok());
    }

    #[test]
    fn projection_on_an_l_shaped_path() {
        let p = ReferencePath::new(&[(0.0, 0.0), (2.0, 0.0), (2.0, 3.0)]).unwrap();
        assert!((p.length_m() - 5.0).abs() < 1e-12);
        // left of the first segment
        let pr = p.project(1.0, 0.3);
        assert!((pr.s_m - 1.0).abs() < 1e-12);
        assert!((pr.lateral_m - 0.3).abs() < 1e-12);
        // right of the second segment (x > 2 while heading +y)
        let pr = p.project(2.4, 2.0);
        assert!((pr.s_m - 4.0).abs() < 1e-12);
        assert!((pr.lateral_m + 0.4).abs() < 1e-12);
        assert!((pr.path_heading_rad - PI / 2.0).abs() < 1e-12);
        // past the end: extended
        let pr = p.project(2.0, 4.0);
        assert!((pr.s_m - 6.0).abs() < 1e-12);
        // before the start: extended
        let pr = p.project(-1.0, -0.2);
        assert!((pr.s_m + 1.0).abs() < 1e-12);
        assert!((pr.lateral_m + 0.2).abs() < 1e-12);
    }

    #[test]
    fn curvature_zero_on_a_line_and_right_on_an_arc() {
        let line = ReferencePath::new(&[(0.0, 0.0), (3.0, 0.0), (6.0, 0.0)]).unwrap();
        for k in 0..80 {
            assert_eq!(line.mean_curvature(-1.0 + 0.1 * k as f64, 0.1), 0.0);
        }
        // circle of radius 4 sampled every 2 cm: mean curvature 0.25 1/m
        let r = 4.0;
        let pts: Vec<_> = (0..=300)
            .map(|i| {
                let a = i as f64 * 0.02 / r;
                (r * a.sin(), r * (1.0 - a.cos()))
            })
            .collect();
        let arc = ReferencePath::new(&pts).unwrap();
        for k in 0..50 {
            let c = arc.mean_curvature(0.3 + 0.1 * k as f64, 0.1);
            assert!((c - 0.25).abs() < 0.06, "c = {c}");
        }
        // summed over 2 m the turn is exact
        let sum: f64 = (0..20)
            .map(|k| arc.mean_curvature(1.0 + 0.1 * k as f64, 0.1) * 0.1)
            .sum();
        assert!((sum - 0.5).abs() < 0.006, "sum = {sum}");
    }

    #[test]
    fn wrap_is_half_open() {
        assert_eq!(wrap_angle(PI), PI);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-15);
        assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
        assert!((wrap_angle(0.1 + 4.0 * PI) - 0.1).abs() < 1e-12);
    }
}
