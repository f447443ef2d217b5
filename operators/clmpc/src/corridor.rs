//! Corridor tolerances δ_l(k), δ_r(k) for each predicted state (the dynamic corridor of
//! Figure 9).

use crate::footprint::Arms;
use msgs::Point2;

use crate::path::ReferencePath;

/// Free space around the path, as the costmap sees it. The adapter implements it by walking
/// the costmap cells from `from` along `dir` until the first lethal cell (an obstacle, or the
/// corridor layer's virtual wall).
pub trait FreeSpace {
    /// Distance (m) from `from` along the unit vector `dir` to the first lethal cell, at most
    /// `max_m`; 0 if `from` itself is lethal. Both points in the path's frame, metres.
    fn free_distance(&self, from: (f64, f64), dir: (f64, f64), max_m: f64) -> f64;

    /// The same for a caller that only needs distances under `stop_m`: exactly
    /// [`FreeSpace::free_distance`] where that is less than `stop_m`, otherwise any value at
    /// least `stop_m` (the probe may end there). By default the full probe.
    fn free_distance_within(
        &self,
        from: (f64, f64),
        dir: (f64, f64),
        max_m: f64,
        stop_m: f64,
    ) -> f64 {
        let _ = stop_m;
        self.free_distance(from, dir, max_m)
    }

    /// [`FreeSpace::free_distance_within`] along two directions from one point (the two sides
    /// of a state): by default one after the other.
    fn free_distance_pair(
        &self,
        from: (f64, f64),
        dirs: [(f64, f64); 2],
        max_m: f64,
        stops: [f64; 2],
    ) -> [f64; 2] {
        [
            self.free_distance_within(from, dirs[0], max_m, stops[0]),
            self.free_distance_within(from, dirs[1], max_m, stops[1]),
        ]
    }
}

impl<F> FreeSpace for F
where
    F: Fn((f64, f64), (f64, f64), f64) -> f64,
{
    fn free_distance(&self, from: (f64, f64), dir: (f64, f64), max_m: f64) -> f64 {
        self(from, dir, max_m)
    }
}

/// Where the tolerances come from.
#[derive(Clone, Copy)]
pub enum Corridor<'a> {
    /// The same tolerances at every step (Move: half the corridor width on each side), metres
    /// from the path, left and right. `margin_m` is taken off both.
    Constant {
        /// δ_l: free space left of the path, metres.
        left_m: f64,
        /// δ_r: free space right of the path, metres.
        right_m: f64,
    },
    /// Probe the free space in the costmap (Avoid: the dynamic corridor of Figure 9). For the
    /// state at abscissa s_k the tolerances are the smallest free distances across the path's
    /// tangent line there, probed every `probe_spacing_m` over each part of the footprint's
    /// extent along that line, `[0, D_f]` and `[−D_r, 0]` ([`forklift::side_clearance`]), less
    /// `margin_m`: the long sides also clear an obstacle between the corners, an end is not held
    /// to an obstacle that only the other end meets, and where the path bends within a
    /// footprint's length the straight body's ends are probed where they are (the tail swings
    /// out of a turn), not where the path goes.
    FreeSpace(&'a dyn FreeSpace),
}

impl std::fmt::Debug for Corridor<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Corridor::Constant { left_m, right_m } => f
                .debug_struct("Constant")
                .field("left_m", left_m)
                .field("right_m", right_m)
                .finish(),
            Corridor::FreeSpace(_) => f.write_str("FreeSpace(..)"),
        }
    }
}

/// Tolerances of one predicted state: free space left and right of the state's tangent line
/// (δ_l, δ_r), metres, over the leading part `[0, D_f]` and over the trailing part `[−D_r, 0]`
/// of the footprint's extent along it ([`forklift::SideClearance`], one definition for the
/// tracker and the planner). With a constant corridor all four are equal.
pub type Tolerances = forklift::SideClearance;

/// Settings of the tolerance computation.
pub(crate) struct ToleranceSpec {
    pub margin_m: f64,
    pub probe_spacing_m: f64,
    pub probe_max_m: f64,
}

