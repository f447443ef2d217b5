//! The forkflow simulator: a corridor world with walls and boxes (static or moving), a
//! differential-drive forklift with actuator lag and limits, a 2D lidar, wheel odometry and
//! localization, and ground-truth metrics that judge the stack from outside.
//!
//! The bridge drives a [`World`] in lockstep: each tick it sets the FSM state it saw
//! ([`World::set_nav_state`]), steps the physics with the last command ([`World::step`]), and
//! publishes what the sensors give ([`World::fill_scan`] when [`World::scan_due`],
//! [`World::odometry`], [`World::localization`]), stamped with sim time in nanoseconds. When
//! [`World::finished`] says so, [`World::report`] gives the verdict; [`render_svg`] and
//! [`write_csv`] turn the [`Trace`] into a picture and a table.
//!
//! ```no_run
//! # fn main() -> Result<(), config::Diagnostics> {
//! let scenario = sim::Scenario::load("sim/scenarios/right_obstacle.yml")?;
//! let mut world = sim::World::new(&scenario);
//! let mut scan = msgs::zeroed_box::<msgs::LaserScan>();
//! while world.finished().is_none() {
//!     if world.scan_due() {
//!         world.fill_scan(&mut scan);
//!     }
//!     world.step(0.01, msgs::Twist2 { v: 0.5, omega: 0.0 });
//! }
//! println!("{:?}", world.report(0.0));
//! # Ok(())
//! # }
//! ```
//!
//! Nothing here reads a clock or a file except [`Scenario::load`]; nothing depends on the
//! operators: the metrics come from the true motion, never from what the stack says of itself
//! (the FSM state is taken only to split time and distance by state).
#![warn(missing_docs)]

pub mod corridor;
pub mod generate;
pub mod geom;
pub mod lidar;
pub mod metrics;
mod noise;
pub mod params;
pub mod render;
pub mod robot;
pub mod scenario;
pub mod trace;
pub mod world;

pub use corridor::CorridorGeometry;
pub use lidar::Lidar;
pub use metrics::{
    LocalizationError, Metrics, Report, ReportRecovery, ReportState, StateChange, WatchdogStop,
};
pub use render::render_svg;
pub use scenario::{
    CorridorSpec, EmergencyStopScript, Expect, LidarParams, LocalizationNoise, Motion, Obstacle,
    OdometryNoise, RobotParams, Scenario, ScenarioRoute, Waypoint,
};
pub use trace::{Trace, TracePath, TraceSample, write_csv};
pub use world::{Outcome, World};
