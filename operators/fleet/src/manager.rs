//! The fleet manager: routes a robot's request, schedules it against every reservation already
//! granted, and grants it (all or nothing).
//!
//! The idea is prioritised planning in space and time: requests are served one at a time, each
//! one planned against the time intervals that earlier grants already hold on nodes and corridors
//! (a space-time reservation table), and its own intervals are then added. Along the chosen route
//! the robot may wait only at *waiting points* (its start, holding points, and the stations where
//! it dwells anyway); between two waiting points it drives without stopping at the speed limits.
//! The search over departure times is a safe-interval search restricted to the route: at each
//! waiting point the free stretches of time between other robots' holds ("safe intervals") are
//! the states, and arriving earlier within one interval is never worse than arriving later, so
//! the earliest arrival per (waiting point, interval) is all that must be kept.
//!
//! Deadlock freedom is by construction: a grant is a complete, finite timetable up to the
//! robot's final node, which it then holds open-ended until its next grant; every timetable is
//! conflict-free against every other, so every granted robot reaches its final node. A request
//! that cannot be scheduled (its goal held open-ended by another robot, or no route around the
//! parked robots) is refused with an error; nothing is reserved then.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use roadmap::{EdgeIx, NodeIx, RoadMap, RouteError, Router};

use crate::table::{Hold, NO_DIR, Table, Want};

/// The safety distances the manager keeps (and the conflict checker checks).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Safety {
    /// A robot occupies a node while it is within this distance of it, m: two robots are
    /// never within it of one node at the same time.
    pub node_radius_m: f64,
    /// Minimal distance between two robots driving one direction of one corridor, m.
    pub gap_m: f64,
    /// Extra time added on both sides of every reservation, s (numerical headroom).
    pub margin_s: f64,
    /// The two directions of a two-lane corridor keep to lanes of their own, so they never meet
    /// (the graph-level model of [`crate::sim`]). The stack as built drives every corridor's
    /// centre line: then (`false`) a two-lane corridor is one resource, like a single lane, and
    /// only followers share it.
    pub lanes_apart: bool,
}

impl Default for Safety {
    /// 2 m around a node (a forklift is about 2.5 m long with its forks), 4 m between
    /// followers, 0.05 s of headroom, lanes apart.
    fn default() -> Self {
        Self {
            node_radius_m: 2.0,
            gap_m: 4.0,
            margin_s: 0.05,
            lanes_apart: true,
        }
    }
}

impl Safety {
    /// For forklifts running the whole stack (`forkflow sim --map`, `forkflow fleet`): a node is
    /// held within [`STACK_NODE_RADIUS_M`] of it, and a two-lane corridor is one resource (the
    /// stack drives every corridor's centre line, so its two directions meet).
    pub fn stack() -> Self {
        Self {
            node_radius_m: STACK_NODE_RADIUS_M,
            lanes_apart: false,
            ..Self::default()
        }
    }
}

/// A forklift of the whole stack holds a node while within this of it, m: the loaded forks
/// behind the control point (1.10 m), the radius swept by another turning in place on the node
/// (1.19 m), and 0.3 m between them.
pub const STACK_NODE_RADIUS_M: f64 = 2.6;

/// Why a request is refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FleetError {
    /// No robot with this index.
    #[error("no robot {0}")]
    UnknownRobot(usize),
    /// No node with this index.
    #[error("no node {0}")]
    UnknownNode(usize),
    /// Two robots would start on one node.
    #[error("robots {0} and {1} start on the same node")]
    SharedStart(usize, usize),
    /// The request comes before the robot has finished its previous grant.
    #[error("robot {robot} is busy until {free_at:.1} s (request at {now:.1} s)")]
    Busy {
        /// The robot.
        robot: usize,
        /// When its grant ends, s.
        free_at: f64,
        /// The request's time, s.
        now: f64,
    },
    /// A stop is held open-ended by another robot (parked there): never schedulable while it
    /// stays.
    #[error("node {node} is held by robot {by} until its next grant")]
    GoalHeld {
        /// The node.
        node: NodeIx,
        /// The robot parked there.
        by: usize,
    },
    /// No route (around the parked robots) leads there.
    #[error("route: {0}")]
    Route(#[from] RouteError),
    /// The given path is not a chain of edges from the robot's node.
    #[error("the path is not a chain of edges from the robot's node")]
    BadPath,
    /// Another robot holds the start node now (only possible for a robot that is not where
    /// the manager put it).
    #[error("the start node is held by another robot")]
    StartHeld,
    /// Requests must come in time order: this one is earlier than the last one.
    #[error("request at {now:.1} s after one at {clock:.1} s")]
    Past {
        /// The request's time, s.
        now: f64,
        /// The latest request so far, s.
        clock: f64,
    },
    /// The search gave up (or an open-ended hold blocks every departure).
    #[error("no conflict-free timetable found")]
    NoSchedule,
}

