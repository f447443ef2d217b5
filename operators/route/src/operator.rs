//! The route as a dataflow operator (`route`): the legs of the route between two nodes of a road
//! map, sent one at a time as the mission the rest of the stack drives. The next leg goes out
//! when the FSM reports the current one arrived; each is re-sent once a second for late joiners
//! (the id stays the same).
//!
//! A corridor found closed: when the FSM has been in Stop on a leg for
//! [`RouteParams::blocked_after_s`], the leg's corridor is taken as closed — the forklift backs
//! out along it, in reverse, to the node it came from, and the route is planned again from there
//! without it. With no other way, it stays stopped at that node and says so. Each of these steps
//! is logged on stderr.
//!
//! Each leg's corridor is the edge's centre line, extended [`EXTEND_BACK_M`] behind its start
//! node and [`EXTEND_AHEAD_M`] past its end node along its end segments: at a node the forklift
//! stands with its forks in the corridor it came from, and the corridor layer of the costmap must
//! not call its own footprint a wall. The goal is the end node.

use flow::{NodeContext, OpError, Operator, OperatorSpec, Outputs, Port, Registry};
use msgs::{Frame, Header, Mission, MsgKind, MsgRef, NavState, Point2};
use serde::Deserialize;

use roadmap::orders::{Orders, Progress};
use roadmap::{RoadMap, Router};

/// Ports of the `route` operator.
pub const SPEC: OperatorSpec = OperatorSpec {
    name: "route",
    summary: "the route between two nodes of a road map (GeoJSON), one leg at a time, as missions",
    inputs: &[
        Port::required("pose", MsgKind::Odometry),
        Port::required("state", MsgKind::FsmState),
        Port::optional("forks", MsgKind::Forks),
        Port::optional("orders", MsgKind::FleetOrders),
    ],
    outputs: &[
        Port::required("mission", MsgKind::Mission),
        Port::optional("forks", MsgKind::Forks),
        Port::optional("progress", MsgKind::FleetProgress),
    ],
};

/// The forks must have done what they were told within this long, s of graph time.
pub const FORKS_TIMEOUT_S: f64 = 10.0;
/// Docking and undocking go no faster than this, m/s.
pub const DOCK_MPS: f64 = 0.3;
/// Docking and undocking arrive within this of their goal, m (the FSM's default is 0.20 m).
pub const DOCK_TOLERANCE_M: f64 = 0.04;
/// The forks move only once the forklift stands still: slower than this, m/s.
pub const STILL_MPS: f64 = 0.005;

/// A leg's corridor starts this far behind its start node, m (the loaded forks reach 1.10 m).
pub const EXTEND_BACK_M: f64 = 1.5;
/// … and ends this far past its end node, m (the front reaches 0.45 m).
pub const EXTEND_AHEAD_M: f64 = 0.6;

/// Registers the operator.
pub fn register(r: &mut Registry) {
    r.register(SPEC, build);
}

/// The node's parameters.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RouteParams {
    /// The road map, relative to the dataflow file (`forkflow sim` gives a route scenario's
    /// own map, start and goal instead).
    #[serde(default)]
    pub map: Option<String>,
    /// The start node (name or id).
    #[serde(default)]
    pub from: Option<String>,
    /// The goal node (name or id).
    #[serde(default)]
    pub to: Option<String>,
    /// Instead of `from` and `to`: under a fleet manager, the node the forklift starts at; its
    /// orders come on the `orders` input and its progress goes out on `progress`.
    #[serde(default)]
    pub home: Option<String>,
    /// Whether the forks carry a load (the bigger footprint).
    #[serde(default)]
    pub loaded: bool,
    /// On the way: take a bin at this pick station (name or id)…
    #[serde(default)]
    pub pick: Option<String>,
    /// … and set it down at this drop station, then go on to `to`.
    #[serde(default)]
    pub drop: Option<String>,
    /// Re-send the current leg this often, s. Default 1.
    #[serde(default = "default_repeat_s")]
    pub repeat_s: f64,
    /// A leg stopped on for this long (graph time) is taken as closed and the route is planned
    /// again without it, s. Default 8 (a forklift crossing ahead has long gone by then).
    #[serde(default = "default_blocked_after_s")]
    pub blocked_after_s: f64,
}

fn default_repeat_s() -> f64 {
    1.0
}

fn default_blocked_after_s() -> f64 {
    8.0
}

