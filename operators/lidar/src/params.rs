//! The tunables of the ingest: the body boxes to filter out, the clearing range, range overrides.

use forklift::Footprint;
use serde::{Deserialize, Serialize};

/// Whether the forks carry a load: it picks the body box that is filtered out.
///
/// The caller takes it from [`msgs::Mission::loaded`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Load {
    /// Empty forks: [`LidarParams::unloaded`].
    #[default]
    Unloaded,
    /// A load on the forks: [`LidarParams::loaded`].
    Loaded,
}

impl From<bool> for Load {
    fn from(loaded: bool) -> Self {
        if loaded { Load::Loaded } else { Load::Unloaded }
    }
}

/// The tunables of the lidar ingest. `LidarParams::default()` gives the documented defaults.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LidarParams {
    /// The body box when the forks are empty. Default [`Footprint::UNLOADED`]
    /// (front 0.45 m, rear 0.92 m, width 0.80 m).
    pub unloaded: Footprint,
    /// The body box with a load. Default [`Footprint::LOADED`] (front 0.45 m, rear 1.10 m,
    /// width 0.90 m).
    pub loaded: Footprint,
    /// Grows the body box on every side, m, so that returns from the chassis edge, the fork
    /// tips or a load that sits slightly askew are also dropped. Default 0.05 m.
    pub padding_m: f64,
    /// How far a beam that saw nothing clears free space, m: its `free` endpoint is this far
    /// from the sensor (at most the scan's `range_max`, since the sensor says nothing about what
    /// lies beyond). Default 10 m.
    pub clear_range_m: f64,
    /// Replaces the scan's `range_min` when set, m: shorter readings are dropped. Default none.
    pub range_min_m: Option<f64>,
    /// Replaces the scan's `range_max` when set, m: longer readings count as "no return".
    /// Default none.
    pub range_max_m: Option<f64>,
}

impl Default for LidarParams {
    fn default() -> Self {
        Self {
            unloaded: Footprint::UNLOADED,
            loaded: Footprint::LOADED,
            padding_m: 0.05,
            clear_range_m: 10.0,
            range_min_m: None,
            range_max_m: None,
        }
    }
}

/// A [`LidarParams`] value that cannot work.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ParamsError {
    /// A footprint length is negative or not finite, or the box is empty.
    #[error("{which} footprint must have finite, non-negative lengths and a non-empty area")]
    Footprint {
        /// `"loaded"` or `"unloaded"`.
        which: &'static str,
    },
    /// The padding is negative or not finite.
    #[error("padding_m must be finite and >= 0, got {0}")]
    Padding(f64),
    /// The clearing range is not a positive finite number.
    #[error("clear_range_m must be finite and > 0, got {0}")]
    ClearRange(f64),
    /// A range override is not finite and non-negative, or the minimum is not below the maximum.
    #[error("range overrides must be finite, >= 0 and min < max (min {min:?}, max {max:?})")]
    RangeOverride {
        /// The minimum override.
        min: Option<f64>,
        /// The maximum override.
        max: Option<f64>,
    },
}

impl LidarParams {
    /// The body box for `load`.
    pub fn footprint(&self, load: Load) -> Footprint {
        match load {
            Load::Unloaded => self.unloaded,
            Load::Loaded => self.loaded,
        }
    }

    /// Checks every field; [`crate::LidarIngest::new`] calls this.
    pub fn validate(&self) -> Result<(), ParamsError> {
        if !self.unloaded.is_valid() {
            return Err(ParamsError::Footprint { which: "unloaded" });
        }
        if !self.loaded.is_valid() {
            return Err(ParamsError::Footprint { which: "loaded" });
        }
        if !(self.padding_m.is_finite() && self.padding_m >= 0.0) {
            return Err(ParamsError::Padding(self.padding_m));
        }
        if !(self.clear_range_m.is_finite() && self.clear_range_m > 0.0) {
            return Err(ParamsError::ClearRange(self.clear_range_m));
        }
        let ok = |v: Option<f64>| v.is_none_or(|v| v.is_finite() && v >= 0.0);
        let ordered = match (self.range_min_m, self.range_max_m) {
            (Some(lo), Some(hi)) => lo < hi,
            _ => true,
        };
        if !(ok(self.range_min_m) && ok(self.range_max_m) && ordered) {
            return Err(ParamsError::RangeOverride {
                min: self.range_min_m,
                max: self.range_max_m,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::Point2;

    #[test]
    fn defaults_are_valid_and_match_the_paper_length() {
        let p = LidarParams::default();
        assert_eq!(p.validate(), Ok(()));
        // Section 4.1: 137 cm long, 80 cm wide.
        assert!((p.unloaded.front_m + p.unloaded.rear_m - 1.37).abs() < 1e-12);
        assert!((p.unloaded.width_m - 0.80).abs() < 1e-12);
    }

    #[test]
    fn bad_values_are_refused_with_the_field() {
        let d = LidarParams::default();
        let p = LidarParams {
            clear_range_m: 0.0,
            ..d
        };
        assert_eq!(p.validate(), Err(ParamsError::ClearRange(0.0)));
        let p = LidarParams {
            loaded: Footprint {
                width_m: f64::NAN,
                ..Footprint::LOADED
            },
            ..d
        };
        assert_eq!(
            p.validate(),
            Err(ParamsError::Footprint { which: "loaded" })
        );
        let p = LidarParams {
            range_min_m: Some(5.0),
            range_max_m: Some(1.0),
            ..d
        };
        assert!(matches!(
            p.validate(),
            Err(ParamsError::RangeOverride { .. })
        ));
        let p = LidarParams {
            padding_m: -0.1,
            ..d
        };
        assert_eq!(p.validate(), Err(ParamsError::Padding(-0.1)));
    }

    #[test]
    fn the_box_boundary_counts_as_inside() {
        let f = Footprint::UNLOADED;
        assert!(f.contains(Point2::new(0.45, 0.40), 0.0));
        assert!(f.contains(Point2::new(-0.92, -0.40), 0.0));
        assert!(!f.contains(Point2::new(0.4501, 0.0), 0.0));
        assert!(f.contains(Point2::new(0.4501, 0.0), 0.01));
    }
}
