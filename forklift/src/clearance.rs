//! The free space beside the forklift's straight body: what the tracker's corner rows (eq. 4–5)
//! hold the corners to, and what the planner asks of a path before it sends it.

use msgs::Point2;

/// Free space left and right of a line, m, over the leading part `[0, lead]` and over the
/// trailing part `[−trail, 0]` of the line's extent from its origin (the body's control point):
/// δ_l and δ_r of eq. (4), one pair per end of the footprint.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SideClearance {
    /// Left, along the leading part.
    pub left_lead_m: f64,
    /// Left, along the trailing part.
    pub left_trail_m: f64,
    /// Right, along the leading part.
    pub right_lead_m: f64,
    /// Right, along the trailing part.
    pub right_trail_m: f64,
}

impl SideClearance {
    /// The same clearance all along.
    pub fn uniform(left_m: f64, right_m: f64) -> Self {
        Self {
            left_lead_m: left_m,
            left_trail_m: left_m,
            right_lead_m: right_m,
            right_trail_m: right_m,
        }
    }

    /// Left, over the whole extent.
    pub fn left_m(&self) -> f64 {
        self.left_lead_m.min(self.left_trail_m)
    }

    /// Right, over the whole extent.
    pub fn right_m(&self) -> f64 {
        self.right_lead_m.min(self.right_trail_m)
    }

    /// The narrowest free width met (per part, and the cross-section at the origin, which meets
    /// the narrowest of both sides).
    pub fn min_width_m(&self) -> f64 {
        (self.left_lead_m + self.right_lead_m)
            .min(self.left_trail_m + self.right_trail_m)
            .min(self.left_m() + self.right_m())
    }

    /// Every clearance less `margin_m`.
    pub fn less(&self, margin_m: f64) -> Self {
        Self {
            left_lead_m: self.left_lead_m - margin_m,
            left_trail_m: self.left_trail_m - margin_m,
            right_lead_m: self.right_lead_m - margin_m,
            right_trail_m: self.right_trail_m - margin_m,
        }
    }

    /// Whether a body `half_width_m` either side of the line fits: every clearance at least that.
    pub fn holds(&self, half_width_m: f64) -> bool {
        self.left_m() >= half_width_m && self.right_m() >= half_width_m
    }
}

/// The free space beside the straight line through `at` along the unit `tangent`, from
/// `lead_m` ahead to `trail_m` behind: at the origin and at points every `spacing_m` at most
/// (the ends included), `free(from, dir, max_m, stop_m)` is asked for the free distance across
/// the line to each side, at most `max_m`, and each part keeps the smallest it got (the origin
/// counts to both). An answer that is not a finite distance counts as 0 (blocked).
///
/// `stop_m` is the smallest answer that side and part has had so far: `free` may answer any
/// value at least `stop_m` instead of a distance at least `stop_m` (a ray walk can end there,
/// [`crate::free_distance_within`]), which changes no minimum — the result is the same as with
/// every probe walked to the end.
///
/// Probing across the straight line, not across a path that bends, is what the body is: a
/// forklift whose control point is on a bend of its path still has its ends on the tangent, so
/// on the outside of the bend its ends come closer to a wall than the path does (the tail
/// swing of a turn), and on the inside they stay farther from it.
pub fn side_clearance(
    free: impl Fn(Point2, Point2, f64, f64) -> f64,
    at: Point2,
    tangent: Point2,
    lead_m: f64,
    trail_m: f64,
    spacing_m: f64,
    max_m: f64,
) -> SideClearance {
    side_clearance_paired(
        |from, [l, r], max_m, [stop_l, stop_r]| {
            [free(from, l, max_m, stop_l), free(from, r, max_m, stop_r)]
        },
        at,
        tangent,
        lead_m,
        trail_m,
        spacing_m,
        max_m,
    )
}

