//! The space-time reservation table: for every resource (a node, or a physical corridor) the
//! time intervals robots hold it, sorted by start, plus at most one open-ended hold per node
//! (a robot parked there until its next grant).

use roadmap::{EdgeIx, NodeIx, RoadMap};

/// The direction tag of a node reservation (nodes have none).
pub(crate) const NO_DIR: u32 = u32::MAX;

/// One robot's hold of one resource.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Hold {
    /// Start, s (inclusive).
    pub start: f64,
    /// End, s.
    pub end: f64,
    /// The robot.
    pub robot: u32,
    /// The directed edge driven (for a corridor), or [`NO_DIR`] for a node.
    pub dir: u32,
    /// Minimal time gap to a robot driving the same direction, s (0 for nodes).
    pub gap_s: f64,
}

/// An interval a plan wants on a resource, relative to nothing (absolute times).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Want {
    pub res: usize,
    pub start: f64,
    /// `f64::INFINITY` for a final hold.
    pub end: f64,
    pub dir: u32,
    pub gap_s: f64,
}

/// Per resource: its holds sorted by start, and the longest one ever stored (bounds the scan).
#[derive(Debug, Clone, Default)]
struct Slot {
    holds: Vec<Hold>,
    max_len: f64,
    max_gap: f64,
}

/// The table. Resources `0..nodes` are the nodes; then one per corridor (see
/// [`Table::corridor_of`]).
#[derive(Debug, Clone)]
pub(crate) struct Table {
    slots: Vec<Slot>,
    /// Per node: the robot parked there from a time on, open-ended.
    tails: Vec<Option<(u32, f64)>>,
    corridor: Vec<usize>,
    nodes: usize,
}

/// The resource of each edge's corridor: resources `0..nodes` are the nodes; a corridor driven
/// both ways is one resource for both of its edges when it has a single lane or when the lanes
/// are not kept apart ([`crate::Safety::lanes_apart`]); every other edge is its own.
pub(crate) fn corridor_resources(map: &RoadMap, lanes_apart: bool) -> Vec<usize> {
    let nodes = map.nodes.len();
    map.edges
        .iter()
        .enumerate()
        .map(|(e, edge)| nodes + corridor_key(e, edge, lanes_apart))
        .collect()
}

/// The physical corridor edge `e` is driven in, as the smaller of its two edges when both
/// directions share it (see [`corridor_resources`]).
pub(crate) fn corridor_key(e: usize, edge: &roadmap::Edge, lanes_apart: bool) -> usize {
    match edge.twin {
        Some(t) if edge.lanes <= 1 || !lanes_apart => e.min(t),
        _ => e,
    }
}

impl Table {
    /// An empty table for `map`, its corridors' resources by [`corridor_resources`].
    pub fn new(map: &RoadMap, lanes_apart: bool) -> Self {
        let nodes = map.nodes.len();
        let corridor = corridor_resources(map, lanes_apart);
        Self {
            slots: vec![Slot::default(); nodes + map.edges.len()],
            tails: vec![None; nodes],
            corridor,
            nodes,
        }
    }

    /// The resource of edge `e`'s corridor.
    pub fn corridor_of(&self, e: EdgeIx) -> usize {
        self.corridor[e]
    }

    /// The open-ended hold on node `n`, if any: (robot, from).
    pub fn tail(&self, n: NodeIx) -> Option<(u32, f64)> {
        self.tails[n]
    }

    /// Sets or clears the open-ended hold on `n`.
    pub fn set_tail(&mut self, n: NodeIx, tail: Option<(u32, f64)>) {
        self.tails[n] = tail;
    }

    /// Whether two holds on one resource are compatible.
    fn compatible(a: &Want, b: &Hold) -> bool {
        if a.dir != NO_DIR && a.dir == b.dir {
            // Followers in one direction: the later one keeps the gap at entry and at exit.
            let g = a.gap_s.max(b.gap_s);
            (a.start >= b.start + g && a.end >= b.end + g)
                || (b.start >= a.start + g && b.end >= a.end + g)
        } else {
            // A node, or a single-lane corridor driven the other way: exclusive.
            a.end <= b.start || b.end <= a.start
        }
    }

