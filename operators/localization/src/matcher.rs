//! Correlative scan matching against the likelihood field (Olson, "Real-time correlative scan
//! matching", ICRA 2009), searched by branch and bound over max-pooled fields (Hess et al.,
//! "Real-time loop closure in 2D LIDAR SLAM", ICRA 2016, §V).
//!
//! A candidate pose is a point of the search lattice around the prediction: whole map cells in x
//! and y, whole angular steps in θ. Its score is the mean likelihood ([`crate::LikelihoodField`])
//! of the cells the scan's endpoints fall in — an integer sum of quantised likelihoods, so two
//! matchers that visit the same candidates in any order agree exactly.
//!
//! - [`Matcher::match_scan`] (fast): for each angle the points are rotated once; the window is
//!   tiled by squares of `2^k` cells whose bound is the mean, over the points, of the field
//!   max-pooled over `2^k × 2^k` cells — never below the score of any pose of the square. The
//!   squares are explored best first and split in four down to single cells; a square whose
//!   bound is below the best score found is never opened.
//! - [`Matcher::match_brute_force`]: every candidate of the window — the oracle and the
//!   benchmark's peer. Both return the same pose: the highest score, ties broken towards the
//!   prediction (then by index), the same key in both.
//!
//! At the winner, a parabola through its score and its two neighbours', axis by axis, places the
//! refined pose between lattice points; the scores of a 7 × 7 × 7 neighbourhood, weighted as
//! `(s / s_best)^n` ([`MatcherParams::independent_beams`]: the beams are not independent, so the
//! product of their likelihoods would be far too confident), give the covariance (their
//! weighted spread plus the lattice's own `step² / 12`): wide along a featureless corridor,
//! tight across it. The quality is the fraction of the points within
//! [`MatcherParams::inlier_sigmas`] σ_hit of an obstacle at the winner.

use msgs::{LaserScan, Point2, Pose2, wrap_angle};
use serde::{Deserialize, Serialize};

use crate::field::{LIKELIHOOD_ONE, LikelihoodField, SigmaError, quantise};
use crate::map::OccupancyMap;

/// A 3 × 3 covariance of `(x, y, θ)`: m², m·rad, rad².
pub type Covariance = [[f64; 3]; 3];

/// The matcher's tunables. `MatcherParams::default()` gives the documented defaults.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MatcherParams {
    /// σ of the likelihood field's Gaussian, m. Default 0.05 (one cell of a 0.05 m map).
    pub sigma_hit_m: f64,
    /// Half-width of the search window in x and y while tracking, m. Default 0.5.
    pub linear_window_m: f64,
    /// Half-width of the search window in θ while tracking, degrees. Default 8.
    pub angular_window_deg: f64,
    /// Half-width in x and y of the first search, from an initial pose, and of the searches
    /// while lost, m. Default 1.5.
    pub initial_linear_window_m: f64,
    /// Half-width in θ of those searches, degrees. Default 30.
    pub initial_angular_window_deg: f64,
    /// Angular step of the search, degrees. Default 0.25 (4.4 cm at 10 m).
    pub angular_step_deg: f64,
    /// Least angle between two beams used, degrees: beams closer to the last one kept are
    /// skipped. Default 0.75 (a 1081-beam, 270° scan gives about 360).
    pub beam_step_deg: f64,
    /// Least distance between the endpoints of two successive beams used, m. Default 0.05.
    pub min_spacing_m: f64,
    /// Shortest range used, m (and at least the scan's `range_min`). Default 0.1.
    pub min_range_m: f64,
    /// Longest range used, m (and below the scan's `range_max`). Default 20.
    pub max_range_m: f64,
    /// Fewest beams a scan must keep to be matched. Default 20.
    pub min_beams: usize,
    /// A beam is an inlier within this many σ_hit of an obstacle. Default 3.
    pub inlier_sigmas: f64,
    /// Half-width in x and y of the neighbourhood the covariance is taken over, m. Default 0.3.
    pub covariance_radius_m: f64,
    /// Half-width in θ of that neighbourhood, degrees. Default 1.5.
    pub covariance_radius_deg: f64,
    /// The exponent `n` of the neighbourhood's weights `(s / s_best)^n`: how many independent
    /// beams a scan is worth. Default 40.
    pub independent_beams: f64,
}

