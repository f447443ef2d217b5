//! The CAN bridge rehearsed on a simulated truck, kept out of `can-bridge` so that the truck's
//! driver never links the simulator.
//!
//! - [`drive`]: a simulated drive controller ([`SimDrive`]) on a bus, moving a [`sim::World`]:
//!   it checks every frame, stops the wheels when the heartbeat stops, obeys an emergency stop.
//! - [`plant`]: that drive, its virtual bus and its world as the [`can_bridge::Plant`] on the
//!   other side of the bridge's bus ([`SimPlant`]); [`bridge`] builds a rehearsal bridge, and
//!   [`register`] registers `can_bridge` with `bus: virtual` (and `bus: socketcan` as
//!   `can_bridge::register` does). A whole graph rehearsed in lockstep is
//!   `stack::run_rehearsal`.
#![warn(missing_docs)]

pub mod drive;
pub mod plant;

pub use drive::{DriveConfig, DriveStats, EStopButton, SimDrive};
pub use plant::{RehearsalBridge, SimPlant, bridge, build_bridge, register};
