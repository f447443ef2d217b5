//! Under a fleet manager (see [`roadmap::orders`]): a grant's path driven stretch by stretch
//! between its stations' tasks, each mission's goal cut at the granted limit (a new mission id
//! whenever the cut moves), and how far along the path the forklift is, for its progress.
//!
//! The path's pass `i` is its edge `i`, from path node `i` to path node `i + 1`; a task at path
//! node `j` is done between pass `j - 1` (into the station) and pass `j` (its corridor driven
//! back out).

use msgs::{Frame, Header};
use roadmap::orders::{Orders, Progress, Task};
use roadmap::{EdgeIx, NodeIx};

use super::{Action, Executive, Phase, Stage};
use crate::legs::{self, REVERSE_MPS};

/// What a forklift driven by a fleet manager is doing with its grant.
#[derive(Debug, Clone)]
pub(super) struct FleetRun {
    grant: u64,
    nodes: Vec<NodeIx>,
    edges: Vec<EdgeIx>,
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
    pub(super) cut: Option<f64>,
    /// Tasks done since the start.
    pub(super) tasks_done: u32,
}

impl Executive {
    /// Under a fleet manager: reads the orders (a new grant once the last one is done; the limit
    /// always) and reports the progress.
    pub(super) fn exchange(&mut self, orders: &Orders) {
        let idle = matches!(self.phase, Phase::Done) && self.stages.is_empty();
        let new = self.fleet.as_ref().is_none_or(|f| f.grant != orders.grant);
        if new && idle && orders.grant != 0 && !orders.edges.is_empty() {
            self.start_grant(orders);
        }
        let Some(mut f) = self.fleet.take() else {
            return;
        };
        if f.grant == orders.grant {
            f.limit_m = orders.limit_m;
        }
        f.along_m = self.along(&f);
        if let (Phase::Driving, Some(leg)) = (&self.phase, self.legs.get(self.current)) {
            // The pass nearest the pose, for the next projection.
            let p0 = f.leg_pass[self.current];
            if let Some(p) =
                (f.pass.max(p0)..p0 + leg.edges.len()).find(|&p| f.along_m < f.arcs[p + 1] - 1e-9)
            {
                f.pass = p;
            }
        }
        let done = matches!(self.phase, Phase::Done) && self.stages.is_empty();
        let progress = Progress {
            grant: f.grant,
            along_m: f.along_m,
            done,
            tasks_done: f.tasks_done,
            failed: None,
        };
        self.out.push(Action::Progress {
            progress,
            header: Header::new(self.now_ns, self.seq, Frame::Map),
        });
        self.fleet = Some(f);
    }

    /// A new grant: its stages (drive to each task's station, the task, back out, on).
    fn start_grant(&mut self, o: &Orders) {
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
                lift: task == Task::Pick,
            });
            // Backing out of the station drives pass j (the station's corridor, the other way).
            first = j + 1;
        }
        self.stages.push_back(Stage::Follow {
            first,
            end: o.edges.len(),
        });
        let path: Vec<String> = o.nodes.iter().map(|&n| self.label(n)).collect();
        self.log(format!("grant {}: {}", o.grant, path.join(" → ")));
        self.advance();
    }

    /// Starts driving passes `first..end` of the fleet's path; `false` when there is nothing to
    /// drive. Out of a dead end the forklift faces (no room to turn at its node), the first
    /// pass is driven in reverse.
    pub(super) fn follow(&mut self, first: usize, end: usize) -> bool {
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
        let mut route_legs = route.legs(&self.map);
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
        if reverse && route_legs.len() > 1 {
            route_legs[1].rotate = true;
        }
        let mut missions = legs::group(&self.map, &route_legs, self.next_id, self.loaded);
        if reverse {
            let m = &mut missions[0].mission;
            m.direction = msgs::Direction::Reverse;
            m.cruise_mps = m.cruise_mps.min(REVERSE_MPS);
        }
        self.next_id += missions.len() as u32;
        f.leg_pass.clear();
        let mut p = first;
        for leg in &missions {
            f.leg_pass.push(p);
            p += leg.edges.len();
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
    pub(super) fn apply_limit(&mut self) -> bool {
        let Some(f) = self.fleet.as_mut() else {
            return false;
        };
        // The mission being driven, its passes of the path, and where it would end.
        let (m, passes) = match &mut self.phase {
            Phase::Driving => match self.legs.get_mut(self.current) {
                Some(leg) => {
                    let p0 = f.leg_pass[self.current];
                    (&mut leg.mission, p0..p0 + leg.edges.len())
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
                let line = roadmap::joined_line(&self.map, edges);
                msgs::polyline::point_at(&line, s - a0).unwrap_or(m.goal)
            }
        };
        m.id = self.next_id;
        self.next_id += 1;
        f.cut = want;
        true
    }

    /// How far along the fleet's path the forklift is, m (from its last pose; never less than
    /// `f.along_m`).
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
            (Phase::Driving, Some(leg)) => {
                let p0 = f.leg_pass[self.current];
                f.pass.max(p0)..p0 + leg.edges.len()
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
}
