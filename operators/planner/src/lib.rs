//! The local path planner of section 2.3 of the paper: A* over the inflated costmap, from the
//! robot to the next waypoint, inside the corridor.
//!
//! - [`SearchSpace`] is the graph: cells at or below a cost threshold derived from a safe distance
//!   through eq. (1) ([`PlannerParams::threshold`]), forward-only along the corridor direction,
//!   4-neighbours plus the diagonals that point along it, step cost `length × (neutral + cost)`,
//!   and the heuristic of eq. (2) ([`Heuristic::Paper`]) or none ([`Heuristic::Dijkstra`]).
//! - [`Planner`] runs A* on it with flat, reused buffers (a stamped node array and a binary heap
//!   of `u32` indices: no hashing, no allocation per call once warm), stops in the region near the
//!   goal, falls back to a reachable low-cost sub-target when the goal cannot be reached, and
//!   box-blurs the path without letting the blur touch a blocked cell.
//! - [`fill_path`] turns a [`PlanResult`] into the [`msgs::Path`] the tracker follows.
//!
//! - [`LocalPlanner`] is A* under its replan policy ([`ReplanPolicy`]): one path per FSM state,
//!   a good path held, a new one started with a lead-in and aimed at a waypoint ahead.
//!
//! Pure algorithm: no clock, no I/O. The dataflow adapter lives in `operator.rs`.
#![warn(missing_docs)]

pub mod operator;
mod params;
mod path;
mod planner;
pub mod pose;
pub mod replan;
mod smooth;
mod space;

pub use params::{Heuristic, ParamsError, PlannerParams, Traversability};
pub use path::{DEFAULT_PATH_SPACING_M, PathFillError, fill_path};
pub use planner::{PlanError, PlanRequest, PlanResult, Planner, plan};
pub use replan::{Known, LocalPlanner, ReplanPolicy};
pub use smooth::segment_clear;
pub use space::{CellIndex, DIAGONAL_STEP, MAX_SIDE, STRAIGHT_STEP, SearchSpace};
