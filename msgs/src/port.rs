//! A typed, named input or output of an operator: the contract two nodes agree on.

use crate::MsgKind;

/// One input or output of an operator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Port {
    /// The port's name.
    pub name: &'static str,
    /// The message type it carries.
    pub kind: MsgKind,
    /// Whether a node of this operator must link it (inputs) or declare it (outputs).
    pub required: bool,
}

impl Port {
    /// A required port.
    pub const fn required(name: &'static str, kind: MsgKind) -> Self {
        Self {
            name,
            kind,
            required: true,
        }
    }
    /// An optional port.
    pub const fn optional(name: &'static str, kind: MsgKind) -> Self {
        Self {
            name,
            kind,
            required: false,
        }
    }
}
