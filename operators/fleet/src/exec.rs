//! Carrying out grants with forklifts that are never on time: the timetable's *order*, not its
//! clock.
//!
//! A [`Grant`] is a timetable at the speed limits; a real forklift turns in place, slows for a
//! junction, docks, and falls behind it. Following the clock would then let two forklifts into
//! one corridor. Instead, every resource (node, corridor) keeps the queue of the holds that
//! grants placed on it, in the timetable's order, and a forklift may take a resource only when
//! every hold queued before its own has been let go (the idea of an action dependency graph,
//! Hönig et al., "Persistent and robust execution of MAPF schedules in warehouses", 2019). Since
//! the timetables never overlap on a resource, every wait points to a hold that comes earlier
//! in timetable time, so waits cannot form a cycle, however late anyone is.
//!
//! Positions are arc lengths along the robot's granted path (`along`, m, from its start node).
//! For each pass of the path, in order:
//! - the corridor is taken before leaving the pass's start node, and let go once the robot is
//!   [`Safety::node_radius_m`] past its end node (or at the end of the path); a follower in the
//!   same direction may take it once the robot ahead is [`Safety::gap_m`] into it;
//! - the end node is taken [`Safety::node_radius_m`] before it (the stop line) and let go the
//!   same distance after it; the path's final node is kept until the robot's next grant.
//!
//! [`Exec::limit_m`] is how far the robot may drive now: the end of the grant's segment it is in
//! (a waiting point; the next one's once it is close), or sooner the point where its first
//! resource not yet taken is needed, or the gap behind a robot ahead in its corridor. A robot
//! that hears nothing more stops there.

use roadmap::{NodeIx, RoadMap};

use crate::manager::{Grant, Safety};
use crate::table::{NO_DIR, corridor_resources};

/// The next segment is released once the robot is this close to the end of its current one, m
/// (stopping from 1.5 m/s at 0.5 m/s² takes 2.25 m): it drives on without stopping there.
pub const RELEASE_AHEAD_M: f64 = 3.0;

/// Behind a robot in its corridor, the limit moves in steps of this, m.
pub const FOLLOW_STEP_M: f64 = 1.0;

/// One resource a path needs, in order.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Step {
    res: usize,
    /// The directed edge for a corridor, [`NO_DIR`] for a node.
    dir: u32,
    /// Timetable time (orders the queue), s.
    start_s: f64,
    /// Needed before `along` passes this, m.
    acquire_m: f64,
    /// Let go once `along` reaches this, m (`INFINITY`: kept until the next grant).
    release_m: f64,
    /// A follower in the same direction may take it once `along` reaches this, m.
    follow_m: f64,
}

#[derive(Debug, Clone)]
struct Run {
    grant: u64,
    nodes: Vec<NodeIx>,
    /// Arc length at each node of the path, m.
    arcs: Vec<f64>,
    steps: Vec<Step>,
    /// Steps taken so far (a prefix).
    taken: usize,
    /// Steps let go.
    released: Vec<bool>,
    along_m: f64,
    /// Arc length at the end of each segment of the grant (its waiting points), m.
    segment_ends: Vec<f64>,
}

/// A queued hold: robot, grant, step, timetable time.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Queued {
    robot: usize,
    grant: u64,
    step: usize,
    start_s: f64,
}

/// The executor: the queues of every resource and each robot's path.
#[derive(Debug, Clone)]
pub struct Exec {
    safety: Safety,
    corridor: Vec<usize>,
    queues: Vec<Vec<Queued>>,
    runs: Vec<Option<Run>>,
    grants: u64,
    /// (robot, resource) taken since the last [`Exec::taken`].
    taken_log: Vec<(usize, usize)>,
}

impl Exec {
    /// An executor for `robots` robots on `map`, with the manager's safety distances.
    pub fn new(map: &RoadMap, safety: Safety, robots: usize) -> Self {
        Self {
            safety,
            corridor: corridor_resources(map, safety.lanes_apart),
            queues: vec![Vec::new(); map.nodes.len() + map.edges.len()],
            runs: vec![None; robots],
            grants: 0,
            taken_log: Vec::new(),
        }
    }