impl Default for MatcherParams {
    fn default() -> Self {
        Self {
            sigma_hit_m: 0.05,
            linear_window_m: 0.5,
            angular_window_deg: 8.0,
            initial_linear_window_m: 1.5,
            initial_angular_window_deg: 30.0,
            angular_step_deg: 0.25,
            beam_step_deg: 0.75,
            min_spacing_m: 0.05,
            min_range_m: 0.1,
            max_range_m: 20.0,
            min_beams: 20,
            inlier_sigmas: 3.0,
            covariance_radius_m: 0.3,
            covariance_radius_deg: 1.5,
            independent_beams: 40.0,
        }
    }
}

/// A [`MatcherParams`] value that cannot work.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum MatcherParamsError {
    /// σ_hit is not a positive finite number.
    #[error(transparent)]
    Sigma(#[from] SigmaError),
    /// A field is not finite, or not within its range.
    #[error("{name} must be finite and {rule}, got {value}")]
    Field {
        /// The field.
        name: &'static str,
        /// What it must be.
        rule: &'static str,
        /// What it is.
        value: f64,
    },
}

impl MatcherParams {
    /// Checks every field; [`Matcher::new`] calls this.
    pub fn validate(&self) -> Result<(), MatcherParamsError> {
        let positive = [
            ("sigma_hit_m", self.sigma_hit_m),
            ("angular_step_deg", self.angular_step_deg),
            ("max_range_m", self.max_range_m),
            ("inlier_sigmas", self.inlier_sigmas),
            ("independent_beams", self.independent_beams),
        ];
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(MatcherParamsError::Field {
                    name,
                    rule: "> 0",
                    value,
                });
            }
        }
        let non_negative = [
            ("linear_window_m", self.linear_window_m),
            ("angular_window_deg", self.angular_window_deg),
            ("initial_linear_window_m", self.initial_linear_window_m),
            (
                "initial_angular_window_deg",
                self.initial_angular_window_deg,
            ),
            ("beam_step_deg", self.beam_step_deg),
            ("min_spacing_m", self.min_spacing_m),
            ("min_range_m", self.min_range_m),
            ("covariance_radius_m", self.covariance_radius_m),
            ("covariance_radius_deg", self.covariance_radius_deg),
        ];
        for (name, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(MatcherParamsError::Field {
                    name,
                    rule: ">= 0",
                    value,
                });
            }
        }
        for (name, value) in [
            ("angular_window_deg", self.angular_window_deg),
            (
                "initial_angular_window_deg",
                self.initial_angular_window_deg,
            ),
        ] {
            if value > 180.0 {
                return Err(MatcherParamsError::Field {
                    name,
                    rule: "<= 180",
                    value,
                });
            }
        }
        if self.min_range_m >= self.max_range_m {
            return Err(MatcherParamsError::Field {
                name: "min_range_m",
                rule: "below max_range_m",
                value: self.min_range_m,
            });
        }
        Ok(())
    }

    /// The window while tracking.
    pub fn tracking_window(&self) -> SearchWindow {
        SearchWindow {
            linear_m: self.linear_window_m,
            angular_rad: self.angular_window_deg.to_radians(),
        }
    }

    /// The window of a first search and of the searches while lost.
    pub fn initial_window(&self) -> SearchWindow {
        SearchWindow {
            linear_m: self.initial_linear_window_m,
            angular_rad: self.initial_angular_window_deg.to_radians(),
        }
    }
}

/// Half-widths of a search around a predicted pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchWindow {
    /// In x and y (along the map's grid axes), m.
    pub linear_m: f64,
    /// In θ, rad.
    pub angular_rad: f64,
}

/// The endpoints of a scan's beams in the body frame (the sensor's mount applied), subsampled by
/// [`MatcherParams`]: beams outside the ranges, or too close in angle or space to the last one
/// kept, are skipped. `out` is cleared first; returns how many beams were valid before the
/// subsampling.
pub fn scan_points(scan: &LaserScan, p: &MatcherParams, out: &mut Vec<Point2>) -> usize {
    out.clear();
    let lo = f64::from(scan.range_min).max(p.min_range_m);
    let hi = f64::from(scan.range_max).min(p.max_range_m);
    let (a0, inc) = (f64::from(scan.angle_min), f64::from(scan.angle_increment));
    let step = p.beam_step_deg.to_radians() - 1e-9;
    let spacing2 = p.min_spacing_m * p.min_spacing_m;
    let mut last: Option<(f64, Point2)> = None;
    let mut valid = 0;
    for (i, &r) in scan.ranges.iter().enumerate() {
        let r = f64::from(r);
        // NaN fails every comparison: dropped with the out-of-range readings.
        if !(r >= lo && r < hi) {
            continue;
        }
        valid += 1;
        let a = a0 + i as f64 * inc;
        let q = scan.mount.transform(Point2::new(r * a.cos(), r * a.sin()));
        if let Some((la, lq)) = last {
            let (dx, dy) = (q.x - lq.x, q.y - lq.y);
            if (a - la).abs() < step || dx * dx + dy * dy < spacing2 {
                continue;
            }
        }
        last = Some((a, q));
        out.push(q);
    }
    valid
}

