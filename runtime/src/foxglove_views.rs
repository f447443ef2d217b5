//! The stack's messages as Foxglove's well-known schemas, for a 3D panel: what `forkflow
//! foxglove` serves live and what a recording holds beside its own channels, so a recording
//! opens in Foxglove or Lichtblick as a scene. One definition for both:
//!
//! - `/tf` (`foxglove.FrameTransform`): `map` → `<robot>/base` from each map-frame pose;
//! - `/<robot>/scan` (`foxglove.LaserScan`): each scan, in `<robot>/base` at its mount;
//! - `/<robot>/path` (`foxglove.PosesInFrame`): the planner's path in `map`;
//! - `/<robot>/footprint` (`foxglove.SceneUpdate`): the forklift's box (loaded or not, as the
//!   last mission says), coloured by the FSM's state;
//! - `/<robot>/costmap` (`foxglove.Grid`, one `cost` byte a cell): at most [`GRID_HZ`] grids a
//!   second of graph time.

use std::collections::HashMap;

use foxglove::messages::packed_element_field::NumericType;
use foxglove::messages::{
    Color, CubePrimitive, FrameTransform, Grid, LaserScan, PackedElementField, Pose, PosesInFrame,
    Quaternion, SceneEntity, SceneUpdate, Timestamp, Vector2, Vector3,
};
use msgs::MsgRef;

/// The costmap goes to the 3D panel at most this often, Hz of graph time (it is 40 kB a grid).
pub const GRID_HZ: f64 = 5.0;

/// One message for the 3D panel.
#[derive(Debug, Clone, PartialEq)]
pub enum View {
    /// On `/tf`.
    Tf(FrameTransform),
    /// A scan.
    Scan(LaserScan),
    /// A path.
    Path(PosesInFrame),
    /// The footprint.
    Footprint(SceneUpdate),
    /// The costmap.
    Grid(Grid),
}

/// What the views remember between messages: each robot's load and when its last grid went.
#[derive(Debug, Default)]
pub struct Views {
    loaded: HashMap<String, bool>,
    last_grid_ns: HashMap<String, u64>,
}

fn stamp(ns: u64) -> Option<Timestamp> {
    Some(Timestamp::new(
        (ns / 1_000_000_000).min(u64::from(u32::MAX)) as u32,
        (ns % 1_000_000_000) as u32,
    ))
}

fn yaw(theta: f64) -> Option<Quaternion> {
    Some(Quaternion {
        x: 0.0,
        y: 0.0,
        z: (theta / 2.0).sin(),
        w: (theta / 2.0).cos(),
    })
}

fn pose(x: f64, y: f64, theta: f64) -> Option<Pose> {
    Some(Pose {
        position: Some(Vector3 { x, y, z: 0.0 }),
        orientation: yaw(theta),
    })
}

impl Views {
    /// `robot`'s message `msg` as views, each with its topic (none for what the panel does not
    /// draw).
    pub fn show(&mut self, robot: &str, msg: MsgRef<'_>) -> Vec<(String, View)> {
        let base = format!("{robot}/base");
        match msg {
            // The localized pose (map frame) places the robot's base frame.
            MsgRef::Odometry(o) if o.header.frame == msgs::Frame::Map => vec![(
                "/tf".into(),
                View::Tf(FrameTransform {
                    timestamp: stamp(o.header.stamp_ns),
                    parent_frame_id: "map".into(),
                    child_frame_id: base,
                    translation: Some(Vector3 {
                        x: o.pose.x,
                        y: o.pose.y,
                        z: 0.0,
                    }),
                    rotation: yaw(o.pose.yaw),
                }),
            )],
            MsgRef::Scan(sc) => {
                let n = sc.ranges.len();
                let end =
                    sc.angle_min as f64 + sc.angle_increment as f64 * n.saturating_sub(1) as f64;
                vec![(
                    format!("/{robot}/scan"),
                    View::Scan(LaserScan {
                        timestamp: stamp(sc.header.stamp_ns),
                        frame_id: base,
                        pose: pose(sc.mount.x, sc.mount.y, sc.mount.yaw),
                        start_angle: sc.angle_min as f64,
                        end_angle: end,
                        ranges: sc.ranges.iter().map(|&r| r as f64).collect(),
                        intensities: Vec::new(),
                    }),
                )]
            }
            MsgRef::Path(p) if !p.points.is_empty() => vec![(
                format!("/{robot}/path"),
                View::Path(PosesInFrame {
                    timestamp: stamp(p.header.stamp_ns),
                    frame_id: "map".into(),
                    poses: p
                        .points
                        .iter()
                        .filter_map(|q| pose(q.x, q.y, 0.0))
                        .collect(),
                }),
            )],
            MsgRef::Mission(m) => {
                self.loaded.insert(robot.to_string(), m.loaded);
                Vec::new()
            }
            MsgRef::Grid(g) => {
                let stamp_ns = g.header.stamp_ns;
                let last = self.last_grid_ns.entry(robot.to_string()).or_insert(0);
                let due = *last == 0 || stamp_ns >= *last + (1e9 / GRID_HZ) as u64;
                if !due {
                    return Vec::new();
                }
                *last = stamp_ns.max(1);
                vec![(
                    format!("/{robot}/costmap"),
                    View::Grid(Grid {
                        timestamp: stamp(stamp_ns),
                        frame_id: "map".into(),
                        pose: pose(g.origin.x, g.origin.y, 0.0),
                        column_count: g.width,
                        cell_size: Some(Vector2 {
                            x: g.resolution_m,
                            y: g.resolution_m,
                        }),
                        row_stride: g.width,
                        cell_stride: 1,
                        fields: vec![PackedElementField {
                            name: "cost".into(),
                            offset: 0,
                            r#type: NumericType::Uint8 as i32,
                        }],
                        data: g.cells.to_vec().into(),
                    }),
                )]
            }
            MsgRef::FsmState(st) => {
                let fp = if self.loaded.get(robot).copied().unwrap_or(false) {
                    forklift::Footprint::LOADED
                } else {
                    forklift::Footprint::UNLOADED
                };
                let (r, g, b) = match st.state {
                    msgs::NavState::Stop => (0.9, 0.1, 0.1),
                    msgs::NavState::Avoid => (0.95, 0.7, 0.1),
                    msgs::NavState::Arrived => (0.1, 0.8, 0.2),
                    msgs::NavState::Forks => (0.55, 0.34, 0.29),
                    msgs::NavState::Recover => (0.89, 0.47, 0.76),
                    _ => (0.2, 0.5, 0.9),
                };
                vec![(
                    format!("/{robot}/footprint"),
                    View::Footprint(SceneUpdate {
                        deletions: Vec::new(),
                        entities: vec![SceneEntity {
                            timestamp: stamp(st.header.stamp_ns),
                            frame_id: base,
                            id: "footprint".into(),
                            frame_locked: true,
                            cubes: vec![CubePrimitive {
                                // From the rear (fork tips) to the front, about the control point.
                                pose: pose(0.5 * (fp.front_m - fp.rear_m), 0.0, 0.0),
                                size: Some(Vector3 {
                                    x: fp.front_m + fp.rear_m,
                                    y: fp.width_m,
                                    z: 0.3,
                                }),
                                color: Some(Color { r, g, b, a: 0.6 }),
                            }],
                            ..Default::default()
                        }],
                    }),
                )]
            }
            _ => Vec::new(),
        }
    }
}
