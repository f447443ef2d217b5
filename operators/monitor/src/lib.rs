//! `monitor`: a read-only operator that prints one line per `every_s` of graph time — the FSM's
//! state and the cause of its last transition, the pose, and the command — and one line at each
//! state change. It sends nothing into the graph. Placed on an offboard machine
//! (`dataflows/split.yml`), its inputs come over zenoh from the robot.
#![warn(missing_docs)]

use flow::{In, NodeContext, OpError, Operator, OperatorSpec, Outputs, Port, Registry};
use msgs::{DriveCmd, FsmState, MsgKind, MsgRef, NavState, Odometry};
use serde::Deserialize;

/// Ports of the `monitor` operator.
pub const SPEC: OperatorSpec = OperatorSpec {
    name: "monitor",
    summary: "prints the forklift's state, pose and command (read-only)",
    inputs: &[
        Port::required("pose", MsgKind::Odometry),
        Port::optional("state", MsgKind::FsmState),
        Port::optional("cmd", MsgKind::DriveCmd),
    ],
    outputs: &[],
};

const POSE: In = SPEC.input_id("pose");
const STATE: In = SPEC.input_id("state");
const CMD: In = SPEC.input_id("cmd");

/// Parameters of `monitor`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MonitorParams {
    /// One line per this much graph time, s. Default 1.
    #[serde(default = "default_every_s")]
    pub every_s: f64,
}

fn default_every_s() -> f64 {
    1.0
}

/// Registers the operator.
pub fn register(r: &mut Registry) {
    r.register(SPEC, build);
}

fn build(ctx: &NodeContext<'_>) -> Result<Box<dyn Operator>, flow::Diagnostic> {
    let p: MonitorParams = ctx.params()?;
    if !(p.every_s.is_finite() && p.every_s > 0.0) {
        return Err(ctx.error(format!("node `{}`: every_s must be positive", ctx.id())));
    }
    Ok(Box::new(Monitor::new(p.every_s)))
}

/// The monitor's state: the latest of each input, and when it last printed.
#[derive(Debug)]
pub struct Monitor {
    every_ns: u64,
    last_line_ns: Option<u64>,
    state: Option<FsmState>,
    cmd: Option<DriveCmd>,
    lines: Vec<String>,
}

impl Monitor {
    /// A monitor printing every `every_s` of graph time.
    pub fn new(every_s: f64) -> Self {
        Self {
            every_ns: (every_s * 1e9) as u64,
            last_line_ns: None,
            state: None,
            cmd: None,
            lines: Vec::new(),
        }
    }

    /// The lines printed so far (also kept for tests).
    pub fn lines(&self) -> &[String] {
        &self.lines
    }

    fn print(&mut self, line: String) {
        println!("{line}");
        self.lines.push(line);
    }

    /// One status line at pose `o`.
    pub fn line(&self, o: &Odometry) -> String {
        let state = self.state.map(|s| s.state).unwrap_or(NavState::Idle);
        let (v, w) = self
            .cmd
            .map(|c| (c.v_mps, c.omega_rps))
            .unwrap_or((0.0, 0.0));
        format!(
            "t={:7.2} s  state={:<7} x={:6.2} y={:5.2} yaw={:5.2}  v={:4.2} m/s  cmd v={:4.2} ω={:5.2}",
            o.header.stamp_ns as f64 * 1e-9,
            format!("{state:?}"),
            o.pose.x,
            o.pose.y,
            o.pose.yaw,
            o.twist.v,
            v,
            w
        )
    }
}

impl Operator for Monitor {
    fn on_input(&mut self, input: In, msg: MsgRef<'_>, _out: &mut Outputs) -> Result<(), OpError> {
        match (input, msg) {
            (POSE, MsgRef::Odometry(o)) => {
                let due = self
                    .last_line_ns
                    .is_none_or(|t| o.header.stamp_ns.saturating_sub(t) >= self.every_ns);
                if due {
                    self.last_line_ns = Some(o.header.stamp_ns);
                    let line = self.line(o);
                    self.print(line);
                }
            }
            (STATE, MsgRef::FsmState(s)) => {
                let changed = self.state.is_none_or(|old| old.state != s.state);
                self.state = Some(*s);
                if changed {
                    self.print(format!(
                        "t={:7.2} s  state {:?} → {:?}: {}",
                        s.header.stamp_ns as f64 * 1e-9,
                        s.previous,
                        s.state,
                        s.cause
                    ));
                }
            }
            (CMD, MsgRef::DriveCmd(c)) => self.cmd = Some(*c),
            (_, m) => return Err(SPEC.unexpected(input, m)),
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::{Frame, Header, Pose2, Text, Twist2};

    fn pose(t_s: f64, x: f64) -> Odometry {
        Odometry {
            header: Header::new((t_s * 1e9) as u64, 0, Frame::Map),
            pose: Pose2 {
                x,
                y: 0.0,
                yaw: 0.0,
            },
            twist: Twist2 { v: 1.0, omega: 0.0 },
        }
    }

    #[test]
    fn one_line_per_period_of_graph_time_and_one_per_state_change() {
        let mut m = Monitor::new(1.0);
        let mut out = SPEC.outputs();
        for k in 0..=40 {
            let t = k as f64 * 0.05; // 2 s of 20 Hz poses
            m.on_input(POSE, MsgRef::Odometry(&pose(t, t)), &mut out)
                .unwrap();
        }
        assert_eq!(m.lines().len(), 3, "{:?}", m.lines()); // t = 0, 1, 2
        assert!(m.lines()[1].contains("x=  1.00"), "{}", m.lines()[1]);
        let s = FsmState {
            header: Header::new(2_000_000_000, 0, Frame::Map),
            state: NavState::Avoid,
            previous: NavState::Move,
            cause: Text::new("obstacle ahead"),
            mission_id: 1,
            rotate_rps: 0.0,
        };
        m.on_input(STATE, MsgRef::FsmState(&s), &mut out).unwrap();
        m.on_input(STATE, MsgRef::FsmState(&s), &mut out).unwrap();
        assert_eq!(m.lines().len(), 4);
        assert!(
            m.lines()[3].contains("Move → Avoid: obstacle ahead"),
            "{}",
            m.lines()[3]
        );
        m.on_input(POSE, MsgRef::Odometry(&pose(3.0, 3.0)), &mut out)
            .unwrap();
        assert!(m.lines()[4].contains("state=Avoid"), "{}", m.lines()[4]);
    }
}
