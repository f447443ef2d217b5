//! The lidar stage as a dataflow operator: `scan` + `pose` (+ `mission` for the load state)
//! → `points`.

use flow::{In, NodeContext, OpError, Operator, OperatorSpec, Out, Outputs, Port, Registry};
use msgs::{MsgKind, MsgRef, ObstaclePoints, Odometry, zeroed_box};

use crate::{LidarIngest, LidarParams, Load, ScanContext, pose_at};

/// Ports of the `lidar` operator.
pub const SPEC: OperatorSpec = OperatorSpec {
    name: "lidar",
    summary: "laser scan + pose → obstacle hits and free rays in the pose's frame, own body filtered",
    inputs: &[
        Port::required("scan", MsgKind::Scan),
        Port::required("pose", MsgKind::Odometry),
        Port::optional("mission", MsgKind::Mission),
    ],
    outputs: &[Port::required("points", MsgKind::Points)],
};

const SCAN: In = SPEC.input_id("scan");
const POSE: In = SPEC.input_id("pose");
const MISSION: In = SPEC.input_id("mission");
const POINTS: Out = SPEC.output_id("points");

/// Registers the operator.
pub fn register(r: &mut Registry) {
    r.register(SPEC, build);
}

fn build(ctx: &NodeContext<'_>) -> Result<Box<dyn Operator>, flow::Diagnostic> {
    let params: LidarParams = ctx.params()?;
    let ingest =
        LidarIngest::new(params).map_err(|e| ctx.error(format!("node `{}`: {e}", ctx.id())))?;
    Ok(Box::new(LidarOp {
        ingest,
        pose: None,
        loaded: false,
        rejected: 0,
    }))
}

struct LidarOp {
    ingest: LidarIngest,
    pose: Option<Odometry>,
    loaded: bool,
    rejected: u64,
}

impl Operator for LidarOp {
    fn counters(&self) -> flow::Counters {
        flow::Counters {
            rejected: self.rejected,
            ..flow::Counters::default()
        }
    }

    fn on_input(&mut self, input: In, msg: MsgRef<'_>, out: &mut Outputs) -> Result<(), OpError> {
        match (input, msg) {
            (POSE, MsgRef::Odometry(o)) => self.pose = Some(*o),
            (MISSION, MsgRef::Mission(m)) => self.loaded = m.loaded,
            (SCAN, MsgRef::Scan(scan)) => {
                // Without a pose the scan cannot be placed: skip it (the costmap keeps its last grid).
                let Some(pose) = &self.pose else {
                    return Ok(());
                };
                let ctx = ScanContext {
                    pose: pose_at(pose, scan.header.stamp_ns),
                    frame: pose.header.frame,
                    load: Load::from(self.loaded),
                };
                let mut points: Box<ObstaclePoints> = zeroed_box();
                match self.ingest.step(scan, &ctx, &mut points) {
                    Ok(_) => out.send(POINTS, points),
                    // A malformed scan is dropped and counted, never trusted.
                    Err(_) => self.rejected += 1,
                }
            }
            (_, m) => return Err(SPEC.unexpected(input, m)),
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::{Frame, Header, LaserScan, Pose2};

    #[test]
    fn a_scan_after_a_pose_gives_points_in_the_pose_frame() {
        let mut op = LidarOp {
            ingest: LidarIngest::new(LidarParams::default()).unwrap(),
            pose: None,
            loaded: false,
            rejected: 0,
        };
        let mut out = SPEC.outputs();
        let mut scan: Box<LaserScan> = zeroed_box();
        scan.header = Header::new(1_000, 0, Frame::Laser);
        scan.mount = Pose2::new(0.4, 0.0, 0.0);
        scan.angle_min = 0.0;
        scan.angle_increment = 0.01;
        scan.range_min = 0.05;
        scan.range_max = 20.0;
        scan.ranges.push(2.0).unwrap();
        // No pose yet: nothing.
        op.on_input(SCAN, MsgRef::Scan(&scan), &mut out).unwrap();
        assert_eq!(out.drain().count(), 0);
        let pose = Odometry {
            header: Header::new(1_000, 0, Frame::Map),
            pose: Pose2::new(5.0, 1.0, std::f64::consts::FRAC_PI_2),
            ..Default::default()
        };
        op.on_input(POSE, MsgRef::Odometry(&pose), &mut out)
            .unwrap();
        op.on_input(SCAN, MsgRef::Scan(&scan), &mut out).unwrap();
        let sent: Vec<_> = out.drain().collect();
        assert_eq!(sent.len(), 1);
        let MsgRef::Points(p) = sent[0].1.as_ref() else {
            panic!()
        };
        assert_eq!(p.header.frame, Frame::Map);
        // Sensor 0.4 m ahead of a robot at (5, 1) facing +y, beam straight ahead at 2 m → (5, 3.4).
        assert!(
            (p.hits[0].x - 5.0).abs() < 1e-6 && (p.hits[0].y - 3.4).abs() < 1e-6,
            "{:?}",
            p.hits[0]
        );
    }
}