/// Fills `out` (n values, for the states k = 1..n at `s0 + kΔs`) from `corridor`.
/// Beyond the end of the path the robot stops at the end, so the steps past it take the
/// tolerance at the end.
pub(crate) fn tolerances(
    corridor: Corridor<'_>,
    path: &ReferencePath,
    s0: f64,
    ds: f64,
    arms: &Arms,
    spec: &ToleranceSpec,
    out: &mut [Tolerances],
) {
    match corridor {
        Corridor::Constant { left_m, right_m } => {
            out.fill(Tolerances::uniform(
                left_m - spec.margin_m,
                right_m - spec.margin_m,
            ));
        }
        Corridor::FreeSpace(space) => {
            let end = path.length_m();
            let free = |from: Point2, [l, r]: [Point2; 2], max_m: f64, stops: [f64; 2]| {
                space.free_distance_pair((from.x, from.y), [(l.x, l.y), (r.x, r.y)], max_m, stops)
            };
            for (k, tol) in out.iter_mut().enumerate() {
                let s = (s0 + ((k + 1) as f64) * ds).min(end);
                let ((px, py), (tx, ty)) = path.frame_at(s);
                *tol = forklift::side_clearance_paired(
                    free,
                    Point2::new(px, py),
                    Point2::new(tx, ty),
                    arms.lead_m,
                    arms.trail_m,
                    spec.probe_spacing_m,
                    spec.probe_max_m,
                )
                .less(spec.margin_m);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Direction;
    use crate::{Footprint, FootprintCorners};

    /// A corridor |y| ≤ 1.5 with a box obstacle x ∈ [4, 4.3], y ∈ [0.6, 1.5].
    fn space(from: (f64, f64), dir: (f64, f64), max_m: f64) -> f64 {
        let step = 0.005;
        let mut d = 0.0;
        while d <= max_m {
            let (x, y) = (from.0 + d * dir.0, from.1 + d * dir.1);
            if y.abs() >= 1.5 || ((4.0..=4.3).contains(&x) && y >= 0.6) {
                return d;
            }
            d += step;
        }
        max_m
    }

    #[test]
    fn each_half_of_the_footprint_sees_its_own_free_space() {
        let path = ReferencePath::new(&[(0.0, 0.0), (10.0, 0.0)]).unwrap();
        let arms = Footprint::new(0.45, 0.92, 0.8).arms(Direction::Forward, 0.04);
        let spec = ToleranceSpec {
            margin_m: 0.05,
            probe_spacing_m: 0.05,
            probe_max_m: 3.0,
        };
        let mut out = vec![Tolerances::default(); 20];
        let f = space;
        tolerances(
            Corridor::FreeSpace(&f),
            &path,
            3.0,
            0.1,
            &arms,
            &spec,
            &mut out,
        );
        let (mut lead_hits, mut trail_hits) = (0, 0);
        for (k, t) in out.iter().enumerate() {
            let s = 3.0 + 0.1 * (k + 1) as f64;
            assert!((t.right_lead_m - 1.45).abs() < 0.006, "k {k}: {t:?}");
            assert!((t.right_trail_m - 1.45).abs() < 0.006, "k {k}: {t:?}");
            // leading half [s, s + 0.468] meets [4, 4.3] for s ∈ [3.532, 4.3]
            let lead_in = s + arms.lead_m >= 4.06 && s <= 4.24;
            let lead_out = s + arms.lead_m <= 3.94 || s >= 4.36;
            // trailing half [s − 0.957, s] meets it for s ∈ [4, 5.257]
            let trail_in = s >= 4.06;
            let trail_out = s <= 3.94;
            let want = |inside: bool| if inside { 0.55 } else { 1.45 };
            if lead_in || lead_out {
                assert!(
                    (t.left_lead_m - want(lead_in)).abs() < 0.006,
                    "k {k}: {t:?}"
                );
                lead_hits += usize::from(lead_in);
            }
            if trail_in || trail_out {
                assert!(
                    (t.left_trail_m - want(trail_in)).abs() < 0.006,
                    "k {k}: {t:?}"
                );
                trail_hits += usize::from(trail_in);
            }
            assert_eq!(t.left_m(), t.left_lead_m.min(t.left_trail_m));
        }
        assert!(
            lead_hits >= 5 && trail_hits >= 8,
            "{lead_hits} {trail_hits}"
        );
        // after the obstacle the leading half is free again while the forks still pass it
        assert!((out[15].left_lead_m - 1.45).abs() < 0.006);
        assert!((out[15].left_trail_m - 0.55).abs() < 0.006);
    }

    #[test]
    fn on_a_bend_the_straight_body_swings_out_towards_the_outer_wall() {
        // A left arc of radius R = 2 m (centre (0, 2)) between concentric walls 1 m either side.
        let r = 2.0_f64;
        let pts: Vec<(f64, f64)> = (0..=150)
            .map(|i| {
                let a = -0.75 + 0.01 * f64::from(i);
                (r * a.sin(), r - r * a.cos())
            })
            .collect();
        let path = ReferencePath::new(&pts).unwrap();
        let space = |from: (f64, f64), dir: (f64, f64), max_m: f64| {
            let mut d = 0.0;
            while d < max_m {
                let (x, y) = (from.0 + d * dir.0, from.1 + d * dir.1);
                let rho = x.hypot(y - r);
                if !(r - 1.0..=r + 1.0).contains(&rho) {
                    return d;
                }
                d += 0.0005;
            }
            max_m
        };
        let arms = Footprint::new(0.45, 0.92, 0.8).arms(Direction::Forward, 0.04);
        let spec = ToleranceSpec {
            margin_m: 0.0,
            probe_spacing_m: 0.05,
            probe_max_m: 3.0,
        };
        let mut out = vec![Tolerances::default(); 5];
        // The state k = 1 lies at s = 1.4 (the arc's angle 0: the point (0, 0), tangent +x).
        let s0 = 0.75 * r - 0.1;
        tolerances(
            Corridor::FreeSpace(&space),
            &path,
            s0,
            0.1,
            &arms,
            &spec,
            &mut out,
        );
        let t = out[0];
        // By hand: the tangent line y = 0, probed straight down from (ξ, 0), meets the outer
        // wall x² + (y − 2)² = 3² at depth √(9 − ξ²) − 2; the farther from the control point,
        // the nearer. The ends: ξ = −D_r = −0.9568 and ξ = D_f = 0.468.
        // (The polyline's tangent there is its next chord's, 0.005 rad off: up to 5 mm at the
        // tail.)
        let outer = |xi: f64| (9.0 - xi * xi).sqrt() - 2.0;
        assert!(
            (t.right_trail_m - outer(arms.trail_m)).abs() < 0.006,
            "{t:?}"
        );
        assert!((t.right_lead_m - outer(arms.lead_m)).abs() < 0.006, "{t:?}");
        // 0.843 m at the tail, not the path's 1 m: probing along the path's normals would miss
        // the tail swing by 0.157 m.
        assert!(t.right_trail_m < 0.85);
        // Up from (ξ, 0) to the inner wall x² + (y − 2)² = 1: 2 − √(1 − ξ²), least at ξ = 0.
        assert!((t.left_lead_m - 1.0).abs() < 0.003 && (t.left_trail_m - 1.0).abs() < 0.003);
    }
}