/// Why a scan was not matched.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum MatchError {
    /// Fewer points than [`MatcherParams::min_beams`].
    #[error("{got} beams kept, {need} needed to match")]
    TooFewBeams {
        /// Points given.
        got: usize,
        /// Points needed.
        need: usize,
    },
}

/// The outcome of one match.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MatchResult {
    /// The best pose of the search lattice, map frame.
    pub pose: Pose2,
    /// `pose` moved, axis by axis, to the vertex of the parabola through its score and its two
    /// neighbours' (at most half a step): the estimate between lattice points.
    pub refined: Pose2,
    /// The covariance of `(x, y, θ)`, map frame.
    pub covariance: Covariance,
    /// The mean likelihood of the points at `pose`, in `[0, 1]`.
    pub score: f64,
    /// The fraction of the points within `inlier_sigmas · σ_hit` of an obstacle at `pose`.
    pub quality: f64,
    /// Points matched.
    pub points: usize,
    /// Candidate scores computed (pooled bounds included): the work done.
    pub evaluations: u64,
}

/// The search's key for one lattice point: angle index, cell offsets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Cell {
    a: i32,
    dx: i32,
    dy: i32,
}

/// The best candidate so far: score, then the tie-break (closer to the prediction, then index).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Best {
    score: u32,
    cell: Cell,
}

/// `(distance² to the prediction in lattice steps, a, dx, dy)`: smaller wins a tie.
fn tie_key(c: Cell, centre: i32) -> (i64, i32, i32, i32) {
    let da = i64::from(c.a - centre);
    (
        da * da + i64::from(c.dx) * i64::from(c.dx) + i64::from(c.dy) * i64::from(c.dy),
        c.a,
        c.dx,
        c.dy,
    )
}

impl Best {
    fn beats(&self, other: &Option<Best>, centre: i32) -> bool {
        match other {
            None => true,
            Some(o) => {
                self.score > o.score
                    || (self.score == o.score
                        && tie_key(self.cell, centre) < tie_key(o.cell, centre))
            }
        }
    }
}

/// The scan rotated to every angle of a search, as indices into the padded grids.
struct Rotated {
    /// Angle index `a`'s points are `idx[start[a]..start[a + 1]]`.
    idx: Vec<u32>,
    start: Vec<usize>,
    /// Points given (the mean's denominator: points off the map count, as zeros).
    n: usize,
    /// The prediction in the grid frame.
    centre: Pose2,
    /// Angle steps either side of the prediction, `A`: angle index `a` is `θ + (a − A)·δ`.
    half: i32,
    /// Cells either side in x and y, `R`.
    reach: i32,
}

/// A correlative scan matcher over one map: the likelihood field and its max-pooled pyramid,
/// built once.
#[derive(Debug, Clone)]
pub struct Matcher {
    params: MatcherParams,
    field: LikelihoodField,
    /// `levels[k]` at padded cell `(X, Y)`: the max of the field over the `2^k × 2^k` cells from
    /// `(X − pad_lo, Y − pad_lo)` up; zero off the map.
    levels: Vec<Vec<u16>>,
    stride: usize,
    pad_lo: i64,
    /// How far (cells) a lookup may be offset from a point's cell: the largest window plus the
    /// covariance neighbourhood.
    reach_max: i64,
    /// Lattice steps of the covariance neighbourhood: (cells, angle steps) between samples.
    cov_step: (i32, i32),
    q_inlier: u16,
    max_window: SearchWindow,
}

/// Samples either side of the winner in each axis of the covariance neighbourhood.
const COV_SAMPLES: i32 = 3;