/// The legs of the route from node `a` to node `b` avoiding the `blocked` edges, as missions
/// (ids from `first_id`) with the corridors extended at both ends, each with its edges.
/// Consecutive edges that run on without a turn in place (at most
/// [`ROTATE_ABOVE_RAD`](roadmap::ROTATE_ABOVE_RAD)) are one leg, so the forklift does not stop at
/// every node along a straight aisle: the leg's corridor is their lines joined, its width the
/// narrowest and its speed the lowest of theirs.
fn plan_legs(
    map: &RoadMap,
    a: usize,
    b: usize,
    blocked: &[bool],
    first_id: u32,
    loaded: bool,
) -> Result<Vec<(Mission, Vec<usize>)>, roadmap::RouteError> {
    let route = Router::new().route(map, a, b, |e| blocked[e])?;
    Ok(group_legs(map, &route.legs(map), first_id, loaded))
}

/// The legs of a chain of edges (each with whether the forklift turns in place at its start) as
/// missions: edges that run straight on are one leg (see [`plan_legs`]).
fn group_legs(
    map: &RoadMap,
    legs: &[roadmap::Leg],
    first_id: u32,
    loaded: bool,
) -> Vec<(Mission, Vec<usize>)> {
    let mut groups: Vec<Vec<usize>> = Vec::new();
    let mut points = 0;
    for leg in legs {
        let n = map.edges[leg.edge].line.len();
        match groups.last_mut() {
            Some(g) if !leg.rotate && points + n < msgs::MAX_CORRIDOR_POINTS => {
                g.push(leg.edge);
                points += n - 1;
            }
            _ => {
                groups.push(vec![leg.edge]);
                points = n;
            }
        }
    }
    groups
        .into_iter()
        .enumerate()
        .map(|(i, edges)| {
            let mut centre = msgs::FixedVec::new();
            // The count was kept within the message's capacity above.
            let _ = centre.extend_from_slice(&roadmap::route::joined_line(map, &edges));
            extend(&mut centre);
            let width_m = edges
                .iter()
                .map(|&e| map.edges[e].width_m)
                .fold(f64::INFINITY, f64::min);
            let cruise_mps = edges
                .iter()
                .map(|&e| map.edges[e].speed_mps)
                .fold(f64::INFINITY, f64::min);
            let last = edges[edges.len() - 1];
            let m = Mission {
                header: Header::default(),
                id: first_id.wrapping_add(i as u32),
                corridor: msgs::Corridor { centre, width_m },
                goal: map.nodes[map.edges[last].to].position,
                cruise_mps,
                direction: msgs::Direction::Forward,
                loaded,
                goal_tolerance_m: 0.0,
            };
            (m, edges)
        })
        .collect()
}

/// Extends a polyline straight back at its start and ahead at its end (keeping within the
/// corridor message's capacity).
fn extend(c: &mut msgs::FixedVec<Point2, { msgs::MAX_CORRIDOR_POINTS }>) {
    let n = c.len();
    if n < 2 {
        return;
    }
    let along = |a: Point2, b: Point2, s: f64| {
        let d = a.dist(b);
        if d <= 0.0 {
            return b;
        }
        Point2::new(b.x + (b.x - a.x) / d * s, b.y + (b.y - a.y) / d * s)
    };
    let back = along(c[1], c[0], EXTEND_BACK_M);
    let ahead = along(c[n - 2], c[n - 1], EXTEND_AHEAD_M);
    // Moving the end points outward keeps the line's shape and its point count.
    c[0] = back;
    c[n - 1] = ahead;
}

fn build(ctx: &NodeContext<'_>) -> Result<Box<dyn Operator>, flow::Diagnostic> {
    let p: RouteParams = ctx.params()?;
    let (Some(map), Some(from), Some(to)) = (
        &p.map,
        p.from.as_ref().or(p.home.as_ref()),
        p.to.as_ref().or(p.home.as_ref()),
    ) else {
        return Err(ctx.error(format!(
            "node `{}`: `params: {{ map: <file>, from: <node>, to: <node> }}` (or `home: <node>` under a fleet manager) is needed",
            ctx.id()
        )));
    };
    let full = ctx.resolve_path(map);
    let map = RoadMap::load(&full).map_err(|e| match e.0.into_iter().next() {
        Some(d) => d,
        None => ctx.error(format!(
            "node `{}`: map {} could not be read",
            ctx.id(),
            full.display()
        )),
    })?;
    for_route(map, from, to, &p)
        .map_err(|e| ctx.error(format!("node `{}`: {}: {e}", ctx.id(), full.display())))
}

