//! The localizer as a dataflow operator: `scan` + `odom` (+ `mission`) → `pose` in the map
//! frame, published only while tracking.
//!
//! ```yaml
//! - id: localization
//!   operator: localization
//!   params:
//!     map: maps/site.yaml            # a Nav2 map, relative to the dataflow file's folder
//!     matcher: { sigma_hit_m: 0.05 } # optional: crate::MatcherParams
//!     filter: { initial_pose: [0.5, 0.0, 0.0], lost_hold_s: 1.0 }   # optional: crate::FilterParams
//!   inputs:
//!     scan: bridge/scan
//!     odom: bridge/odom
//!     mission: mission/mission       # optional: its start is the initial pose if none is given
//! ```
//!
//! On every `odom` message the node sends the pose ([`Localizer::pose`]) — the estimate at the
//! last scan advanced by odometry to this message's stamp, with its twist. While initialising or
//! lost it sends nothing and counts the withheld pose among its stops, so that the stages
//! downstream see no fresh pose and the truck stops. Every decision is the library's; this file
//! converts.

use flow::{In, NodeContext, OpError, Operator, OperatorSpec, Out, Outputs, Port, Registry};
use msgs::{MsgKind, MsgRef};
use serde::Deserialize;

use crate::{FilterParams, Localizer, Matcher, MatcherParams, Status, map};

/// Ports of the `localization` operator.
pub const SPEC: OperatorSpec = OperatorSpec {
    name: "localization",
    summary: "laser scan + wheel odometry → map pose (scan matching on a Nav2 map), nothing while lost",
    inputs: &[
        Port::required("scan", MsgKind::Scan),
        Port::required("odom", MsgKind::Odometry),
        Port::optional("mission", MsgKind::Mission),
    ],
    outputs: &[
        Port::required("pose", MsgKind::Odometry),
        Port::optional("status", MsgKind::Localization),
    ],
};

const SCAN: In = SPEC.input_id("scan");
const ODOM: In = SPEC.input_id("odom");
const MISSION: In = SPEC.input_id("mission");
const POSE: Out = SPEC.output_id("pose");
const STATUS: Out = SPEC.output_id("status");

/// The node's `params:`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LocalizationParams {
    /// The Nav2 map YAML, relative to the dataflow file's folder (or absolute). Required.
    #[serde(default)]
    pub map: Option<String>,
    /// The matcher's tunables (defaults: [`MatcherParams::default`]).
    #[serde(default)]
    pub matcher: MatcherParams,
    /// The filter's tunables (defaults: [`FilterParams::default`]).
    #[serde(default)]
    pub filter: FilterParams,
}

/// Registers the operator.
pub fn register(r: &mut Registry) {
    r.register(SPEC, build);
}

fn build(ctx: &NodeContext<'_>) -> Result<Box<dyn Operator>, flow::Diagnostic> {
    let p: LocalizationParams = ctx.params()?;
    let Some(file) = &p.map else {
        return Err(ctx.error(format!(
            "node `{}`: `params: {{ map: <file.yaml> }}` (a Nav2 map) is needed",
            ctx.id()
        )));
    };
    let full = ctx.resolve_path(file);
    let site = map::load(&full).map_err(|e| match e.first() {
        // Located in the map's own files.
        Some(d) => d.clone(),
        None => ctx.error(format!("node `{}`: map: {e}", ctx.id())),
    })?;
    for_map(&site, &p).map_err(|e| ctx.error(format!("node `{}`: {e}", ctx.id())))
}

/// The operator on `site` instead of the map file its params name (a simulated run draws the
/// scenario's world): the params' matcher and filter, its `map` ignored.
pub fn for_map(
    site: &map::OccupancyMap,
    p: &LocalizationParams,
) -> Result<Box<dyn Operator>, String> {
    let matcher = Matcher::new(site, p.matcher).map_err(|e| format!("matcher: {e}"))?;
    let localizer = Localizer::new(matcher, p.filter).map_err(|e| format!("filter: {e}"))?;
    Ok(Box::new(LocalizationOp::new(localizer)))
}

/// The operator around a [`Localizer`].
pub struct LocalizationOp {
    localizer: Localizer,
    seq: u64,
    status_seq: u64,
    withheld: u64,
}

impl LocalizationOp {
    /// The operator of `localizer`.
    pub fn new(localizer: Localizer) -> Self {
        Self {
            localizer,
            seq: 0,
            status_seq: 0,
            withheld: 0,
        }
    }

    /// What the localizer says of itself (for a status output).
    pub fn status(&self) -> Status {
        self.localizer.status()
    }

    /// Poses not sent since the start (initialising or lost).
    pub fn withheld(&self) -> u64 {
        self.withheld
    }
}

impl Operator for LocalizationOp {
    fn counters(&self) -> flow::Counters {
        let c = self.localizer.status().counts;
        flow::Counters {
            rejected: c.stale_odometry + c.skipped,
            stops: self.withheld,
            ..flow::Counters::default()
        }
    }

