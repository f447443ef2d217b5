//! The fleet manager: assigns corridor access to forklifts so that no two meet head-on in a
//! single-lane corridor, none follows another closer than a safe gap, none share an
//! intersection, and the fleet never deadlocks; plus a graph-level fleet simulation, an
//! independent conflict checker, and the fleet benchmark.
//!
//! - The reservation table (private) — a space-time reservation table: per resource (every node; every
//!   physical corridor, a single-lane corridor driven both ways being one resource) the time
//!   intervals robots hold it.
//! - [`FleetManager`] — prioritised planning against that table: each request is routed, then
//!   timed with a safe-interval search along the route (waiting only at the start, at holding
//!   points and at the stations it dwells at), and granted all or nothing; the final node stays
//!   held until the robot's next grant.
//! - [`Exec`] — carries grants out with robots that are late: each resource's holds in the
//!   timetable's order, a robot driving only as far as the resources it may take.
//! - [`Dispatcher`] — the manager's side of a fleet at work: missions asked for in turn,
//!   granted, carried out by [`Exec`], orders kept up to date from progress, waits recorded.
//! - [`check()`] — replays trajectories and counts head-on meetings, shared nodes and
//!   too-close followers, knowing nothing of the table.
//! - [`sim`] — robots serving random pick → drop missions, through the manager or with
//!   collisions ignored.
//! - [`bench()`] — the `forkflow bench fleet` table.
#![warn(missing_docs)]

pub mod bench;
pub mod check;
pub mod dispatch;
pub mod exec;
pub mod manager;
pub mod sim;
mod table;

pub use bench::{BenchConfig, BenchRow, bench, bench_case};
pub use check::{Conflicts, Drive, Trajectory, check};
pub use dispatch::{Dispatcher, Wait};
pub use exec::Exec;
pub use manager::{FleetError, FleetManager, Grant, Pass, Place, Safety, Segment, Stop};
pub use sim::{Mode, SimConfig, SimOutcome, SimReport};