/// The operator for the route from `from` to `to` on `map`, with the tunables of `p` (its
/// `map`, `from` and `to` are not used): what a `route` node runs, and what `forkflow sim` gives
/// a route scenario's `route` nodes. With `p.pick` and `p.drop` the route is a mission: to the
/// pick station, dock there (forward, slowly, to the station's pose), lift the forks, back out to
/// the node before the station, carry the bin to the drop station, dock, lower, back out, then on
/// to `to`; every step is logged with its outcome.
pub fn for_route(
    map: RoadMap,
    from: &str,
    to: &str,
    p: &RouteParams,
) -> Result<Box<dyn Operator>, String> {
    Ok(Box::new(route_op(map, from, to, p)?))
}

fn route_op(map: RoadMap, from: &str, to: &str, p: &RouteParams) -> Result<RouteOp, String> {
    if !(p.repeat_s.is_finite() && p.repeat_s > 0.0) {
        return Err("repeat_s must be positive".into());
    }
    if !(p.blocked_after_s.is_finite() && p.blocked_after_s > 0.0) {
        return Err("blocked_after_s must be positive".into());
    }
    let a = map.find(from).map_err(|e| e.to_string())?;
    let b = map.find(to).map_err(|e| e.to_string())?;
    let mut stages = std::collections::VecDeque::new();
    match (&p.pick, &p.drop) {
        (None, None) => {}
        (Some(pick), Some(drop)) => {
            let station = |key: &str, kind: roadmap::StationKind| -> Result<usize, String> {
                let n = map.find(key).map_err(|e| e.to_string())?;
                match map.nodes[n].station {
                    Some(s) if s.kind == kind => Ok(n),
                    _ => Err(format!("node `{key}` is not a {kind:?} station")),
                }
            };
            let (pk, dr) = (
                station(pick, roadmap::StationKind::Pick)?,
                station(drop, roadmap::StationKind::Drop)?,
            );
            stages.push_back(Stage::Travel {
                to: pk,
                loaded: p.loaded,
            });
            stages.push_back(Stage::Dock {
                station: pk,
                lift: true,
            });
            stages.push_back(Stage::Travel {
                to: dr,
                loaded: true,
            });
            stages.push_back(Stage::Dock {
                station: dr,
                lift: false,
            });
        }
        _ => return Err("a bin needs both `pick` and `drop`".into()),
    }
    stages.push_back(Stage::Travel {
        to: b,
        loaded: p.loaded && p.pick.is_none(),
    });
    let blocked = vec![false; map.edges.len()];
    let mut op = RouteOp {
        map,
        goal: a,
        loaded: p.loaded,
        blocked,
        next_id: 1,
        legs: Vec::new(),
        current: 0,
        phase: Phase::Done,
        stages,
        at: a,
        last_edge: None,
        held: None,
        repeat_ns: (p.repeat_s * 1e9) as u64,
        blocked_after_ns: (p.blocked_after_s * 1e9) as u64,
        last_sent_ns: None,
        seq: 0,
        now_ns: 0,
        stop_since_ns: None,
        position: Point2::default(),
        speed_mps: 0.0,
        yaw: 0.0,
        link: None,
        fleet: None,
    };
    // The first way must exist: refused at start, not found out on the way.
    if let Some(Stage::Travel { to, .. }) = op.stages.front().copied()
        && to != a
    {
        Router::new()
            .route(&op.map, a, to, |_| false)
            .map_err(|e| format!("{from} → {}: {e}", op.map.nodes[to].label()))?;
    }
    op.advance();
    Ok(op)
}

/// The operator of a forklift that a fleet manager drives through `link` (see
/// [`roadmap::orders`]), standing at node `at` of `map`; the tunables of `p` (its `map`, `from`,
/// `to`, `pick` and `drop` are not used). No corridor is ever taken as closed: a forklift
/// stopped behind another waits.
pub fn for_fleet(
    map: RoadMap,
    at: usize,
    link: Link,
    p: &RouteParams,
) -> Result<Box<dyn Operator>, String> {
    let mut p = p.clone();
    p.pick = None;
    p.drop = None;
    let label = map
        .nodes
        .get(at)
        .map(|n| n.label())
        .ok_or_else(|| format!("no node {at}"))?;
    let mut op = route_op(map, &label, &label, &p)?;
    op.link = Some(link);
    Ok(Box::new(op))
}

/// What comes after the current travel.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Stage {
    /// Drive the route to node `to`, loaded or not.
    Travel { to: usize, loaded: bool },
    /// Dock at `station`'s pose, lift (or lower) the forks, back out.
    Dock { station: usize, lift: bool },
    /// Drive the fleet's path from its pass `first` up to (not including) pass `end`.
    Follow { first: usize, end: usize },
}

