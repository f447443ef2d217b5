//! The conflict checker: replays the robots' actual trajectories (which edge each one drove
//! when, and where it stood in between) and counts every unsafe encounter. It knows nothing of
//! the reservation table: it works from positions over time only.

use roadmap::{EdgeIx, NodeIx, RoadMap};

use crate::manager::Safety;

/// Tolerance of the checker's comparisons, s or m.
const TOL: f64 = 1e-6;

/// One edge driven: entered (left its start node) at `enter_s`, left (reached its end node)
/// at `exit_s`, at constant speed.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Drive {
    /// The edge.
    pub edge: EdgeIx,
    /// Entry time, s.
    pub enter_s: f64,
    /// Exit time, s.
    pub exit_s: f64,
}

/// A robot's whole motion: its start node (where it stands from time 0) and the edges it
/// drove, in order; between two drives it stands at the node they share.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct Trajectory {
    /// Where it stands at time 0.
    pub start: NodeIx,
    /// The edges driven, in time order.
    pub drives: Vec<Drive>,
}

/// What the checker found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct Conflicts {
    /// Pairs of robots in one single-lane corridor, driving opposite ways, at one time.
    pub head_on: u64,
    /// Pairs of robots within the node radius of one node at one time.
    pub node: u64,
    /// Pairs of robots on one directed edge closer than the safe gap.
    pub follow: u64,
    /// Trajectory faults: a drive that does not start where the last one ended, starts before
    /// it ended, runs backwards in time, or exceeds the speed limit.
    pub broken: u64,
}

impl Conflicts {
    /// All conflicts (trajectory faults included).
    pub fn total(&self) -> u64 {
        self.head_on + self.node + self.follow + self.broken
    }
}

/// A robot near a node from `start` to `end`.
#[derive(Debug, Clone, Copy)]
struct Stay {
    robot: usize,
    start: f64,
    end: f64,
}

/// A drive, tagged with its robot.
#[derive(Debug, Clone, Copy)]
struct Run {
    robot: usize,
    edge: EdgeIx,
    enter: f64,
    exit: f64,
}

/// Checks the trajectories up to `end_s` (robots stand at their last node until then).
pub fn check(map: &RoadMap, safety: &Safety, trajs: &[Trajectory], end_s: f64) -> Conflicts {
    let r = safety.node_radius_m;
    let mut c = Conflicts::default();
    let mut stays: Vec<Vec<Stay>> = vec![Vec::new(); map.nodes.len()];
    let mut corridors: Vec<Vec<Run>> = vec![Vec::new(); map.edges.len()];
    let mut directed: Vec<Vec<Run>> = vec![Vec::new(); map.edges.len()];
    // The time to cover the node radius (or the whole edge, if shorter) on a drive.
    let near = |d: &Drive| {
        let e = &map.edges[d.edge];
        (d.exit_s - d.enter_s) * (r / e.length_m).min(1.0)
    };
    for (robot, t) in trajs.iter().enumerate() {
        let mut at = t.start;
        let mut since = f64::NEG_INFINITY;
        let mut free_from = f64::NEG_INFINITY;
        for d in &t.drives {
            let Some(e) = map.edges.get(d.edge) else {
                c.broken += 1;
                continue;
            };
            let speed = e.length_m / (d.exit_s - d.enter_s);
            if e.from != at
                || d.enter_s + TOL < free_from
                || d.exit_s <= d.enter_s
                || speed > e.speed_mps * (1.0 + 1e-9) + TOL
            {
                c.broken += 1;
            }
            stays[at].push(Stay {
                robot,
                start: since,
                end: d.enter_s + near(d),
            });
            let run = Run {
                robot,
                edge: d.edge,
                enter: d.enter_s,
                exit: d.exit_s,
            };
            let key = crate::table::corridor_key(d.edge, e, safety.lanes_apart);
            corridors[key].push(run);
            directed[d.edge].push(run);
            at = e.to;
            since = d.exit_s - near(d);
            free_from = d.exit_s;
        }
        stays[at].push(Stay {
            robot,
            start: since,
            end: end_s.max(since),
        });
    }
    for list in &mut stays {
        list.sort_by(|a, b| a.start.total_cmp(&b.start));
        for (i, a) in list.iter().enumerate() {
            for b in &list[i + 1..] {
                if b.start >= a.end - TOL {
                    break;
                }
                if b.robot != a.robot {
                    c.node += 1;
                }
            }
        }
    }
    for list in &mut corridors {
        list.sort_by(|a, b| a.enter.total_cmp(&b.enter));
        for (i, a) in list.iter().enumerate() {
            for b in &list[i + 1..] {
                if b.enter >= a.exit - TOL {
                    // Sorted by entry: no later run overlaps `a` either.
                    break;
                }
                if b.robot != a.robot && b.edge != a.edge {
                    c.head_on += 1;
                }
            }
        }
    }
    for (e, list) in directed.iter_mut().enumerate() {
        let len = map.edges[e].length_m;
        list.sort_by(|a, b| a.enter.total_cmp(&b.enter));
        for (i, a) in list.iter().enumerate() {
            for b in &list[i + 1..] {
                if b.enter >= a.exit - TOL {
                    break;
                }
                if b.robot == a.robot {
                    continue;
                }
                // Both on the edge during [lo, hi]; positions are linear in time, so the
                // closest approach is at an end of the overlap, or zero if they cross.
                let (lo, hi) = (a.enter.max(b.enter), a.exit.min(b.exit));
                let pos = |x: &Run, t: f64| (t - x.enter) / (x.exit - x.enter) * len;
                let d_lo = pos(a, lo) - pos(b, lo);
                let d_hi = pos(a, hi) - pos(b, hi);
                let closest = if d_lo.signum() != d_hi.signum() {
                    0.0
                } else {
                    d_lo.abs().min(d_hi.abs())
                };
                if closest < safety.gap_m - TOL {
                    c.follow += 1;
                }
            }
        }
    }
    c
}
