//! The forkflow stack in ROS 2, without a ROS installation: the `ros2_bridge` operator is a zenoh
//! client of a ROS 2 system's router (rmw_zenohd) that speaks ROS 2's own zenoh middleware,
//! rmw_zenoh, so `ros2 topic echo`, RViz and ROS 2 drivers see forkflow as one more ROS 2 node.
//!
//! - [`cdr`]: the ROS 2 messages (LaserScan, Odometry, Path, Twist, OccupancyGrid, TFMessage,
//!   String) and their CDR encoding;
//! - [`rmw`]: rmw_zenoh's keys, liveliness tokens, attachments and type hashes;
//! - [`names`]: ROS 2 names, checked as rcl checks them;
//! - [`convert`]: the stack's messages as ROS 2's and a ROS 2 scan as the stack's;
//! - [`bridge`]: the node's publishers, its scan subscription, the counts of what it dropped;
//! - [`operator`]: the `ros2_bridge` dataflow operator.
#![warn(missing_docs)]

pub mod bridge;
pub mod cdr;
pub mod convert;
pub mod names;
pub mod operator;
pub mod params;
pub mod rmw;

pub use operator::register;
