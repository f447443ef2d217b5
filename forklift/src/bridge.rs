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
    Port::optional("safety", MsgKind::Safety),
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
/// Input: the safety layer's status (the simulator counts its interventions).
pub const SAFETY: In = In::of(INPUTS, "safety");
/// Output: the localized pose.
pub const POSE: Out = Out::of(OUTPUTS, "pose");
/// Output: the odometry.
pub const ODOM: Out = Out::of(OUTPUTS, "odom");
/// Output: the scan.
pub const SCAN: Out = Out::of(OUTPUTS, "scan");
/// Output: the forks' state.
pub const FORKS: Out = Out::of(OUTPUTS, "forks");

/// A command stamped this far ahead of the bridge's clock is still taken (two machines' clocks
/// and a tick's rounding), ns: 50 ms, one control period.
pub const FUTURE_TOLERANCE_NS: u64 = 50_000_000;

/// Why a bridge refused a drive command (dropped and counted; the previous one ages on).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refused {
    /// Stamped more than [`FUTURE_TOLERANCE_NS`] ahead of the bridge's clock.
    Future {
        /// How far ahead, ns.
        ahead_ns: u64,
    },
    /// Stamped before the last command taken.
    Older {
        /// How far before, ns.
        behind_ns: u64,
    },
}

impl std::fmt::Display for Refused {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Refused::Future { ahead_ns } => write!(
                f,
                "a command stamped {:.3} s ahead of the bridge's clock",
                *ahead_ns as f64 * 1e-9
            ),
            Refused::Older { behind_ns } => write!(
                f,
                "a command stamped {:.3} s before the last one",
                *behind_ns as f64 * 1e-9
            ),
        }
    }
}

/// How every bridge takes its drive commands and decides whether the latest is still fresh: by
/// the bridge's own clock, never by the command's word alone.
///
/// A command counts from the earlier of its stamp and its arrival (on the bridge's clock): one
/// that waited in a queue is as old as its stamp says, one stamped in the future (a clock ahead on
/// another machine, or `u64::MAX`) is no younger than its arrival, so it goes stale like any
/// other. Commands stamped beyond [`FUTURE_TOLERANCE_NS`] ahead, or before the last one taken,
/// are refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CommandGate {
    watchdog_ns: u64,
    /// (stamp, counts from) of the last command taken.
    last: Option<(u64, u64)>,
    refused: u64,
}

impl CommandGate {
    /// A gate whose commands stay fresh for `watchdog_ns`.
    pub const fn new(watchdog_ns: u64) -> Self {
        Self {
            watchdog_ns,
            last: None,
            refused: 0,
        }
    }

    /// A command stamped `stamp_ns` arrived at `now_ns` (the bridge's clock): taken, or refused
    /// (and counted).
    pub fn offer(&mut self, stamp_ns: u64, now_ns: u64) -> Result<(), Refused> {
        let verdict = if stamp_ns > now_ns.saturating_add(FUTURE_TOLERANCE_NS) {
            Err(Refused::Future {
                ahead_ns: stamp_ns - now_ns,
            })
        } else {
            match self.last {
                Some((last, _)) if stamp_ns < last => Err(Refused::Older {
                    behind_ns: last - stamp_ns,
                }),
                _ => Ok(()),
            }
        };
        match verdict {
            Ok(()) => self.last = Some((stamp_ns, stamp_ns.min(now_ns))),
            Err(_) => self.refused += 1,
        }
        verdict
    }

    /// Whether a command was taken and is still fresh at `now_ns`.
    pub fn fresh(&self, now_ns: u64) -> bool {
        self.last
            .is_some_and(|(_, from)| now_ns.saturating_sub(from) <= self.watchdog_ns)
    }

    /// When the last command taken counts from, ns (the earlier of its stamp and its arrival).
    pub fn counts_from(&self) -> Option<u64> {
        self.last.map(|(_, from)| from)
    }

    /// Commands refused so far.
    pub fn refused(&self) -> u64 {
        self.refused
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn a_command_stamped_in_the_future_goes_stale_by_the_bridges_clock() {
        let mut g = CommandGate::new(200 * MS);
        assert!(!g.fresh(0), "no command yet is not fresh");
        // Within the tolerance: taken, but it counts from its arrival (1 s), not its stamp.
        assert_eq!(g.offer(1_000 * MS + 40 * MS, 1_000 * MS), Ok(()));
        assert_eq!(g.counts_from(), Some(1_000 * MS));
        assert!(g.fresh(1_200 * MS));
        assert!(!g.fresh(1_200 * MS + 1), "stale 200 ms after it arrived");
        // Far ahead, or u64::MAX: refused, counted; the last one ages on.
        assert_eq!(
            g.offer(u64::MAX, 1_100 * MS),
            Err(Refused::Future {
                ahead_ns: u64::MAX - 1_100 * MS
            })
        );
        assert_eq!(
            g.offer(1_100 * MS + 51 * MS, 1_100 * MS),
            Err(Refused::Future { ahead_ns: 51 * MS })
        );
        assert_eq!(g.refused(), 2);
        assert!(!g.fresh(1_201 * MS));
    }

    #[test]
    fn an_older_command_is_refused_and_a_queued_one_is_as_old_as_its_stamp() {
        let mut g = CommandGate::new(200 * MS);
        assert_eq!(g.offer(500 * MS, 550 * MS), Ok(()));
        // The same stamp again (a node's last word on stop) is taken; an earlier one is not.
        assert_eq!(g.offer(500 * MS, 560 * MS), Ok(()));
        assert_eq!(
            g.offer(450 * MS, 570 * MS),
            Err(Refused::Older { behind_ns: 50 * MS })
        );
        // Waited 150 ms in a queue: it counts from its stamp.
        assert_eq!(g.offer(600 * MS, 750 * MS), Ok(()));
        assert!(g.fresh(800 * MS));
        assert!(!g.fresh(800 * MS + 1));
    }
}
