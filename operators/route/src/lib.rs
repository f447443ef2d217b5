//! The `route` operator: drives a route of the factory's road network ([`roadmap`]) leg by leg
//! through the local stack, alone (from one node to another, backing out of a closed corridor
//! and routing around it) or under a fleet manager's orders (see [`operator`]).
#![warn(missing_docs)]

pub mod operator;

pub use operator::{Exchange, Link};