/// [`side_clearance`] asking both sides of a point at once: `free(from, [left, right], max_m,
/// [stop_left, stop_right])` answers the two probes from `from` (so that their walks can overlap,
/// [`crate::Probes::within_pair`]).
pub fn side_clearance_paired(
    free: impl Fn(Point2, [Point2; 2], f64, [f64; 2]) -> [f64; 2],
    at: Point2,
    tangent: Point2,
    lead_m: f64,
    trail_m: f64,
    spacing_m: f64,
    max_m: f64,
) -> SideClearance {
    let normal = Point2::new(-tangent.y, tangent.x);
    let away = Point2::new(tangent.y, -tangent.x);
    let clean = |d: f64| {
        if d.is_finite() {
            d.clamp(0.0, max_m)
        } else {
            0.0
        }
    };
    // Each side keeps the smallest answer so far, and asks the next probe only below it.
    let probe = |along: f64, (l, r): (f64, f64)| {
        let from = Point2::new(at.x + along * tangent.x, at.y + along * tangent.y);
        let [dl, dr] = free(from, [normal, away], max_m, [l, r]);
        (l.min(clean(dl)), r.min(clean(dr)))
    };
    let steps = |len: f64| {
        if spacing_m > 0.0 && len > 0.0 {
            ((len / spacing_m).ceil() as usize).max(1)
        } else {
            0
        }
    };
    let here = probe(0.0, (f64::INFINITY, f64::INFINITY));
    let n = steps(lead_m);
    let (left_lead_m, right_lead_m) =
        (1..=n).fold(here, |m, j| probe(lead_m * j as f64 / n as f64, m));
    let n = steps(trail_m);
    let (left_trail_m, right_trail_m) =
        (1..=n).fold(here, |m, j| probe(-trail_m * j as f64 / n as f64, m));
    SideClearance {
        left_lead_m,
        left_trail_m,
        right_lead_m,
        right_trail_m,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Walls at y = ±1 and a box x ∈ [2, 3], y ≥ 0.4, probed in 1 mm steps (to the end: the
    /// stop is a permission, not a duty).
    fn free(from: Point2, dir: Point2, max_m: f64, _stop_m: f64) -> f64 {
        let mut d = 0.0;
        while d < max_m {
            let (x, y) = (from.x + d * dir.x, from.y + d * dir.y);
            if y.abs() >= 1.0 || ((2.0..=3.0).contains(&x) && y >= 0.4) {
                return d;
            }
            d += 0.001;
        }
        max_m
    }

    #[test]
    fn each_part_sees_what_is_beside_it() {
        let along = Point2::new(1.0, 0.0);
        // Control point at x = 1.7: the lead part [1.7, 2.2] reaches the box, the trail part
        // [0.7, 1.7] does not.
        let c = side_clearance(free, Point2::new(1.7, 0.0), along, 0.5, 1.0, 0.05, 3.0);
        assert!((c.left_lead_m - 0.4).abs() < 2e-3, "{c:?}");
        assert!((c.left_trail_m - 1.0).abs() < 2e-3, "{c:?}");
        assert!((c.right_lead_m - 1.0).abs() < 2e-3 && (c.right_trail_m - 1.0).abs() < 2e-3);
        assert!((c.min_width_m() - 1.4).abs() < 4e-3);
        assert!(c.holds(0.4 - 1e-3) && !c.holds(0.41));
        // Past the box: now only the trail part meets it.
        let c = side_clearance(free, Point2::new(3.5, 0.0), along, 0.5, 1.0, 0.05, 3.0);
        assert!((c.left_lead_m - 1.0).abs() < 2e-3 && (c.left_trail_m - 0.4).abs() < 2e-3);
    }

    #[test]
    fn a_tilted_line_meets_the_wall_at_its_ends() {
        // Heading 0.2 rad up at the corridor's centre: the lead end, 0.5 m ahead, is
        // 0.5·sin 0.2 = 0.0993 m nearer the left wall, and the wall across the tilted line is
        // (1 − 0.0993)/cos 0.2 away from it.
        let t = Point2::new(0.2f64.cos(), 0.2f64.sin());
        let c = side_clearance(free, Point2::new(0.5, 0.0), t, 0.5, 0.0, 0.05, 3.0);
        let want = (1.0 - 0.5 * 0.2f64.sin()) / 0.2f64.cos();
        assert!((c.left_lead_m - want).abs() < 2e-3, "{c:?} vs {want}");
        // No trailing part: it is the origin's.
        assert!((c.left_trail_m - 1.0 / 0.2f64.cos()).abs() < 2e-3, "{c:?}");
    }

    #[test]
    fn nonsense_answers_count_as_blocked() {
        let along_x = |free: fn(Point2, Point2, f64, f64) -> f64| {
            side_clearance(
                free,
                Point2::new(0.0, 0.0),
                Point2::new(1.0, 0.0),
                0.5,
                1.0,
                0.05,
                3.0,
            )
        };
        assert_eq!(
            along_x(|_, _, _, _| f64::NAN),
            SideClearance::uniform(0.0, 0.0)
        );
        assert_eq!(along_x(|_, _, _, _| 9.0), SideClearance::uniform(3.0, 3.0));
    }

    /// Probes stopped at the smallest answer so far give, bit for bit, what probes walked to
    /// the end give: random boxes in a grid, random lines, the tracker's and the planner's
    /// spacings.
    #[test]
    fn stopped_probes_give_exactly_the_full_probes_minimum() {
        use msgs::{CostGrid, cost};
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
        let mut g = msgs::zeroed_box::<CostGrid>();
        (g.width, g.height, g.resolution_m) = (120, 120, 0.05);
        g.origin = Point2::new(-3.0, -3.0);
        g.cells.resize(120 * 120, cost::FREE).unwrap();
        let (stopped_early, probes) = (std::cell::Cell::new(0), std::cell::Cell::new(0));
        for round in 0..40 {
            g.cells.fill(cost::FREE);
            for _ in 0..6 {
                let (x0, y0) = (rng.random_range(0..110usize), rng.random_range(0..110usize));
                let (bw, bh) = (rng.random_range(1..12usize), rng.random_range(1..12usize));
                for y in y0..(y0 + bh).min(120) {
                    for x in x0..(x0 + bw).min(120) {
                        g.cells[y * 120 + x] = cost::LETHAL;
                    }
                }
            }
            for _ in 0..50 {
                let at = Point2::new(rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0));
                let a: f64 = rng.random_range(-3.2..3.2);
                let t = Point2::new(a.cos(), a.sin());
                let (spacing, max) = if round % 2 == 0 {
                    (0.1, 3.0)
                } else {
                    (0.05, 0.5)
                };
                let full = side_clearance(
                    |f, d, m, _| crate::free_distance(&g, f, d, m),
                    at,
                    t,
                    0.45,
                    0.92,
                    spacing,
                    max,
                );
                let stopped = side_clearance(
                    |f, d, m, stop| {
                        probes.set(probes.get() + 1);
                        let v = crate::free_distance_within(&g, f, d, m, stop);
                        if v.to_bits() != crate::free_distance(&g, f, d, m).to_bits() {
                            stopped_early.set(stopped_early.get() + 1);
                        }
                        v
                    },
                    at,
                    t,
                    0.45,
                    0.92,
                    spacing,
                    max,
                );
                assert_eq!(format!("{full:?}"), format!("{stopped:?}"), "{at:?} {t:?}");
            }
        }
        // The stop did happen (and so could have changed something).
        let (early, all) = (stopped_early.get(), probes.get());
        assert!(early * 10 > all, "{early} of {all} probes stopped early");
    }
}
