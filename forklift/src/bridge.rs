//! The ports of a bridge: what the stack sends the forklift and what it gets back. Every bridge
//! (`sim_bridge`, `can_bridge`) offers exactly these, so a graph swaps one for the other.

use msgs::{MsgKind, Port};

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
