//! The planner's tunables, checked once at construction.

use msgs::cost;
use serde::{Deserialize, Serialize};

/// The heuristic `h` that orders the search.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Heuristic {
    /// Eq. (2) of the paper: the Manhattan distance from the node to the goal cell, in cells,
    /// times the mean traversal cost of the two cells (see [`crate::SearchSpace`] for the units).
    ///
    /// The Manhattan distance is longer than any path that uses diagonals, and the node's own
    /// cost may exceed the cost of the cells actually crossed, so this heuristic can overestimate
    /// (the paper says so): the search is faster than Dijkstra, but its path is not guaranteed to
    /// be the cheapest.
    #[default]
    Paper,
    /// `h = 0`: Dijkstra's algorithm, optimal for the cost model, slow. The reference to compare
    /// against.
    Dijkstra,
}

/// The planner's tunables. Every length is in metres, measured on the ground in the grid's frame.
///
/// The defaults fit the paper's forklift (0.80 m wide) in its 3 m corridor at 0.05 m per cell.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlannerParams {
    /// Inflation radius `r` of eq. (1), m: the radius the costmap inflated obstacles with (a value
    /// that covers the robot's half width, section 2.2). Default 0.45 m. Must match the costmap's.
    pub inflation_radius_m: f64,
    /// Decay `factor` of eq. (1), 1/m. Default 1.0, as in the paper. Must match the costmap's.
    pub inflation_factor: f64,
    /// Clearance the control point keeps from the nearest obstacle cell, m. The cost threshold is
    /// eq. (1) evaluated at this distance (see [`PlannerParams::threshold`]): cells costing more
    /// are never entered. Default 0.55 m (0.10 m beyond the default `r`, threshold 229).
    pub safe_distance_m: f64,
    /// The "region near the goal": the search stops at the first cell whose centre is within this
    /// distance of the goal (the goal's own cell always counts), m. Default 0.25 m.
    pub goal_tolerance_m: f64,
    /// Heuristic, default [`Heuristic::Paper`] (eq. 2).
    pub heuristic: Heuristic,
    /// Traversal cost of a free cell, in cost units (a cell of costmap cost `c` costs
    /// `neutral_cost + c` per cell crossed). Larger values weigh length against clearance. Default
    /// 50 (Nav2's NavFn neutral cost). Range 1..=1000.
    pub neutral_cost: u32,
    /// Whether unknown cells ([`msgs::cost::UNKNOWN`]) may be entered. If so, they cost as much as
    /// a cell at the threshold, so known free space is preferred. Default false: an autonomous
    /// forklift does not drive where its sensors have not looked.
    pub allow_unknown: bool,
    /// Length of the box-blur window along the path, m (`2k + 1` cells with
    /// `k = round(window / 2 / resolution)`); 0 turns smoothing off. Default 1.0 m.
    pub smoothing_window_m: f64,
    /// A sub-target prefers cells at least this far from obstacles (costmap cost at most eq. (1)
    /// of this distance): the "low-cost cell" of section 2.3. Default 0.8 m.
    pub subtarget_clearance_m: f64,
    /// A sub-target must lie at least this far ahead of the start along the direction; if no
    /// reachable cell does, the result is [`msgs::PlanStatus::NoPath`]. Default 0.25 m.
    pub min_progress_m: f64,
    /// Most nodes expanded in one call; past it the search stops and a sub-target is chosen among
    /// the cells reached so far. Default 200 000 (more than the 160 000 cells a grid can hold).
    pub max_expansions: u32,
}

impl Default for PlannerParams {
    fn default() -> Self {
        Self {
            inflation_radius_m: 0.45,
            inflation_factor: 1.0,
            safe_distance_m: 0.55,
            goal_tolerance_m: 0.25,
            heuristic: Heuristic::Paper,
            neutral_cost: 50,
            allow_unknown: false,
            smoothing_window_m: 1.0,
            subtarget_clearance_m: 0.8,
            min_progress_m: 0.25,
            max_expansions: 200_000,
        }
    }
}

/// A parameter is out of its range.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("planner parameter `{name}` = {value} is out of range: {expected}")]
pub struct ParamsError {
    /// The field's name.
    pub name: &'static str,
    /// Its value.
    pub value: f64,
    /// What was expected.
    pub expected: &'static str,
}