impl Matcher {
    /// The matcher of `map` with `params` (the field is computed here, once).
    pub fn new(map: &OccupancyMap, params: MatcherParams) -> Result<Self, MatcherParamsError> {
        params.validate()?;
        let field = LikelihoodField::new(map, params.sigma_hit_m)?;
        let res = field.resolution_m();
        let max_window = SearchWindow {
            linear_m: params.linear_window_m.max(params.initial_linear_window_m),
            angular_rad: params
                .angular_window_deg
                .max(params.initial_angular_window_deg)
                .to_radians(),
        };
        let window_cells = (max_window.linear_m / res).ceil() as i64;
        let depth = depth_for(window_cells);
        let w_max = 1i64 << depth;
        let cov_cells = (params.covariance_radius_m / res).round() as i32;
        let step_deg = params.angular_step_deg;
        let cov_steps = (params.covariance_radius_deg / step_deg).round() as i32;
        let cov_step = (
            (cov_cells / COV_SAMPLES).max(1),
            (cov_steps / COV_SAMPLES).max(1),
        );
        let reach_max = window_cells + i64::from(COV_SAMPLES * cov_step.0);
        let pad_lo = w_max - 1 + 2 * reach_max;
        let pad_hi = 2 * reach_max;
        let (w, h) = (i64::from(field.width()), i64::from(field.height()));
        let stride = (w + pad_lo + pad_hi) as usize;
        let rows = (h + pad_lo + pad_hi) as usize;
        let mut base = vec![0u16; stride * rows];
        for (iy, row) in field.quantised().chunks_exact(w as usize).enumerate() {
            let at = (iy + pad_lo as usize) * stride + pad_lo as usize;
            base[at..at + w as usize].copy_from_slice(row);
        }
        let mut levels = vec![base];
        for k in 0..depth {
            let prev = &levels[k as usize];
            let half = 1usize << k;
            levels.push(pool(prev, stride, rows, half));
        }
        let q_inlier = quantise((-0.5 * params.inlier_sigmas * params.inlier_sigmas).exp());
        Ok(Self {
            params,
            field,
            levels,
            stride,
            pad_lo,
            reach_max,
            cov_step,
            q_inlier,
            max_window,
        })
    }

    /// The tunables.
    pub fn params(&self) -> &MatcherParams {
        &self.params
    }

    /// The likelihood field.
    pub fn field(&self) -> &LikelihoodField {
        &self.field
    }

    /// The largest window this matcher searches (larger ones are cut to it).
    pub fn max_window(&self) -> SearchWindow {
        self.max_window
    }

    /// The best pose for `points` (body frame, [`scan_points`]) within `window` of
    /// `predicted` (map frame), by branch and bound.
    pub fn match_scan(
        &self,
        points: &[Point2],
        predicted: Pose2,
        window: SearchWindow,
    ) -> Result<MatchResult, MatchError> {
        let rot = self.rotate(points, predicted, window)?;
        let mut evaluations = 0u64;
        let best = self.branch_and_bound(&rot, &mut evaluations);
        let mut m = self.finish(&rot, best, evaluations);
        m.refined = self.refine(points, m.refined);
        Ok(m)
    }

    /// The best pose by scoring every candidate of the window: the oracle of
    /// [`Matcher::match_scan`], which it equals exactly.
    pub fn match_brute_force(
        &self,
        points: &[Point2],
        predicted: Pose2,
        window: SearchWindow,
    ) -> Result<MatchResult, MatchError> {
        let rot = self.rotate(points, predicted, window)?;
        let r = rot.reach;
        let mut best: Option<Best> = None;
        let mut evaluations = 0u64;
        for a in 0..=2 * rot.half {
            for dy in -r..=r {
                for dx in -r..=r {
                    let cell = Cell { a, dx, dy };
                    let c = Best {
                        score: self.score(0, &rot, cell),
                        cell,
                    };
                    evaluations += 1;
                    if c.beats(&best, rot.half) {
                        best = Some(c);
                    }
                }
            }
        }
        let mut m = self.finish(&rot, best, evaluations);
        m.refined = self.refine(points, m.refined);
        Ok(m)
    }

