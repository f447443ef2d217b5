//! `forkflow foxglove`: a live Foxglove WebSocket server fed from the zenoh taps, so the Foxglove
//! app shows a running robot: one channel per output key (`forkflow/<robot>/<node>/<output>`),
//! JSON messages with a JSON Schema per type, the same encoding as a recording; and, for the 3D
//! panel, Foxglove's own schemas: `/tf` (map → `<robot>/base` from each pose), `/<robot>/scan`
//! (`foxglove.LaserScan` in the base frame) and `/<robot>/path` (`foxglove.PosesInFrame`, the
//! planner's path in the map frame), `/<robot>/footprint` (`foxglove.SceneUpdate`: the
//! forklift's box, loaded or not, coloured by the FSM's state) and `/<robot>/costmap`
//! (`foxglove.Grid`, one `cost` byte a cell, at most [`GRID_HZ`] times a second). It listens on
//! loopback unless `--host` says otherwise.

use std::collections::HashMap;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use foxglove::messages::packed_element_field::NumericType;
use foxglove::messages::{
    Color, CubePrimitive, FrameTransform, Grid, LaserScan, PackedElementField, Pose, PosesInFrame,
    Quaternion, SceneEntity, SceneUpdate, Timestamp, Vector2, Vector3,
};
use foxglove::{Channel, ChannelBuilder, RawChannel, Schema, WebSocketServer};
use msgs::MsgRef;
use runtime::watch::split_key;

use crate::exit;

/// `forkflow foxglove`.
pub fn run(endpoint: &str, host: &str, port: u16, robot: Option<&str>) -> u8 {
    if host.parse::<std::net::IpAddr>().is_err() {
        eprintln!("error: --host {host}: expected an IP address (127.0.0.1 by default)");
        return exit::BAD_INPUT;
    }
    let w = match crate::watch::connect(endpoint) {
        Ok(w) => w,
        Err(code) => return code,
    };
    let sub = match w.subscribe_outputs(robot) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return exit::FAILED;
        }
    };
    // The user's address is the front's, which speaks both names of the protocol; the SDK's
    // server listens behind it on a loopback port of its own.
    let listener = match std::net::TcpListener::bind((host, port)) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("error: cannot listen on {host}:{port}: {e}");
            return exit::FAILED;
        }
    };
    let server = match WebSocketServer::new()
        .name("forkflow")
        .bind("127.0.0.1", 0)
        .start_blocking()
    {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: the Foxglove server cannot listen on loopback: {e}");
            return exit::FAILED;
        }
    };
    let backend = std::net::SocketAddr::from(([127, 0, 0, 1], server.port()));
    let front = match crate::foxglove_front::Front::start(listener, backend) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("error: cannot serve {host}:{port}: {e}");
            return exit::FAILED;
        }
    };
    // Tests and scripts read the port from this line (with --port 0, a free one).
    println!(
        "foxglove: ws://{host}:{} (open it in Foxglove or Lichtblick: subprotocols {} and {}); fed from {endpoint}",
        front.port(),
        crate::foxglove_front::WEBSOCKET_V1,
        crate::foxglove_front::SDK_V1,
    );
    let stop = runtime::node::stop_flag();
    let mut channels: HashMap<String, Arc<RawChannel>> = HashMap::new();
    let mut next_note = Instant::now() + Duration::from_secs(5);
    let mut sent = 0u64;
    let mut views = Views::default();
    while !stop.load(Ordering::Relaxed) {
        let Some(seen) = sub.next(Duration::from_millis(200)) else {
            continue;
        };
        let Some((robot, _, _)) = split_key(&seen.key) else {
            continue;
        };
        let Ok(msg) = &seen.msg else { continue };
        let channel = match channels.get(&seen.key) {
            Some(c) => c.clone(),
            None => {
                let kind = msg.kind();
                let schema = Schema::new(
                    format!("forkflow.{kind}"),
                    "jsonschema",
                    runtime::recording::schema_of(kind).into_bytes(),
                );
                match ChannelBuilder::new(seen.key.clone())
                    .message_encoding("json")
                    .schema(schema)
                    .build_raw()
                {
                    Ok(c) => {
                        channels.insert(seen.key.clone(), c.clone());
                        c
                    }
                    Err(e) => {
                        eprintln!("warning: {}: {e}", seen.key);
                        continue;
                    }
                }
            }
        };
        if let Ok(json) = serde_json::to_vec(msg) {
            channel.log(&json);
            sent += 1;
        }
        views.show(robot, msg);
        if Instant::now() >= next_note {
            eprintln!("foxglove: {} channels, {sent} messages", channels.len());
            next_note += Duration::from_secs(5);
        }
    }
    drop(front);
    server.stop().wait_blocking();
    exit::OK
}

