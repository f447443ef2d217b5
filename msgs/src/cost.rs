//! Cost values of a [`CostGrid`](crate::CostGrid), following Nav2's costmap_2d conventions, and
//! the cost law that fills them: eq. (1) of the paper, with the parameters a grid was inflated
//! with ([`Inflation`], carried by every grid so that its readers never assume them).

use serde::{Deserialize, Serialize};

/// Free space.
pub const FREE: u8 = 0;
/// The control point here would put the footprint's inscribed circle on an obstacle.
pub const INSCRIBED: u8 = 253;
/// An obstacle, real (lidar) or virtual (corridor wall).
pub const LETHAL: u8 = 254;
/// Not observed.
pub const UNKNOWN: u8 = 255;

/// The parameters of eq. (1) a grid's costs were computed with: `r`, `factor` and `cost_max`.
///
/// Eq. (1) is `e^(−factor·max(0, d − r)) · (cost_max − 1)` for a cell whose centre is `d` from the
/// nearest lethal cell. It saturates at `cost_max − 1 = 254` for `d ≤ r`; as in costmap_2d the
/// lethal cell itself (`d = 0`) is [`LETHAL`], a cell within `r` is [`INSCRIBED`], and beyond `r`
/// eq. (1) is truncated to an integer and capped at 252, so that cost order matches distance
/// order.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, bytemuck::Zeroable)]
pub struct Inflation {
    /// The inflation radius `r`, m (section 2.2: it covers the footprint's half width).
    pub radius_m: f64,
    /// The decay rate, 1/m (the paper uses 1).
    pub factor: f64,
    /// The top of the scale (the paper uses 255).
    pub cost_max: u8,
}

/// Why an [`Inflation`] cannot be used (a grid from elsewhere may carry one).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error(
    "eq. (1) needs a finite r >= 0, a finite factor > 0 and cost_max >= 2 (r {radius_m}, factor {factor}, cost_max {cost_max})"
)]
pub struct BadInflation {
    /// The radius given.
    pub radius_m: f64,
    /// The factor given.
    pub factor: f64,
    /// The top of the scale given.
    pub cost_max: u8,
}

impl Inflation {
    /// The paper's decay rate and top of the scale with radius `radius_m`.
    pub const fn paper(radius_m: f64) -> Self {
        Self {
            radius_m,
            factor: 1.0,
            cost_max: 255,
        }
    }

    /// Whether eq. (1) is defined with these values.
    pub fn validate(&self) -> Result<(), BadInflation> {
        let ok = self.radius_m.is_finite()
            && self.radius_m >= 0.0
            && self.factor.is_finite()
            && self.factor > 0.0
            && self.cost_max >= 2;
        if ok {
            Ok(())
        } else {
            Err(BadInflation {
                radius_m: self.radius_m,
                factor: self.factor,
                cost_max: self.cost_max,
            })
        }
    }

    /// Eq. (1) for a cell whose centre is `d_m` from the nearest lethal cell centre: `d ≤ 0` is
    /// [`LETHAL`], `0 < d ≤ r` is [`INSCRIBED`] whatever `cost_max` is (costmap_2d's fixed
    /// codes); beyond `r` it is `⌊e^(−factor·(d − r))·(cost_max − 1)⌋` capped at 252. With
    /// `cost_max < 2` every cell beyond `r` costs 0.
    pub fn cost_at(&self, d_m: f64) -> u8 {
        if d_m <= 0.0 {
            return LETHAL;
        }
        if d_m <= self.radius_m {
            return INSCRIBED;
        }
        let scale = f64::from(self.cost_max.saturating_sub(1));
        let c = (-self.factor * (d_m - self.radius_m)).exp() * scale;
        (c.floor() as u8).min(INSCRIBED - 1)
    }

    /// The distance from an obstacle beyond which eq. (1) gives cost 0: `r + ln(cost_max −
    /// 1)/factor`, m (≈ r + 5.54 m with the paper's factor 1 and cost_max 255). Infinite if
    /// `factor ≤ 0`.
    pub fn reach_m(&self) -> f64 {
        if self.factor <= 0.0 {
            return f64::INFINITY;
        }
        let scale = f64::from(self.cost_max.saturating_sub(1)).max(1.0);
        self.radius_m + scale.ln() / self.factor
    }

