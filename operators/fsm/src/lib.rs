//! The navigation finite-state machine of section 4.2.3 of the paper: Idle, Rotate, Move,
//! Avoid, Stop, Arrived ([`msgs::NavState`]), and Forks for the mission steps at a station.
//!
//! [`Fsm::step`] takes one [`FsmInput`] — plain values from the latest messages: the stamp, the
//! pose in the map frame, the mission, the blocked/clear measure along the corridor centre
//! ([`PathAhead`], which [`path_ahead`] reads from a costmap), the planner's and the tracker's
//! last statuses — and returns an [`FsmOutput`]: the state, the [`Transition`] made with its
//! [`Cause`], and what the rest of the stack should do ([`Command`]: hold, turn in place, or
//! track the corridor centre or the planner's path; whether the planner runs).
//! [`FsmOutput::to_msg`] gives the [`msgs::FsmState`] to publish.
//!
//! No clock, no I/O: the same inputs give the same outputs.
#![warn(missing_docs)]

mod ahead;
mod cause;
mod corridor;
mod input;
mod machine;
pub mod operator;
mod params;

pub use ahead::path_ahead;
pub use cause::{Backout, Cause, MissionError, Transition};
pub use input::{FsmInput, Localization, PathAhead, Stamped};
pub use machine::{Command, Fsm, FsmOutput, InputError, Reference, RotateCmd};
pub use params::{FsmParams, ParamsError};