    /// Robot `grant.robot` starts on `grant`: its previous grant's holds are let go (it stands
    /// at that grant's final node, this one's start) and this one's are queued.
    pub fn start(&mut self, map: &RoadMap, grant: &Grant) {
        let r = grant.robot;
        if r >= self.runs.len() {
            self.runs.resize(r + 1, None);
        }
        if let Some(old) = self.runs[r].take() {
            for s in old.steps {
                self.queues[s.res].retain(|q| !(q.robot == r && q.grant == old.grant));
            }
        }
        let sf = self.safety;
        let mut arcs = vec![0.0];
        for p in &grant.passes {
            let last = arcs[arcs.len() - 1];
            arcs.push(last + map.edges[p.edge].length_m);
        }
        let total = arcs[arcs.len() - 1];
        let mut steps = vec![Step {
            res: grant.nodes[0],
            dir: NO_DIR,
            start_s: f64::NEG_INFINITY,
            acquire_m: f64::NEG_INFINITY,
            release_m: if grant.passes.is_empty() {
                f64::INFINITY
            } else {
                sf.node_radius_m.min(total)
            },
            follow_m: f64::INFINITY,
        }];
        let k = grant.passes.len();
        for (i, p) in grant.passes.iter().enumerate() {
            let (a, b) = (arcs[i], arcs[i + 1]);
            let after = if i + 2 <= k { arcs[i + 2] } else { b };
            steps.push(Step {
                res: self.corridor[p.edge],
                dir: p.edge as u32,
                start_s: p.enter_s,
                acquire_m: a,
                release_m: (b + sf.node_radius_m).min(after),
                follow_m: a + sf.gap_m,
            });
            let release = if i + 1 == k {
                f64::INFINITY
            } else {
                (b + sf.node_radius_m).min(after)
            };
            steps.push(Step {
                res: grant.nodes[i + 1],
                dir: NO_DIR,
                start_s: p.exit_s,
                acquire_m: (b - sf.node_radius_m).max(a),
                release_m: release,
                follow_m: release,
            });
        }
        self.grants += 1;
        let id = self.grants;
        for (j, s) in steps.iter().enumerate() {
            let runs = &self.runs;
            let q = &mut self.queues[s.res];
            let mut at = q.partition_point(|x| x.start_s <= s.start_s);
            // Never before a hold another robot has already taken: it is on its way there.
            if let Some(k) = q.iter().rposition(|x| {
                runs[x.robot]
                    .as_ref()
                    .is_some_and(|o| o.grant == x.grant && x.step < o.taken)
            }) {
                at = at.max(k + 1);
            }
            q.insert(
                at,
                Queued {
                    robot: r,
                    grant: id,
                    step: j,
                    start_s: s.start_s,
                },
            );
        }
        let n = steps.len();
        let segment_ends = grant.segments.iter().map(|s| arcs[s.end_pass]).collect();
        self.runs[r] = Some(Run {
            segment_ends,
            grant: id,
            nodes: grant.nodes.clone(),
            arcs,
            steps,
            taken: 0,
            released: vec![false; n],
            along_m: 0.0,
        });
    }

    /// Robot `r` is `along_m` along its path: what it has passed is let go.
    pub fn progress(&mut self, r: usize, along_m: f64) {
        let Some(Some(run)) = self.runs.get_mut(r) else {
            return;
        };
        run.along_m = run.along_m.max(along_m);
        let (grant, along) = (run.grant, run.along_m);
        for j in 0..run.taken {
            let s = run.steps[j];
            if !run.released[j] && along >= s.release_m {
                run.released[j] = true;
                self.queues[s.res].retain(|q| !(q.robot == r && q.grant == grant && q.step == j));
            }
        }
    }

    /// Whether robot `r` may take its step `j` now.
    fn may_take(&self, r: usize, run: &Run, j: usize) -> bool {
        let s = run.steps[j];
        for q in &self.queues[s.res] {
            if q.robot == r && q.grant == run.grant && q.step == j {
                return true;
            }
            if q.robot == r {
                continue;
            }
            let Some(other) = self.runs[q.robot].as_ref().filter(|o| o.grant == q.grant) else {
                continue;
            };
            let os = other.steps[q.step];
            let follows = s.dir != NO_DIR && s.dir == os.dir && q.step < other.taken;
            if !(follows && other.along_m >= os.follow_m) {
                return false;
            }
        }
        // Not queued: let go already (cannot happen before it is taken).
        true
    }

