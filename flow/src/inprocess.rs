//! The in-process, lockstep executor: the whole graph in one process, deterministic.
//!
//! Each [`InProcess::tick`], the nodes run in the graph's topological order. A node first receives
//! every message due on its inputs (by input name, then in the order they were sent), then its
//! [`Operator::on_tick`] is called. A message sent on an undelayed link reaches its consumer in the
//! same tick (the consumer runs later in the order); on a link with `delay: d` it arrives `d` ticks
//! later. There is no clock and no thread: the same inputs give the same outputs, bit for bit.

use std::collections::VecDeque;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Arc;
use std::time::Instant;

use config::Diagnostics;
use msgs::Msg;

use crate::descriptor::{Dataflow, NodeIndex, NodeKind};
use crate::operator::{Finish, OpError, Operator, Outputs};
use crate::port::{Binding, In};
use crate::registry::{NodeContext, Registry};

/// A run stopped because a node failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RunError {
    /// An operator returned an error.
    #[error("node `{node}` failed: {error}")]
    Operator {
        /// The node's id.
        node: String,
        /// What it said.
        error: OpError,
    },
    /// An operator panicked.
    #[error("node `{node}` panicked: {message}")]
    Panic {
        /// The node's id.
        node: String,
        /// The panic's message.
        message: String,
    },
}

struct Slot {
    id: String,
    op: Box<dyn Operator>,
    out: Outputs,
    /// (tick due, input index, message)
    pending: VecDeque<(u64, usize, Arc<Msg>)>,
    /// For each linked input (the node's order): the operator's input.
    inputs: Vec<In>,
    /// For each output: the (consumer node, its input index, delay) it feeds.
    routes: Vec<Vec<(usize, usize, u32)>>,
    /// Wall time of the node's work (its inputs and its tick), ns, one entry per tick.
    compute_ns: Vec<u64>,
}

/// Sees every message a node sends, in order (recording, tracing, tests).
pub trait Observer {
    /// Node `node` sent `msg` on `output` during tick `tick`.
    fn on_message(&mut self, tick: u64, node: &str, output: &str, msg: &Msg);
}

impl<F: FnMut(u64, &str, &str, &Msg)> Observer for F {
    fn on_message(&mut self, tick: u64, node: &str, output: &str, msg: &Msg) {
        self(tick, node, output, msg)
    }
}

/// The lockstep executor. Build it with [`InProcess::new`], drive it with [`InProcess::tick`] or
/// [`InProcess::run`].
pub struct InProcess {
    slots: Vec<Slot>,
    order: Vec<usize>,
    tick: u64,
    finished: Option<Finish>,
}

/// How [`InProcess::run`] ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// A node called [`Outputs::finish`].
    Finished(Finish),
    /// The tick budget ran out first.
    TickLimit(u64),
}

impl InProcess {
    /// Builds every node's operator. External executables cannot run in process: refused,
    /// located at the node.
    pub fn new(dataflow: &Dataflow, registry: &Registry) -> Result<Self, Diagnostics> {
        Self::with_overrides(dataflow, registry, Vec::new())
    }

    /// Like [`InProcess::new`], but the nodes named in `overrides` run the operator given there
    /// instead of one built from the registry (a command that owns the world, e.g. `forkflow sim`,
    /// hands in its own bridge).
    pub fn with_overrides(
        dataflow: &Dataflow,
        registry: &Registry,
        mut overrides: Vec<(String, Box<dyn Operator>)>,
    ) -> Result<Self, Diagnostics> {
        let mut errors = Vec::new();
        let mut slots = Vec::new();
        for (i, node) in dataflow.nodes().iter().enumerate() {
            let given = overrides
                .iter()
                .position(|(id, _)| id == node.id())
                .map(|k| overrides.swap_remove(k).1);
            let op: Option<Box<dyn Operator>> = match (&node.kind, given) {
                (_, Some(op)) => Some(op),
                (kind, None) => {
                    match kind {
                        NodeKind::Operator(name) => match registry.factory(name) {
                            Some(f) => match f(&NodeContext {
                                dataflow,
                                node: NodeIndex(i),
                            }) {
                                Ok(op) => Some(op),
                                Err(d) => {
                                    errors.push(d);
                                    None
                                }
                            },
                            None => {
                                errors.push(dataflow.error_at_node(
                                    NodeIndex(i),
                                    format!("unknown operator `{name}`"),
                                ));
                                None
                            }
                        },
                        NodeKind::Executable { path, .. } => {
                            errors.push(dataflow.error_at_node(
                        NodeIndex(i),
                        format!("node `{}` is an external program (`{path}`): the in-process executor runs built-in operators only; use `forkflow run`", node.id()),
                    ));
                            None
                        }
                    }
                }
            };
            let spec = node.operator().and_then(|o| registry.spec(o));
            let binding = match Binding::resolve(spec, node) {
                Ok(b) => b,
                Err(e) => {
                    errors.push(dataflow.error_at_node(NodeIndex(i), e));
                    continue;
                }
            };
            if let Some(op) = op {
                slots.push(Slot {
                    id: node.id().to_string(),
                    op,
                    out: binding.outputs(),
                    pending: VecDeque::new(),
                    inputs: (0..node.inputs.len()).map(|k| binding.input(k)).collect(),
                    routes: vec![Vec::new(); node.outputs.len()],
                    compute_ns: Vec::new(),
                });
            }
        }
        if !errors.is_empty() {
            return Err(Diagnostics(errors));
        }
        for (to, node) in dataflow.nodes().iter().enumerate() {
            for (k, inp) in node.inputs.iter().enumerate() {
                slots[inp.from.0].routes[inp.output].push((to, k, inp.delay));
            }
        }
        let order = dataflow.order().iter().map(|n| n.0).collect();
        Ok(Self {
            slots,
            order,
            tick: 0,
            finished: None,
        })
    }

