//! The forklift's body rectangle around its control point.

use msgs::Point2;
use serde::{Deserialize, Serialize};

/// Relative enlargement of the footprint's sizes where a linear model places its corners: the
/// "≈ 4 %" the paper adds after eq. (4), the tracker's default and the planner's path test.
pub const CORNER_ENLARGE: f64 = 0.04;

/// A rectangle around the control point, in the body frame (x forward, y left), m.
///
/// This is the footprint of section 2.2 / Figure 6 of the paper and the `D_f`, `D_r`, `W` of
/// eq. (4): the front end `front_m` ahead of the control point (the wheelbase centre), the rear
/// end `rear_m` behind it (the forks are at the rear), `width_m` across, centred.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Footprint {
    /// Distance from the control point to the front end, m (`D_f`).
    pub front_m: f64,
    /// Distance from the control point to the rear end (fork tips, or the load), m (`D_r`).
    pub rear_m: f64,
    /// Full width, m (`W`).
    pub width_m: f64,
}

impl Footprint {
    /// The unloaded forklift of the paper (section 4.1: 1.37 m × 0.80 m): front 0.45 m, rear
    /// 0.92 m, width 0.80 m.
    pub const UNLOADED: Footprint = Footprint::new(0.45, 0.92, 0.80);

    /// The forklift with a paper bin on its forks: the load reaches further back and is wider
    /// than the chassis. Front 0.45 m, rear 1.10 m, width 0.90 m.
    pub const LOADED: Footprint = Footprint::new(0.45, 1.10, 0.90);

    /// A footprint from its three sizes, m (not checked: see [`Footprint::is_valid`]).
    pub const fn new(front_m: f64, rear_m: f64, width_m: f64) -> Self {
        Self {
            front_m,
            rear_m,
            width_m,
        }
    }

    /// [`Footprint::LOADED`] with a load on the forks, else [`Footprint::UNLOADED`].
    pub const fn for_load(loaded: bool) -> Self {
        if loaded { Self::LOADED } else { Self::UNLOADED }
    }

    /// Half the width, m: the inflation radius `r` of eq. (1) that covers the body's sides
    /// (section 2.2 takes `r` between the inscribed and the circumscribed radius).
    pub const fn half_width_m(&self) -> f64 {
        0.5 * self.width_m
    }

    /// Whether `p` (body frame) lies in this box grown by `padding_m` on every side; points on
    /// the boundary count as inside.
    pub fn contains(&self, p: Point2, padding_m: f64) -> bool {
        p.x <= self.front_m + padding_m
            && p.x >= -(self.rear_m + padding_m)
            && p.y.abs() <= 0.5 * self.width_m + padding_m
    }

    /// Finite, non-negative lengths and a non-empty area.
    pub fn is_valid(&self) -> bool {
        [self.front_m, self.rear_m, self.width_m]
            .iter()
            .all(|v| v.is_finite() && *v >= 0.0)
            && self.front_m + self.rear_m > 0.0
            && self.width_m > 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_papers_forklift() {
        let f = Footprint::UNLOADED;
        // Section 4.1: 1.37 m long, 0.80 m wide.
        assert!((f.front_m + f.rear_m - 1.37).abs() < 1e-12);
        assert_eq!(f.width_m, 0.80);
        assert_eq!(f.half_width_m(), 0.40);
        assert_eq!(Footprint::LOADED.half_width_m(), 0.45);
        assert_eq!(Footprint::for_load(true), Footprint::LOADED);
        assert!(f.is_valid() && Footprint::LOADED.is_valid());
    }

    #[test]
    fn contains_is_the_box_grown_by_the_padding() {
        let f = Footprint::UNLOADED;
        assert!(f.contains(Point2::new(0.45, 0.40), 0.0));
        assert!(!f.contains(Point2::new(0.46, 0.0), 0.0));
        assert!(f.contains(Point2::new(0.46, 0.0), 0.05));
        assert!(!f.contains(Point2::new(-0.98, 0.0), 0.05));
        assert!(!f.contains(Point2::new(0.0, -0.46), 0.05));
    }

    #[test]
    fn invalid_boxes() {
        assert!(!Footprint::new(0.0, 0.0, 0.8).is_valid());
        assert!(!Footprint::new(0.45, 0.92, 0.0).is_valid());
        assert!(!Footprint::new(f64::NAN, 0.92, 0.8).is_valid());
        assert!(!Footprint::new(-0.1, 0.92, 0.8).is_valid());
    }
}
