//! A small registry of test operators: a source, a transform, a sink, and one that fails.
#![allow(dead_code)]

use flow::{Finish, In, NodeContext, OpError, Operator, OperatorSpec, Outputs, Port, Registry};
use msgs::{Frame, Header, MsgKind, MsgRef, Odometry, Pose2};
use serde::Deserialize;

/// Emits an odometry message per tick, x = tick; ends the run after `ticks`.
pub struct Source {
    p: SourceParams,
    n: u64,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct SourceParams {
    pub ticks: u64,
    pub step_ns: u64,
}

impl Operator for Source {
    fn on_input(&mut self, _: In, _: MsgRef<'_>, _: &mut Outputs) -> Result<(), OpError> {
        Ok(())
    }
    fn on_tick(&mut self, out: &mut Outputs) -> Result<(), OpError> {
        if self.n >= self.p.ticks {
            out.finish(Finish {
                success: true,
                reason: format!("{} ticks", self.n),
                report: None,
            });
            return Ok(());
        }
        let h = Header::new(self.n * self.p.step_ns, self.n, Frame::Odom);
        out.send(
            SOURCE.output_id("odom"),
            Odometry {
                header: h,
                pose: Pose2::new(self.n as f64, 0.0, 0.0),
                ..Default::default()
            },
        );
        self.n += 1;
        Ok(())
    }
}

/// Scales x by `gain`; fails when x reaches `fail_at` (if set).
pub struct Scale {
    p: ScaleParams,
    seq: u64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScaleParams {
    pub gain: f64,
    #[serde(default)]
    pub fail_at: Option<f64>,
    #[serde(default)]
    pub panic_at: Option<f64>,
}

impl Operator for Scale {
    fn on_input(&mut self, input: In, msg: MsgRef<'_>, out: &mut Outputs) -> Result<(), OpError> {
        let MsgRef::Odometry(o) = msg else {
            return Err(OpError::new(format!(
                "unexpected {} on {input:?}",
                msg.kind()
            )));
        };
        if Some(o.pose.x) == self.p.fail_at {
            return Err(OpError::new(format!("x reached {}", o.pose.x)));
        }
        if Some(o.pose.x) == self.p.panic_at {
            panic!("boom at {}", o.pose.x);
        }
        let mut m = *o;
        m.header.seq = self.seq;
        self.seq += 1;
        m.pose.x *= self.p.gain;
        out.send(SCALE.output_id("odom"), m);
        Ok(())
    }
}

/// Sums what it sees and echoes the sum; with a delayed feedback input it adds that too.
#[derive(Default)]
pub struct Sink {
    sum: f64,
    feedback: f64,
}

impl Operator for Sink {
    fn on_input(&mut self, input: In, msg: MsgRef<'_>, out: &mut Outputs) -> Result<(), OpError> {
        let MsgRef::Odometry(o) = msg else {
            return Ok(());
        };
        // The sink's spec serves the grid user too: its `grid` is input 0, like `odom`.
        match input {
            i if i == SINK.input_id("feedback") => self.feedback = o.pose.x,
            _ => {
                self.sum += o.pose.x + self.feedback;
                out.send(
                    SINK.output_id("total"),
                    Odometry {
                        header: o.header,
                        pose: Pose2::new(self.sum, 0.0, 0.0),
                        ..Default::default()
                    },
                );
            }
        }
        Ok(())
    }
}

const SOURCE: OperatorSpec = OperatorSpec {
    name: "source",
    summary: "test source",
    inputs: &[Port::optional("feedback", MsgKind::Odometry)],
    outputs: &[Port::required("odom", MsgKind::Odometry)],
};
const SCALE: OperatorSpec = OperatorSpec {
    name: "scale",
    summary: "test transform",
    inputs: &[Port::required("odom", MsgKind::Odometry)],
    outputs: &[Port::required("odom", MsgKind::Odometry)],
};
const SINK: OperatorSpec = OperatorSpec {
    name: "sink",
    summary: "test sink",
    inputs: &[
        Port::required("odom", MsgKind::Odometry),
        Port::optional("feedback", MsgKind::Odometry),
    ],
    outputs: &[Port::optional("total", MsgKind::Odometry)],
};
const GRID_USER: OperatorSpec = OperatorSpec {
    name: "grid_user",
    summary: "takes grids",
    inputs: &[Port::required("grid", MsgKind::Grid)],
    outputs: &[],
};

pub fn registry() -> Registry {
    let mut r = Registry::new();
    r.register(SOURCE, |ctx: &NodeContext<'_>| {
        Ok(Box::new(Source {
            p: ctx.params()?,
            n: 0,
        }) as Box<dyn Operator>)
    });
    r.register(SCALE, |ctx: &NodeContext<'_>| {
        Ok(Box::new(Scale {
            p: ctx.params()?,
            seq: 0,
        }) as Box<dyn Operator>)
    });
    r.register(SINK, |_: &NodeContext<'_>| {
        Ok(Box::new(Sink::default()) as Box<dyn Operator>)
    });
    r.register(GRID_USER, |_: &NodeContext<'_>| {
        Ok(Box::new(Sink::default()) as Box<dyn Operator>)
    });
    r
}

pub const GOOD: &str = "\
robot: test-bot
nodes:
  - id: src
    operator: source
    params: { ticks: 5, step_ns: 50000000 }
  - id: double
    operator: scale
    params: { gain: 2.0 }
    inputs:
      odom: src/odom
  - id: sum
    operator: sink
    inputs:
      odom: double/odom
";