/// One edge of a grant: when the robot enters and leaves it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Pass {
    /// The edge.
    pub edge: EdgeIx,
    /// Entry (leaving its start node), s.
    pub enter_s: f64,
    /// Exit (reaching its end node), s.
    pub exit_s: f64,
}

/// A stretch of a grant between two waiting points, driven without stopping. A robot that
/// loses the manager drives the segments it has received and stops at the end of the last one:
/// a waiting point, never inside a corridor.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Segment {
    /// Its first pass (index into [`Grant::passes`]).
    pub first_pass: usize,
    /// One past its last pass.
    pub end_pass: usize,
    /// Departure from its start waiting point, s.
    pub depart_s: f64,
    /// Arrival at its end waiting point, s.
    pub arrive_s: f64,
    /// Its end waiting point.
    pub end_node: NodeIx,
    /// Time waited at its start waiting point beyond the dwell required there, s.
    pub wait_s: f64,
}

/// Where a robot is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Place {
    /// At (or waiting on) a node.
    AtNode(NodeIx),
    /// On an edge, this far from its start, m.
    OnEdge {
        /// The edge.
        edge: EdgeIx,
        /// Distance driven on it, m.
        along_m: f64,
    },
}

/// A granted timetable.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Grant {
    /// The robot.
    pub robot: usize,
    /// The nodes passed, from the start node.
    pub nodes: Vec<NodeIx>,
    /// One per edge driven, in order.
    pub passes: Vec<Pass>,
    /// The segments between waiting points, in order.
    pub segments: Vec<Segment>,
    /// The request's time, s.
    pub request_s: f64,
    /// End of the dwell at the final node (the robot is free for its next grant), s.
    pub finish_s: f64,
    /// Driving plus dwelling, without any waiting, s.
    pub free_s: f64,
}

impl Grant {
    /// Time spent waiting for other robots, s.
    pub fn wait_s(&self) -> f64 {
        (self.finish_s - self.request_s - self.free_s).max(0.0)
    }

    /// The final node.
    pub fn goal(&self) -> NodeIx {
        self.nodes.last().copied().unwrap_or_default()
    }

    /// Where a robot that has received only the first `released` segments is at time `t`: it
    /// follows the timetable and stops at the end of the last segment it has.
    pub fn position_at(&self, map: &RoadMap, t: f64, released: usize) -> Place {
        let released = released.min(self.segments.len());
        let Some(last) = released.checked_sub(1).map(|i| self.segments[i]) else {
            return Place::AtNode(self.nodes.first().copied().unwrap_or_default());
        };
        for p in &self.passes[..last.end_pass] {
            if t < p.enter_s {
                return Place::AtNode(map.edges[p.edge].from);
            }
            if t < p.exit_s {
                let edge = &map.edges[p.edge];
                let f = (t - p.enter_s) / (p.exit_s - p.enter_s);
                return Place::OnEdge {
                    edge: p.edge,
                    along_m: f * edge.length_m,
                };
            }
        }
        Place::AtNode(last.end_node)
    }
}

/// A stop of a request: a node to reach, and how long to stay there at least.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stop {
    /// The node.
    pub node: NodeIx,
    /// Minimal dwell there, s.
    pub dwell_s: f64,
}

#[derive(Debug, Clone, Copy)]
struct RobotState {
    node: NodeIx,
    /// When its open-ended hold of `node` began.
    since: f64,
    free_at: f64,
}

/// A waiting point of a path: its index in the path, and the dwell required there.
#[derive(Debug, Clone, Copy)]
struct Wp {
    ix: usize,
    dwell: f64,
}

