//! The costmap's tunables, in one `Copy` struct.

use forklift::Footprint;
use msgs::MAX_GRID_CELLS;
use msgs::cost::Inflation;
use serde::{Deserialize, Serialize};

/// Tunables of the [`Costmap`](crate::Costmap). Every length is in metres.
///
/// The defaults are the paper's values for the 1.37 m × 0.80 m forklift (sections 2.1–2.2) on a
/// 10 m × 10 m window at 0.05 m. [`CostmapParams::validate`] refuses nonsense.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CostmapParams {
    /// Side of the square rolling window, m; rounded to a whole number of cells. Default 10.0.
    pub size_m: f64,
    /// Side of a cell, m. Default 0.05 (so 200 × 200 cells by default).
    pub resolution_m: f64,
    /// Decay rate of eq. (1), 1/m. Default 1.0 (the paper's value).
    pub factor: f64,
    /// `cost_max` of eq. (1): costs beyond `r` are `⌊e^(−factor·(d − r))·(cost_max − 1)⌋`, capped
    /// at 252. Default 255 (the paper's value). Must be at least 2.
    pub cost_max: u8,
    /// Inflation radius `r` without a load, m: cells this close to a lethal cell are
    /// [`INSCRIBED`](msgs::cost::INSCRIBED). Section 2.2 picks `r` between the inscribed and the
    /// circumscribed radius, covering the robot's width: half of [`Footprint::UNLOADED`]'s 0.80 m.
    /// Default 0.40.
    pub r_unloaded_m: f64,
    /// Inflation radius `r` with a load on the forks (a bigger footprint), m; at least
    /// `r_unloaded_m`. Default 0.45, half of [`Footprint::LOADED`]'s width.
    pub r_loaded_m: f64,
    /// Hits farther than this from the sensor are not marked, m. Default 5.0 (half the window).
    pub mark_range_m: f64,
    /// Beams clear free space up to this distance from the sensor, m. Default 6.0.
    pub clear_range_m: f64,
    /// Whether never-observed cells are published as [`UNKNOWN`](msgs::cost::UNKNOWN) (255) rather
    /// than [`FREE`](msgs::cost::FREE); costmap_2d's `track_unknown_space`. An unknown cell within
    /// `r` of a lethal cell is still published [`INSCRIBED`](msgs::cost::INSCRIBED). Default false
    /// (costmap_2d's default for a rolling local costmap: the 90° behind a 270° lidar would
    /// otherwise stay unknown).
    pub track_unknown: bool,
}

impl CostmapParams {
    /// The defaults (see each field).
    pub const DEFAULT: Self = Self {
        size_m: 10.0,
        resolution_m: 0.05,
        factor: 1.0,
        cost_max: 255,
        r_unloaded_m: Footprint::UNLOADED.half_width_m(),
        r_loaded_m: Footprint::LOADED.half_width_m(),
        mark_range_m: 5.0,
        clear_range_m: 6.0,
        track_unknown: false,
    };

    /// Cells along each side of the window: `size_m / resolution_m`, rounded.
    pub fn cells_per_side(&self) -> u32 {
        let n = (self.size_m / self.resolution_m).round();
        if n.is_finite() && n >= 0.0 && n <= f64::from(u32::MAX) {
            n as u32
        } else {
            0
        }
    }

    /// The inflation radius for a load state, m.
    pub fn radius_m(&self, loaded: bool) -> f64 {
        if loaded {
            self.r_loaded_m
        } else {
            self.r_unloaded_m
        }
    }

    /// Eq. (1) for a load state: its radius, `factor` and `cost_max` (what the grid carries).
    pub fn inflation(&self, loaded: bool) -> Inflation {
        Inflation {
            radius_m: self.radius_m(loaded),
            factor: self.factor,
            cost_max: self.cost_max,
        }
    }