    /// `start` moved to where `points` lie closest to the map's obstacles: Gauss–Newton on the
    /// squared distances to the nearest occupied cell, interpolated between cell centres
    /// ([`LikelihoodField::distance_between_centres`]), over the points within [`REFINE_INLIER_SIGMAS`] σ_hit of
    /// one at `start` (the others are not on the map). Each step is damped (a direction the
    /// points do not fix, along a bare corridor, stays where it was) and kept only if it lowers
    /// the sum; a result more than a cell or an angular step from `start` — out of the lattice
    /// point's own basin — is refused, and `start` returned, as it is with fewer than
    /// [`REFINE_MIN_POINTS`] points on the map.
    pub fn refine(&self, points: &[Point2], start: Pose2) -> Pose2 {
        let cutoff = REFINE_INLIER_SIGMAS * self.params.sigma_hit_m;
        let inliers: Vec<Point2> = points
            .iter()
            .copied()
            .filter(|&q| {
                self.field
                    .distance_between_centres(start.transform(q))
                    .is_some_and(|(d, _)| d <= cutoff)
            })
            .collect();
        if inliers.len() < REFINE_MIN_POINTS {
            return start;
        }
        let cost = |pose: Pose2| -> f64 {
            inliers
                .iter()
                .map(|&q| {
                    let d = self
                        .field
                        .distance_between_centres(pose.transform(q))
                        .map_or(cutoff, |(d, _)| d.min(cutoff));
                    d * d
                })
                .sum()
        };
        let res = self.field.resolution_m();
        let delta = self.params.angular_step_deg.to_radians();
        let mut pose = start;
        let mut now = cost(pose);
        for _ in 0..REFINE_ITERATIONS {
            let (s, c) = pose.yaw.sin_cos();
            let mut h = [[0.0f64; 3]; 3];
            let mut g = [0.0f64; 3];
            for &q in &inliers {
                let Some((d, grad)) = self.field.distance_between_centres(pose.transform(q)) else {
                    continue;
                };
                let j = [
                    grad.x,
                    grad.y,
                    grad.x * (-s * q.x - c * q.y) + grad.y * (c * q.x - s * q.y),
                ];
                for r in 0..3 {
                    g[r] += j[r] * d;
                    for k in 0..3 {
                        h[r][k] += j[r] * j[k];
                    }
                }
            }
            let damping = 1e-3 * (h[0][0] + h[1][1] + h[2][2]) + 1e-9;
            for (r, row) in h.iter_mut().enumerate() {
                row[r] += damping;
            }
            let Some(step) = solve3(&h, &[-g[0], -g[1], -g[2]]) else {
                break;
            };
            let next = Pose2::new(pose.x + step[0], pose.y + step[1], pose.yaw + step[2]);
            let then = cost(next);
            if then >= now {
                break;
            }
            let small = step[0].hypot(step[1]) < 1e-5 && step[2].abs() < 1e-6;
            (pose, now) = (next, then);
            if small {
                break;
            }
        }
        let far = (pose.x - start.x).hypot(pose.y - start.y) > res
            || wrap_angle(pose.yaw - start.yaw).abs() > delta;
        if far {
            start
        } else {
            Pose2::new(pose.x, pose.y, wrap_angle(pose.yaw))
        }
    }

    /// The mean likelihood of `points` at `pose` (map frame) and its quality, without a search.
    pub fn evaluate(&self, points: &[Point2], pose: Pose2) -> (f64, f64) {
        let n = points.len().max(1) as f64;
        let (mut sum, mut inliers) = (0.0, 0usize);
        for &q in points {
            let l = self.field.likelihood_at(pose.transform(q));
            sum += l;
            if quantise(l) >= self.q_inlier {
                inliers += 1;
            }
        }
        (sum / n, inliers as f64 / n)
    }

    fn rotate(
        &self,
        points: &[Point2],
        predicted: Pose2,
        window: SearchWindow,
    ) -> Result<Rotated, MatchError> {
        if points.len() < self.params.min_beams.max(1) {
            return Err(MatchError::TooFewBeams {
                got: points.len(),
                need: self.params.min_beams.max(1),
            });
        }
        let res = self.field.resolution_m();
        let delta = self.params.angular_step_deg.to_radians();
        let linear = window.linear_m.clamp(0.0, self.max_window.linear_m);
        let angular = window.angular_rad.clamp(0.0, self.max_window.angular_rad);
        let reach = ((linear / res).ceil() as i64).min(self.reach_max) as i32;
        let half = (angular / delta).round() as i32;
        let centre = to_grid(self.field.origin(), predicted);
        let (w, h) = (
            i64::from(self.field.width()),
            i64::from(self.field.height()),
        );
        let keep = self.reach_max;
        let mut idx = Vec::with_capacity(points.len() * (2 * half as usize + 1));
        let mut start = Vec::with_capacity(2 * half as usize + 2);
        for a in 0..=2 * half {
            start.push(idx.len());
            let (s, c) = (centre.yaw + f64::from(a - half) * delta).sin_cos();
            for q in points {
                let ux = ((centre.x + c * q.x - s * q.y) / res).floor();
                let uy = ((centre.y + s * q.x + c * q.y) / res).floor();
                if !(ux.is_finite() && uy.is_finite()) {
                    continue;
                }
                let (cx, cy) = (ux as i64, uy as i64);
                // Off the map by more than any lookup can bring back: zero for every candidate.
                let lo = -(self.pad_lo - 2 * keep) - keep;
                if cx < lo || cy < lo || cx > w - 1 + keep || cy > h - 1 + keep {
                    continue;
                }
                let i = (cy + self.pad_lo) as usize * self.stride + (cx + self.pad_lo) as usize;
                idx.push(i as u32);
            }
        }
        start.push(idx.len());
        Ok(Rotated {
            idx,
            start,
            n: points.len(),
            centre,
            half,
            reach,
        })
    }

