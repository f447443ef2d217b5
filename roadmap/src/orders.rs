//! What a fleet manager tells one forklift's `route` node, and what the node tells it back: the
//! granted path, how far along it the forklift may drive now, and how far it has come.
//!
//! The forklift drives only as far as the last [`Orders::limit_m`] it has read, so a forklift
//! that hears nothing more stops there.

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

impl Orders {
    /// The orders of a message, checked against `map`: every node and edge on it, each edge from
    /// the node before it to the node after it, the tasks at station nodes of the right kind.
    pub fn from_msg(map: &crate::RoadMap, m: &msgs::FleetOrders) -> Result<Orders, String> {
        let nodes: Vec<usize> = m.nodes.iter().map(|&n| n as usize).collect();
        let edges: Vec<usize> = m.edges.iter().map(|&e| e as usize).collect();
        if let Some(&n) = nodes.iter().find(|&&n| n >= map.nodes.len()) {
            return Err(format!("grant {}: no node {n} on the map", m.grant));
        }
        if !edges.is_empty() && nodes.len() != edges.len() + 1 {
            return Err(format!(
                "grant {}: {} nodes for {} edges",
                m.grant,
                nodes.len(),
                edges.len()
            ));
        }
        for (i, &e) in edges.iter().enumerate() {
            match map.edges.get(e) {
                Some(edge) if edge.from == nodes[i] && edge.to == nodes[i + 1] => {}
                _ => {
                    return Err(format!(
                        "grant {}: edge {e} does not join path nodes {i} and {}",
                        m.grant,
                        i + 1
                    ));
                }
            }
        }
        let mut tasks = Vec::new();
        for (at, task, kind) in [
            (m.pick_at, Task::Pick, crate::StationKind::Pick),
            (m.drop_at, Task::Drop, crate::StationKind::Drop),
        ] {
            if at == msgs::NO_TASK {
                continue;
            }
            let ok = nodes
                .get(at as usize)
                .is_some_and(|&n| map.nodes[n].station.is_some_and(|s| s.kind == kind));
            if !ok {
                return Err(format!(
                    "grant {}: path node {at} is not a {kind:?} station",
                    m.grant
                ));
            }
            tasks.push((at as usize, task));
        }
        if !(m.limit_m.is_finite() && m.limit_m >= 0.0) {
            return Err(format!("grant {}: limit {} m", m.grant, m.limit_m));
        }
        Ok(Orders {
            grant: m.grant,
            nodes,
            edges,
            tasks,
            limit_m: m.limit_m,
        })
    }

    /// These orders as a message, stamped `header`; `None` when the path does not fit one.
    pub fn to_msg(&self, header: msgs::Header) -> Option<Box<msgs::FleetOrders>> {
        let mut m = msgs::zeroed_box::<msgs::FleetOrders>();
        m.header = header;
        m.grant = self.grant;
        m.limit_m = self.limit_m;
        m.pick_at = msgs::NO_TASK;
        m.drop_at = msgs::NO_TASK;
        for &(at, task) in &self.tasks {
            match task {
                Task::Pick => m.pick_at = at as u32,
                Task::Drop => m.drop_at = at as u32,
            }
        }
        let nodes: Vec<u32> = self.nodes.iter().map(|&n| n as u32).collect();
        let edges: Vec<u32> = self.edges.iter().map(|&e| e as u32).collect();
        m.nodes.extend_from_slice(&nodes).ok()?;
        m.edges.extend_from_slice(&edges).ok()?;
        Some(m)
    }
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

impl Progress {
    /// This progress as a message, stamped `header`.
    pub fn to_msg(&self, header: msgs::Header) -> msgs::FleetProgress {
        msgs::FleetProgress {
            header,
            grant: self.grant,
            along_m: self.along_m,
            done: self.done.into(),
            tasks_done: self.tasks_done,
        }
    }

    /// The progress a message carries.
    pub fn from_msg(m: &msgs::FleetProgress) -> Progress {
        Progress {
            grant: m.grant,
            along_m: m.along_m,
            done: m.done == 1,
            tasks_done: m.tasks_done,
            failed: None,
        }
    }
}
