//! The catalogue of built-in operators: their ports, how to build one from its parameters, and
//! how to check those parameters without starting anything ([`Check`]).

use std::collections::BTreeMap;

pub use msgs::Port;
use serde::de::DeserializeOwned;

use crate::descriptor::{Dataflow, MachineIndex, NodeIndex, NodeKind};
use crate::operator::Operator;
use config::{Diagnostic, Diagnostics};

/// What a built-in operator looks like from the outside.
#[derive(Debug, Clone)]
pub struct OperatorSpec {
    /// The name used in `operator:` of a dataflow file.
    pub name: &'static str,
    /// One line on what it does.
    pub summary: &'static str,
    /// Its inputs.
    pub inputs: &'static [Port],
    /// Its outputs.
    pub outputs: &'static [Port],
}

impl OperatorSpec {
    /// The input called `name`.
    pub fn input(&self, name: &str) -> Option<&Port> {
        self.inputs.iter().find(|p| p.name == name)
    }
    /// The output called `name`.
    pub fn output(&self, name: &str) -> Option<&Port> {
        self.outputs.iter().find(|p| p.name == name)
    }
}

/// What a factory is given to build one node's operator.
pub struct NodeContext<'a> {
    /// The whole validated graph.
    pub dataflow: &'a Dataflow,
    /// The node being built.
    pub node: NodeIndex,
}

impl NodeContext<'_> {
    /// The node's id.
    pub fn id(&self) -> &str {
        self.dataflow.node(self.node).id()
    }

    /// The node's `params:` parsed as `P` (defaults from an empty mapping if absent); errors point
    /// at the offending line of the dataflow file.
    pub fn params<P: DeserializeOwned>(&self) -> Result<P, Diagnostic> {
        self.dataflow.params(self.node)
    }

    /// An error about this node's parameters, located at its `params:` (or its id).
    pub fn error(&self, message: impl Into<String>) -> Diagnostic {
        self.dataflow.error_at_node(self.node, message)
    }

    /// Resolves a path written in the dataflow file relative to that file's folder.
    pub fn resolve_path(&self, p: &str) -> std::path::PathBuf {
        self.dataflow.resolve_path(p)
    }
}

/// Builds an operator for a node.
pub type Factory = fn(&NodeContext<'_>) -> Result<Box<dyn Operator>, Diagnostic>;

/// Checks a node's parameters as its [`Factory`] would, refusing what it would refuse, but
/// without the I/O the factory does (opening a zenoh session, a CAN bus).
pub type Checker = fn(&NodeContext<'_>) -> Result<(), Diagnostic>;

/// How [`Registry::check_operators`] (`forkflow check`) tries a node's operator without starting
/// anything.
#[derive(Debug, Clone, Copy)]
pub enum Check {
    /// The factory is pure — it computes, and reads files at most: the operator is built and
    /// dropped. The default of [`Registry::register`].
    Build,
    /// The factory does I/O: this checks the parameters instead ([`Registry::register_io`]).
    Params(Checker),
}

/// The built-in operators a dataflow file may name.
#[derive(Default)]
pub struct Registry {
    entries: BTreeMap<&'static str, (OperatorSpec, Factory, Check)>,
}

impl Registry {
    /// An empty registry.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds an operator whose factory is pure: it opens no session, socket or bus and writes no
    /// file, so `forkflow check` may build it ([`Check::Build`]). A later registration under the
    /// same name replaces the earlier one.
    pub fn register(&mut self, spec: OperatorSpec, factory: Factory) -> &mut Self {
        self.entries
            .insert(spec.name, (spec, factory, Check::Build));
        self
    }

    /// Adds an operator whose factory does I/O (a bridge, a link to another process), with the
    /// checker `forkflow check` runs in its place ([`Check::Params`]).
    pub fn register_io(
        &mut self,
        spec: OperatorSpec,
        factory: Factory,
        checker: Checker,
    ) -> &mut Self {
        self.entries
            .insert(spec.name, (spec, factory, Check::Params(checker)));
        self
    }

    /// The spec of the operator called `name`.
    pub fn spec(&self, name: &str) -> Option<&OperatorSpec> {
        self.entries.get(name).map(|(s, _, _)| s)
    }

    /// The factory of the operator called `name`.
    pub fn factory(&self, name: &str) -> Option<Factory> {
        self.entries.get(name).map(|(_, f, _)| *f)
    }

    /// How the operator called `name` is checked.
    pub fn check(&self, name: &str) -> Option<Check> {
        self.entries.get(name).map(|(_, _, c)| *c)
    }

    /// Whether building the operator called `name` does I/O — opens a session, a socket or a bus
    /// ([`Registry::register_io`]): an *active* operator, which a replay does not build unless
    /// told to.
    pub fn is_active(&self, name: &str) -> bool {
        matches!(self.check(name), Some(Check::Params(_)))
    }

    /// Every operator's name, sorted.
    pub fn names(&self) -> impl Iterator<Item = &'static str> + '_ {
        self.entries.keys().copied()
    }

    /// Every operator's spec, sorted by name.
    pub fn specs(&self) -> impl Iterator<Item = &OperatorSpec> + '_ {
        self.entries.values().map(|(s, _, _)| s)
    }

    /// Tries every built-in node of `dataflow` as `forkflow run` and `forkflow sim` would build
    /// it, starting nothing: a pure operator is built and dropped, one whose factory does I/O has
    /// its parameters checked ([`Check`]). External programs are not tried (their parameters are
    /// theirs to read). Every refusal is returned, in the file's order, each located in the file.
    pub fn check_operators(&self, dataflow: &Dataflow) -> Result<(), Diagnostics> {
        self.check_operators_on(dataflow, None)
    }

    /// [`Registry::check_operators`] for the nodes of `machine` only (every node: `None`): what
    /// `forkflow run` tries before it starts one of them.
    pub fn check_operators_on(
        &self,
        dataflow: &Dataflow,
        machine: Option<MachineIndex>,
    ) -> Result<(), Diagnostics> {
        let mut errors = Vec::new();
        for (i, n) in dataflow.nodes().iter().enumerate() {
            let NodeKind::Operator(name) = &n.kind else {
                continue;
            };
            if machine.is_some_and(|m| m != n.machine) {
                continue;
            }
            let ctx = NodeContext {
                dataflow,
                node: NodeIndex(i),
            };
            let tried = match self.entries.get(name.as_str()) {
                Some((_, factory, Check::Build)) => factory(&ctx).map(drop),
                Some((_, _, Check::Params(checker))) => checker(&ctx),
                None => Err(ctx.error(format!("unknown operator `{name}`"))),
            };
            if let Err(d) = tried {
                errors.push(d);
            }
        }
        if errors.is_empty() {
            Ok(())
        } else {
            Err(Diagnostics(errors))
        }
    }
}