/// A search state: arrived at waiting point `j` at `arrive`, which stays free until `limit`.
#[derive(Debug, Clone, Copy)]
struct St {
    j: usize,
    arrive: f64,
    limit: f64,
    parent: usize,
    /// Departure from the parent's waiting point.
    depart: f64,
}

/// A relative want of a segment: offsets from the departure time.
#[derive(Debug, Clone, Copy)]
struct Rel {
    res: usize,
    start: f64,
    end: f64,
    dir: u32,
    gap_s: f64,
}

const MAX_POPS: usize = 20_000;
const MAX_SHIFTS: usize = 100_000;
const SUCCESSORS: usize = 16;

/// The fleet manager: one reservation table, the robots' positions, and a router.
#[derive(Debug, Clone)]
pub struct FleetManager<'m> {
    map: &'m RoadMap,
    safety: Safety,
    table: Table,
    router: Router,
    robots: Vec<RobotState>,
    grants: u64,
    clock: f64,
}

impl<'m> FleetManager<'m> {
    /// A manager for robots parked at `starts` (distinct nodes) at time 0; each holds its node
    /// until its first grant. Maps of more than 2000 nodes get ALT landmarks for routing.
    pub fn new(map: &'m RoadMap, safety: Safety, starts: &[NodeIx]) -> Result<Self, FleetError> {
        let mut table = Table::new(map, safety.lanes_apart);
        for (r, &n) in starts.iter().enumerate() {
            if n >= map.nodes.len() {
                return Err(FleetError::UnknownNode(n));
            }
            if let Some((other, _)) = table.tail(n) {
                return Err(FleetError::SharedStart(other as usize, r));
            }
            table.set_tail(n, Some((r as u32, 0.0)));
        }
        let router = if map.nodes.len() > 2000 {
            Router::with_landmarks(map, 8)
        } else {
            Router::new()
        };
        Ok(Self {
            map,
            safety,
            table,
            router,
            robots: starts
                .iter()
                .map(|&node| RobotState {
                    node,
                    since: 0.0,
                    free_at: 0.0,
                })
                .collect(),
            grants: 0,
            clock: 0.0,
        })
    }

