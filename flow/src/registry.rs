//! The catalogue of built-in operators: their ports, and how to build one from its parameters.

use std::collections::BTreeMap;

pub use msgs::Port;
use serde::de::DeserializeOwned;

use crate::descriptor::{Dataflow, NodeIndex};
use crate::operator::Operator;
use config::Diagnostic;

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

/// The built-in operators a dataflow file may name.
#[derive(Default)]
pub struct Registry {
    entries: BTreeMap<&'static str, (OperatorSpec, Factory)>,
}

impl Registry {
    /// An empty registry.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds an operator; a later registration under the same name replaces the earlier one.
    pub fn register(&mut self, spec: OperatorSpec, factory: Factory) -> &mut Self {
        self.entries.insert(spec.name, (spec, factory));
        self
    }

    /// The spec of the operator called `name`.
    pub fn spec(&self, name: &str) -> Option<&OperatorSpec> {
        self.entries.get(name).map(|(s, _)| s)
    }

    /// The factory of the operator called `name`.
    pub fn factory(&self, name: &str) -> Option<Factory> {
        self.entries.get(name).map(|(_, f)| *f)
    }

    /// Every operator's name, sorted.
    pub fn names(&self) -> impl Iterator<Item = &'static str> + '_ {
        self.entries.keys().copied()
    }

    /// Every operator's spec, sorted by name.
    pub fn specs(&self) -> impl Iterator<Item = &OperatorSpec> + '_ {
        self.entries.values().map(|(s, _)| s)
    }
}
