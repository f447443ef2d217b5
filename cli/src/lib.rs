//! The `forkflow` command line: the commands. The registry of built-in operators is
//! [`stack::registry`].
//!
//! `main.rs` only parses and calls [`cli::run`]; every command is a function here.
#![warn(missing_docs)]

pub mod bench_fleet;
pub mod bench_monitoring;
pub mod cli;
pub mod dashboard;
pub mod exit;
pub mod fleet;
pub mod fleet_file;
pub mod foxglove;
pub mod graph;
pub mod record;
pub mod route;
pub mod run;
pub mod sim;
pub mod watch;

pub use stack::registry;