/// What a forklift driven by a fleet manager is doing with its grant.
#[derive(Debug, Clone)]
struct FleetRun {
    grant: u64,
    nodes: Vec<usize>,
    edges: Vec<usize>,
    /// Arc length at each node of the path, m.
    arcs: Vec<f64>,
    limit_m: f64,
    /// The first pass of each leg of the current `Follow`.
    leg_pass: Vec<usize>,
    /// The pass being driven (for the progress).
    pass: usize,
    /// One past the last pass of the current `Follow` (at a station: the pass out of it).
    follow_end: usize,
    along_m: f64,
    /// The arc length the current leg's goal was cut at (the limit), if it was.
    cut: Option<f64>,
    tasks_done: u32,
}

/// What the operator is doing.
#[derive(Debug, Clone, PartialEq)]
enum Phase {
    /// Sending the legs, `current` the one being driven.
    Driving,
    /// Backing out of the closed corridor of edge `edge` to its start node.
    BackingOut { edge: usize, mission: Box<Mission> },
    /// Driving forward onto a station's pose.
    Docking {
        mission: Box<Mission>,
        station: usize,
        lift: bool,
    },
    /// Docked; the forks told to lift (or lower) at `since_ns`.
    Forking {
        station: usize,
        lift: bool,
        since_ns: Option<u64>,
    },
    /// Backing out of the station to the node before it.
    Undocking { mission: Box<Mission>, to: usize },
    /// The goal reached, or no way on: nothing new to send.
    Done,
}

struct RouteOp {
    map: RoadMap,
    /// The current travel's target node.
    goal: usize,
    loaded: bool,
    blocked: Vec<bool>,
    legs: Vec<(Mission, Vec<usize>)>,
    current: usize,
    phase: Phase,
    stages: std::collections::VecDeque<Stage>,
    /// The node the forklift is at between stages.
    at: usize,
    /// The last edge driven into `at`.
    last_edge: Option<usize>,
    /// The last mission sent (held while the forks work, or once done).
    held: Option<Mission>,
    next_id: u32,
    repeat_ns: u64,
    blocked_after_ns: u64,
    last_sent_ns: Option<u64>,
    seq: u64,
    now_ns: u64,
    /// Since when the FSM has reported Stop on the current leg.
    stop_since_ns: Option<u64>,
    /// The last pose's position.
    position: Point2,
    /// The last pose's forward speed, m/s.
    speed_mps: f64,
    /// The last pose's heading, rad.
    yaw: f64,
    /// Driven by a fleet manager: its orders, and this forklift's progress back (shared with an
    /// in-process manager, or filled from the `orders` input).
    link: Option<Link>,
    fleet: Option<FleetRun>,
}

impl RouteOp {
    /// The mission in force, if any.
    fn mission(&self) -> Option<Mission> {
        match &self.phase {
            Phase::Driving => self.legs.get(self.current).map(|l| l.0),
            Phase::BackingOut { mission, .. }
            | Phase::Docking { mission, .. }
            | Phase::Undocking { mission, .. } => Some(**mission),
            Phase::Forking { .. } | Phase::Done => self.held,
        }
    }

    fn send(&mut self, out: &mut Outputs, force: bool) {
        let force = self.apply_limit() || force;
        let due = force
            || self
                .last_sent_ns
                .is_none_or(|t| self.now_ns.saturating_sub(t) >= self.repeat_ns);
        let Some(mut m) = self.mission() else {
            return;
        };
        self.held = Some(m);
        if due {
            m.header = Header::new(self.now_ns, self.seq, Frame::Map);
            self.seq += 1;
            self.last_sent_ns = Some(self.now_ns);
            out.send("mission", m);
        }
        if let Phase::Forking { lift, .. } = self.phase
            && self.speed_mps.abs() < STILL_MPS
        {
            out.send(
                "forks",
                msgs::Forks {
                    header: Header::new(self.now_ns, self.seq, Frame::Base),
                    lifted: lift.into(),
                    loaded: 0,
                },
            );
        }
    }

    /// A slow mission along `line` (a station's approach or a way back out of it), `direction`,
    /// arriving within [`DOCK_TOLERANCE_M`].
    fn straight(&mut self, line: &[Point2], width_m: f64, direction: msgs::Direction) -> Mission {
        let mut centre = msgs::FixedVec::new();
        let _ = centre.extend_from_slice(line);
        // Only back: a station's pose is the end of the way, and the wall behind it must not be
        // "ahead" on the line.
        let ahead = centre[centre.len() - 1];
        extend(&mut centre);
        let n = centre.len();
        centre[n - 1] = ahead;
        let id = self.next_id;
        self.next_id += 1;
        Mission {
            header: Header::default(),
            id,
            corridor: msgs::Corridor { centre, width_m },
            goal: line[line.len() - 1],
            cruise_mps: DOCK_MPS,
            direction,
            loaded: self.loaded,
            goal_tolerance_m: DOCK_TOLERANCE_M,
        }
    }

