//! The ports of a bridge: what the stack sends the forklift and what it gets back. Every bridge
//! (`sim_bridge`, `can_bridge`) offers exactly these, so a graph swaps one for the other.

use msgs::{In, MsgKind, Out, Port};

/// What a bridge takes: the drive command (required), and for the picture and the forks the
/// FSM's state, the planner's path and the mission source's fork commands; for the report the
/// safety layer's status and a localization node's pose (`estimate`).
pub const INPUTS: &[Port] = &[
    Port::required("cmd", MsgKind::DriveCmd),
    Port::optional("state", MsgKind::FsmState),
    Port::optional("path", MsgKind::Path),
    Port::optional("forks", MsgKind::Forks),
    Port::optional("safety", MsgKind::Safety),
    Port::optional("estimate", MsgKind::Odometry),
];

/// What a bridge gives: the localized pose, the odometry, the scan (all required), the forks'
/// state, and the drive's emergency-stop circuit (for the safety layer, every tick).
pub const OUTPUTS: &[Port] = &[
    Port::required("pose", MsgKind::Odometry),
    Port::required("odom", MsgKind::Odometry),
    Port::required("scan", MsgKind::Scan),
    Port::optional("forks", MsgKind::Forks),
    Port::optional("estop", MsgKind::EmergencyStop),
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
/// Input: a localization node's pose, judged against the truth where there is one.
pub const ESTIMATE: In = In::of(INPUTS, "estimate");
/// Output: the localized pose.
pub const POSE: Out = Out::of(OUTPUTS, "pose");
/// Output: the odometry.
pub const ODOM: Out = Out::of(OUTPUTS, "odom");
/// Output: the scan.
pub const SCAN: Out = Out::of(OUTPUTS, "scan");
/// Output: the forks' state.
pub const FORKS: Out = Out::of(OUTPUTS, "forks");
/// Output: the emergency-stop circuit.
pub const ESTOP: Out = Out::of(OUTPUTS, "estop");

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
/// are refused. Every command taken also answers the gate's [`Pacer`], which a simulated world
/// asks above real time whether its next step should wait.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CommandGate {
    watchdog_ns: u64,
    /// (stamp, counts from) of the last command taken.
    last: Option<(u64, u64)>,
    refused: u64,
    pacer: Pacer,
}

impl CommandGate {
    /// A gate whose commands stay fresh for `watchdog_ns`.
    pub const fn new(watchdog_ns: u64) -> Self {
        Self {
            watchdog_ns,
            last: None,
            refused: 0,
            pacer: Pacer::new(watchdog_ns),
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
            Ok(()) => {
                self.last = Some((stamp_ns, stamp_ns.min(now_ns)));
                self.pacer.answered(stamp_ns);
            }
            Err(_) => self.refused += 1,
        }
        verdict
    }

    /// The pacing of a simulated world by the commands this gate takes ([`Pacer`]): tell it of
    /// each scan sent and of each step, ask it whether the next step should wait.
    pub fn pacer(&mut self) -> &mut Pacer {
        &mut self.pacer
    }

    /// How long a simulated world's next step may still wait for the stack ([`Pacer::awaiting`]).
    pub fn awaiting(&self) -> Option<std::time::Duration> {
        self.pacer.awaiting()
    }