    /// The integer score at `cell` on pyramid level `level`.
    #[inline]
    fn score(&self, level: usize, rot: &Rotated, cell: Cell) -> u32 {
        let grid = &self.levels[level];
        let a = cell.a as usize;
        let pts = &rot.idx[rot.start[a]..rot.start[a + 1]];
        let off = (cell.dy as isize * self.stride as isize + cell.dx as isize) as usize;
        pts.iter()
            .map(|&i| u32::from(grid[(i as usize).wrapping_add(off)]))
            .sum()
    }

    fn branch_and_bound(&self, rot: &Rotated, evaluations: &mut u64) -> Option<Best> {
        let r = rot.reach;
        let top = depth_for(i64::from(r)).min(self.levels.len() as u32 - 1);
        let width = 1i32 << top;
        #[derive(Clone, Copy)]
        struct Node {
            cell: Cell,
            level: u32,
            bound: u32,
        }
        let mut stack: Vec<Node> = Vec::new();
        for a in 0..=2 * rot.half {
            let mut dy = -r;
            while dy <= r {
                let mut dx = -r;
                while dx <= r {
                    let cell = Cell { a, dx, dy };
                    stack.push(Node {
                        cell,
                        level: top,
                        bound: self.score(top as usize, rot, cell),
                    });
                    *evaluations += 1;
                    dx += width;
                }
                dy += width;
            }
        }
        // Best first: the stack pops from its end.
        let order = |n: &Node| (n.bound, std::cmp::Reverse(tie_key(n.cell, rot.half)));
        stack.sort_unstable_by_key(order);
        let mut best: Option<Best> = None;
        let mut children: Vec<Node> = Vec::with_capacity(4);
        while let Some(n) = stack.pop() {
            if best.is_some_and(|b| n.bound < b.score) {
                continue;
            }
            if n.level == 0 {
                let c = Best {
                    score: n.bound,
                    cell: n.cell,
                };
                if c.beats(&best, rot.half) {
                    best = Some(c);
                }
                continue;
            }
            let level = n.level - 1;
            let h = 1i32 << level;
            children.clear();
            for (i, j) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                let cell = Cell {
                    a: n.cell.a,
                    dx: n.cell.dx + i * h,
                    dy: n.cell.dy + j * h,
                };
                if cell.dx > r || cell.dy > r {
                    continue;
                }
                let bound = self.score(level as usize, rot, cell);
                *evaluations += 1;
                if best.is_some_and(|b| bound < b.score) {
                    continue;
                }
                children.push(Node { cell, level, bound });
            }
            children.sort_unstable_by_key(order);
            stack.extend_from_slice(&children);
        }
        best
    }

    fn finish(&self, rot: &Rotated, best: Option<Best>, evaluations: u64) -> MatchResult {
        let res = self.field.resolution_m();
        let delta = self.params.angular_step_deg.to_radians();
        let origin = self.field.origin();
        let n = rot.n.max(1) as f64;
        let Some(best) = best else {
            // No candidate (cannot happen with points): the prediction, score 0.
            return MatchResult {
                pose: from_grid(origin, rot.centre),
                refined: from_grid(origin, rot.centre),
                covariance: diag(res * res / 12.0, delta * delta / 12.0),
                score: 0.0,
                quality: 0.0,
                points: rot.n,
                evaluations,
            };
        };
        let cell = best.cell;
        let lattice = |c: Cell| {
            Pose2::new(
                rot.centre.x + f64::from(c.dx) * res,
                rot.centre.y + f64::from(c.dy) * res,
                rot.centre.yaw + f64::from(c.a - rot.half) * delta,
            )
        };
        let at = lattice(cell);
        // Quality: the points within k σ of an obstacle at the winner.
        let grid = &self.levels[0];
        let a = cell.a as usize;
        let off = (cell.dy as isize * self.stride as isize + cell.dx as isize) as usize;
        let inliers = rot.idx[rot.start[a]..rot.start[a + 1]]
            .iter()
            .filter(|&&i| grid[(i as usize).wrapping_add(off)] >= self.q_inlier)
            .count();
        // Between lattice points: the vertex of the parabola through the winner and its two
        // neighbours, axis by axis (none where the score is flat or a neighbour is outside).
        let s0 = f64::from(best.score);
        let vertex = |lo: Option<Cell>, hi: Option<Cell>| -> f64 {
            let (Some(lo), Some(hi)) = (lo, hi) else {
                return 0.0;
            };
            let (sl, sh) = (
                f64::from(self.score(0, rot, lo)),
                f64::from(self.score(0, rot, hi)),
            );
            let curv = sl - 2.0 * s0 + sh;
            if curv < 0.0 {
                (0.5 * (sl - sh) / curv).clamp(-0.5, 0.5)
            } else {
                0.0
            }
        };
        let shifted = |da: i32, ddx: i32, ddy: i32| {
            let c = Cell {
                a: cell.a + da,
                dx: cell.dx + ddx,
                dy: cell.dy + ddy,
            };
            (c.a >= 0 && c.a <= 2 * rot.half).then_some(c)
        };
        let sub = [
            vertex(shifted(0, -1, 0), shifted(0, 1, 0)) * res,
            vertex(shifted(0, 0, -1), shifted(0, 0, 1)) * res,
            vertex(shifted(-1, 0, 0), shifted(1, 0, 0)) * delta,
        ];
        // The spread of the neighbourhood's scores, weighted `(s / s_best)^n`, about its
        // weighted mean (offsets from the winner, grid frame).
        let mut cov = [[0.0f64; 3]; 3];
        if best.score > 0 {
            let (sc, sa) = self.cov_step;
            let mut samples: Vec<([f64; 3], f64)> = Vec::with_capacity(343);
            let mut total = 0.0;
            for i in -COV_SAMPLES..=COV_SAMPLES {
                for j in -COV_SAMPLES..=COV_SAMPLES {
                    for k in -COV_SAMPLES..=COV_SAMPLES {
                        let Some(c) = shifted(i * sa, k * sc, j * sc) else {
                            continue;
                        };
                        let s = f64::from(self.score(0, rot, c));
                        let w = (s / s0).powf(self.params.independent_beams);
                        let v = [
                            f64::from(k * sc) * res,
                            f64::from(j * sc) * res,
                            f64::from(i * sa) * delta,
                        ];
                        total += w;
                        samples.push((v, w));
                    }
                }
            }
            if total > 0.0 {
                let mut mean = [0.0f64; 3];
                for (v, w) in &samples {
                    for (m, x) in mean.iter_mut().zip(v) {
                        *m += w * x / total;
                    }
                }
                for (v, w) in &samples {
                    for r in 0..3 {
                        for c in 0..3 {
                            cov[r][c] += w * (v[r] - mean[r]) * (v[c] - mean[c]) / total;
                        }
                    }
                }
            }
        }
        let floor = diag(res * res / 12.0, delta * delta / 12.0);
        for r in 0..3 {
            for c in 0..3 {
                cov[r][c] += floor[r][c];
            }
        }
        let refined = Pose2::new(at.x + sub[0], at.y + sub[1], at.yaw + sub[2]);
        MatchResult {
            pose: from_grid(origin, at),
            refined: from_grid(origin, refined),
            covariance: rotate_covariance(&cov, origin.yaw),
            score: f64::from(best.score) / (n * f64::from(LIKELIHOOD_ONE)),
            quality: inliers as f64 / n,
            points: rot.n,
            evaluations,
        }
    }
}

