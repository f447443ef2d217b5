//! The safety layer: the last stage before the bridge, and one that trusts none of the others.
//!
//! It reads the raw scan (not the costmap), the bridge's odometry and forks, and the tracker's
//! command, and passes the command on, slower, or as zero:
//!
//! - **Protective field** ([`Field::protective`]): the footprint swept over the way to
//!   standstill — the reaction time at the current speed and yaw rate, then each braking at its
//!   deceleration (`|v|·t_react + v²/(2·a_brake)` along the path) — grown by a margin ahead and
//!   at the sides. An object inside it (at least `min_returns` returns): the command is zero at
//!   once, and the stop holds until the field has been clear for a hold time ([`Guard`]).
//! - **Warning field** ([`Field::warning`]): the same sweep `warning_s` longer. An object inside:
//!   the speed is capped.
//! - **Limits** ([`Limits`], per load state): speed, reverse speed, yaw rate, and how fast
//!   either may grow (braking is never limited).
//! - **Blind** driving (where the scanner does not see the field's leading edge, as when a front
//!   scanner reverses): the speed is capped.
//! - **Stale** inputs (the command, scan or odometry older than `stale_s`; the emergency-stop
//!   report, once heard): zero.
//! - **Emergency stop** (the drive's stop circuit, `msgs::EmergencyStop` from the bridge): zero
//!   while engaged and after, until the truck's reset button is pressed once it is released
//!   (`forklift::estop`). Nothing restarts the truck on its own.
//!
//! Every decision says what it did and why ([`Decision`], `msgs::SafetyStatus`). The field
//! geometry is checked by a property test against a brute-force braking simulation
//! (`tests/field.rs`).
#![warn(missing_docs)]

pub mod field;
mod guard;
pub mod operator;
mod params;
pub mod rogue;

pub use field::{Field, sees, to_body_points};
pub use guard::{Decision, Guard, Situation};
pub use params::{Limits, ParamsError, SafetyParams};
