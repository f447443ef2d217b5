//! Eq. (1) of the paper, and its table over squared cell distances.

use msgs::cost;

/// The cost of a cell whose centre is `d_m` from the nearest lethal cell, eq. (1):
/// `e^(−factor·max(0, d − r)) · (cost_max − 1)` with `cost_max = 255`.
///
/// Eq. (1) saturates at `cost_max − 1 = 254` for `d ≤ r`. We follow costmap_2d's conventions for
/// the top of the scale: the lethal cell itself (`d = 0`) is [`cost::LETHAL`] (254), a cell within
/// the inflation radius (`0 < d ≤ r`) is [`cost::INSCRIBED`] (253), and beyond it eq. (1) is
/// truncated to an integer and capped at 252, so that cost order matches distance order.
///
/// `factor` is in 1/m (the paper uses 1); `d_m` and `r_m` in metres.
pub fn inflation_cost(d_m: f64, r_m: f64, factor: f64) -> u8 {
    inflation_cost_scaled(d_m, r_m, factor, u8::MAX)
}

/// Eq. (1) with a chosen top of the scale `cost_max` (the paper's value is 255, which makes this
/// [`inflation_cost`]).
///
/// `d ≤ 0` is [`cost::LETHAL`], `0 < d ≤ r` is [`cost::INSCRIBED`] whatever `cost_max` is (these
/// two are costmap_2d's fixed codes); beyond `r` the cost is `⌊e^(−factor·(d − r))·(cost_max − 1)⌋`
/// capped at 252 (one below inscribed). With `cost_max < 2` every cell beyond `r` costs 0.
pub fn inflation_cost_scaled(d_m: f64, r_m: f64, factor: f64, cost_max: u8) -> u8 {
    if d_m <= 0.0 {
        return cost::LETHAL;
    }
    if d_m <= r_m {
        return cost::INSCRIBED;
    }
    let scale = f64::from(cost_max.saturating_sub(1));
    let c = (-factor * (d_m - r_m)).exp() * scale;
    (c.floor() as u8).min(cost::INSCRIBED - 1)
}

/// The distance from an obstacle beyond which eq. (1) gives cost 0: `r + ln(cost_max − 1)/factor`,
/// m (≈ r + 5.54 m with the paper's factor 1 and cost_max 255). Infinite if `factor ≤ 0`.
pub fn inflation_reach_m(r_m: f64, factor: f64, cost_max: u8) -> f64 {
    if factor <= 0.0 {
        return f64::INFINITY;
    }
    let scale = f64::from(cost_max.saturating_sub(1)).max(1.0);
    r_m + scale.ln() / factor
}

/// The highest cost a path may enter to keep `safe_distance_m` from obstacles: eq. (1) evaluated
/// at that distance. Cells costing more than this are closer than `safe_distance_m`.
pub fn cost_threshold(safe_distance_m: f64, r_m: f64, factor: f64) -> u8 {
    inflation_cost(safe_distance_m, r_m, factor)
}

/// Eq. (1) tabulated over the squared distance between cell centres, in cells²: entry `k` is
/// [`inflation_cost_scaled`] at `√k · resolution`. Beyond the table the cost is 0.
///
/// Distances between cell centres are `√k` cells for integer `k`, so the table is exact, and the
/// inflation costs one lookup per cell.
#[derive(Debug, Clone)]
pub(crate) struct CostTable {
    costs: Vec<u8>,
}

impl CostTable {
    /// The table for radius `r_m`, at `resolution_m`, for squared distances up to `max_d2` cells².
    pub(crate) fn new(r_m: f64, factor: f64, cost_max: u8, resolution_m: f64, max_d2: u64) -> Self {
        let mut costs = Vec::new();
        for k in 0..=max_d2 {
            let d_m = (k as f64).sqrt() * resolution_m;
            let c = inflation_cost_scaled(d_m, r_m, factor, cost_max);
            if c == cost::FREE && d_m > r_m {
                // Eq. (1) does not increase with d: every farther entry is 0 too.
                break;
            }
            costs.push(c);
        }
        Self { costs }
    }