    /// On to the next stage (or done).
    fn advance(&mut self) {
        while let Some(stage) = self.stages.pop_front() {
            match stage {
                Stage::Travel { to, loaded } => {
                    self.loaded = loaded;
                    self.goal = to;
                    if to == self.at {
                        continue;
                    }
                    match plan_legs(&self.map, self.at, to, &self.blocked, self.next_id, loaded) {
                        Ok(legs) => {
                            self.next_id += legs.len() as u32;
                            self.legs = legs;
                            self.current = 0;
                            self.phase = Phase::Driving;
                            return;
                        }
                        Err(e) => {
                            eprintln!(
                                "route: stopped at {}: to {}: {e}",
                                self.label(self.at),
                                self.label(to)
                            );
                            self.stages.clear();
                            self.phase = Phase::Done;
                            return;
                        }
                    }
                }
                Stage::Follow { first, end } => {
                    if self.follow(first, end) {
                        return;
                    }
                }
                Stage::Dock { station, lift } => {
                    let Some(st) = self.map.nodes[station].station else {
                        continue;
                    };
                    let node = self.map.nodes[station].position;
                    let width = self.last_edge.map_or(roadmap::min_corridor_width_m(), |e| {
                        self.map.edges[e].width_m
                    });
                    let mission =
                        self.straight(&[node, st.pose.position()], width, msgs::Direction::Forward);
                    eprintln!(
                        "route: docking at {} to {} a bin",
                        self.label(station),
                        if lift { "pick up" } else { "set down" }
                    );
                    self.phase = Phase::Docking {
                        mission: Box::new(mission),
                        station,
                        lift,
                    };
                    return;
                }
            }
        }
        self.phase = Phase::Done;
    }

    /// Starts driving passes `first..end` of the fleet's path; `false` when there is nothing to
    /// drive. Out of a dead end the forklift faces (no room to turn at its node), the first
    /// pass is driven in reverse.
    fn follow(&mut self, first: usize, end: usize) -> bool {
        let Some(f) = self.fleet.as_mut() else {
            return false;
        };
        let end = end.min(f.edges.len());
        self.goal = f.nodes[end];
        if first >= end {
            return false;
        }
        let route = roadmap::Route {
            nodes: f.nodes[first..=end].to_vec(),
            edges: f.edges[first..end].to_vec(),
            length_m: 0.0,
            drive_s: 0.0,
            cost_s: 0.0,
        };
        let mut legs = route.legs(&self.map);
        let e0 = &self.map.edges[route.edges[0]];
        let out = msgs::wrap_angle(
            (e0.line[1].y - e0.line[0].y).atan2(e0.line[1].x - e0.line[0].x) - self.yaw,
        );
        let room = self
            .map
            .arcs(route.nodes[0])
            .iter()
            .map(|a| self.map.edges[a.edge as usize].width_m)
            .fold(0.0, f64::max)
            >= 2.0 * roadmap::turn_radius_m();
        let reverse = out.abs() > std::f64::consts::FRAC_PI_2 && !room;
        if reverse && legs.len() > 1 {
            legs[1].rotate = true;
        }
        let mut missions = group_legs(&self.map, &legs, self.next_id, self.loaded);
        if reverse {
            let m = &mut missions[0].0;
            m.direction = msgs::Direction::Reverse;
            m.cruise_mps = m.cruise_mps.min(REVERSE_MPS);
        }
        self.next_id += missions.len() as u32;
        f.leg_pass.clear();
        let mut p = first;
        for (_, edges) in &missions {
            f.leg_pass.push(p);
            p += edges.len();
        }
        f.pass = first;
        f.follow_end = end;
        f.cut = None;
        self.legs = missions;
        self.current = 0;
        self.phase = Phase::Driving;
        true
    }

    /// Under a fleet manager: cuts the current leg's goal at the granted limit (a new mission
    /// id whenever the cut moves); `true` when the mission changed.
    fn apply_limit(&mut self) -> bool {
        let Some(f) = self.fleet.as_mut() else {
            return false;
        };
        // The mission being driven, its passes of the path, and where it would end.
        let (m, passes) = match &mut self.phase {
            Phase::Driving => match self.legs.get_mut(self.current) {
                Some((m, edges)) => {
                    let p0 = f.leg_pass[self.current];
                    (m, p0..p0 + edges.len())
                }
                None => return false,
            },
            // Out of a station: its corridor, driven back (the pass after the station).
            Phase::Undocking { mission, .. } if f.follow_end < f.edges.len() => {
                (&mut **mission, f.follow_end..f.follow_end + 1)
            }
            _ => return false,
        };
        let (a0, a1) = (f.arcs[passes.start], f.arcs[passes.end]);
        let want = (f.limit_m < a1 - 1e-6).then(|| f.limit_m.max(a0));
        if want == f.cut {
            return false;
        }
        let edges = &f.edges[passes];
        m.goal = match want {
            None => self.map.nodes[self.map.edges[edges[edges.len() - 1]].to].position,
            Some(s) => {
                let line = roadmap::route::joined_line(&self.map, edges);
                msgs::polyline::point_at(&line, s - a0).unwrap_or(m.goal)
            }
        };
        m.id = self.next_id;
        self.next_id += 1;
        f.cut = want;
        true
    }

