//! Corridor tolerances δ_l(k), δ_r(k) for each predicted state (the dynamic corridor of
//! Figure 9).

use crate::footprint::Arms;
use crate::path::ReferencePath;

/// Free space around the path, as the costmap sees it. The adapter implements it by walking
/// the costmap cells from `from` along `dir` until the first lethal cell (an obstacle, or the
/// corridor layer's virtual wall).
pub trait FreeSpace {
    /// Distance (m) from `from` along the unit vector `dir` to the first lethal cell, at most
    /// `max_m`; 0 if `from` itself is lethal. Both points in the path's frame, metres.
    fn free_distance(&self, from: (f64, f64), dir: (f64, f64), max_m: f64) -> f64;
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
    /// Probe the free space along the path normal (Avoid: the dynamic corridor of Figure 9).
    /// For the state at abscissa s_k the tolerances are the smallest free distances found over
    /// each half of the footprint's extent, `[s_k, s_k + D_f]` and `[s_k − D_r, s_k]`
    /// ([`Tolerances`]), less `margin_m`: the long sides also clear an obstacle between the
    /// corners' abscissae, and an end is not held to an obstacle that only the other end
    /// meets.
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

/// Tolerances of one predicted state: free space left and right of the path (δ_l, δ_r),
/// metres, over the leading half `[s_k, s_k + D_f]` and over the trailing half
/// `[s_k − D_r, s_k]` of the footprint's extent along the path. With a constant corridor all
/// four are equal.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Tolerances {
    /// δ_l along the leading half.
    pub left_lead_m: f64,
    /// δ_l along the trailing half.
    pub left_trail_m: f64,
    /// δ_r along the leading half.
    pub right_lead_m: f64,
    /// δ_r along the trailing half.
    pub right_trail_m: f64,
}

impl Tolerances {
    /// The same tolerance everywhere.
    pub fn uniform(left_m: f64, right_m: f64) -> Self {
        Self {
            left_lead_m: left_m,
            left_trail_m: left_m,
            right_lead_m: right_m,
            right_trail_m: right_m,
        }
    }
    /// δ_l over the whole footprint.
    pub fn left_m(&self) -> f64 {
        self.left_lead_m.min(self.left_trail_m)
    }
    /// δ_r over the whole footprint.
    pub fn right_m(&self) -> f64 {
        self.right_lead_m.min(self.right_trail_m)
    }
    /// The narrowest free width the footprint meets (per half, and the cross-section at the
    /// control point, which meets the narrowest of both sides).
    pub fn min_width_m(&self) -> f64 {
        (self.left_lead_m + self.right_lead_m)
            .min(self.left_trail_m + self.right_trail_m)
            .min(self.left_m() + self.right_m())
    }
}

/// Settings of the tolerance computation.
pub(crate) struct ToleranceSpec {
    pub margin_m: f64,
    pub probe_spacing_m: f64,
    pub probe_max_m: f64,
}

/// Fills `out` (n values, for the states k = 1..n at `s0 + kΔs`) from `corridor`.
/// Beyond the end of the path the robot stops at the end, so the steps past it take the
/// tolerance at the end. `probes` is scratch space.
#[allow(clippy::too_many_arguments)]
pub(crate) fn tolerances(
    corridor: Corridor<'_>,
    path: &ReferencePath,
    s0: f64,
    ds: f64,
    arms: &Arms,
    spec: &ToleranceSpec,
    probes: &mut Vec<(f64, f64)>,
    out: &mut [Tolerances],
) {
    let n = out.len();
    match corridor {
        Corridor::Constant { left_m, right_m } => {
            out.fill(Tolerances::uniform(
                left_m - spec.margin_m,
                right_m - spec.margin_m,
            ));
        }
        Corridor::FreeSpace(space) => {
            let end = path.length_m();
            let s_at = |k: usize| (s0 + (k as f64) * ds).min(end);
            let lo = s_at(1) - arms.trail_m;
            let hi = s_at(n) + arms.lead_m;
            let count = (((hi - lo) / spec.probe_spacing_m).ceil() as usize).max(1);
            let h = (hi - lo) / count as f64;
            probes.clear();
            for i in 0..=count {
                let s = lo + h * i as f64;
                let (p, t) = path.frame_at(s);
                let nrm = (-t.1, t.0);
                // A probe that answers nonsense (NaN, negative) counts as blocked.
                let clean = |d: f64| {
                    if d.is_finite() {
                        d.clamp(0.0, spec.probe_max_m)
                    } else {
                        0.0
                    }
                };
                let l = clean(space.free_distance(p, nrm, spec.probe_max_m));
                let r = clean(space.free_distance(p, (-nrm.0, -nrm.1), spec.probe_max_m));
                probes.push((l, r));
            }
            let idx = |s: f64, up: bool| {
                let f = (s - lo) / h;
                let i = if up { f.ceil() } else { f.floor() };
                (i.max(0.0) as usize).min(count)
            };
            let min_over = |a: usize, b: usize| {
                probes[a..=b]
                    .iter()
                    .fold((f64::INFINITY, f64::INFINITY), |(l, r), &(pl, pr)| {
                        (l.min(pl), r.min(pr))
                    })
            };
            for (k, tol) in out.iter_mut().enumerate() {
                let s = s_at(k + 1);
                let mid_lo = idx(s, false);
                let mid_hi = idx(s, true);
                let (ll, rl) = min_over(mid_lo, idx(s + arms.lead_m, true));
                let (lt, rt) = min_over(idx(s - arms.trail_m, false), mid_hi);
                *tol = Tolerances {
                    left_lead_m: ll - spec.margin_m,
                    left_trail_m: lt - spec.margin_m,
                    right_lead_m: rl - spec.margin_m,
                    right_trail_m: rt - spec.margin_m,
                };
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
        let mut probes = Vec::new();
        let f = space;
        tolerances(
            Corridor::FreeSpace(&f),
            &path,
            3.0,
            0.1,
            &arms,
            &spec,
            &mut probes,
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
}
