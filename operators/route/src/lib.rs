//! The `route` operator: drives a route of the factory's road network ([`roadmap`]) leg by leg
//! through the local stack, alone (from one node to another, backing out of a closed corridor
//! and routing around it) or under a fleet manager's orders.
//!
//! The decisions are the [`Executive`]'s, a state machine of plain values (no clock, no I/O, no
//! transport): poses, FSM states, fork states and a fleet manager's orders in, missions, fork
//! commands, progress and log lines out ([`Action`]); the missions are built by [`legs`].
//! [`operator`] is the adapter to `flow::Operator`: it converts messages and carries the
//! actions out.
#![warn(missing_docs)]

mod executive;
pub mod legs;
pub mod operator;
mod params;
#[cfg(test)]
mod testmap;

pub use executive::{Action, Executive, ForksReport, FsmReport, Pose};
pub use params::RouteParams;