    /// How much later `w` must start so that it no longer conflicts with one of the holds of
    /// other robots it now conflicts with (`Some(0.0)`: no conflict); `None` when no delay ever
    /// helps (an open-ended hold of another robot is in the way).
    pub fn delay_needed(&self, w: &Want, robot: u32) -> Option<f64> {
        if w.res < self.nodes
            && let Some((r, from)) = self.tails[w.res]
            && r != robot
            && w.end > from
        {
            return None;
        }
        let slot = &self.slots[w.res];
        let g = w.gap_s.max(slot.max_gap);
        let hi = if w.end.is_finite() {
            slot.holds.partition_point(|h| h.start < w.end + g)
        } else {
            slot.holds.len()
        };
        let lo_start = w.start - slot.max_len - g;
        let mut need: f64 = 0.0;
        for h in slot.holds[..hi].iter().rev() {
            if h.start < lo_start {
                break;
            }
            if h.robot == robot || Self::compatible(w, h) {
                continue;
            }
            let shift = if w.dir != NO_DIR && w.dir == h.dir {
                let g = w.gap_s.max(h.gap_s);
                (h.start + g - w.start).max(h.end + g - w.end)
            } else {
                h.end - w.start
            };
            need = need.max(shift);
        }
        Some(need)
    }

    /// The start of the first hold of another robot on `res` that starts at or after `t`
    /// (`INFINITY` if none), and its end; an open-ended hold counts.
    pub fn next_hold_after(&self, res: usize, t: f64, robot: u32) -> (f64, f64) {
        let slot = &self.slots[res];
        let i = slot.holds.partition_point(|h| h.start < t);
        let mut best = (f64::INFINITY, f64::INFINITY);
        if let Some(h) = slot.holds[i..].iter().find(|h| h.robot != robot) {
            best = (h.start, h.end);
        }
        if res < self.nodes
            && let Some((r, from)) = self.tails[res]
            && r != robot
            && from >= t
            && from < best.0
        {
            best = (from, f64::INFINITY);
        }
        best
    }

    /// Stores a finite hold.
    pub fn insert(&mut self, res: usize, h: Hold) {
        let slot = &mut self.slots[res];
        let i = slot.holds.partition_point(|x| x.start <= h.start);
        slot.max_len = slot.max_len.max(h.end - h.start);
        slot.max_gap = slot.max_gap.max(h.gap_s);
        slot.holds.insert(i, h);
    }

    /// Robot `robot` has begun to use `res` at `now`, maybe before its timetable said: its first
    /// hold of it that starts later (or its open-ended one) now starts at `now`, so that no later
    /// plan slips in before it.
    pub fn pin(&mut self, res: usize, robot: u32, now: f64) {
        if res < self.nodes
            && let Some((r, from)) = self.tails[res]
            && r == robot
            && from > now
        {
            self.tails[res] = Some((r, now));
        }
        let slot = &mut self.slots[res];
        if let Some(i) = slot
            .holds
            .iter()
            .position(|h| h.robot == robot && h.start > now)
        {
            let mut h = slot.holds.remove(i);
            h.start = now;
            slot.max_len = slot.max_len.max(h.end - h.start);
            let j = slot.holds.partition_point(|x| x.start <= h.start);
            slot.holds.insert(j, h);
        }
    }

    /// Forgets every hold that ended before `t` (no query will ever look there again).
    pub fn forget_before(&mut self, t: f64) {
        for slot in &mut self.slots {
            slot.holds.retain(|h| h.end >= t);
        }
    }

    /// Finite holds stored (for statistics and tests).
    pub fn len(&self) -> usize {
        self.slots.iter().map(|s| s.holds.len()).sum()
    }
}