    /// How far robot `r` may drive along its path now, m: takes every resource it can, in
    /// order, and stops at the first it cannot. `None` for a robot without a grant.
    pub fn limit_m(&mut self, r: usize) -> Option<f64> {
        let mut run = self.runs.get_mut(r)?.take()?;
        let total = run.arcs[run.arcs.len() - 1];
        // No further than the end of the segment it is in (a waiting point), or the next one's
        // once it is within RELEASE_AHEAD_M of it: so a robot that hears nothing more stops at a
        // waiting point (or where a resource was not free), never beyond. Resources are taken
        // only up to there: a grant made later may still come first further on.
        let horizon = run
            .segment_ends
            .iter()
            .copied()
            .find(|&e| e > run.along_m + RELEASE_AHEAD_M)
            .unwrap_or(total);
        while run.taken < run.steps.len()
            && run.steps[run.taken].acquire_m <= horizon
            && self.may_take(r, &run, run.taken)
        {
            self.taken_log.push((r, run.steps[run.taken].res));
            run.taken += 1;
        }
        let mut limit = match run.steps.get(run.taken) {
            Some(s) => s.acquire_m.max(0.0).min(total),
            None => total,
        };
        // In a corridor behind a robot driving the same way: stay the gap behind it.
        for j in 0..run.taken {
            let s = run.steps[j];
            if run.released[j] || s.dir == NO_DIR {
                continue;
            }
            for q in &self.queues[s.res] {
                if q.robot == r {
                    break;
                }
                let Some(other) = self.runs[q.robot].as_ref().filter(|o| o.grant == q.grant) else {
                    continue;
                };
                let os = other.steps[q.step];
                if os.dir == s.dir && q.step < other.taken {
                    // In whole FOLLOW_STEP_M: the forklift's goal moves in steps, not every tick.
                    let ahead = other.along_m - os.acquire_m - self.safety.gap_m;
                    let ahead = (ahead / FOLLOW_STEP_M).floor() * FOLLOW_STEP_M;
                    limit = limit.min(s.acquire_m + ahead);
                }
            }
        }
        let limit = limit.min(horizon).max(run.along_m.min(total));
        self.runs[r] = Some(run);
        self.progress(r, f64::NEG_INFINITY);
        Some(limit)
    }

    /// The (robot, resource) pairs taken since the last call: hand each to
    /// [`FleetManager::pin`](crate::FleetManager::pin), so that requests planned from now on
    /// come after what is already under way.
    pub fn taken(&mut self) -> Vec<(usize, usize)> {
        std::mem::take(&mut self.taken_log)
    }

    /// Robot `r`'s path: its nodes and the arc length at each, m.
    pub fn path(&self, r: usize) -> Option<(&[NodeIx], &[f64])> {
        let run = self.runs.get(r)?.as_ref()?;
        Some((&run.nodes, &run.arcs))
    }

