//! Lidar ingest: one [`msgs::LaserScan`] and the robot's pose become a [`msgs::ObstaclePoints`]
//! in the map (or odometry) frame, ready for the costmap's obstacle layer (paper section 2.1).
//!
//! - `hits`: endpoints of beams with a valid return;
//! - `free`: endpoints, at the clearing range, of beams that saw nothing, so the costmap can
//!   clear the rays of obstacles that have gone (the dynamic obstacle of Figure 15);
//! - returns that fall on the robot itself — chassis, forks, load — are dropped, with the body
//!   box of section 2.2 / Figure 6 picked by whether the forks are loaded;
//! - NaN and too-short readings are dropped; every drop is counted by cause ([`ScanStats`]).
//!
//! The algorithm is [`LidarIngest::step`]; it has no clock and no I/O. [`pose_at`] and
//! [`interpolate_pose`] bring an odometry pose to the scan's stamp.
#![warn(missing_docs)]

mod ingest;
pub mod operator;
mod params;
mod pose;

pub use ingest::{LidarIngest, ScanContext, ScanError, ScanStats, ScanTotals};
pub use params::{LidarParams, Load, ParamsError};
pub use pose::{interpolate_pose, pose_at};
