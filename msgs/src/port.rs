//! A typed, named input or output of an operator: the contract two nodes agree on; and the typed
//! index an operator addresses it by ([`In`], [`Out`]: the port's position in its list, taken
//! from the name at compile time).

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

macro_rules! port_index {
    ($(#[$doc:meta])* $name:ident, $what:literal) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub struct $name(u16);

        impl $name {
            #[doc = concat!("The ", $what, " called `name` in `ports`. In a `const` a name the list")]
            /// lacks fails to compile; at run time it panics (a bug in the operator, never the
            /// data).
            pub const fn of(ports: &[Port], name: &str) -> Self {
                match find(ports, name) {
                    Some(i) => $name(i as u16),
                    None => panic!(concat!("no ", $what, " of that name")),
                }
            }
            #[doc = concat!("The ", $what, " called `name` in `ports`, if there is one.")]
            pub const fn find(ports: &[Port], name: &str) -> Option<Self> {
                match find(ports, name) {
                    Some(i) => Some($name(i as u16)),
                    None => None,
                }
            }
            /// The `i`-th port (for an operator whose ports are its node's own, in the node's
            /// order).
            pub const fn at(i: usize) -> Self {
                $name(i as u16)
            }
            /// The position.
            pub const fn index(self) -> usize {
                self.0 as usize
            }
        }
    };
}

port_index!(
    /// An input of an operator: the position of its port in the operator's list of inputs.
    /// Taken from the name once, in a `const` ([`In::of`]), and matched on by the operator.
    In,
    "input"
);
port_index!(
    /// An output of an operator: the position of its port in the operator's list of outputs
    /// ([`Out::of`]).
    Out,
    "output"
);

const fn same(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        if a[i] != b[i] {
            return false;
        }
        i += 1;
    }
    true
}

const fn find(ports: &[Port], name: &str) -> Option<usize> {
    let mut i = 0;
    while i < ports.len() {
        if same(ports[i].name, name) {
            return Some(i);
        }
        i += 1;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    const PORTS: &[Port] = &[
        Port::required("pose", MsgKind::Odometry),
        Port::optional("po", MsgKind::Odometry),
        Port::optional("scan", MsgKind::Scan),
    ];

    #[test]
    fn a_name_is_its_position_and_only_the_whole_name_matches() {
        const SCAN: In = In::of(PORTS, "scan");
        assert_eq!(SCAN.index(), 2);
        assert_eq!(Out::of(PORTS, "po").index(), 1);
        assert_eq!(In::find(PORTS, "pos"), None);
        assert_eq!(In::find(PORTS, "pose"), Some(In::at(0)));
        assert!(std::panic::catch_unwind(|| Out::of(PORTS, "odom")).is_err());
    }
}