    /// What a cost says of its cell, by eq. (1) read backwards: its centre is more than this
    /// far, m, from every lethal cell centre (for a grid whose costs are eq. (1) of those
    /// distances, as the costmap's are). `None` where the cost tells no distance: [`UNKNOWN`],
    /// [`INSCRIBED`], [`LETHAL`], or an invalid law. A cost of `c` beyond `r` is
    /// `⌊e^(−factor·(d − r))·(cost_max − 1)⌋ = c`, so `d > r + ln((cost_max − 1)/(c + 1))/factor`;
    /// the cap at 252 and small `cost_max` leave only `d > r`. A micrometre is kept off for the
    /// rounding of `exp` and `ln`.
    pub fn distance_above(&self, c: u8) -> Option<f64> {
        if self.validate().is_err() || c >= INSCRIBED {
            return None;
        }
        let scale = f64::from(self.cost_max - 1);
        let beyond = if c >= INSCRIBED - 1 {
            0.0
        } else {
            ((scale / (f64::from(c) + 1.0)).ln() / self.factor).max(0.0)
        };
        Some((self.radius_m + beyond - 1e-6).max(0.0))
    }

    /// The highest cost a control point may stand on to keep `margin_m` beyond `r` from every
    /// obstacle: eq. (1) at `r + margin_m`. A cell costing more is closer than that.
    pub fn threshold_beyond_radius(&self, margin_m: f64) -> u8 {
        self.cost_at(self.radius_m + margin_m)
    }
}

