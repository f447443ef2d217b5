//! Ports as typed indices: an operator names its inputs and outputs once, as constants taken from
//! its [`OperatorSpec`] at compile time, and the executor resolves a node's linked inputs and
//! declared outputs to those indices once, when the node is built. No message is dispatched or
//! sent by comparing names.
//!
//! ```
//! use flow::{In, OperatorSpec, Out, Port};
//! use msgs::MsgKind;
//!
//! const SPEC: OperatorSpec = OperatorSpec {
//!     name: "echo",
//!     summary: "sends back what it gets",
//!     inputs: &[Port::required("pose", MsgKind::Odometry)],
//!     outputs: &[Port::required("pose", MsgKind::Odometry)],
//! };
//! const POSE_IN: In = SPEC.input_id("pose"); // a name the spec lacks does not compile
//! const POSE_OUT: Out = SPEC.output_id("pose");
//! assert_eq!((POSE_IN.index(), POSE_OUT.index()), (0, 0));
//! ```

use crate::descriptor::Node;
use crate::operator::Outputs;
use crate::registry::OperatorSpec;
pub use msgs::{In, Out};

impl OperatorSpec {
    /// The input called `name`. In a `const` a name the spec does not have fails to compile;
    /// at run time it panics (a bug in the operator, never the data).
    pub const fn input_id(&self, name: &str) -> In {
        In::of(self.inputs, name)
    }

    /// The output called `name`; like [`OperatorSpec::input_id`].
    pub const fn output_id(&self, name: &str) -> Out {
        Out::of(self.outputs, name)
    }

    /// The input called `name`, if the spec has one.
    pub fn find_input(&self, name: &str) -> Option<In> {
        In::find(self.inputs, name)
    }

    /// `msg` arrived on `input`, which does not take it: the error, naming the input.
    pub fn unexpected(&self, input: In, msg: msgs::MsgRef<'_>) -> crate::OpError {
        let name = self.inputs.get(input.index()).map_or("?", |p| p.name);
        crate::OpError::unexpected(name, msg)
    }

    /// An output buffer in which every output of the spec is declared (tests, harnesses that
    /// build an operator by hand).
    pub fn outputs(&self) -> Outputs {
        let names: Vec<String> = self.outputs.iter().map(|p| p.name.to_string()).collect();
        Outputs::bound(names.clone(), (0..names.len()).map(Some).collect(), names)
    }
}

/// A node's ports resolved against its operator's spec, once, when the node is built: for each
/// linked input (in the node's order) the operator's [`In`], and the output buffer that maps each
/// [`Out`] to the node's declared output.
#[derive(Debug, Clone)]
pub struct Binding {
    inputs: Vec<In>,
    names: Vec<String>,
    slots: Vec<Option<usize>>,
    port_names: Vec<String>,
}

impl Binding {
    /// Resolves `node` against `spec`. Without a spec (an operator whose ports are the node's
    /// own) the `i`-th input and output are `In::at(i)` and `Out::at(i)`. A port the spec lacks
    /// is refused (the descriptor's check makes this a mismatch between the graph and the
    /// registry it is built with).
    pub fn resolve(spec: Option<&OperatorSpec>, node: &Node) -> Result<Self, String> {
        let names: Vec<String> = node.outputs.iter().map(|o| o.name.clone()).collect();
        let Some(spec) = spec else {
            return Ok(Self {
                inputs: (0..node.inputs.len()).map(In::at).collect(),
                slots: (0..names.len()).map(Some).collect(),
                port_names: names.clone(),
                names,
            });
        };
        let inputs = node
            .inputs
            .iter()
            .map(|i| {
                spec.find_input(&i.name)
                    .ok_or_else(|| format!("operator `{}` has no input `{}`", spec.name, i.name))
            })
            .collect::<Result<Vec<_>, _>>()?;
        if let Some(o) = names.iter().find(|n| Out::find(spec.outputs, n).is_none()) {
            return Err(format!("operator `{}` has no output `{o}`", spec.name));
        }
        let slots = spec
            .outputs
            .iter()
            .map(|p| names.iter().position(|n| n == p.name))
            .collect();
        Ok(Self {
            inputs,
            names,
            slots,
            port_names: spec.outputs.iter().map(|p| p.name.to_string()).collect(),
        })
    }

    /// The operator's input for the node's `k`-th linked input.
    pub fn input(&self, k: usize) -> In {
        self.inputs[k]
    }

    /// The operator's input for the node's input called `name` (a recorded trace names them).
    pub fn input_named(&self, node: &Node, name: &str) -> Option<In> {
        node.inputs
            .iter()
            .position(|i| i.name == name)
            .map(|k| self.inputs[k])
    }

    /// The node's output buffer.
    pub fn outputs(&self) -> Outputs {
        Outputs::bound(
            self.names.clone(),
            self.slots.clone(),
            self.port_names.clone(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::{MsgKind, Port};

    const SPEC: OperatorSpec = OperatorSpec {
        name: "t",
        summary: "",
        inputs: &[
            Port::required("a", MsgKind::Odometry),
            Port::optional("b", MsgKind::Odometry),
        ],
        outputs: &[
            Port::required("x", MsgKind::Odometry),
            Port::optional("y", MsgKind::Odometry),
            Port::optional("z", MsgKind::Odometry),
        ],
    };

    #[test]
    fn names_resolve_to_their_position_in_the_spec() {
        assert_eq!(SPEC.input_id("a").index(), 0);
        assert_eq!(SPEC.input_id("b").index(), 1);
        assert_eq!(SPEC.output_id("z").index(), 2);
        assert_eq!(SPEC.find_input("c"), None);
    }

    #[test]
    fn a_send_goes_to_the_nodes_declared_output_and_an_undeclared_one_is_an_error() {
        // A node that declares z and x (in that order), not y.
        let b = Binding {
            inputs: vec![SPEC.input_id("b"), SPEC.input_id("a")],
            names: vec!["z".into(), "x".into()],
            slots: vec![Some(1), None, Some(0)],
            port_names: vec!["x".into(), "y".into(), "z".into()],
        };
        assert_eq!(b.input(0), SPEC.input_id("b"));
        let mut out = b.outputs();
        assert!(out.has(SPEC.output_id("x")) && !out.has(SPEC.output_id("y")));
        out.send(SPEC.output_id("x"), msgs::Odometry::default());
        out.send(SPEC.output_id("z"), msgs::Odometry::default());
        let sent: Vec<&str> = out.drain().map(|(n, _)| n).collect();
        assert_eq!(sent, ["x", "z"]);
        assert_eq!(out.take_error(), None);
        out.send(SPEC.output_id("y"), msgs::Odometry::default());
        assert_eq!(
            out.take_error(),
            Some(crate::OpError::UndeclaredOutput { output: "y".into() })
        );
    }
}
