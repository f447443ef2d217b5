//! The forklift, as every stage of the stack sees it: one definition of each fact.
//!
//! - [`Footprint`]: the body rectangle around the **control point** (the wheelbase centre: the
//!   origin of [`msgs::Frame::Base`], the point the planner's path and the tracker's lateral
//!   error are about), unloaded and loaded (paper, section 4.1 and Figure 6; `D_f`, `D_r`, `W` of
//!   eq. 4). The lidar filters it out of its scans, the costmap inflates by half its width, the
//!   tracker keeps its corners in the corridor, the simulator collides it and the road map sizes
//!   its corridors by the loaded one.
//! - [`side_clearance`]: the free space beside the straight body on a line through a cost grid
//!   (or any free-distance function) — what the tracker holds the corners to and what the
//!   planner asks of a path before it sends it.
//! - [`forks`]: how high the forks carry a bin and how fast they travel, for the drive controller
//!   and the simulated forklift alike.
//! - [`bridge`]: the ports every bridge (the simulated forklift, the CAN drive) offers, so a
//!   graph swaps one for the other, and how a sensor's mount on the truck is written in a
//!   bridge's parameters ([`bridge::MountParams`]).
//! - [`clock`]: the drive's clock at the moment a sensor's reading arrived, for its stamp (the
//!   SICK driver's scans, a ROS 2 driver's through the ROS 2 bridge).
//! - [`raytrace`]: exact walks through a [`msgs::CostGrid`] (Amanatides–Woo): the costmap's beam
//!   clearing and the free distance the planner and the tracker ask of the grid they are given.
//! - [`edt`]: the exact Euclidean distance transform of a grid (Felzenszwalb–Huttenlocher): the
//!   costmap's inflation distances and localization's likelihood field.
//!
//! Eq. (1), the cost law of the grid, lives with the grid: [`msgs::cost::Inflation`], whose
//! parameters every grid carries.
#![warn(missing_docs)]

pub mod bridge;
mod clearance;
pub mod clock;
pub mod edt;
pub mod estop;
mod footprint;
pub mod forks;
pub mod raytrace;

pub use clearance::{SideClearance, side_clearance, side_clearance_paired};

/// The deceleration the truck is sure to brake at, m/s² (the drive's own when told zero; the
/// simulated truck's `max_accel`). A safety field that assumes harder braking is shorter than the
/// truck's way to standstill.
pub const BRAKE_MPS2: f64 = 0.5;

/// The least time from a return appearing to the drive braking, s: a scan period (50 ms), the
/// command's tick to the bridge (50 ms) and the drive's lag (0.1 s).
pub const REACTION_S: f64 = 0.20;

/// Below this forward speed the truck counts as standing, m/s: a back-out or a turn in place
/// starts only from standing.
pub const STANDING_MPS: f64 = 0.05;
pub use footprint::{CORNER_ENLARGE, Footprint};
pub use raytrace::{Probes, free_distance, free_distance_until, free_distance_within};