/// A cost as ROS's occupancy (`nav_msgs/OccupancyGrid`: 0 free to 100 occupied, −1 unknown), by
/// Nav2's own translation (`costmap_2d`'s publisher): [`FREE`] 0, [`INSCRIBED`] 99, [`LETHAL`]
/// 100, [`UNKNOWN`] −1, and 1–252 spread over 1–98 (`1 + 97·(c − 1)/251`).
pub fn occupancy(c: u8) -> i8 {
    match c {
        FREE => 0,
        INSCRIBED => 99,
        LETHAL => 100,
        UNKNOWN => -1,
        // 1 + 97·251/251 = 98 at most: fits.
        c => (1 + 97 * (u32::from(c) - 1) / 251) as i8,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Nav2's table by hand: 1 → 1, 252 → 1 + 97·251/251 = 98, 128 → 1 + 97·127/251 = 50.08.
    #[test]
    fn occupancy_follows_nav2s_translation() {
        assert_eq!(occupancy(FREE), 0);
        assert_eq!(occupancy(1), 1);
        assert_eq!(occupancy(128), 50);
        assert_eq!(occupancy(252), 98);
        assert_eq!(occupancy(INSCRIBED), 99);
        assert_eq!(occupancy(LETHAL), 100);
        assert_eq!(occupancy(UNKNOWN), -1);
        // Order is kept: more cost is never less occupied.
        assert!((1..=254u8).all(|c| occupancy(c) >= occupancy(c - 1)));
    }

    const R40: Inflation = Inflation::paper(0.40);

    /// Eq. (1) by hand, r = 0.40 m, factor 1: `⌊254·e^(−(d − r))⌋`.
    #[test]
    fn eq1_by_hand() {
        // d − r = 0.5 m: 254·e^−0.5 = 154.06.
        assert_eq!(R40.cost_at(0.90), 154);
        // d − r = 1 m: 254·e^−1 = 93.44.
        assert_eq!(R40.cost_at(1.40), 93);
        // d − r = 2 m: 254·e^−2 = 34.37.
        assert_eq!(R40.cost_at(2.40), 34);
        // d − r = 5.5 m: 254·e^−5.5 = 1.038; 5.54 m: 0.9985.
        assert_eq!(R40.cost_at(5.90), 1);
        assert_eq!(R40.cost_at(0.40 + 5.54), 0);
        assert_eq!(R40.cost_at(20.0), 0);
        // Factor 2 halves the decay length: d − r = 0.5 m gives 254·e^−1 = 93.
        let f2 = Inflation { factor: 2.0, ..R40 };
        assert_eq!(f2.cost_at(0.90), 93);
    }

    /// Read backwards, a cost bounds its cell's distance from below, tightly: every distance
    /// that eq. (1) gives that cost is above the bound, and just past it (beyond the cap) the
    /// cost is no higher. By hand: cost 93 (d − r from 0.99 m to 1.01 m) is more than
    /// 0.40 + ln(254/94) = 1.394 m away.
    #[test]
    fn distance_above_bounds_a_cost_from_below() {
        let b93 = R40.distance_above(93).unwrap();
        assert!(
            (b93 - (0.40 + (254.0f64 / 94.0).ln())).abs() < 2e-6,
            "{b93}"
        );
        assert!(b93 < 1.40 && R40.cost_at(b93 + 2e-6) == 93);
        assert_eq!(R40.distance_above(INSCRIBED), None);
        assert_eq!(R40.distance_above(LETHAL), None);
        assert_eq!(R40.distance_above(UNKNOWN), None);
        assert_eq!(Inflation { factor: 0.0, ..R40 }.distance_above(10), None);
        for law in [
            R40,
            Inflation {
                factor: 2.5,
                ..Inflation::paper(0.49)
            },
            Inflation {
                cost_max: 101,
                ..R40
            },
            Inflation { cost_max: 2, ..R40 },
        ] {
            for k in 0..200_000 {
                let d = k as f64 * 5e-5;
                let c = law.cost_at(d);
                let Some(bound) = law.distance_above(c) else {
                    assert!(c >= INSCRIBED, "{law:?} at {d}: cost {c}");
                    continue;
                };
                assert!(bound < d, "{law:?}: cost {c} at {d}, bound {bound}");
                if c < INSCRIBED - 1 && bound > law.radius_m {
                    assert!(
                        law.cost_at(bound + 2e-6) <= c,
                        "{law:?}: cost {c}, bound {bound}"
                    );
                }
            }
        }
    }

    #[test]
    fn top_of_the_scale_follows_costmap_2d() {
        let r = R40.radius_m;
        assert_eq!(R40.cost_at(0.0), LETHAL);
        assert_eq!(R40.cost_at(0.05), INSCRIBED);
        assert_eq!(R40.cost_at(r), INSCRIBED);
        // Just beyond r eq. (1) gives 253.99…: capped one below inscribed.
        assert_eq!(R40.cost_at(r + 1e-9), 252);
        // 254·e^−x < 253 from x = ln(254/253) = 0.00394 on, 252 from x = 0.00791.
        assert_eq!(R40.cost_at(r + 0.006), 252);
        assert_eq!(R40.cost_at(r + 0.009), 251);
    }

    #[test]
    fn scaled_top() {
        // cost_max 101: ⌊100·e^−0.5⌋ = 60.
        let c101 = Inflation {
            cost_max: 101,
            ..R40
        };
        assert_eq!(c101.cost_at(0.9), 60);
        assert_eq!(c101.cost_at(0.3), INSCRIBED);
        let c1 = Inflation { cost_max: 1, ..R40 };
        assert_eq!(c1.cost_at(0.9), 0);
    }

    #[test]
    fn reach_is_where_the_cost_reaches_zero() {
        let reach = R40.reach_m();
        assert!((reach - (0.4 + 254f64.ln())).abs() < 1e-12);
        assert!((reach - 5.937).abs() < 1e-3);
        assert_eq!(R40.cost_at(reach - 1e-6), 1);
        assert_eq!(R40.cost_at(reach + 1e-6), 0);
    }

    #[test]
    fn threshold_is_eq1_beyond_the_radius() {
        // 254·e^−0.5 = 154.06, whatever r is.
        assert_eq!(R40.threshold_beyond_radius(0.50), 154);
        assert_eq!(Inflation::paper(0.45).threshold_beyond_radius(0.50), 154);
        // 254·e^−0.1 = 229.83: the planner's default clearance.
        assert_eq!(R40.threshold_beyond_radius(0.10), 229);
        assert_eq!(R40.threshold_beyond_radius(-0.1), INSCRIBED);
    }

    #[test]
    fn validate_refuses_what_eq1_cannot_use() {
        assert!(R40.validate().is_ok());
        assert!(Inflation::default().validate().is_err());
        for bad in [
            Inflation { factor: 0.0, ..R40 },
            Inflation {
                factor: f64::NAN,
                ..R40
            },
            Inflation {
                radius_m: -0.1,
                ..R40
            },
            Inflation {
                radius_m: f64::INFINITY,
                ..R40
            },
            Inflation { cost_max: 1, ..R40 },
        ] {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
    }
}
