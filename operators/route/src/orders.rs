//! What a fleet manager tells one forklift's `route` node, and what the node tells it back: the
//! granted path, how far along it the forklift may drive now, and how far it has come.
//!
//! In process the two sides share a [`Link`]; the forklift drives only as far as the last
//! [`Orders::limit_m`] it has read, so a forklift that hears nothing more stops there.

use std::sync::{Arc, Mutex};

/// A task at a node of the path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Task {
    /// Dock at the pick station there and lift a bin.
    Pick,
    /// Dock at the drop station there and set the bin down.
    Drop,
}

/// The fleet manager's orders.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Orders {
    /// Counts the grants: a new value is a new path (read once the last one is done).
    pub grant: u64,
    /// The path's nodes, from the one the forklift stands on.
    pub nodes: Vec<usize>,
    /// `edges[i]` goes from `nodes[i]` to `nodes[i + 1]`.
    pub edges: Vec<usize>,
    /// Tasks at path indices (into `nodes`): a station node, its corridor driven back out after.
    pub tasks: Vec<(usize, Task)>,
    /// How far along the path the forklift may drive now, m (arc length from its first node).
    pub limit_m: f64,
}

/// The forklift's progress.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Progress {
    /// The grant it is driving (0: none yet).
    pub grant: u64,
    /// How far along the grant's path it is, m (never decreases within a grant).
    pub along_m: f64,
    /// The grant's path driven to its end and its tasks done.
    pub done: bool,
    /// Tasks done since the start (bins picked up plus set down).
    pub tasks_done: u32,
    /// Set when the forklift gave up on the grant, in words.
    pub failed: Option<String>,
}

/// Both directions of one forklift's link to the fleet manager.
#[derive(Debug, Clone, Default)]
pub struct Exchange {
    /// Written by the fleet manager.
    pub orders: Orders,
    /// Written by the forklift.
    pub progress: Progress,
}

/// A shared [`Exchange`].
pub type Link = Arc<Mutex<Exchange>>;