/// The costmap is sent to the 3D panel at most this often, Hz (it is 40 kB a grid).
pub const GRID_HZ: f64 = 5.0;

/// The typed channels of the 3D panel, made as their first message comes.
#[derive(Default)]
struct Views {
    grids: HashMap<String, (Channel<Grid>, u64)>,
    tf: Option<Channel<FrameTransform>>,
    scans: HashMap<String, Channel<LaserScan>>,
    paths: HashMap<String, Channel<PosesInFrame>>,
    footprints: HashMap<String, Channel<SceneUpdate>>,
    loaded: HashMap<String, bool>,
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
    fn show(&mut self, robot: &str, msg: &msgs::Msg) {
        let base = format!("{robot}/base");
        match msg.as_ref() {
            // The localized pose (map frame) places the robot's base frame.
            MsgRef::Odometry(o) if o.header.frame == msgs::Frame::Map => {
                let tf = self
                    .tf
                    .get_or_insert_with(|| Channel::<FrameTransform>::new("/tf"));
                tf.log(&FrameTransform {
                    timestamp: stamp(o.header.stamp_ns),
                    parent_frame_id: "map".into(),
                    child_frame_id: base,
                    translation: Some(Vector3 {
                        x: o.pose.x,
                        y: o.pose.y,
                        z: 0.0,
                    }),
                    rotation: yaw(o.pose.yaw),
                });
            }
            MsgRef::Scan(sc) => {
                let ch = self
                    .scans
                    .entry(robot.to_string())
                    .or_insert_with(|| Channel::<LaserScan>::new(format!("/{robot}/scan")));
                let n = sc.ranges.len();
                let end =
                    sc.angle_min as f64 + sc.angle_increment as f64 * n.saturating_sub(1) as f64;
                ch.log(&LaserScan {
                    timestamp: stamp(sc.header.stamp_ns),
                    frame_id: base,
                    pose: pose(sc.mount.x, sc.mount.y, sc.mount.yaw),
                    start_angle: sc.angle_min as f64,
                    end_angle: end,
                    ranges: sc.ranges.iter().map(|&r| r as f64).collect(),
                    intensities: Vec::new(),
                });
            }
            MsgRef::Path(p) if !p.points.is_empty() => {
                let ch = self
                    .paths
                    .entry(robot.to_string())
                    .or_insert_with(|| Channel::<PosesInFrame>::new(format!("/{robot}/path")));
                ch.log(&PosesInFrame {
                    timestamp: stamp(p.header.stamp_ns),
                    frame_id: "map".into(),
                    poses: p
                        .points
                        .iter()
                        .filter_map(|q| pose(q.x, q.y, 0.0))
                        .collect(),
                });
            }
            MsgRef::Mission(m) => {
                self.loaded.insert(robot.to_string(), m.loaded);
            }
            MsgRef::Grid(g) => {
                let (ch, last_ns) = self
                    .grids
                    .entry(robot.to_string())
                    .or_insert_with(|| (Channel::<Grid>::new(format!("/{robot}/costmap")), 0));
                let stamp_ns = g.header.stamp_ns;
                let due = *last_ns == 0 || stamp_ns >= *last_ns + (1e9 / GRID_HZ) as u64;
                if !due {
                    return;
                }
                *last_ns = stamp_ns.max(1);
                ch.log(&Grid {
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
                });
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
                let ch = self
                    .footprints
                    .entry(robot.to_string())
                    .or_insert_with(|| Channel::<SceneUpdate>::new(format!("/{robot}/footprint")));
                ch.log(&SceneUpdate {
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
                });
            }
            _ => {}
        }
    }
}