    /// How far along the fleet's path the forklift is, m (from its last pose).
    fn along(&self, f: &FleetRun) -> f64 {
        let on = |p: usize| {
            let line = &self.map.edges[f.edges[p]].line;
            msgs::polyline::project(line, self.position).map(|pr| {
                (
                    pr.lateral_m.abs(),
                    f.arcs[p] + pr.s_m.clamp(0.0, f.arcs[p + 1] - f.arcs[p]),
                )
            })
        };
        let passes = match (&self.phase, self.legs.get(self.current)) {
            (Phase::Driving, Some((_, edges))) => {
                let p0 = f.leg_pass[self.current];
                f.pass.max(p0)..p0 + edges.len()
            }
            (Phase::Undocking { .. }, _) if f.follow_end < f.edges.len() => {
                f.follow_end..f.follow_end + 1
            }
            _ => return f.along_m,
        };
        passes
            .filter_map(on)
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map_or(f.along_m, |(_, s)| s.max(f.along_m))
    }

    /// Under a fleet manager: reads the orders (a new grant once the last one is done; the limit
    /// always) and writes the progress.
    fn exchange(&mut self, out: &mut Outputs) {
        let Some(link) = self.link.clone() else {
            return;
        };
        let Ok(mut x) = link.lock() else {
            return;
        };
        let idle = matches!(self.phase, Phase::Done) && self.stages.is_empty();
        let new = self
            .fleet
            .as_ref()
            .is_none_or(|f| f.grant != x.orders.grant);
        if new && idle && x.orders.grant != 0 && !x.orders.edges.is_empty() {
            self.start_grant(&x.orders);
        }
        if let Some(mut f) = self.fleet.take() {
            if f.grant == x.orders.grant {
                f.limit_m = x.orders.limit_m;
            }
            f.along_m = self.along(&f);
            if let (Phase::Driving, Some((_, edges))) = (&self.phase, self.legs.get(self.current)) {
                // The pass nearest the pose, for the next projection.
                let p0 = f.leg_pass[self.current];
                if let Some(p) =
                    (f.pass.max(p0)..p0 + edges.len()).find(|&p| f.along_m < f.arcs[p + 1] - 1e-9)
                {
                    f.pass = p;
                }
            }
            let done = matches!(self.phase, Phase::Done) && self.stages.is_empty();
            x.progress = roadmap::orders::Progress {
                grant: f.grant,
                along_m: f.along_m,
                done,
                tasks_done: f.tasks_done,
                failed: None,
            };
            out.send(
                "progress",
                x.progress
                    .to_msg(Header::new(self.now_ns, self.seq, Frame::Map)),
            );
            self.fleet = Some(f);
        }
    }

    /// A new grant: its stages (drive to each task's station, the task, back out, on).
    fn start_grant(&mut self, o: &roadmap::orders::Orders) {
        let mut arcs = vec![0.0];
        for &e in &o.edges {
            let last = arcs[arcs.len() - 1];
            arcs.push(last + self.map.edges[e].length_m);
        }
        let tasks_done = self.fleet.as_ref().map_or(0, |f| f.tasks_done);
        self.fleet = Some(FleetRun {
            grant: o.grant,
            nodes: o.nodes.clone(),
            edges: o.edges.clone(),
            arcs,
            limit_m: o.limit_m,
            leg_pass: Vec::new(),
            pass: 0,
            follow_end: 0,
            along_m: 0.0,
            cut: None,
            tasks_done,
        });
        self.stages.clear();
        let mut first = 0;
        let mut tasks = o.tasks.clone();
        tasks.sort_by_key(|t| t.0);
        for (j, task) in tasks {
            if j < first || j >= o.nodes.len() {
                continue;
            }
            self.stages.push_back(Stage::Follow { first, end: j });
            self.stages.push_back(Stage::Dock {
                station: o.nodes[j],
                lift: task == roadmap::orders::Task::Pick,
            });
            // Backing out of the station drives pass j (the station's corridor, the other way).
            first = j + 1;
        }
        self.stages.push_back(Stage::Follow {
            first,
            end: o.edges.len(),
        });
        eprintln!(
            "route: grant {}: {}",
            o.grant,
            o.nodes
                .iter()
                .map(|&n| self.label(n))
                .collect::<Vec<_>>()
                .join(" → ")
        );
        self.advance();
    }

