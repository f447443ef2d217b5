//! The route as a dataflow operator (`route`): the legs of the route between two nodes of a road
//! map, sent one at a time as the mission the rest of the stack drives. The next leg goes out
//! when the FSM reports the current one arrived; each is re-sent once a second for late joiners
//! (the id stays the same).
//!
//! Each leg's corridor is the edge's centre line, extended [`EXTEND_BACK_M`] behind its start
//! node and [`EXTEND_AHEAD_M`] past its end node along its end segments: at a node the forklift
//! stands with its forks in the corridor it came from, and the corridor layer of the costmap must
//! not call its own footprint a wall. The goal is the end node.

use flow::{NodeContext, OpError, Operator, OperatorSpec, Outputs, Port, Registry};
use msgs::{Frame, Header, Mission, MsgKind, MsgRef, NavState, Point2};
use serde::Deserialize;

use crate::{RoadMap, Router};

/// Ports of the `route` operator.
pub const SPEC: OperatorSpec = OperatorSpec {
    name: "route",
    summary: "the route between two nodes of a road map (GeoJSON), one leg at a time, as missions",
    inputs: &[
        Port::required("pose", MsgKind::Odometry),
        Port::required("state", MsgKind::FsmState),
    ],
    outputs: &[Port::required("mission", MsgKind::Mission)],
};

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
    /// The road map, relative to the dataflow file.
    pub map: String,
    /// The start node (name or id).
    pub from: String,
    /// The goal node (name or id).
    pub to: String,
    /// Whether the forks carry a load (the bigger footprint).
    #[serde(default)]
    pub loaded: bool,
    /// Re-send the current leg this often, s. Default 1.
    #[serde(default = "default_repeat_s")]
    pub repeat_s: f64,
}

fn default_repeat_s() -> f64 {
    1.0
}

/// The legs of the route from `from` to `to` on the map at `path`, as missions (ids 1, 2, …),
/// with the corridors extended at both ends; the error says what is wrong, in words.
pub fn leg_missions(
    map: &RoadMap,
    from: &str,
    to: &str,
    loaded: bool,
) -> Result<Vec<Mission>, String> {
    let a = map.find(from).map_err(|e| e.to_string())?;
    let b = map.find(to).map_err(|e| e.to_string())?;
    let route = Router::new()
        .route(map, a, b, |_| false)
        .map_err(|e| format!("{from} → {to}: {e}"))?;
    let mut missions = route.missions(map, Header::default(), 1, loaded);
    for m in &mut missions {
        extend(&mut m.corridor.centre);
    }
    Ok(missions)
}

/// The whole route's centre line (every leg's edge line, joined at the nodes), its narrowest
/// corridor width and each leg's line and width: the world a simulation of the route is built
/// on.
#[allow(clippy::type_complexity)]
pub fn route_line(
    map: &RoadMap,
    from: &str,
    to: &str,
) -> Result<(Vec<Point2>, f64, Vec<(Vec<Point2>, f64)>), String> {
    let a = map.find(from).map_err(|e| e.to_string())?;
    let b = map.find(to).map_err(|e| e.to_string())?;
    let route = Router::new()
        .route(map, a, b, |_| false)
        .map_err(|e| format!("{from} → {to}: {e}"))?;
    let mut line: Vec<Point2> = Vec::new();
    let mut width = f64::INFINITY;
    let mut legs = Vec::new();
    for &e in &route.edges {
        let edge = &map.edges[e];
        width = width.min(edge.width_m);
        legs.push((edge.line.clone(), edge.width_m));
        let skip = usize::from(!line.is_empty());
        line.extend(edge.line.iter().skip(skip).copied());
    }
    Ok((line, width, legs))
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
    if !(p.repeat_s.is_finite() && p.repeat_s > 0.0) {
        return Err(ctx.error(format!("node `{}`: repeat_s must be positive", ctx.id())));
    }
    let full = ctx.resolve_path(&p.map);
    let map = RoadMap::load(&full).map_err(|e| match e.0.into_iter().next() {
        Some(d) => d,
        None => ctx.error(format!(
            "node `{}`: map {} could not be read",
            ctx.id(),
            full.display()
        )),
    })?;
    let legs = leg_missions(&map, &p.from, &p.to, p.loaded)
        .map_err(|e| ctx.error(format!("node `{}`: {}: {e}", ctx.id(), full.display())))?;
    Ok(Box::new(RouteOp {
        legs,
        current: 0,
        repeat_ns: (p.repeat_s * 1e9) as u64,
        last_sent_ns: None,
        seq: 0,
        now_ns: 0,
    }))
}

struct RouteOp {
    legs: Vec<Mission>,
    current: usize,
    repeat_ns: u64,
    last_sent_ns: Option<u64>,
    seq: u64,
    now_ns: u64,
}

impl RouteOp {
    fn send(&mut self, out: &mut Outputs, force: bool) {
        let due = force
            || self
                .last_sent_ns
                .is_none_or(|t| self.now_ns.saturating_sub(t) >= self.repeat_ns);
        let Some(leg) = self.legs.get(self.current) else {
            return;
        };
        if due {
            let mut m = *leg;
            m.header = Header::new(self.now_ns, self.seq, Frame::Map);
            self.seq += 1;
            self.last_sent_ns = Some(self.now_ns);
            out.send("mission", m);
        }
    }
}

impl Operator for RouteOp {
    fn on_input(&mut self, input: &str, msg: MsgRef<'_>, out: &mut Outputs) -> Result<(), OpError> {
        match (input, msg) {
            ("pose", MsgRef::Odometry(o)) => {
                self.now_ns = self.now_ns.max(o.header.stamp_ns);
                self.send(out, false);
            }
            ("state", MsgRef::FsmState(s)) => {
                let id = self.legs.get(self.current).map(|m| m.id);
                if s.state == NavState::Arrived
                    && Some(s.mission_id) == id
                    && self.current + 1 < self.legs.len()
                {
                    self.current += 1;
                    self.send(out, true);
                }
            }
            (_, m) => return Err(OpError::unexpected(input, m)),
        }
        Ok(())
    }
}
