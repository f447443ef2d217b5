//! The whole stack, put together: the registry of every built-in operator, and the fleet
//! manager's process loop. The `forkflow` binary parses its arguments, calls these and prints;
//! tests call them directly, without the binary's crate.
//!
//! The in-process harness is here too: one scenario through a graph ([`run_scenario`]), a
//! fleet of forklifts in one world under the fleet manager ([`run_fleet`]), a graph on the
//! virtual CAN bus ([`run_rehearsal`]); the replay executor ([`replay`]); and the fleet-file
//! launcher ([`fleet_file`]: the manager and every forklift as its own processes).
#![warn(missing_docs)]

pub mod bench;
pub mod fleet_file;
pub mod fleet_manager;
pub mod fleet_sim;
pub mod rehearsal;
pub mod replay;
pub mod scenario;

pub use fleet_sim::{FleetRun, FleetSim, ForkliftRun, run_fleet};
pub use rehearsal::{Rehearsal, run_rehearsal};
pub use scenario::{NodeTimes, ScenarioRun, run_scenario};

use flow::Registry;

/// Every built-in operator a dataflow file may name; each is either pure to build or has a
/// checker that tries its parameters without its I/O ([`flow::Check`], what `forkflow check`
/// runs).
pub fn registry() -> Registry {
    let mut r = Registry::new();
    lidar::operator::register(&mut r);
    costmap::operator::register(&mut r);
    planner::operator::register(&mut r);
    clmpc::operator::register(&mut r);
    fsm::operator::register(&mut r);
    monitor::register(&mut r);
    safety::operator::register(&mut r);
    safety::rogue::register(&mut r);
    route::operator::register(&mut r);
    sim_bridge::register(&mut r);
    can_rehearsal::register(&mut r);
    sick::register(&mut r);
    ros2_bridge::register(&mut r);
    localization::operator::register(&mut r);
    runtime::fleet_link::register(&mut r);
    r
}