    /// The robot whose hold robot `r` is waiting for, if it is waiting (for a deadlock report).
    pub fn waiting_for(&self, r: usize) -> Option<usize> {
        let run = self.runs.get(r)?.as_ref()?;
        let s = run.steps.get(run.taken)?;
        self.queues[s.res]
            .iter()
            .take_while(|q| !(q.robot == r && q.grant == run.grant))
            .find(|q| q.robot != r)
            .map(|q| q.robot)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::manager::{FleetManager, Stop};
    use msgs::Point2;
    use roadmap::map::{Edge, Node, push_corridor};

    fn node(x: f64, y: f64, holding: bool) -> Node {
        Node {
            id: 0,
            name: None,
            position: Point2::new(x, y),
            station: None,
            holding,
            charger: false,
        }
    }

    fn corridor(edges: &mut Vec<Edge>, nodes: &[Node], a: usize, b: usize, lanes: u8) {
        let (pa, pb) = (nodes[a].position, nodes[b].position);
        push_corridor(
            edges,
            Edge {
                id: edges.len() as u64,
                reversed: false,
                from: a,
                to: b,
                line: vec![pa, pb],
                length_m: pa.dist(pb),
                width_m: 2.0,
                speed_mps: 1.0,
                lanes,
                door: None,
                penalty_s: 0.0,
                twin: None,
            },
            true,
        );
    }

    /// h0 —(single lane, 20 m)— m —(20 m)— h1, holding points at both ends; parking spurs of
    /// 10 m: p0 beside h0, p1 and p2 beside h1.
    fn lane() -> RoadMap {
        let nodes = vec![
            node(0.0, 0.0, true),    // 0 h0
            node(20.0, 0.0, false),  // 1 m
            node(40.0, 0.0, true),   // 2 h1
            node(0.0, -10.0, true),  // 3 p0
            node(40.0, -10.0, true), // 4 p1
            node(40.0, 10.0, true),  // 5 p2
        ];
        let mut edges = Vec::new();
        corridor(&mut edges, &nodes, 0, 1, 1);
        corridor(&mut edges, &nodes, 1, 2, 1);
        corridor(&mut edges, &nodes, 3, 0, 1);
        corridor(&mut edges, &nodes, 4, 2, 1);
        corridor(&mut edges, &nodes, 2, 5, 1);
        RoadMap::from_parts(nodes, edges)
    }

    #[test]
    fn a_late_robot_keeps_the_single_lane_the_timetable_gave_it_first() {
        let map = lane();
        let sf = Safety::default();
        let mut fm = FleetManager::new(&map, sf, &[3, 4]).expect("starts");
        let mut ex = Exec::new(&map, sf, 2);
        // Robot 0: p0 → h0 → m → h1 → p2, 60 m.
        let g0 = fm
            .request(
                0,
                0.0,
                &[Stop {
                    node: 5,
                    dwell_s: 0.0,
                }],
            )
            .expect("robot 0");
        ex.start(&map, &g0);
        // Robot 1: p1 → h1 → m → h0, the lane the other way: the timetable puts it after.
        let g1 = fm
            .request(
                1,
                0.0,
                &[Stop {
                    node: 0,
                    dwell_s: 0.0,
                }],
            )
            .expect("robot 1");
        ex.start(&map, &g1);
        assert!(
            g1.passes[1].enter_s >= g0.passes[2].exit_s,
            "the timetable orders them"
        );
        // Robot 0 is late (it has not moved): robot 1 may drive up to the stop line before h1,
        // never into the lane.
        let l1 = ex.limit_m(1).expect("grant");
        assert!((l1 - (10.0 - sf.node_radius_m)).abs() < 1e-9, "limit {l1}");
        assert_eq!(ex.waiting_for(1), Some(0));
        // Robot 0 may drive on to its first waiting point (h0, 10 m), the next one (h1, 50 m)
        // once it is within RELEASE_AHEAD_M of it.
        assert_eq!(ex.limit_m(0), Some(10.0));
        let at = |ex: &mut Exec, r: usize, along: f64| {
            ex.progress(r, along);
            ex.limit_m(r)
        };
        assert_eq!(at(&mut ex, 0, 10.0 - RELEASE_AHEAD_M + 0.1), Some(50.0));
        // Robot 0 in the lane, then at h1: robot 1 still waits at its stop line …
        at(&mut ex, 0, 30.0);
        assert_eq!(ex.limit_m(1), Some(10.0 - sf.node_radius_m));
        at(&mut ex, 0, 50.0 + sf.node_radius_m - 0.1);
        assert_eq!(ex.limit_m(1), Some(10.0 - sf.node_radius_m));
        // … until robot 0 is out of the lane and off h1: then to h1, its first waiting point,
        // and on through the lane to its goal h0 (50 m) once close to h1.
        at(&mut ex, 0, 50.0 + sf.node_radius_m);
        assert_eq!(ex.limit_m(1), Some(10.0));
        assert_eq!(at(&mut ex, 1, 10.0 - RELEASE_AHEAD_M + 0.1), Some(50.0));
        assert_eq!(ex.waiting_for(1), None);
    }

    #[test]
    fn a_follower_keeps_the_gap_and_a_head_on_robot_waits_for_the_whole_corridor() {
        let map = lane();
        let sf = Safety::default();
        let mut fm = FleetManager::new(&map, sf, &[3, 0]).expect("starts");
        let mut ex = Exec::new(&map, sf, 2);
        // Robot 1 on h0 goes to h1 first; robot 0 from p0 follows it down the lane to m.
        let g1 = fm
            .request(
                1,
                0.0,
                &[Stop {
                    node: 2,
                    dwell_s: 0.0,
                }],
            )
            .expect("robot 1");
        ex.start(&map, &g1);
        let g0 = fm
            .request(
                0,
                0.0,
                &[Stop {
                    node: 1,
                    dwell_s: 0.0,
                }],
            )
            .expect("robot 0");
        ex.start(&map, &g0);
        assert_eq!(ex.limit_m(1), Some(40.0));
        // Robot 0 needs h0, which robot 1 stands on: the stop line 2 m before it.
        assert_eq!(ex.limit_m(0), Some(10.0 - sf.node_radius_m));
        // Robot 1 has left h0's circle: robot 0 may reach h0, but not enter the lane until robot 1
        // is the gap into it.
        ex.progress(1, sf.node_radius_m);
        assert_eq!(ex.limit_m(0), Some(10.0));
        let at = |ex: &mut Exec, r: usize, along: f64| {
            ex.progress(r, along);
            ex.limit_m(r)
        };
        assert_eq!(
            at(&mut ex, 0, 10.0),
            Some(10.0),
            "at h0, waiting for the gap"
        );
        ex.progress(1, sf.gap_m);
        assert_eq!(ex.limit_m(0), Some(10.0), "in, the gap behind");
        // In the corridor it stays the gap behind the robot ahead …
        ex.progress(1, 15.0);
        assert_eq!(ex.limit_m(0), Some(10.0 + 15.0 - sf.gap_m));
        // … in whole steps.
        ex.progress(1, 15.5);
        assert_eq!(ex.limit_m(0), Some(10.0 + 15.0 - sf.gap_m));
        // … until that one is past m (robot 0's goal): then all the way.
        ex.progress(1, 20.0 + sf.node_radius_m);
        assert_eq!(ex.limit_m(0), Some(30.0));
    }
}
