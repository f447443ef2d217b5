//! The [`Operator`] trait: what every stage of the graph implements.

use msgs::{Msg, MsgRef};

/// An operator failed; the executor stops the run and names the node.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OpError {
    /// A message of a kind the input does not take (the descriptor's type check makes this a
    /// bug in the graph or the runtime, never a normal event), or on an input it does not have.
    #[error("input `{input}` does not take `{kind}` messages")]
    Unexpected {
        /// The input.
        input: String,
        /// The message's kind.
        kind: msgs::MsgKind,
    },
    /// The operator sent on an output its node does not declare (a bug in the operator).
    #[error("sent on undeclared output `{output}`")]
    UndeclaredOutput {
        /// The output's name.
        output: String,
    },
    /// The operator cannot go on, in words.
    #[error("{0}")]
    Failed(String),
}

impl OpError {
    /// An operator that cannot go on, saying why.
    pub fn new(msg: impl Into<String>) -> Self {
        OpError::Failed(msg.into())
    }

    /// `msg` arrived on `input`, which does not take it.
    pub fn unexpected(input: &str, msg: MsgRef<'_>) -> Self {
        OpError::Unexpected {
            input: input.to_string(),
            kind: msg.kind(),
        }
    }
}

/// How a graph run ended, as decided by the node that owns the mission's outcome (the bridge).
#[derive(Debug, Clone, PartialEq)]
pub struct Finish {
    /// Whether the mission succeeded.
    pub success: bool,
    /// Why it ended.
    pub reason: String,
    /// A machine-readable result (the simulator's metrics), if any.
    pub report: Option<serde_json::Value>,
}

/// Where an operator puts what it produces during one call.
///
/// Messages are delivered to the linked inputs by the executor after the call returns.
#[derive(Debug, Default)]
pub struct Outputs {
    pub(crate) sent: Vec<(usize, Msg)>,
    pub(crate) names: Vec<String>,
    pub(crate) finish: Option<Finish>,
    pub(crate) error: Option<OpError>,
}

impl Outputs {
    /// An output buffer for a node that declares `names`.
    pub fn new(names: Vec<String>) -> Self {
        Self {
            names,
            ..Default::default()
        }
    }

    /// Sends `msg` on the output called `output`. Sending on an output the node does not declare
    /// is an error the executor reports once the call returns.
    pub fn send(&mut self, output: &str, msg: impl Into<Msg>) {
        match self.names.iter().position(|n| n == output) {
            Some(i) => self.sent.push((i, msg.into())),
            None => {
                if self.error.is_none() {
                    self.error = Some(OpError::UndeclaredOutput {
                        output: output.to_string(),
                    });
                }
            }
        }
    }

    /// Whether the node declares an output called `output` (optional outputs can be skipped).
    pub fn has(&self, output: &str) -> bool {
        self.names.iter().any(|n| n == output)
    }

    /// Ends the run after this tick with `finish`.
    pub fn finish(&mut self, finish: Finish) {
        self.finish.get_or_insert(finish);
    }

    /// The messages sent during this call, in order (for tests and executors).
    pub fn drain(&mut self) -> impl Iterator<Item = (&str, Msg)> + '_ {
        let names = &self.names;
        self.sent
            .drain(..)
            .map(move |(i, m)| (names[i].as_str(), m))
    }

    /// The error of a send on an undeclared output, if one happened (executors check it after
    /// each call).
    pub fn take_error(&mut self) -> Option<OpError> {
        self.error.take()
    }

    /// The end of the run, if the node asked for it.
    pub fn take_finish(&mut self) -> Option<Finish> {
        self.finish.take()
    }
}

/// What an operator counts about the messages it was given and what it did about them, since
/// it was built: reported with the node's health, so that "dropped and counted" is visible to
/// whoever watches the robot (`forkflow monitor`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Counters {
    /// Inputs it could not use and refused (a malformed scan, a grid it cannot plan on, …).
    pub rejected: u64,
    /// Messages or frames it dropped on arrival (a bad checksum, a stale counter, …).
    pub dropped: u64,
    /// Cycles it stopped the forklift for safety's sake (a stale command, a predictive safety
    /// stop, an emergency stop, …).
    pub stops: u64,
}

/// A stage of the dataflow.
///
/// An operator is built from its parameters (see [`crate::Registry`]), receives messages on
/// named inputs and sends messages on named outputs. It reads time only from its inputs' headers,
/// never from a clock, so a lockstep run is deterministic and a replay exact.
pub trait Operator: Send {
    /// A message arrived on `input`.
    fn on_input(&mut self, input: &str, msg: MsgRef<'_>, out: &mut Outputs) -> Result<(), OpError>;

    /// Called once per tick of the executor, after this tick's inputs were delivered. Sources
    /// (a bridge stepping the world, a mission source) produce here; most operators do nothing.
    fn on_tick(&mut self, _out: &mut Outputs) -> Result<(), OpError> {
        Ok(())
    }

    /// The run is ending (normally or not): a bridge commands zero velocity here.
    fn on_stop(&mut self, _out: &mut Outputs) {}

    /// What it counted so far ([`Counters`]); nothing by default.
    fn counters(&self) -> Counters {
        Counters::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_operators_errors_are_typed_and_say_what_went_wrong() {
        let mut out = Outputs::new(vec!["cmd".into()]);
        out.send("path", msgs::DriveCmd::default());
        let e = out.take_error().expect("an undeclared output is an error");
        assert_eq!(
            e,
            OpError::UndeclaredOutput {
                output: "path".into()
            }
        );
        assert_eq!(e.to_string(), "sent on undeclared output `path`");
        // Declared: sent, no error.
        out.send("cmd", msgs::DriveCmd::default());
        assert_eq!(out.take_error(), None);
        assert_eq!(out.drain().count(), 1);

        let m = msgs::Msg::from(msgs::DriveCmd::default());
        let e = OpError::unexpected("scan", m.as_ref());
        assert_eq!(
            e,
            OpError::Unexpected {
                input: "scan".into(),
                kind: msgs::MsgKind::DriveCmd
            }
        );
        assert!(
            e.to_string().starts_with("input `scan` does not take `"),
            "{e}"
        );
        assert_eq!(OpError::new("no grid").to_string(), "no grid");
    }
}
