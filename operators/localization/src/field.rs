//! The likelihood field: how likely a beam endpoint is in each cell of the map.
//!
//! For every cell, the exact Euclidean distance `d` from its centre to the centre of the nearest
//! occupied cell ([`forklift::edt`], Felzenszwalb–Huttenlocher — the transform the costmap's
//! inflation layer of the paper's section 2.1 uses), and the Gaussian `exp(−d² / 2σ_hit²)` of it:
//! the "hit" part of the likelihood-field beam model (Thrun, Burgard and Fox, *Probabilistic
//! Robotics*, §6.4). It is computed once per map and stored quantised to `u16`
//! ([`LIKELIHOOD_ONE`] is 1), so that the matcher's scores are integer sums: exact, and the same
//! whichever order or matcher computes them.

use forklift::edt::{NO_SITE, squared_edt};
use msgs::{Point2, Pose2};

use crate::map::OccupancyMap;

/// The quantised likelihood of a beam endpoint on an obstacle's cell centre.
pub const LIKELIHOOD_ONE: u16 = u16::MAX;

/// A σ_hit that cannot work.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("sigma_hit_m must be finite and > 0, got {0}")]
pub struct SigmaError(pub f64);

/// The distance and likelihood of every cell of a map, in the map's grid.
#[derive(Debug, Clone)]
pub struct LikelihoodField {
    width: u32,
    height: u32,
    resolution_m: f64,
    origin: Pose2,
    sigma_m: f64,
    /// Distance to the nearest occupied cell centre, m (`f32::INFINITY` in a map without one).
    distance_m: Vec<f32>,
    /// `exp(−d² / 2σ²)`, quantised: `LIKELIHOOD_ONE` is 1.
    likelihood: Vec<u16>,
}

impl LikelihoodField {
    /// The field of `map` with `sigma_hit_m`; the obstacles are the cells
    /// [`OccupancyMap::is_occupied`] holds (free and unknown cells are not).
    pub fn new(map: &OccupancyMap, sigma_hit_m: f64) -> Result<Self, SigmaError> {
        if !(sigma_hit_m.is_finite() && sigma_hit_m > 0.0) {
            return Err(SigmaError(sigma_hit_m));
        }
        let (w, h) = (map.width() as usize, map.height() as usize);
        let sites: Vec<bool> = map
            .cells()
            .iter()
            .map(|&c| OccupancyMap::is_occupied(c))
            .collect();
        let sq = squared_edt(&sites, w, h);
        let r = map.resolution_m();
        let distance_m: Vec<f32> = sq
            .iter()
            .map(|&s| {
                if s == NO_SITE {
                    f32::INFINITY
                } else {
                    (f64::from(s).sqrt() * r) as f32
                }
            })
            .collect();
        let k = 1.0 / (2.0 * sigma_hit_m * sigma_hit_m);
        let likelihood = distance_m
            .iter()
            .map(|&d| quantise((-(f64::from(d) * f64::from(d)) * k).exp()))
            .collect();
        Ok(Self {
            width: map.width(),
            height: map.height(),
            resolution_m: r,
            origin: map.origin(),
            sigma_m: sigma_hit_m,
            distance_m,
            likelihood,
        })
    }

    /// Cells along x.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Cells along y.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Side of a cell, m.
    pub fn resolution_m(&self) -> f64 {
        self.resolution_m
    }

    /// The map's origin (pose of the lower-left corner of cell `(0, 0)`).
    pub fn origin(&self) -> Pose2 {
        self.origin
    }

    /// σ_hit, m.
    pub fn sigma_m(&self) -> f64 {
        self.sigma_m
    }

    /// Distance from the centre of cell `(ix, iy)` to the nearest occupied cell centre, m
    /// (`None` outside; infinite in a map with no obstacle).
    pub fn distance_m(&self, ix: u32, iy: u32) -> Option<f64> {
        self.index(ix, iy).map(|i| f64::from(self.distance_m[i]))
    }

    /// The likelihood of cell `(ix, iy)`, in `[0, 1]` (`None` outside).
    pub fn likelihood(&self, ix: u32, iy: u32) -> Option<f64> {
        self.index(ix, iy)
            .map(|i| f64::from(self.likelihood[i]) / f64::from(LIKELIHOOD_ONE))
    }

    /// The likelihood of the cell holding `p` (map frame); 0 outside the map.
    pub fn likelihood_at(&self, p: Point2) -> f64 {
        let (s, c) = self.origin.yaw.sin_cos();
        let (dx, dy) = (p.x - self.origin.x, p.y - self.origin.y);
        let gx = ((c * dx + s * dy) / self.resolution_m).floor();
        let gy = ((-s * dx + c * dy) / self.resolution_m).floor();
        if gx < 0.0 || gy < 0.0 || gx >= f64::from(self.width) || gy >= f64::from(self.height) {
            return 0.0;
        }
        self.likelihood(gx as u32, gy as u32).unwrap_or(0.0)
    }

    /// The distance from `p` (map frame) to the nearest occupied cell's centre, m, interpolated
    /// bilinearly between the four cell centres round `p`, with its gradient (map frame, per m):
    /// the smooth surface a scan is refined on between the matcher's lattice points. `None`
    /// outside the map, or where a cell round `p` has no obstacle at all.
    pub fn distance_between_centres(&self, p: Point2) -> Option<(f64, Point2)> {
        let r = self.resolution_m;
        let (s, c) = self.origin.yaw.sin_cos();
        let (dx, dy) = (p.x - self.origin.x, p.y - self.origin.y);
        let u = (c * dx + s * dy) / r - 0.5;
        let v = (-s * dx + c * dy) / r - 0.5;
        let (iu, iv) = (u.floor(), v.floor());
        if iu < 0.0
            || iv < 0.0
            || iu + 1.0 >= f64::from(self.width)
            || iv + 1.0 >= f64::from(self.height)
        {
            return None;
        }
        let (fu, fv) = (u - iu, v - iv);
        let at = |ix: f64, iy: f64| {
            f64::from(self.distance_m[iy as usize * self.width as usize + ix as usize])
        };
        let (d00, d10, d01, d11) = (
            at(iu, iv),
            at(iu + 1.0, iv),
            at(iu, iv + 1.0),
            at(iu + 1.0, iv + 1.0),
        );
        if !(d00.is_finite() && d10.is_finite() && d01.is_finite() && d11.is_finite()) {
            return None;
        }
        let d = d00 * (1.0 - fu) * (1.0 - fv)
            + d10 * fu * (1.0 - fv)
            + d01 * (1.0 - fu) * fv
            + d11 * fu * fv;
        // Per cell of the grid frame, then per metre of the map frame.
        let gu = ((d10 - d00) * (1.0 - fv) + (d11 - d01) * fv) / r;
        let gv = ((d01 - d00) * (1.0 - fu) + (d11 - d10) * fu) / r;
        Some((d, Point2::new(c * gu - s * gv, s * gu + c * gv)))
    }

    /// The quantised likelihoods, row-major, row 0 at the lowest y.
    pub fn quantised(&self) -> &[u16] {
        &self.likelihood
    }

    fn index(&self, ix: u32, iy: u32) -> Option<usize> {
        (ix < self.width && iy < self.height)
            .then(|| iy as usize * self.width as usize + ix as usize)
    }
}

/// `v` in `[0, 1]` as a `u16` ([`LIKELIHOOD_ONE`] is 1).
pub fn quantise(v: f64) -> u16 {
    (v.clamp(0.0, 1.0) * f64::from(LIKELIHOOD_ONE)).round() as u16
}