    /// Checks every field; the first problem found is the error.
    pub fn validate(&self) -> Result<(), ParamsError> {
        let positive = [
            ("size_m", self.size_m),
            ("resolution_m", self.resolution_m),
            ("factor", self.factor),
            ("mark_range_m", self.mark_range_m),
            ("clear_range_m", self.clear_range_m),
        ];
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(ParamsError::NotPositive { name, value });
            }
        }
        for (name, value) in [
            ("r_unloaded_m", self.r_unloaded_m),
            ("r_loaded_m", self.r_loaded_m),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ParamsError::NegativeRadius { name, value });
            }
        }
        if self.r_loaded_m < self.r_unloaded_m {
            return Err(ParamsError::LoadedRadiusSmaller {
                unloaded_m: self.r_unloaded_m,
                loaded_m: self.r_loaded_m,
            });
        }
        if self.cost_max < 2 {
            return Err(ParamsError::CostMaxTooSmall(self.cost_max));
        }
        let n = (self.size_m / self.resolution_m).round();
        if n < 1.0 {
            return Err(ParamsError::WindowTooSmall {
                size_m: self.size_m,
                resolution_m: self.resolution_m,
            });
        }
        if n * n > MAX_GRID_CELLS as f64 {
            return Err(ParamsError::TooManyCells {
                cells_per_side: n,
                max: MAX_GRID_CELLS,
            });
        }
        Ok(())
    }
}

impl Default for CostmapParams {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// What is wrong with a [`CostmapParams`].
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ParamsError {
    /// A length or rate that must be a finite number above zero is not.
    #[error("`{name}` must be a finite number above 0, got {value}")]
    NotPositive {
        /// The field.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// An inflation radius is negative or not finite.
    #[error("`{name}` must be a finite number of metres, 0 or more, got {value}")]
    NegativeRadius {
        /// The field.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// The loaded footprint is bigger, so its radius cannot be smaller.
    #[error("`r_loaded_m` ({loaded_m} m) must be at least `r_unloaded_m` ({unloaded_m} m)")]
    LoadedRadiusSmaller {
        /// `r_unloaded_m`.
        unloaded_m: f64,
        /// `r_loaded_m`.
        loaded_m: f64,
    },
    /// `cost_max − 1` would leave no cost for eq. (1).
    #[error("`cost_max` must be at least 2, got {0}")]
    CostMaxTooSmall(u8),
    /// The window is less than one cell wide.
    #[error("`size_m` ({size_m} m) is less than one cell of `resolution_m` ({resolution_m} m)")]
    WindowTooSmall {
        /// `size_m`.
        size_m: f64,
        /// `resolution_m`.
        resolution_m: f64,
    },
    /// The window does not fit in a [`msgs::CostGrid`].
    #[error(
        "the window is {cells_per_side} × {cells_per_side} cells, more than the {max} a \
         CostGrid holds (make `size_m` smaller or `resolution_m` larger)"
    )]
    TooManyCells {
        /// `size_m / resolution_m`, rounded.
        cells_per_side: f64,
        /// [`msgs::MAX_GRID_CELLS`].
        max: usize,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_200_cells() {
        let p = CostmapParams::default();
        assert_eq!(p.validate(), Ok(()));
        assert_eq!(p.cells_per_side(), 200);
        assert_eq!(p.radius_m(false), 0.40);
        assert_eq!(p.radius_m(true), 0.45);
    }

    #[test]
    fn nonsense_is_refused() {
        let d = CostmapParams::default();
        let bad = |p: CostmapParams| p.validate().unwrap_err();
        assert_eq!(
            bad(CostmapParams {
                resolution_m: 0.0,
                ..d
            }),
            ParamsError::NotPositive {
                name: "resolution_m",
                value: 0.0
            }
        );
        assert!(matches!(
            bad(CostmapParams {
                size_m: f64::NAN,
                ..d
            }),
            ParamsError::NotPositive { name: "size_m", .. }
        ));
        assert!(matches!(
            bad(CostmapParams { factor: -1.0, ..d }),
            ParamsError::NotPositive { name: "factor", .. }
        ));
        assert!(matches!(
            bad(CostmapParams {
                r_unloaded_m: -0.1,
                ..d
            }),
            ParamsError::NegativeRadius {
                name: "r_unloaded_m",
                ..
            }
        ));
        assert!(matches!(
            bad(CostmapParams {
                r_loaded_m: 0.3,
                ..d
            }),
            ParamsError::LoadedRadiusSmaller { .. }
        ));
        assert_eq!(
            bad(CostmapParams { cost_max: 1, ..d }),
            ParamsError::CostMaxTooSmall(1)
        );
        assert!(matches!(
            bad(CostmapParams { size_m: 0.01, ..d }),
            ParamsError::WindowTooSmall { .. }
        ));
        // 20 m at 0.05 m is the largest grid; 20.05 m is one cell too many per side.
        assert_eq!(CostmapParams { size_m: 20.0, ..d }.validate(), Ok(()));
        let e = bad(CostmapParams { size_m: 20.05, ..d });
        assert!(matches!(e, ParamsError::TooManyCells { .. }));
        assert!(e.to_string().contains("401 × 401"), "{e}");
    }
}