    /// The number of ticks run so far.
    pub fn ticks(&self) -> u64 {
        self.tick
    }

    /// Each node's compute time, in the graph's topological order: its id and the wall time, ns,
    /// of its work in each tick run so far (delivering its inputs and its tick; not the routing
    /// of what it sent). Timing never changes what the nodes compute.
    pub fn compute_times(&self) -> impl Iterator<Item = (&str, &[u64])> {
        self.order.iter().map(|&n| {
            (
                self.slots[n].id.as_str(),
                self.slots[n].compute_ns.as_slice(),
            )
        })
    }

    /// Runs one tick; `Some(finish)` once a node has ended the run.
    pub fn tick(&mut self, observer: &mut dyn Observer) -> Result<Option<Finish>, RunError> {
        let t = self.tick;
        for idx in 0..self.order.len() {
            let n = self.order[idx];
            self.run_node(n, t, observer)?;
        }
        self.tick += 1;
        Ok(self.finished.clone())
    }

    fn run_node(&mut self, n: usize, t: u64, observer: &mut dyn Observer) -> Result<(), RunError> {
        let slot = &mut self.slots[n];
        // Deliver what is due, in arrival order; what is not yet due stays queued.
        let mut due = Vec::new();
        slot.pending.retain(|(at, k, m)| {
            if *at <= t {
                due.push((*k, m.clone()));
                false
            } else {
                true
            }
        });
        let started = Instant::now();
        let result = catch_unwind(AssertUnwindSafe(|| -> Result<(), OpError> {
            for (k, m) in &due {
                slot.op
                    .on_input(slot.inputs[*k], m.as_ref().as_ref(), &mut slot.out)?;
            }
            slot.op.on_tick(&mut slot.out)
        }));
        slot.compute_ns
            .push(u64::try_from(started.elapsed().as_nanos()).unwrap_or(u64::MAX));
        match result {
            Ok(Ok(())) => {}
            Ok(Err(error)) => {
                return Err(RunError::Operator {
                    node: slot.id.clone(),
                    error,
                });
            }
            Err(p) => {
                return Err(RunError::Panic {
                    node: slot.id.clone(),
                    message: panic_message(&p),
                });
            }
        }
        if let Some(error) = slot.out.take_error() {
            return Err(RunError::Operator {
                node: slot.id.clone(),
                error,
            });
        }
        if let Some(f) = slot.out.finish.take() {
            self.finished.get_or_insert(f);
        }
        self.route(n, t, observer);
        Ok(())
    }

    fn route(&mut self, n: usize, t: u64, observer: &mut dyn Observer) {
        let sent: Vec<(usize, Msg)> = self.slots[n].out.sent.drain(..).collect();
        for (o, msg) in sent {
            let slot = &self.slots[n];
            observer.on_message(t, &slot.id, &slot.out.names[o], &msg);
            let routes = slot.routes[o].clone();
            let msg = Arc::new(msg);
            for (to, k, delay) in routes {
                self.slots[to]
                    .pending
                    .push_back((t + u64::from(delay), k, msg.clone()));
            }
        }
    }

    /// Runs ticks until a node ends the run or `max_ticks` have run, then tells every node the
    /// run is stopping ([`Operator::on_stop`]).
    pub fn run(
        &mut self,
        max_ticks: u64,
        observer: &mut dyn Observer,
    ) -> Result<Outcome, RunError> {
        let result = loop {
            if self.tick >= max_ticks {
                break Ok(Outcome::TickLimit(self.tick));
            }
            match self.tick(observer) {
                Ok(Some(f)) => break Ok(Outcome::Finished(f)),
                Ok(None) => {}
                Err(e) => break Err(e),
            }
        };
        self.stop(observer);
        result
    }

    /// Tells every node the run is stopping and routes what they send (a bridge's zero command).
    pub fn stop(&mut self, observer: &mut dyn Observer) {
        let t = self.tick;
        for idx in 0..self.order.len() {
            let n = self.order[idx];
            let slot = &mut self.slots[n];
            let _ = catch_unwind(AssertUnwindSafe(|| slot.op.on_stop(&mut slot.out)));
            self.route(n, t, observer);
        }
    }
}

fn panic_message(p: &Box<dyn std::any::Any + Send>) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".into()
    }
}