    /// The cost of a cell `√d2` cells from the nearest lethal cell.
    #[inline]
    pub(crate) fn cost(&self, d2: u32) -> u8 {
        self.costs.get(d2 as usize).copied().unwrap_or(cost::FREE)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Eq. (1) by hand, r = 0.40 m, factor 1: `⌊254·e^(−(d − r))⌋`.
    #[test]
    fn eq1_by_hand() {
        let r = 0.40;
        // d − r = 0.5 m: 254·e^−0.5 = 154.06.
        assert_eq!(inflation_cost(0.90, r, 1.0), 154);
        // d − r = 1 m: 254·e^−1 = 93.44.
        assert_eq!(inflation_cost(1.40, r, 1.0), 93);
        // d − r = 2 m: 254·e^−2 = 34.37.
        assert_eq!(inflation_cost(2.40, r, 1.0), 34);
        // d − r = 5.5 m: 254·e^−5.5 = 1.038; 5.54 m: 0.9985.
        assert_eq!(inflation_cost(5.90, r, 1.0), 1);
        assert_eq!(inflation_cost(r + 5.54, r, 1.0), 0);
        assert_eq!(inflation_cost(20.0, r, 1.0), 0);
        // Factor 2 halves the decay length: d − r = 0.5 m gives 254·e^−1 = 93.
        assert_eq!(inflation_cost(0.90, r, 2.0), 93);
    }

    #[test]
    fn top_of_the_scale_follows_costmap_2d() {
        let r = 0.40;
        assert_eq!(inflation_cost(0.0, r, 1.0), cost::LETHAL);
        assert_eq!(inflation_cost(0.05, r, 1.0), cost::INSCRIBED);
        assert_eq!(inflation_cost(r, r, 1.0), cost::INSCRIBED);
        // Just beyond r eq. (1) gives 253.99…: capped one below inscribed.
        assert_eq!(inflation_cost(r + 1e-9, r, 1.0), 252);
        // 254·e^−x < 253 from x = ln(254/253) = 0.00394 on, 252 from x = 0.00791.
        assert_eq!(inflation_cost(r + 0.006, r, 1.0), 252);
        assert_eq!(inflation_cost(r + 0.009, r, 1.0), 251);
    }

    #[test]
    fn scaled_top() {
        // cost_max 101: ⌊100·e^−0.5⌋ = 60.
        assert_eq!(inflation_cost_scaled(0.9, 0.4, 1.0, 101), 60);
        assert_eq!(
            inflation_cost_scaled(0.9, 0.4, 1.0, 255),
            inflation_cost(0.9, 0.4, 1.0)
        );
        assert_eq!(inflation_cost_scaled(0.3, 0.4, 1.0, 101), cost::INSCRIBED);
        assert_eq!(inflation_cost_scaled(0.9, 0.4, 1.0, 1), 0);
    }

    #[test]
    fn reach_is_where_the_cost_reaches_zero() {
        let reach = inflation_reach_m(0.4, 1.0, 255);
        assert!((reach - (0.4 + 254f64.ln())).abs() < 1e-12);
        assert!((reach - 5.937).abs() < 1e-3);
        assert_eq!(inflation_cost(reach - 1e-6, 0.4, 1.0), 1);
        assert_eq!(inflation_cost(reach + 1e-6, 0.4, 1.0), 0);
    }

    #[test]
    fn threshold_is_eq1_at_the_safe_distance() {
        assert_eq!(cost_threshold(0.90, 0.40, 1.0), 154);
        assert_eq!(cost_threshold(0.30, 0.40, 1.0), cost::INSCRIBED);
    }

    #[test]
    fn table_matches_the_function() {
        let t = CostTable::new(0.4, 1.0, 255, 0.05, 2 * 199 * 199);
        for k in 0..20_000u32 {
            let d = (k as f64).sqrt() * 0.05;
            assert_eq!(t.cost(k), inflation_cost(d, 0.4, 1.0), "k = {k}");
        }
        // 18 cells = 0.90 m.
        assert_eq!(t.cost(18 * 18), 154);
        assert_eq!(t.cost(u32::MAX), 0);
        // It stops at the reach: (5.94 / 0.05)² ≈ 14 100 entries.
        assert!(
            t.costs.len() < 14_200 && t.costs.len() > 14_000,
            "{}",
            t.costs.len()
        );
    }
}
