//! The ports of a bridge: what the stack sends the forklift and what it gets back. Every bridge
//! (`sim_bridge`, `can_bridge`) offers exactly these, so a graph swaps one for the other.

use msgs::{In, MsgKind, Out, Port};

/// What a bridge takes: the drive command (required), and for the picture and the forks the
/// FSM's state, the planner's path and the mission source's fork commands.
pub const INPUTS: &[Port] = &[
    Port::required("cmd", MsgKind::DriveCmd),
    Port::optional("state", MsgKind::FsmState),
    Port::optional("path", MsgKind::Path),
    Port::optional("forks", MsgKind::Forks),
];

/// What a bridge gives: the localized pose, the odometry, the scan (all required), and the
/// forks' state.
pub const OUTPUTS: &[Port] = &[
    Port::required("pose", MsgKind::Odometry),
    Port::required("odom", MsgKind::Odometry),
    Port::required("scan", MsgKind::Scan),
    Port::optional("forks", MsgKind::Forks),
];

/// Input: the drive command.
pub const CMD: In = In::of(INPUTS, "cmd");
/// Input: the FSM's state.
pub const STATE: In = In::of(INPUTS, "state");
/// Input: the planner's path.
pub const PATH: In = In::of(INPUTS, "path");
/// Input: the fork command.
pub const FORKS_CMD: In = In::of(INPUTS, "forks");
/// Output: the localized pose.
pub const POSE: Out = Out::of(OUTPUTS, "pose");
/// Output: the odometry.
pub const ODOM: Out = Out::of(OUTPUTS, "odom");
/// Output: the scan.
pub const SCAN: Out = Out::of(OUTPUTS, "scan");
/// Output: the forks' state.
pub const FORKS: Out = Out::of(OUTPUTS, "forks");
