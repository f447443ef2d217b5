//! `ros2_bridge`'s parameters as a dataflow file gives them, and their checks: every refusal
//! names the parameter and says why.

use serde::Deserialize;

use crate::convert::Frames;
use crate::names::{self, Name};

/// ROS 2 topic names of what the bridge publishes. A relative name is in the node's namespace, an
/// absolute one (`/tf`) is not.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Topics {
    /// `sensor_msgs/LaserScan` from the `scan` input. Default `scan`.
    pub scan: String,
    /// `nav_msgs/Odometry` from the `pose` input. Default `odom`.
    pub pose: String,
    /// `nav_msgs/Path` from the `path` input. Default `plan`.
    pub path: String,
    /// `geometry_msgs/Twist` from the `cmd` input. Default `cmd_vel`.
    pub cmd: String,
    /// `nav_msgs/OccupancyGrid` from the `grid` input. Default `costmap`.
    pub grid: String,
    /// `std_msgs/String` from the `state` input. Default `state`.
    pub state: String,
    /// `tf2_msgs/TFMessage`: map → base from each map-frame pose, base → laser from each scan.
    /// Default `/tf`.
    pub tf: String,
}

impl Default for Topics {
    fn default() -> Self {
        Self {
            scan: "scan".into(),
            pose: "odom".into(),
            path: "plan".into(),
            cmd: "cmd_vel".into(),
            grid: "costmap".into(),
            state: "state".into(),
            tf: "/tf".into(),
        }
    }
}

/// Parameters of `ros2_bridge`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ros2Params {
    /// The ROS 2 system's zenoh router (rmw_zenohd). Default `tcp/127.0.0.1:7447`, rmw_zenohd's
    /// own default; `tls/…` with `tls`.
    #[serde(default = "default_connect")]
    pub connect: String,
    /// Let `connect` be outside 127.0.0.0/8 (a ROS 2 router on another computer). Default false.
    #[serde(default)]
    pub allow_off_host: bool,
    /// Mutual TLS with the ROS 2 router, `{ ca, cert, key }` (PEM files: the ROS system's CA, not
    /// forkflow's). Default none (plain TCP, as rmw_zenohd's default).
    #[serde(default)]
    pub tls: Option<transport::tls::Tls>,
    /// `ROS_DOMAIN_ID`. Default 0.
    #[serde(default)]
    pub domain_id: u32,
    /// The node's namespace. Default: the robot's id as a ROS name (`forklift-1` → `/forklift_1`).
    #[serde(default)]
    pub namespace: Option<String>,
    /// The node's name. Default `forkflow`.
    #[serde(default = "default_node")]
    pub node_name: String,
    /// Topic names.
    #[serde(default)]
    pub topics: Topics,
    /// Frame ids.
    #[serde(default)]
    pub frames: Frames,
    /// Take a `sensor_msgs/LaserScan` from this ROS 2 topic as the stack's `scan` output (a ROS 2
    /// lidar driver). Default none.
    #[serde(default)]
    pub scan_in: Option<String>,
    /// Where that lidar sits on the truck.
    #[serde(default)]
    pub scan_in_mount: forklift::bridge::MountParams,
}

fn default_connect() -> String {
    DEFAULT_ROS2_ENDPOINT.into()
}

fn default_node() -> String {
    "forkflow".into()
}

/// rmw_zenohd's default endpoint.
pub const DEFAULT_ROS2_ENDPOINT: &str = "tcp/127.0.0.1:7447";

/// What the parameters resolve to: every name made and checked.
#[derive(Debug, Clone, PartialEq)]
pub struct Ros2Config {
    /// The session: where it connects, TLS.
    pub session: transport::remote::RemoteConfig,
    /// `ROS_DOMAIN_ID`.
    pub domain_id: u32,
    /// The namespace (`/` for none).
    pub namespace: Name,
    /// The node's name.
    pub node_name: String,
    /// Fully qualified topics, in the order of [`Topics`]'s fields.
    pub topics: ResolvedTopics,
    /// Frame ids.
    pub frames: Frames,
    /// The fully qualified topic scans are taken from, if any.
    pub scan_in: Option<Name>,
    /// That lidar's mount.
    pub scan_in_mount: msgs::Pose2,
}

/// Fully qualified topic names.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ResolvedTopics {
    /// Scan.
    pub scan: Name,
    /// Pose.
    pub pose: Name,
    /// Path.
    pub path: Name,
    /// Command.
    pub cmd: Name,
    /// Costmap.
    pub grid: Name,
    /// State.
    pub state: Name,
    /// Transforms.
    pub tf: Name,
}

impl Ros2Params {
    /// The configuration for `robot`'s bridge, or the first parameter that cannot be used.
    pub fn config(&self, robot: &str) -> Result<Ros2Config, String> {
        let namespace = match &self.namespace {
            Some(ns) => Name::namespace(ns).map_err(|e| format!("namespace `{ns}`: {e}"))?,
            None => Name::namespace(&names::from_robot_id(robot)).map_err(|e| {
                format!("robot `{robot}` makes no namespace ({e}); set `namespace`")
            })?,
        };
        names::check_node_name(&self.node_name)
            .map_err(|e| format!("node_name `{}`: {e}", self.node_name))?;
        let topic = |field: &str, t: &str| {
            Name::topic(t, &namespace).map_err(|e| format!("topics.{field} `{t}`: {e}"))
        };
        let t = &self.topics;
        let topics = ResolvedTopics {
            scan: topic("scan", &t.scan)?,
            pose: topic("pose", &t.pose)?,
            path: topic("path", &t.path)?,
            cmd: topic("cmd", &t.cmd)?,
            grid: topic("grid", &t.grid)?,
            state: topic("state", &t.state)?,
            tf: topic("tf", &t.tf)?,
        };
        let scan_in = match &self.scan_in {
            Some(s) => Some(Name::topic(s, &namespace).map_err(|e| format!("scan_in `{s}`: {e}"))?),
            None => None,
        };
        let f = &self.frames;
        for (field, id) in [
            ("map", &f.map),
            ("odom", &f.odom),
            ("base", &f.base),
            ("laser", &f.laser),
        ] {
            if id.is_empty() || id.contains(char::is_whitespace) {
                return Err(format!("frames.{field} `{id}`: a frame id is one word"));
            }
        }
        let session = transport::remote::RemoteConfig {
            connect: vec![self.connect.clone()],
            tls: self.tls.clone(),
            allow_off_host: self.allow_off_host,
            mode: transport::remote::Mode::Client,
            ..Default::default()
        };
        transport::remote::zenoh_config(&session).map_err(|e| format!("connect: {e}"))?;
        if let Some(t) = &self.tls {
            for (field, p) in [("ca", &t.ca), ("cert", &t.cert), ("key", &t.key)] {
                if !p.is_file() {
                    return Err(format!("tls.{field} {}: no such file", p.display()));
                }
            }
        }
        Ok(Ros2Config {
            session,
            domain_id: self.domain_id,
            namespace,
            node_name: self.node_name.clone(),
            topics,
            frames: f.clone(),
            scan_in,
            scan_in_mount: self.scan_in_mount.pose(),
        })
    }
}
