//! The forkflow runtime core.
//!
//! - [`Operator`]: what every stage implements — messages in on its inputs, out on its outputs
//!   (typed indices resolved when a node is built, [`port`]), time only from the messages'
//!   headers.
//! - [`Registry`]: the built-in operators a dataflow file may name, with their typed ports.
//! - [`Dataflow`]: `dataflow.yml`, parsed and validated before anything starts; every refusal
//!   is located (`file:line:column`).
//! - [`InProcess`]: the lockstep executor — one process, deterministic, driven by a source.
//! - [`supervisor::Supervisor`]: one child process per node, output prefixed, failures restarted
//!   by policy, everything stopped on the way out.
#![warn(missing_docs)]

pub mod descriptor;
pub mod inprocess;
pub mod operator;
pub mod port;
pub mod registry;
pub mod supervisor;

pub use descriptor::{
    Dataflow, Input, Machine, MachineIndex, Node, NodeIndex, NodeKind, Output, Overrides, Process,
    Restart, Security, is_key_safe,
};
pub use inprocess::{InProcess, Observer, Outcome, RunError};
pub use operator::{Counters, Finish, OpError, Operator, Outputs};
pub use port::{Binding, In, Out};
pub use registry::{Check, Checker, Factory, NodeContext, OperatorSpec, Port, Registry};

pub use config::{Diagnostic, Diagnostics};