/// The pyramid depth whose top square (`2^depth` cells) covers a window of `2·reach + 1` cells,
/// at most 7 (128 cells).
fn depth_for(reach: i64) -> u32 {
    let span = (2 * reach.max(0) + 1) as u64;
    span.next_power_of_two().trailing_zeros().min(7)
}

/// One pyramid level up: the max of the level below at offsets `{0, half}²`.
fn pool(prev: &[u16], stride: usize, rows: usize, half: usize) -> Vec<u16> {
    let mut tmp = vec![0u16; prev.len()];
    for y in 0..rows {
        let row = &prev[y * stride..(y + 1) * stride];
        let out = &mut tmp[y * stride..(y + 1) * stride];
        for x in 0..stride {
            let far = if x + half < stride { row[x + half] } else { 0 };
            out[x] = row[x].max(far);
        }
    }
    let mut out = vec![0u16; prev.len()];
    for y in 0..rows {
        for x in 0..stride {
            let far = if y + half < rows {
                tmp[(y + half) * stride + x]
            } else {
                0
            };
            out[y * stride + x] = tmp[y * stride + x].max(far);
        }
    }
    out
}

/// `pose` (map frame) in the grid frame of a map whose origin is `origin`.
fn to_grid(origin: Pose2, pose: Pose2) -> Pose2 {
    let (s, c) = origin.yaw.sin_cos();
    let (dx, dy) = (pose.x - origin.x, pose.y - origin.y);
    Pose2::new(c * dx + s * dy, -s * dx + c * dy, pose.yaw - origin.yaw)
}