    /// Docked and the forks done: back out to the node before the station.
    fn undock(&mut self, station: usize) {
        let Some(edge) = self.last_edge else {
            self.advance();
            return;
        };
        let e = &self.map.edges[edge];
        let (to, width) = (e.from, e.width_m);
        let mut line = vec![
            self.map.nodes[station]
                .station
                .map_or(self.map.nodes[station].position, |s| s.pose.position()),
        ];
        line.extend(e.line.iter().rev().copied());
        line.dedup_by(|a, b| a.dist(*b) < 1e-6);
        let mission = self.straight(&line, width, msgs::Direction::Reverse);
        if let Some(f) = &mut self.fleet {
            f.cut = None;
        }
        self.phase = Phase::Undocking {
            mission: Box::new(mission),
            to,
        };
    }

    /// Of the current leg's edges, the one the forklift is on (nearest its last pose).
    fn edge_here(&self) -> usize {
        let edges = &self.legs[self.current].1;
        // The projection is onto the segments themselves, so its offset is the distance.
        let dist = |e: usize| {
            msgs::polyline::project(&self.map.edges[e].line, self.position)
                .map_or(f64::INFINITY, |p| p.lateral_m.abs())
        };
        edges
            .iter()
            .copied()
            .min_by(|&a, &b| dist(a).total_cmp(&dist(b)))
            .unwrap_or(edges[0])
    }

    fn label(&self, n: usize) -> String {
        self.map.nodes[n].label()
    }

    /// The leg's corridor is closed: back out of it, in reverse, to its start node.
    fn back_out(&mut self, edge: usize) {
        let e = &self.map.edges[edge];
        self.blocked[edge] = true;
        if let Some(t) = e.twin {
            self.blocked[t] = true;
        }
        let mut centre = msgs::FixedVec::new();
        let back: Vec<Point2> = e.line.iter().rev().copied().collect();
        let _ = centre.extend_from_slice(&back);
        extend(&mut centre);
        let mission = Mission {
            header: Header::default(),
            id: self.next_id,
            corridor: msgs::Corridor {
                centre,
                width_m: e.width_m,
            },
            goal: self.map.nodes[e.from].position,
            cruise_mps: e.speed_mps.min(REVERSE_MPS),
            direction: msgs::Direction::Reverse,
            loaded: self.loaded,
            goal_tolerance_m: 0.0,
        };
        self.next_id += 1;
        eprintln!(
            "route: corridor {} ({} → {}) is closed: backing out to {}",
            e.label(),
            self.label(e.from),
            self.label(e.to),
            self.label(e.from)
        );
        self.phase = Phase::BackingOut {
            edge,
            mission: Box::new(mission),
        };
    }

    /// Out of the closed corridor: the route again from its start node, without it.
    fn reroute(&mut self, edge: usize) {
        let from = self.map.edges[edge].from;
        let planned = plan_legs(
            &self.map,
            from,
            self.goal,
            &self.blocked,
            self.next_id,
            self.loaded,
        );
        match planned {
            Ok(legs) => {
                self.next_id += legs.len() as u32;
                let names: Vec<String> = std::iter::once(from)
                    .chain(legs.iter().map(|l| self.map.edges[l.1[l.1.len() - 1]].to))
                    .map(|n| self.label(n))
                    .collect();
                eprintln!("route: rerouted: {}", names.join(" → "));
                self.legs = legs;
                self.current = 0;
                self.phase = Phase::Driving;
            }
            Err(e) => {
                eprintln!(
                    "route: stopped at {}: to {}: {e}",
                    self.label(from),
                    self.label(self.goal)
                );
                if let Phase::BackingOut { mission, .. } = &self.phase {
                    // Hold the node backed out to.
                    self.legs = vec![(**mission, vec![edge])];
                }
                self.phase = Phase::Done;
            }
        }
    }
}

/// Backing out of a closed corridor goes no faster than this, m/s (the lidar looks ahead).
pub const REVERSE_MPS: f64 = 0.5;

