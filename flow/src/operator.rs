//! The [`Operator`] trait: what every stage of the graph implements.

use msgs::{Msg, MsgRef};

use crate::port::{In, Out};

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
    pub report: Option<Box<msgs::report::Report>>,
}

/// Where an operator puts what it produces during one call.
///
/// Messages are delivered to the linked inputs by the executor after the call returns. Outputs
/// are addressed by [`Out`] (the port's position in the operator's spec); the buffer maps each to
/// the node's declared output, resolved once when the node was built ([`crate::Binding`]).
#[derive(Debug, Default)]
pub struct Outputs {
    /// (the node's output index, message)
    pub(crate) sent: Vec<(usize, Msg)>,
    /// The node's output names, in its order.
    pub(crate) names: Vec<String>,
    /// For each [`Out`]: the node's output it is, if the node declares it.
    slots: Vec<Option<usize>>,
    /// For each [`Out`]: its name (for the error of an undeclared send).
    port_names: Vec<String>,
    pub(crate) finish: Option<Finish>,
    pub(crate) error: Option<OpError>,
}

impl Outputs {
    /// An output buffer for an operator without a spec whose node declares `names`:
    /// `Out::at(i)` is the `i`-th of them.
    pub fn new(names: Vec<String>) -> Self {
        Self::bound(names.clone(), (0..names.len()).map(Some).collect(), names)
    }

    pub(crate) fn bound(
        names: Vec<String>,
        slots: Vec<Option<usize>>,
        port_names: Vec<String>,
    ) -> Self {
        Self {
            names,
            slots,
            port_names,
            ..Default::default()
        }
    }

    /// Sends `msg` on `output`. Sending on an output the node does not declare is an error the
    /// executor reports once the call returns.
    pub fn send(&mut self, output: Out, msg: impl Into<Msg>) {
        match self.slots.get(output.index()).copied().flatten() {
            Some(i) => self.sent.push((i, msg.into())),
            None => {
                if self.error.is_none() {
                    self.error = Some(OpError::UndeclaredOutput {
                        output: self
                            .port_names
                            .get(output.index())
                            .cloned()
                            .unwrap_or_else(|| format!("#{}", output.index())),
                    });
                }
            }
        }
    }

    /// Whether the node declares `output` (optional outputs can be skipped).
    pub fn has(&self, output: Out) -> bool {
        self.slots.get(output.index()).copied().flatten().is_some()
    }

    /// Ends the run after this tick with `finish`.
    pub fn finish(&mut self, finish: Finish) {
        self.finish.get_or_insert(finish);
    }

    /// The messages sent during this call, in order, by the node's output name (for tests and
    /// executors).
    pub fn drain(&mut self) -> impl Iterator<Item = (&str, Msg)> + '_ {
        let names = &self.names;
        self.sent
            .drain(..)
            .map(move |(i, m)| (names[i].as_str(), m))
    }

    /// The name of the node's `k`-th output.
    pub fn name(&self, k: usize) -> &str {
        &self.names[k]
    }

    /// The messages sent during this call, in order, by the index of the node's output.
    pub fn drain_indexed(&mut self) -> impl Iterator<Item = (usize, Msg)> + '_ {
        self.sent.drain(..)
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
    /// Cycles it slowed the forklift (a drive limit, a warning field, …).
    pub caps: u64,
}

/// A stage of the dataflow.
///
/// An operator is built from its parameters (see [`crate::Registry`]), receives messages on its
/// inputs and sends messages on its outputs, both addressed by typed indices ([`In`], [`Out`]). It reads time only from its inputs' headers,
/// never from a clock, so a lockstep run is deterministic and a replay exact.
pub trait Operator: Send {
    /// A message arrived on `input` (match it against the constants taken from the spec,
    /// [`crate::OperatorSpec::input_id`]).
    fn on_input(&mut self, input: In, msg: MsgRef<'_>, out: &mut Outputs) -> Result<(), OpError>;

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

    /// Whether the operator is off the control loop (a bridge to viewers, which feeds no node):
    /// run as a process, its node's loop is then a background thread
    /// (`runtime::background_thread`), scheduled only when the loop's processes leave a core
    /// idle; what it cannot keep up with its inputs drop (the newest wins), and nothing upstream
    /// waits. Asked once, after the operator is built; in process it changes nothing. Default
    /// `false`.
    fn runs_in_background(&self) -> bool {
        false
    }

    /// Whether this source's next tick should wait for the graph's answer to its last one, and
    /// for at most how long of wall time; `None` (the default): tick when due.
    ///
    /// Asked only by an executor paced by the wall clock and running faster than it
    /// (`forkflow run --speed` above 1): a simulated world answers here so that it never outruns
    /// a stack that a slow computer cannot keep at the pace asked (see
    /// `forklift::bridge::Pacer`). The executor ticks anyway when the bound has passed, so a
    /// dead or hung stage still shows as it would on the truck. The in-process executor, whose
    /// lockstep delivers every answer before the next tick, never asks.
    fn awaiting(&self) -> Option<std::time::Duration> {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_operators_errors_are_typed_and_say_what_went_wrong() {
        let mut out = Outputs::bound(
            vec!["cmd".into()],
            vec![Some(0), None],
            vec!["cmd".into(), "path".into()],
        );
        out.send(Out::at(1), msgs::DriveCmd::default());
        let e = out.take_error().expect("an undeclared output is an error");
        assert_eq!(
            e,
            OpError::UndeclaredOutput {
                output: "path".into()
            }
        );
        assert_eq!(e.to_string(), "sent on undeclared output `path`");
        // Declared: sent, no error.
        out.send(Out::at(0), msgs::DriveCmd::default());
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