    fn on_input(&mut self, input: In, msg: MsgRef<'_>, out: &mut Outputs) -> Result<(), OpError> {
        match (input, msg) {
            (SCAN, MsgRef::Scan(scan)) => {
                self.localizer.on_scan(scan);
                out.send(
                    STATUS,
                    status_msg(&self.localizer.status(), self.status_seq),
                );
                self.status_seq += 1;
            }
            (MISSION, MsgRef::Mission(m)) => self.localizer.on_mission(m),
            (ODOM, MsgRef::Odometry(o)) => {
                if !self.localizer.on_odometry(o) {
                    return Ok(());
                }
                match self.localizer.pose() {
                    Some(mut pose) => {
                        pose.header.seq = self.seq;
                        self.seq += 1;
                        out.send(POSE, pose);
                    }
                    None => self.withheld += 1,
                }
            }
            (_, m) => return Err(SPEC.unexpected(input, m)),
        }
        Ok(())
    }
}

/// The library's [`Status`] as the message the FSM reads.
fn status_msg(s: &Status, seq: u64) -> msgs::LocalizationStatus {
    msgs::LocalizationStatus {
        header: msgs::Header::new(s.stamp_ns, seq, msgs::Frame::Map),
        state: s.state,
        beams: s.beams,
        quality: s.quality,
        poor_for_s: s.poor_for_s,
        var_x: s.covariance[0][0],
        var_y: s.covariance[1][1],
        cov_xy: s.covariance[0][1],
        var_yaw: s.covariance[2][2],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::{Bounds, OCCUPIED};
    use msgs::{Frame, Header, LaserScan, Odometry, Point2, Pose2, zeroed_box};

    /// A 6 m × 4 m room, its walls drawn in a map; a scan ray-cast in it by hand.
    fn room() -> Vec<(Point2, Point2)> {
        let c = [
            Point2::new(0.0, 0.0),
            Point2::new(6.0, 0.0),
            Point2::new(6.0, 4.0),
            Point2::new(0.0, 4.0),
        ];
        let mut w: Vec<_> = (0..4).map(|i| (c[i], c[(i + 1) % 4])).collect();
        // A box, so that no direction is featureless.
        w.push((Point2::new(2.0, 1.0), Point2::new(2.5, 1.0)));
        w.push((Point2::new(2.5, 1.0), Point2::new(2.5, 1.5)));
        w
    }

    /// The range from `o` along `d` (unit) to the nearest of `segs`.
    fn cast(o: Point2, d: Point2, segs: &[(Point2, Point2)]) -> f32 {
        let mut best = f64::INFINITY;
        for (a, b) in segs {
            let e = Point2::new(b.x - a.x, b.y - a.y);
            let den = d.x * e.y - d.y * e.x;
            if den.abs() < 1e-12 {
                continue;
            }
            let w = Point2::new(a.x - o.x, a.y - o.y);
            let t = (w.x * e.y - w.y * e.x) / den;
            let u = (w.x * d.y - w.y * d.x) / den;
            if t > 0.0 && (0.0..=1.0).contains(&u) {
                best = best.min(t);
            }
        }
        best as f32
    }

    fn scan_at(truth: Pose2, stamp_ns: u64) -> Box<LaserScan> {
        let mut s: Box<LaserScan> = zeroed_box();
        s.header = Header::new(stamp_ns, 0, Frame::Laser);
        s.mount = Pose2::new(0.4, 0.0, 0.0);
        s.angle_min = -std::f32::consts::PI * 0.75;
        s.angle_increment = std::f32::consts::PI * 1.5 / 540.0;
        s.range_min = 0.05;
        s.range_max = 20.0;
        let sensor = truth.compose(s.mount);
        for i in 0..541 {
            let a = sensor.yaw + f64::from(s.angle_min) + i as f64 * f64::from(s.angle_increment);
            let r = cast(sensor.position(), Point2::new(a.cos(), a.sin()), &room());
            s.ranges.push(r).unwrap();
        }
        s
    }

    #[test]
    fn a_pose_only_while_tracking_stamped_by_the_odometry() {
        let site = map::rasterize(
            &room(),
            Bounds {
                min: Point2::new(-0.5, -0.5),
                max: Point2::new(6.5, 4.5),
            },
            0.05,
        )
        .unwrap();
        assert!(site.cells().contains(&OCCUPIED));
        let truth = Pose2::new(3.2, 2.1, 0.3);
        let filter = FilterParams {
            initial_pose: Some([3.0, 2.0, 0.25]),
            ..FilterParams::default()
        };
        let loc = Localizer::new(
            Matcher::new(&site, MatcherParams::default()).unwrap(),
            filter,
        )
        .unwrap();
        let mut op = LocalizationOp::new(loc);
        let mut out = SPEC.outputs();
        // The odometry frame is elsewhere: only its increments count.
        let odom = |t: u64, x: f64| Odometry {
            header: Header::new(t, 0, Frame::Odom),
            pose: Pose2::new(10.0 + x, -5.0, 1.0),
            ..Default::default()
        };
        // Before any scan: nothing, counted.
        op.on_input(ODOM, MsgRef::Odometry(&odom(0, 0.0)), &mut out)
            .unwrap();
        assert_eq!(out.drain().count(), 0);
        assert_eq!(op.counters().stops, 1);
        op.on_input(SCAN, MsgRef::Scan(&scan_at(truth, 0)), &mut out)
            .unwrap();
        assert_eq!(
            op.status().state,
            crate::State::Tracking,
            "{:?}",
            op.status()
        );
        // Each scan: one status, as the FSM reads it.
        let sent: Vec<_> = out.drain().collect();
        assert_eq!(sent.len(), 1);
        let MsgRef::Localization(st) = sent[0].1.as_ref() else {
            panic!("{:?}", sent[0].1)
        };
        assert_eq!(st.state, msgs::LocalizationState::Tracking);
        assert_eq!(st.quality, op.status().quality);
        assert!(st.quality > 0.5 && st.beams > 20, "{st:?}");
        assert_eq!(st.poor_for_s, 0.0);
        // The next odometry: 0.1 m ahead along the odometry's own heading (body +x).
        op.on_input(ODOM, MsgRef::Odometry(&odom(50_000_000, 0.1)), &mut out)
            .unwrap();
        let sent: Vec<_> = out.drain().collect();
        assert_eq!(sent.len(), 1);
        let MsgRef::Odometry(p) = sent[0].1.as_ref() else {
            panic!("{:?}", sent[0].1)
        };
        assert_eq!(p.header.frame, Frame::Map);
        assert_eq!(p.header.stamp_ns, 50_000_000);
        // Odometry moved 0.1 m along its x axis while heading 1 rad: in the body frame that is
        // (0.1 cos 1, −0.1 sin 1); the map pose is the truth composed with it, within a cell.
        let u = crate::odometry::between(Pose2::new(10.0, -5.0, 1.0), Pose2::new(10.1, -5.0, 1.0));
        let want = truth.compose(u);
        assert!(
            p.pose.position().dist(want.position()) < 0.05,
            "{:?} vs {want:?}",
            p.pose
        );
        // A stale odometry message is refused and counted.
        op.on_input(ODOM, MsgRef::Odometry(&odom(10_000_000, 0.0)), &mut out)
            .unwrap();
        assert_eq!(out.drain().count(), 0);
        assert_eq!(op.counters().rejected, 1);
        // A message of the wrong kind is an error naming the input.
        let e = op
            .on_input(MISSION, MsgRef::Odometry(&odom(0, 0.0)), &mut out)
            .unwrap_err();
        assert!(e.to_string().contains("mission"), "{e}");
    }

    #[test]
    fn the_map_path_is_resolved_against_the_dataflow_file_and_errors_are_located() {
        let dir = std::env::temp_dir().join(format!("forkflow-loc-op-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("maps")).unwrap();
        let site = map::rasterize(
            &room(),
            Bounds {
                min: Point2::new(-0.5, -0.5),
                max: Point2::new(6.5, 4.5),
            },
            0.05,
        )
        .unwrap();
        map::write(&site, &dir.join("maps/site.yaml")).unwrap();
        // A registry whose localization takes no input, so that a graph of this node alone is
        // valid.
        let mut loose = Registry::new();
        loose.register(
            OperatorSpec {
                inputs: &[],
                ..SPEC
            },
            build,
        );
        let graph = |params: &str| {
            let text = format!(
                "robot: t\nnodes:\n  - id: loc\n    operator: localization\n    params: {params}\n"
            );
            let src = config::Source::new("graph.yml", text);
            flow::Dataflow::from_source(src, dir.clone(), &loose).unwrap()
        };
        let built = |df: &flow::Dataflow| {
            let ctx = NodeContext {
                dataflow: df,
                node: df.find("loc").unwrap(),
            };
            build(&ctx).map(drop)
        };
        assert_eq!(built(&graph("{ map: maps/site.yaml }")), Ok(()));
        // No map: located at the params.
        let e = built(&graph("{ filter: { lost_hold_s: 2 } }")).unwrap_err();
        assert_eq!((e.file.as_str(), e.line), ("graph.yml", 5), "{e}");
        assert!(e.message.contains("map"), "{e}");
        // A misspelt tunable: located at it.
        let e = built(&graph("{ map: maps/site.yaml, matcher: { sigma: 1 } }")).unwrap_err();
        assert_eq!(e.line, 5, "{e}");
        assert!(e.message.contains("unknown field `sigma`"), "{e}");
        // A bad value: refused with its name.
        let e = built(&graph(
            "{ map: maps/site.yaml, filter: { lost_hold_s: 0 } }",
        ))
        .unwrap_err();
        assert!(e.message.contains("lost_hold_s"), "{e}");
        // A broken map: the error is in the map's file.
        std::fs::write(
            dir.join("maps/bad.yaml"),
            "image: site.pgm\nresolution: -1\n",
        )
        .unwrap();
        let e = built(&graph("{ map: maps/bad.yaml }")).unwrap_err();
        assert!(e.file.ends_with("bad.yaml"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