impl Operator for RouteOp {
    fn on_input(&mut self, input: &str, msg: MsgRef<'_>, out: &mut Outputs) -> Result<(), OpError> {
        match (input, msg) {
            ("pose", MsgRef::Odometry(o)) => {
                self.now_ns = self.now_ns.max(o.header.stamp_ns);
                self.position = o.pose.position();
                self.speed_mps = o.twist.v;
                self.yaw = o.pose.yaw;
                if self.link.is_some() {
                    self.exchange(out);
                }
                if matches!(self.phase, Phase::Forking { .. }) {
                    // The fork command goes out (again) once the forklift stands still.
                    self.send(out, true);
                    return Ok(());
                }
                self.send(out, false);
            }
            ("state", MsgRef::FsmState(s)) => {
                let Some(m) = self.mission() else {
                    return Ok(());
                };
                if s.mission_id != m.id {
                    return Ok(());
                }
                let stamp = s.header.stamp_ns;
                let stopped_s = if s.state == NavState::Stop {
                    stamp.saturating_sub(*self.stop_since_ns.get_or_insert(stamp))
                } else {
                    self.stop_since_ns = None;
                    0
                };
                let cut = self.fleet.as_ref().is_some_and(|f| f.cut.is_some());
                match (&self.phase, s.state) {
                    // At the end of what the fleet manager has granted so far: wait there.
                    (Phase::Driving, NavState::Arrived) if cut => {}
                    (Phase::Driving, NavState::Arrived) => {
                        if self.current + 1 < self.legs.len() {
                            self.current += 1;
                        } else {
                            self.at = self.goal;
                            self.last_edge = self.legs[self.current].1.last().copied();
                            self.advance();
                        }
                        self.send(out, true);
                    }
                    (Phase::Docking { station, lift, .. }, NavState::Arrived) => {
                        let (station, lift) = (*station, *lift);
                        self.phase = Phase::Forking {
                            station,
                            lift,
                            since_ns: None,
                        };
                        self.send(out, true);
                    }
                    (Phase::Undocking { .. }, NavState::Arrived) if cut => {}
                    (Phase::Undocking { to, .. }, NavState::Arrived) => {
                        self.at = *to;
                        self.last_edge = None;
                        self.advance();
                        self.send(out, true);
                    }
                    (Phase::Driving, NavState::Stop)
                        if stopped_s >= self.blocked_after_ns && self.link.is_none() =>
                    {
                        self.stop_since_ns = None;
                        let edge = self.edge_here();
                        self.back_out(edge);
                        self.send(out, true);
                    }
                    (Phase::BackingOut { edge, .. }, NavState::Arrived) => {
                        let edge = *edge;
                        self.reroute(edge);
                        self.send(out, true);
                    }
                    _ => {}
                }
            }
            ("orders", MsgRef::FleetOrders(o)) => {
                match roadmap::orders::Orders::from_msg(&self.map, o) {
                    // Orders by message go into the same exchange an in-process manager shares.
                    Ok(o) => {
                        if let Ok(mut x) = self.link.get_or_insert_with(Default::default).lock() {
                            x.orders = o;
                        }
                    }
                    Err(e) => eprintln!("route: orders refused: {e}"),
                }
            }
            ("forks", MsgRef::Forks(f)) => {
                let Phase::Forking {
                    station,
                    lift,
                    mut since_ns,
                } = self.phase
                else {
                    return Ok(());
                };
                let since = *since_ns.get_or_insert(self.now_ns);
                self.phase = Phase::Forking {
                    station,
                    lift,
                    since_ns: Some(since),
                };
                let what = if lift { "picked up" } else { "set down" };
                if (f.lifted == 1) == lift && (f.loaded == 1) == lift {
                    eprintln!("route: bin {what} at {}", self.label(station));
                    self.loaded = lift;
                    if let Some(f) = &mut self.fleet {
                        f.tasks_done += 1;
                    }
                    self.undock(station);
                    self.send(out, true);
                } else if self.now_ns.saturating_sub(since) as f64 * 1e-9 >= FORKS_TIMEOUT_S {
                    eprintln!(
                        "route: stopped at {}: no bin {what} within {FORKS_TIMEOUT_S} s (forks {}, {})",
                        self.label(station),
                        if f.lifted == 1 { "up" } else { "down" },
                        if f.loaded == 1 { "loaded" } else { "empty" }
                    );
                    self.stages.clear();
                    self.phase = Phase::Done;
                }
            }
            (_, m) => return Err(OpError::unexpected(input, m)),
        }
        Ok(())
    }
}

/// Both directions of one forklift's link to the fleet manager.
#[derive(Debug, Clone, Default)]
pub struct Exchange {
    /// Written by the fleet manager.
    pub orders: Orders,
    /// Written by the forklift.
    pub progress: Progress,
}

/// A shared [`Exchange`]: in process, the fleet manager and a forklift's `route` node hold one
/// each.
pub type Link = std::sync::Arc<std::sync::Mutex<Exchange>>;