impl PlannerParams {
    /// Checks every field; the planner refuses parameters that fail.
    pub fn validate(&self) -> Result<(), ParamsError> {
        let non_negative = [
            ("inflation_radius_m", self.inflation_radius_m),
            ("safe_distance_m", self.safe_distance_m),
            ("goal_tolerance_m", self.goal_tolerance_m),
            ("smoothing_window_m", self.smoothing_window_m),
            ("subtarget_clearance_m", self.subtarget_clearance_m),
            ("min_progress_m", self.min_progress_m),
        ];
        for (name, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ParamsError {
                    name,
                    value,
                    expected: "a finite value >= 0",
                });
            }
        }
        let f = self.inflation_factor;
        if !(f.is_finite() && f > 0.0) {
            return Err(ParamsError {
                name: "inflation_factor",
                value: f,
                expected: "a finite value > 0",
            });
        }
        if !(1..=1000).contains(&self.neutral_cost) {
            let value = f64::from(self.neutral_cost);
            return Err(ParamsError {
                name: "neutral_cost",
                value,
                expected: "1..=1000",
            });
        }
        if self.max_expansions == 0 {
            return Err(ParamsError {
                name: "max_expansions",
                value: 0.0,
                expected: "> 0",
            });
        }
        Ok(())
    }

    /// The highest costmap cost the path may enter: eq. (1) at `safe_distance_m`
    /// ([`costmap::cost_threshold`]), capped at `INSCRIBED − 1` = 252 so that inscribed and lethal
    /// cells are never entered, whatever the safe distance.
    pub fn threshold(&self) -> u8 {
        let t = costmap::cost_threshold(
            self.safe_distance_m,
            self.inflation_radius_m,
            self.inflation_factor,
        );
        t.min(cost::INSCRIBED - 1)
    }

    /// The highest cost of a "low-cost" sub-target cell: eq. (1) at `subtarget_clearance_m`, and
    /// never above [`PlannerParams::threshold`].
    pub fn low_cost_bound(&self) -> u8 {
        let c = costmap::inflation_cost(
            self.subtarget_clearance_m,
            self.inflation_radius_m,
            self.inflation_factor,
        );
        c.min(self.threshold())
    }

    /// The rule that says which cells the path may touch.
    pub fn traversability(&self) -> Traversability {
        Traversability {
            threshold: self.threshold(),
            allow_unknown: self.allow_unknown,
        }
    }
}

/// Which costmap cells a path may touch: cost at most `threshold`, and unknown cells only if
/// `allow_unknown`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Traversability {
    /// Highest cost allowed (at most 252).
    pub threshold: u8,
    /// Whether [`msgs::cost::UNKNOWN`] cells are allowed.
    pub allow_unknown: bool,
}

impl Traversability {
    /// Whether a cell of cost `c` may be entered.
    #[inline]
    pub fn allows(self, c: u8) -> bool {
        c <= self.threshold || (c == cost::UNKNOWN && self.allow_unknown)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_threshold_is_eq1_at_the_safe_distance() {
        let p = PlannerParams::default();
        // 254 · e^(−(0.55 − 0.45)) = 229.83 → 229.
        assert_eq!(p.threshold(), 229);
        // 254 · e^(−(0.8 − 0.45)) = 178.99 → 178.
        assert_eq!(p.low_cost_bound(), 178);
        assert!(p.validate().is_ok());
    }

    #[test]
    fn threshold_never_admits_inscribed_or_lethal() {
        let p = PlannerParams {
            safe_distance_m: 0.0,
            ..PlannerParams::default()
        };
        assert_eq!(p.threshold(), 252);
        let t = p.traversability();
        assert!(t.allows(252) && !t.allows(cost::INSCRIBED) && !t.allows(cost::LETHAL));
        assert!(!t.allows(cost::UNKNOWN));
        let t = PlannerParams {
            allow_unknown: true,
            ..p
        }
        .traversability();
        assert!(t.allows(cost::UNKNOWN) && !t.allows(cost::LETHAL));
    }

    #[test]
    fn bad_params_are_refused() {
        let bad = PlannerParams {
            goal_tolerance_m: f64::NAN,
            ..PlannerParams::default()
        };
        assert_eq!(bad.validate().map_err(|e| e.name), Err("goal_tolerance_m"));
        let bad = PlannerParams {
            neutral_cost: 0,
            ..PlannerParams::default()
        };
        assert_eq!(bad.validate().map_err(|e| e.name), Err("neutral_cost"));
        let bad = PlannerParams {
            inflation_factor: 0.0,
            ..PlannerParams::default()
        };
        assert_eq!(bad.validate().map_err(|e| e.name), Err("inflation_factor"));
    }
}