    /// The most a simulated world's step waits, wall time ([`Pacer::bound`]).
    pub fn pacing_bound(&self) -> std::time::Duration {
        self.pacer.bound()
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

/// How a simulated world keeps pace with the stack when a rehearsal runs faster than real time
/// (`forkflow run --speed` above 1), so that a computer slower than the pace asked makes the run
/// slower, never the truck's behaviour worse.
///
/// The stack's loop runs from a scan to a command: everything after the lidar works on the scan's
/// data, and the tracker stamps its command with the pose it was computed from. After a tick that
/// sent a scan, the world's next step waits (through the executor:
/// `flow::Operator::awaiting`) for a command stamped no earlier than that scan, for at most the
/// watchdog's period of wall time: at 1× the command would have been stale by then anyway. A
/// wait that runs out means the stack is not answering (a stage dead, hung or restarting): the
/// world stops waiting and runs at the pace asked, so its watchdog trips in graph time as it
/// would on the truck, until a command comes again. Before the first command nothing waits
/// either (the stack is still starting).
///
/// It changes only when the world steps, never what it computes: a paced run replays bit for bit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Pacer {
    bound: std::time::Duration,
    /// The stamp of the scan whose answer is awaited.
    asked_ns: Option<u64>,
    /// A command came since the last wait that ran out.
    live: bool,
}

impl Pacer {
    /// A pacer that waits at most `watchdog_ns` of wall time for an answer.
    pub const fn new(watchdog_ns: u64) -> Self {
        Self {
            bound: std::time::Duration::from_nanos(watchdog_ns),
            asked_ns: None,
            live: false,
        }
    }

    /// A scan stamped `stamp_ns` went out: the next step waits for its answer.
    pub fn asked(&mut self, stamp_ns: u64) {
        self.asked_ns = Some(stamp_ns);
    }

    /// A command stamped `stamp_ns` was taken ([`CommandGate::offer`] says so): the stack is
    /// answering, and this answers the scan awaited if it is stamped no earlier.
    pub fn answered(&mut self, stamp_ns: u64) {
        self.live = true;
        if self.asked_ns.is_some_and(|asked| stamp_ns >= asked) {
            self.asked_ns = None;
        }
    }

    /// How long the next step may still wait: the bound while a scan is unanswered by a stack
    /// that answers; else `None`.
    pub fn awaiting(&self) -> Option<std::time::Duration> {
        (self.live && self.asked_ns.is_some()).then_some(self.bound)
    }

    /// The most it waits, wall time.
    pub fn bound(&self) -> std::time::Duration {
        self.bound
    }

    /// The world steps now. An answer still missing means the wait ran out (or nothing waited,
    /// at real time): no more waiting until a command comes.
    pub fn stepping(&mut self) {
        if self.asked_ns.take().is_some() {
            self.live = false;
        }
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

    #[test]
    fn the_world_waits_for_the_answer_to_its_scan_and_not_for_a_stack_that_stopped_answering() {
        use std::time::Duration;
        let mut p = Pacer::new(200 * MS);
        // Starting: no command yet, nothing waits.
        p.asked(0);
        assert_eq!(p.awaiting(), None);
        p.stepping();
        // The stack answers: from now on a scan's answer is awaited, for at most 200 ms.
        p.answered(0);
        p.asked(50 * MS);
        assert_eq!(p.awaiting(), Some(Duration::from_millis(200)));
        // A late command answering an earlier scan is not the answer.
        p.answered(0);
        assert_eq!(p.awaiting(), Some(Duration::from_millis(200)));
        p.answered(50 * MS);
        assert_eq!(p.awaiting(), None);
        p.stepping();
        // A tick without a scan awaits nothing.
        assert_eq!(p.awaiting(), None);
        p.stepping();
        // The wait runs out (the world steps unanswered): no more waiting, even for a new scan,
        // until a command comes again.
        p.asked(150 * MS);
        assert!(p.awaiting().is_some());
        p.stepping();
        p.asked(200 * MS);
        assert_eq!(p.awaiting(), None);
        p.answered(150 * MS);
        assert_eq!(p.awaiting(), Some(Duration::from_millis(200)));
    }
}

/// A sensor's pose on the truck, in the body frame, as a bridge's parameters write it
/// (`mount: { x_m, y_m, theta_rad }`).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MountParams {
    /// Ahead of the control point, m. Default 0.
    #[serde(default)]
    pub x_m: f64,
    /// Left of the control point, m. Default 0.
    #[serde(default)]
    pub y_m: f64,
    /// Heading, counter-clockwise from the truck's forward axis, rad. Default 0.
    #[serde(default)]
    pub theta_rad: f64,
}

impl MountParams {
    /// The mount as a pose.
    pub fn pose(&self) -> msgs::Pose2 {
        msgs::Pose2::new(self.x_m, self.y_m, self.theta_rad)
    }
}
