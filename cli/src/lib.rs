//! The `forkflow` command line: the registry of built-in operators and the commands.
//!
//! `main.rs` only parses and calls [`cli::run`]; every command is a function here.
#![warn(missing_docs)]

pub mod bench_fleet;
pub mod bench_monitoring;
pub mod cli;
pub mod dashboard;
pub mod fleet;
pub mod fleet_file;
pub mod foxglove;
pub mod record;
pub mod route;
pub mod run;
pub mod sim;
pub mod watch;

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
    ::route::operator::register(&mut r);
    sim_bridge::register(&mut r);
    can_bridge::register(&mut r);
    runtime::fleet_link::register(&mut r);
    r
}