    /// The map.
    pub fn map(&self) -> &'m RoadMap {
        self.map
    }

    /// The safety distances.
    pub fn safety(&self) -> Safety {
        self.safety
    }

    /// The node robot `r` is at (or bound for) after its last grant.
    pub fn robot_node(&self, r: usize) -> Option<NodeIx> {
        self.robots.get(r).map(|s| s.node)
    }

    /// When robot `r` has finished its last grant, s.
    pub fn free_at(&self, r: usize) -> Option<f64> {
        self.robots.get(r).map(|s| s.free_at)
    }

    /// The robot parked open-ended on node `n` (now or after its current grant), if any.
    pub fn parked_on(&self, n: NodeIx) -> Option<usize> {
        self.table.tail(n).map(|(r, _)| r as usize)
    }

    /// Robot `robot` has taken resource `res` (a node, or `nodes + edge` for a corridor, as
    /// [`crate::Exec`] numbers them) at `now`, perhaps before its timetable: from now on its
    /// hold there counts from `now`, so no later request is planned in before it.
    pub fn pin(&mut self, robot: usize, res: usize, now: f64) {
        self.table.pin(res, robot as u32, now);
    }

    /// Finite reservations stored.
    pub fn reservations(&self) -> usize {
        self.table.len()
    }

    /// Robot `robot`, free at `now`, asks to visit `stops` in order (dwelling at each). The
    /// manager routes each leg (shortest, around nodes other robots are parked on), schedules
    /// the whole path and grants it, or refuses and reserves nothing.
    pub fn request(&mut self, robot: usize, now: f64, stops: &[Stop]) -> Result<Grant, FleetError> {
        let st = *self
            .robots
            .get(robot)
            .ok_or(FleetError::UnknownRobot(robot))?;
        let map = self.map;
        let mut nodes = vec![st.node];
        let mut edges = Vec::new();
        let mut dwell = vec![(0usize, 0.0f64)];
        for s in stops {
            if s.node >= map.nodes.len() {
                return Err(FleetError::UnknownNode(s.node));
            }
            if let Some((by, _)) = self.table.tail(s.node)
                && by as usize != robot
            {
                return Err(FleetError::GoalHeld {
                    node: s.node,
                    by: by as usize,
                });
            }
            let from = nodes.last().copied().unwrap_or(st.node);
            if from != s.node {
                let table = &self.table;
                let r = self.router.route(map, from, s.node, |e| {
                    matches!(table.tail(map.edges[e].to), Some((by, _)) if by as usize != robot)
                })?;
                nodes.extend_from_slice(&r.nodes[1..]);
                edges.extend_from_slice(&r.edges);
            }
            let ix = edges.len();
            match dwell.last_mut() {
                Some(last) if last.0 == ix => last.1 += s.dwell_s,
                _ => dwell.push((ix, s.dwell_s)),
            }
        }
        self.schedule(robot, now, &edges, &dwell)
    }

    /// Schedules and grants a given path for `robot` at `now`: `edges` a chain from the robot's
    /// node; `dwell` (path index, seconds) the stops, where the robot may also wait. The path's
    /// final node is held open-ended afterwards. An empty path is a dwell in place.
    pub fn schedule(
        &mut self,
        robot: usize,
        now: f64,
        edges: &[EdgeIx],
        dwell: &[(usize, f64)],
    ) -> Result<Grant, FleetError> {
        let st = *self
            .robots
            .get(robot)
            .ok_or(FleetError::UnknownRobot(robot))?;
        if now < self.clock {
            return Err(FleetError::Past {
                now,
                clock: self.clock,
            });
        }
        if now + 1e-9 < st.free_at {
            return Err(FleetError::Busy {
                robot,
                free_at: st.free_at,
                now,
            });
        }
        let map = self.map;
        let mut nodes = vec![st.node];
        for &e in edges {
            let edge = map.edges.get(e).ok_or(FleetError::BadPath)?;
            if Some(&edge.from) != nodes.last() {
                return Err(FleetError::BadPath);
            }
            nodes.push(edge.to);
        }
        let k = edges.len();
        if k == 0 {
            // Staying put: the robot already holds its node open-ended; it just dwells.
            let stay: f64 = dwell.iter().map(|d| d.1).sum();
            self.clock = now;
            self.robots[robot].free_at = now + stay;
            return Ok(Grant {
                robot,
                nodes,
                passes: Vec::new(),
                segments: Vec::new(),
                request_s: now,
                finish_s: now + stay,
                free_s: stay,
            });
        }
        let goal = nodes[k];
        if let Some((by, _)) = self.table.tail(goal)
            && by as usize != robot
        {
            return Err(FleetError::GoalHeld {
                node: goal,
                by: by as usize,
            });
        }
        let sf = self.safety;
        let m = sf.margin_s;
        let r_id = robot as u32;
        let dur = |i: usize| map.edges[edges[i]].length_m / map.edges[edges[i]].speed_mps;
        let tau_in = |i: usize| {
            if i == 0 {
                0.0
            } else {
                sf.node_radius_m / map.edges[edges[i - 1]].speed_mps
            }
        };
        let tau_out = |i: usize| {
            if i >= k {
                0.0
            } else {
                sf.node_radius_m / map.edges[edges[i]].speed_mps
            }
        };
        // Waiting points.
        let dwell_at = |i: usize| {
            dwell
                .iter()
                .filter(|d| d.0 == i)
                .map(|d| d.1)
                .fold(None, |a: Option<f64>, b| Some(a.unwrap_or(0.0) + b))
        };
        let mut wps = Vec::new();
        for (i, &n) in nodes.iter().enumerate() {
            let d = dwell_at(i);
            if i == 0 || i == k || d.is_some() || map.nodes[n].holding {
                wps.push(Wp {
                    ix: i,
                    dwell: d.unwrap_or(0.0),
                });
            }
        }
        // Each segment's wants, relative to its departure, and its driving time.
        let mut segs: Vec<(Vec<Rel>, f64)> = Vec::with_capacity(wps.len() - 1);
        for w in wps.windows(2) {
            let (p, q) = (w[0].ix, w[1].ix);
            let mut rel = Vec::with_capacity(2 * (q - p));
            let mut t = 0.0;
            for (i, &e) in edges.iter().enumerate().take(q).skip(p) {
                let v = map.edges[e].speed_mps;
                let exit = t + dur(i);
                rel.push(Rel {
                    res: self.table.corridor_of(e),
                    start: t - m,
                    end: exit + m,
                    dir: e as u32,
                    gap_s: sf.gap_m / v,
                });
                let n = i + 1;
                let end = if n < q {
                    exit + tau_out(n) + m
                } else if n == k {
                    f64::INFINITY
                } else {
                    exit + w[1].dwell + tau_out(n) + m
                };
                rel.push(Rel {
                    res: nodes[n],
                    start: exit - tau_in(n) - m,
                    end,
                    dir: NO_DIR,
                    gap_s: 0.0,
                });
                t = exit;
            }
            segs.push((rel, t));
        }
        // The start: nobody else may hold the node now.
        let n0 = nodes[0];
        let start_want = Want {
            res: n0,
            start: now,
            end: now + wps[0].dwell + tau_out(0) + m,
            dir: NO_DIR,
            gap_s: 0.0,
        };
        if self.table.delay_needed(&start_want, r_id) != Some(0.0) {
            return Err(FleetError::StartHeld);
        }
        let (limit0, _) = self.table.next_hold_after(n0, now, r_id);
        let last = wps.len() - 1;
        let mut states = vec![St {
            j: 0,
            arrive: now,
            limit: limit0,
            parent: usize::MAX,
            depart: now,
        }];
        let mut best: Vec<Vec<(f64, f64)>> = vec![Vec::new(); wps.len()];
        let mut heap = BinaryHeap::new();
        heap.push((Reverse(Ord64(now)), 0usize));
        let mut pops = 0;
        let found = loop {
            let Some((_, si)) = heap.pop() else {
                return Err(FleetError::NoSchedule);
            };
            pops += 1;
            if pops > MAX_POPS {
                return Err(FleetError::NoSchedule);
            }
            let s = states[si];
            if s.j == last {
                break si;
            }
            let (rel, seg_dur) = &segs[s.j];
            let wp_next = wps[s.j + 1];
            let p = wps[s.j].ix;
            let hi = s.limit - tau_out(p) - m;
            let mut lo = s.arrive + wps[s.j].dwell;
            for _ in 0..SUCCESSORS {
                let Some(d) = self.earliest(rel, lo, r_id) else {
                    break;
                };
                if d > hi {
                    break;
                }
                let arr = d + seg_dur;
                let q = wp_next.ix;
                let (limit, limit_end) = if s.j + 1 == last {
                    (f64::INFINITY, f64::INFINITY)
                } else {
                    self.table
                        .next_hold_after(nodes[q], arr - tau_in(q) - m, r_id)
                };
                let seen = &mut best[s.j + 1];
                let better = match seen.iter_mut().find(|x| x.0 == limit) {
                    Some(x) if x.1 <= arr => false,
                    Some(x) => {
                        x.1 = arr;
                        true
                    }
                    None => {
                        seen.push((limit, arr));
                        true
                    }
                };
                if better {
                    states.push(St {
                        j: s.j + 1,
                        arrive: arr,
                        limit,
                        parent: si,
                        depart: d,
                    });
                    heap.push((Reverse(Ord64(arr)), states.len() - 1));
                }
                if !limit_end.is_finite() {
                    break;
                }
                // Land after the hold that ends this interval, in the next one.
                lo = (limit_end + tau_in(q) + 2.0 * m - seg_dur).max(d + 1e-6);
            }
        };
        // The chain of states, start first.
        let mut chain = Vec::new();
        let mut i = found;
        while i != usize::MAX {
            chain.push(states[i]);
            i = states[i].parent;
        }
        chain.reverse();
        self.clock = now;
        Ok(self.commit(robot, now, st, &nodes, edges, &wps, &chain))
    }

    /// The earliest departure at or after `lo` at which every want of a segment is free;
    /// `None` if an open-ended hold blocks it for ever.
    fn earliest(&self, rel: &[Rel], lo: f64, robot: u32) -> Option<f64> {
        let mut d = lo;
        for _ in 0..MAX_SHIFTS {
            let mut moved = false;
            for r in rel {
                let w = Want {
                    res: r.res,
                    start: d + r.start,
                    end: d + r.end,
                    dir: r.dir,
                    gap_s: r.gap_s,
                };
                let need = self.table.delay_needed(&w, robot)?;
                if need > 0.0 {
                    d += need + 1e-9;
                    moved = true;
                }
            }
            if !moved {
                return Some(d);
            }
        }
        None
    }

    #[allow(clippy::too_many_arguments)]
    fn commit(
        &mut self,
        robot: usize,
        now: f64,
        st: RobotState,
        nodes: &[NodeIx],
        edges: &[EdgeIx],
        wps: &[Wp],
        chain: &[St],
    ) -> Grant {
        let map = self.map;
        let sf = self.safety;
        let m = sf.margin_s;
        let r_id = robot as u32;
        let k = edges.len();
        let tau = |e: EdgeIx| sf.node_radius_m / map.edges[e].speed_mps;
        let mut passes = Vec::with_capacity(k);
        let mut segments = Vec::with_capacity(wps.len() - 1);
        // The start node: the open-ended hold becomes a finite one up to the departure.
        if self.table.tail(nodes[0]).map(|t| t.0) == Some(r_id) {
            self.table.set_tail(nodes[0], None);
        }
        let mut hold_from = st.since.min(now);
        for (j, w) in wps.windows(2).enumerate() {
            let (p, q) = (w[0].ix, w[1].ix);
            let d = chain[j + 1].depart;
            let arr_at_p = chain[j].arrive;
            // The waiting point p, from arrival (or the old hold) to departure.
            self.table.insert(
                nodes[p],
                Hold {
                    start: hold_from,
                    end: d + tau(edges[p]) + m,
                    robot: r_id,
                    dir: NO_DIR,
                    gap_s: 0.0,
                },
            );
            let first_pass = passes.len();
            let mut t = d;
            for i in p..q {
                let e = edges[i];
                let edge = &map.edges[e];
                let exit = t + edge.length_m / edge.speed_mps;
                passes.push(Pass {
                    edge: e,
                    enter_s: t,
                    exit_s: exit,
                });
                self.table.insert(
                    self.table.corridor_of(e),
                    Hold {
                        start: t - m,
                        end: exit + m,
                        robot: r_id,
                        dir: e as u32,
                        gap_s: sf.gap_m / edge.speed_mps,
                    },
                );
                if i + 1 < q {
                    self.table.insert(
                        nodes[i + 1],
                        Hold {
                            start: exit - tau(e) - m,
                            end: exit + tau(edges[i + 1]) + m,
                            robot: r_id,
                            dir: NO_DIR,
                            gap_s: 0.0,
                        },
                    );
                }
                t = exit;
            }
            hold_from = t - tau(edges[q - 1]) - m;
            segments.push(Segment {
                first_pass,
                end_pass: passes.len(),
                depart_s: d,
                arrive_s: t,
                end_node: nodes[q],
                wait_s: (d - arr_at_p - w[0].dwell).max(0.0),
            });
        }
        let goal = nodes[k];
        let arrive = chain.last().map_or(now, |s| s.arrive);
        let final_dwell = wps.last().map_or(0.0, |w| w.dwell);
        self.table.set_tail(goal, Some((r_id, hold_from)));
        let finish = arrive + final_dwell;
        self.robots[robot] = RobotState {
            node: goal,
            since: hold_from,
            free_at: finish,
        };
        let free_s = passes.iter().map(|p| p.exit_s - p.enter_s).sum::<f64>()
            + wps.iter().map(|w| w.dwell).sum::<f64>();
        self.grants += 1;
        if self.grants.is_multiple_of(512) {
            // Requests come in time order, and every want starts after `now` less the time
            // to cross a node radius at the slowest speed limit, less the margin; a hold
            // matters to a want within a follower gap of it.
            let slowest = map
                .edges
                .iter()
                .map(|e| e.speed_mps)
                .fold(f64::INFINITY, f64::min);
            self.table
                .forget_before(now - (sf.node_radius_m + sf.gap_m) / slowest - 2.0 * m - 1.0);
        }
        Grant {
            robot,
            nodes: nodes.to_vec(),
            passes,
            segments,
            request_s: now,
            finish_s: finish,
            free_s,
        }
    }
}

/// An `f64` ordered totally (for the search heap).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Ord64(f64);

impl Eq for Ord64 {}
impl PartialOrd for Ord64 {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Ord64 {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&o.0)
    }
}
