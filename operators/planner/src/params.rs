//! The planner's tunables, checked once at construction.

use msgs::cost::{self, Inflation};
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
    /// Clearance the control point keeps beyond the inflation radius `r` of the grid it plans on,
    /// m: the cost threshold is eq. (1) at `r + safe_margin_m`, with the `r`, factor and
    /// `cost_max` the grid carries ([`msgs::CostGrid::inflation`]; see
    /// [`PlannerParams::threshold`]). Cells costing more are never entered. Default 0.10 m
    /// (threshold 229 with the paper's factor 1: 0.50 m from obstacles unloaded, 0.55 m loaded).
    pub safe_margin_m: f64,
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
    /// A sub-target prefers cells at least this far beyond the grid's `r` from obstacles
    /// (costmap cost at most eq. (1) of `r` + this): the "low-cost cell" of section 2.3. Default
    /// 0.35 m (cost 178: 0.75 m from obstacles unloaded, 0.80 m loaded).
    pub subtarget_margin_m: f64,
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
            safe_margin_m: 0.10,
            goal_tolerance_m: 0.25,
            heuristic: Heuristic::Paper,
            neutral_cost: 50,
            allow_unknown: false,
            smoothing_window_m: 1.0,
            subtarget_margin_m: 0.35,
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
            ("safe_margin_m", self.safe_margin_m),
            ("goal_tolerance_m", self.goal_tolerance_m),
            ("smoothing_window_m", self.smoothing_window_m),
            ("subtarget_margin_m", self.subtarget_margin_m),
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

    /// The highest cost the path may enter on a grid inflated by `law`: eq. (1) at
    /// `r + safe_margin_m` ([`Inflation::threshold_beyond_radius`]), capped at `INSCRIBED − 1` =
    /// 252 so that inscribed and lethal cells are never entered, whatever the margin.
    pub fn threshold(&self, law: &Inflation) -> u8 {
        law.threshold_beyond_radius(self.safe_margin_m)
            .min(cost::INSCRIBED - 1)
    }

    /// The highest cost of a "low-cost" sub-target cell on a grid inflated by `law`: eq. (1) at
    /// `r + subtarget_margin_m`, and never above [`PlannerParams::threshold`].
    pub fn low_cost_bound(&self, law: &Inflation) -> u8 {
        law.threshold_beyond_radius(self.subtarget_margin_m)
            .min(self.threshold(law))
    }

    /// The rule that says which cells of a grid inflated by `law` the path may touch.
    pub fn traversability(&self, law: &Inflation) -> Traversability {
        Traversability {
            threshold: self.threshold(law),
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
    fn default_threshold_is_eq1_beyond_the_grids_radius() {
        let p = PlannerParams::default();
        for r in [0.40, 0.45] {
            let law = Inflation::paper(r);
            // 254 · e^(−0.10) = 229.83 → 229, whatever r the grid was inflated with.
            assert_eq!(p.threshold(&law), 229);
            // 254 · e^(−0.35) = 178.99 → 178.
            assert_eq!(p.low_cost_bound(&law), 178);
        }
        // A steeper law (factor 2): 254 · e^(−0.2) = 207.96 → 207.
        let steep = Inflation {
            factor: 2.0,
            ..Inflation::paper(0.40)
        };
        assert_eq!(p.threshold(&steep), 207);
        assert!(p.validate().is_ok());
    }

    #[test]
    fn threshold_never_admits_inscribed_or_lethal() {
        let law = Inflation::paper(0.40);
        let p = PlannerParams {
            safe_margin_m: 0.0,
            ..PlannerParams::default()
        };
        assert_eq!(p.threshold(&law), 252);
        let t = p.traversability(&law);
        assert!(t.allows(252) && !t.allows(cost::INSCRIBED) && !t.allows(cost::LETHAL));
        assert!(!t.allows(cost::UNKNOWN));
        let t = PlannerParams {
            allow_unknown: true,
            ..p
        }
        .traversability(&law);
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
            safe_margin_m: -0.1,
            ..PlannerParams::default()
        };
        assert_eq!(bad.validate().map_err(|e| e.name), Err("safe_margin_m"));
    }
}
