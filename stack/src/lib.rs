//! The whole stack, put together: the registry of every built-in operator, and the fleet
//! manager's process loop. The `forkflow` binary parses its arguments, calls these and prints;
//! tests call them directly, without the binary's crate.
//!
//! What still runs a graph from elsewhere (the in-process harness in `sim-bridge`, the replay
//! executor and the fleet-file launcher in the cli) moves here in turn.
#![warn(missing_docs)]

pub mod bench;
pub mod fleet_manager;

use flow::Registry;

/// Every built-in operator a dataflow file may name.
pub fn registry() -> Registry {
    let mut r = Registry::new();
    lidar::operator::register(&mut r);
    costmap::operator::register(&mut r);
    planner::operator::register(&mut r);
    clmpc::operator::register(&mut r);
    fsm::operator::register(&mut r);
    monitor::register(&mut r);
    route::operator::register(&mut r);
    sim_bridge::register(&mut r);
    can_rehearsal::register(&mut r);
    runtime::fleet_link::register(&mut r);
    r
}