/// Points farther than this many σ_hit from an obstacle at the lattice's best pose take no part
/// in its refinement ([`Matcher::refine`]).
pub const REFINE_INLIER_SIGMAS: f64 = 2.0;
/// Fewest points on the map for a refinement.
pub const REFINE_MIN_POINTS: usize = 10;
/// Most Gauss–Newton steps of a refinement.
pub const REFINE_ITERATIONS: usize = 10;

/// `x` with `a·x = b` (Cramer's rule), `None` when `a` is singular.
fn solve3(a: &[[f64; 3]; 3], b: &[f64; 3]) -> Option<[f64; 3]> {
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(a);
    if !d.is_normal() {
        return None;
    }
    let mut x = [0.0; 3];
    for (col, xc) in x.iter_mut().enumerate() {
        let mut m = *a;
        for r in 0..3 {
            m[r][col] = b[r];
        }
        *xc = det(&m) / d;
    }
    Some(x)
}

/// `pose` (grid frame) in the map frame.
fn from_grid(origin: Pose2, pose: Pose2) -> Pose2 {
    origin.compose(Pose2::new(pose.x, pose.y, wrap_angle(pose.yaw)))
}

fn diag(xy: f64, theta: f64) -> Covariance {
    [[xy, 0.0, 0.0], [0.0, xy, 0.0], [0.0, 0.0, theta]]
}

/// `cov` of the grid frame in the map frame: the x–y block turned by `yaw`.
fn rotate_covariance(cov: &Covariance, yaw: f64) -> Covariance {
    let (s, c) = yaw.sin_cos();
    let j = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]];
    let mut tmp = [[0.0; 3]; 3];
    for r in 0..3 {
        for k in 0..3 {
            tmp[r][k] = (0..3).map(|m| j[r][m] * cov[m][k]).sum();
        }
    }
    let mut out = [[0.0; 3]; 3];
    for r in 0..3 {
        for k in 0..3 {
            out[r][k] = (0..3).map(|m| tmp[r][m] * j[k][m]).sum();
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::{FREE, OCCUPIED};

    #[test]
    fn pyramid_levels_are_maxima_over_their_squares() {
        let mut m = OccupancyMap::new(9, 7, 0.1, Pose2::default(), FREE).unwrap();
        m.set(4, 3, OCCUPIED);
        m.set(0, 6, OCCUPIED);
        let p = MatcherParams {
            linear_window_m: 0.3,
            initial_linear_window_m: 0.3,
            covariance_radius_m: 0.0,
            sigma_hit_m: 0.1,
            ..MatcherParams::default()
        };
        let mt = Matcher::new(&m, p).unwrap();
        let f = mt.field();
        let val = |ix: i64, iy: i64| -> u16 {
            if ix < 0 || iy < 0 || ix >= 9 || iy >= 7 {
                0
            } else {
                f.quantised()[iy as usize * 9 + ix as usize]
            }
        };
        for (k, level) in mt.levels.iter().enumerate() {
            let w = 1i64 << k;
            for iy in -(w + 2)..9 {
                for ix in -(w + 2)..11 {
                    let mut want = 0;
                    for b in 0..w {
                        for a in 0..w {
                            want = want.max(val(ix + a, iy + b));
                        }
                    }
                    let at = (iy + mt.pad_lo) as usize * mt.stride + (ix + mt.pad_lo) as usize;
                    assert_eq!(level[at], want, "level {k} at ({ix}, {iy})");
                }
            }
        }
    }

    #[test]
    fn params_refuse_what_cannot_work() {
        let d = MatcherParams::default();
        assert_eq!(d.validate(), Ok(()));
        let p = MatcherParams {
            angular_step_deg: 0.0,
            ..d
        };
        assert!(matches!(
            p.validate(),
            Err(MatcherParamsError::Field {
                name: "angular_step_deg",
                ..
            })
        ));
        let p = MatcherParams {
            min_range_m: 30.0,
            ..d
        };
        assert!(p.validate().is_err());
        let p = MatcherParams {
            linear_window_m: f64::NAN,
            ..d
        };
        assert!(p.validate().is_err());
    }

    #[test]
    fn depth_covers_the_window() {
        assert_eq!(depth_for(0), 0);
        assert_eq!(depth_for(1), 2);
        assert_eq!(depth_for(10), 5);
        assert_eq!(depth_for(30), 6);
        assert_eq!(depth_for(1000), 7);
    }
}
