//! The message types of the forkflow stack.
//!
//! Every message starts with a [`Header`]: the stamp (nanoseconds of the source's clock — the
//! simulator in simulation, the bridge on hardware), a sequence number and a frame. Operators read
//! time from these stamps, never from a wall clock.
//!
//! Large messages ([`LaserScan`], [`ObstaclePoints`], [`CostGrid`], [`Path`]) are flat
//! `#[repr(C)]` blocks of plain data with inline, fixed-capacity payloads ([`FixedVec`]), so a
//! local reader can use them in place from shared memory; on the wire only the used part is
//! encoded ([`codec`]).
//!
//! [`Msg`] owns any one message, [`MsgRef`] borrows one (this is what operators receive, so that a
//! message read in place from shared memory needs no copy), and [`MsgKind`] names the type of a
//! link in a dataflow file.
#![warn(missing_docs)]

pub mod alloc_watch;
pub mod codec;
pub mod cost;
mod fixed;
mod geometry;
pub mod polyline;
mod port;
pub mod report;
mod wire;

pub use fixed::{CapacityError, FixedVec, Text};
pub use geometry::{Point2, Pose2, Twist2, hypot_at_least, wrap_angle};
pub use port::{In, Out, Port};

use serde::{Deserialize, Serialize};

/// Beams a [`LaserScan`] can hold (the default lidar has 1081).
pub const MAX_BEAMS: usize = 2048;
/// Points an [`ObstaclePoints`] message can hold, per list.
pub const MAX_POINTS: usize = MAX_BEAMS;
/// Cells a [`CostGrid`] can hold: 400 × 400, i.e. 20 m × 20 m at 0.05 m.
pub const MAX_GRID_CELLS: usize = 400 * 400;
/// Points a [`Path`] can hold.
pub const MAX_PATH_POINTS: usize = 2048;
/// Vertices of a corridor's centre line.
pub const MAX_CORRIDOR_POINTS: usize = 64;

/// The coordinate frame a message is expressed in.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Frame {
    /// The fixed map frame (the corridors are drawn in it; localization gives poses in it).
    #[default]
    Map = 0,
    /// The odometry frame: continuous, drifting.
    Odom = 1,
    /// The robot body, origin at the control point (the wheelbase centre).
    Base = 2,
    /// The lidar.
    Laser = 3,
}

// SAFETY: discriminant 0 (`Map`) is a valid value.
unsafe impl bytemuck::Zeroable for Frame {}

/// Stamp, sequence number and frame: the first field of every message.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Header {
    /// Time of the data, in nanoseconds of the source's clock.
    pub stamp_ns: u64,
    /// Sequence number of this message on its output, from 0.
    pub seq: u64,
    /// Frame the contents are expressed in.
    pub frame: Frame,
}

// SAFETY: all fields are zeroable (Frame: see above).
unsafe impl bytemuck::Zeroable for Header {}

impl Header {
    /// A header at `stamp_ns` with sequence `seq` in `frame`.
    pub fn new(stamp_ns: u64, seq: u64, frame: Frame) -> Self {
        Self {
            stamp_ns,
            seq,
            frame,
        }
    }

    /// The stamp in seconds.
    pub fn stamp_s(&self) -> f64 {
        self.stamp_ns as f64 * 1e-9
    }
}

/// Pose and velocity of the robot's control point.
///
/// Published twice by a bridge: in [`Frame::Odom`] (integrated wheel odometry, drifts) and in
/// [`Frame::Map`] (localization, as a SLAM system gives it). The stack tracks corridors in the map
/// frame.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, bytemuck::Zeroable)]
pub struct Odometry {
    /// Stamp and frame.
    pub header: Header,
    /// Pose of the control point.
    pub pose: Pose2,
    /// Velocity in the body frame (v forward, ω counter-clockwise).
    pub twist: Twist2,
}

/// One revolution of a 2D lidar.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LaserScan {
    /// Stamp; the frame is [`Frame::Laser`].
    pub header: Header,
    /// Pose of the sensor in the body frame (relative to the control point).
    pub mount: Pose2,
    /// Angle of the first beam, rad, counter-clockwise from the sensor's x axis.
    pub angle_min: f32,
    /// Angle between consecutive beams, rad.
    pub angle_increment: f32,
    /// Shortest valid range, m.
    pub range_min: f32,
    /// Longest valid range, m; a beam with no return reads `f32::INFINITY` or more than this.
    pub range_max: f32,
    /// Measured ranges, m, one per beam.
    pub ranges: FixedVec<f32, MAX_BEAMS>,
}

// SAFETY: all fields are zeroable.
unsafe impl bytemuck::Zeroable for LaserScan {}

/// The beams' directions of a scan in its sensor's frame, `(sin, cos)` of
/// `angle_min + i · angle_increment` (in `f64`) for beam `i`: computed once and kept while the
/// scan's angles and beam count stay the same, as they do from one revolution of a scanner to the
/// next (a thousand `sin_cos` a scan cost more than the rest of reading it). The one definition of
/// a beam's angle for every reader of scans.
#[derive(Debug, Clone, Default)]
pub struct BeamDirections {
    /// `angle_min` and `angle_increment` (their bits) and the beam count the table is for.
    key: (u32, u32, usize),
    dirs: Vec<(f64, f64)>,
}

impl BeamDirections {
    /// The directions of `scan`'s beams, one per range.
    pub fn of(&mut self, scan: &LaserScan) -> &[(f64, f64)] {
        let key = (
            scan.angle_min.to_bits(),
            scan.angle_increment.to_bits(),
            scan.ranges.len(),
        );
        if key != self.key || self.dirs.len() != key.2 {
            let (a0, inc) = (f64::from(scan.angle_min), f64::from(scan.angle_increment));
            self.dirs.clear();
            self.dirs
                .extend((0..key.2).map(|i| (a0 + i as f64 * inc).sin_cos()));
            self.key = key;
        }
        &self.dirs
    }
}

/// Obstacle points from one scan, in the frame of the header.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ObstaclePoints {
    /// Stamp of the scan and the frame of the points.
    pub header: Header,
    /// Position of the sensor when the scan was taken (rays are cleared from here).
    pub sensor: Point2,
    /// Beam endpoints that hit something.
    pub hits: FixedVec<Point2, MAX_POINTS>,
    /// Endpoints, at the clearing range, of beams that saw nothing: free space up to there.
    pub free: FixedVec<Point2, MAX_POINTS>,
}

// SAFETY: all fields are zeroable.
unsafe impl bytemuck::Zeroable for ObstaclePoints {}

/// A 2D grid of costs (row-major, row 0 at the lowest y).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CostGrid {
    /// Stamp and frame of the grid.
    pub header: Header,
    /// World position of the outer corner of cell (0, 0) (its lowest x and y).
    pub origin: Point2,
    /// Side of a cell, m.
    pub resolution_m: f64,
    /// Cells along x.
    pub width: u32,
    /// Cells along y.
    pub height: u32,
    /// The parameters of eq. (1) the costs were inflated with (the radius of the load state the
    /// grid was made for); readers take them from here, never from a setting of their own.
    pub inflation: cost::Inflation,
    /// `width × height` costs, row-major; see [`cost`].
    pub cells: FixedVec<u8, MAX_GRID_CELLS>,
}

// SAFETY: all fields are zeroable.
unsafe impl bytemuck::Zeroable for CostGrid {}

impl CostGrid {
    /// The cell holding world point `p`, if it is inside the grid.
    pub fn cell_of(&self, p: Point2) -> Option<(u32, u32)> {
        self.cell_at((
            (p.x - self.origin.x) / self.resolution_m,
            (p.y - self.origin.y) / self.resolution_m,
        ))
    }

    /// The cell holding the point `(fx, fy)` in cell units (`(p − origin) / resolution`, as
    /// [`CostGrid::cell_of`] computes it), if inside.
    pub fn cell_at(&self, (fx, fy): (f64, f64)) -> Option<(u32, u32)> {
        if fx < 0.0 || fy < 0.0 || !fx.is_finite() || !fy.is_finite() {
            return None;
        }
        let (ix, iy) = (fx as u64, fy as u64);
        (ix < self.width as u64 && iy < self.height as u64).then_some((ix as u32, iy as u32))
    }

    /// The world position of the centre of cell `(ix, iy)`.
    pub fn cell_centre(&self, ix: u32, iy: u32) -> Point2 {
        Point2::new(
            self.origin.x + (ix as f64 + 0.5) * self.resolution_m,
            self.origin.y + (iy as f64 + 0.5) * self.resolution_m,
        )
    }

    /// The cost of cell `(ix, iy)`, or `None` outside the grid.
    pub fn cost(&self, ix: u32, iy: u32) -> Option<u8> {
        if ix >= self.width || iy >= self.height {
            return None;
        }
        self.cells
            .get(iy as usize * self.width as usize + ix as usize)
            .copied()
    }

    /// The cost at world point `p`, or `None` outside the grid.
    pub fn cost_at(&self, p: Point2) -> Option<u8> {
        self.cell_of(p).and_then(|(ix, iy)| self.cost(ix, iy))
    }
}

/// How a planner request ended.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanStatus {
    /// No plan was asked for (the FSM is not in Avoid).
    #[default]
    Idle = 0,
    /// A path to the waypoint.
    Found = 1,
    /// The waypoint is not reachable: a path to a reachable low-cost sub-target instead.
    SubTarget = 2,
    /// No path at all: the start cell is free but nothing ahead is reachable.
    NoPath = 3,
    /// The start cell is above the cost threshold.
    StartBlocked = 4,
}

// SAFETY: discriminant 0 is valid.
unsafe impl bytemuck::Zeroable for PlanStatus {}

/// A path for the tracker: the corridor centre line, or the smoothed A* path.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Path {
    /// Stamp (of the grid it was planned on) and frame.
    pub header: Header,
    /// How the search ended.
    pub status: PlanStatus,
    /// Nodes the search expanded.
    pub expansions: u32,
    /// Where the path ends (the waypoint, or the sub-target).
    pub target: Point2,
    /// The path starts with a turn in place: the planner found the way only from another
    /// heading than the robot's. Turn to [`Path::turn_yaw_rad`] first, then follow `points`.
    pub turn_first: bool,
    /// The heading to turn to before following the path, rad (map frame); 0 without
    /// `turn_first`.
    pub turn_yaw_rad: f64,
    /// The path, from the robot towards the target.
    pub points: FixedVec<Point2, MAX_PATH_POINTS>,
}

// SAFETY: all fields are zeroable.
unsafe impl bytemuck::Zeroable for Path {}

/// Direction of travel along a corridor.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    /// Forks behind: the usual way.
    #[default]
    Forward = 0,
    /// Forks first: picking up and setting down loads.
    Reverse = 1,
}

// SAFETY: discriminant 0 is a valid value.
unsafe impl bytemuck::Zeroable for Direction {}

/// A corridor: a centre line with a width, bounded by real or virtual walls.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, bytemuck::Zeroable)]
pub struct Corridor {
    /// Centre line, in the map frame, in the direction of travel.
    pub centre: FixedVec<Point2, MAX_CORRIDOR_POINTS>,
    /// Full width between the walls, m.
    pub width_m: f64,
}

/// What to do next: drive along a corridor to a goal. Sent by the mission source (a scenario
/// file today, the road-network planner later) to the FSM and the costmap.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, bytemuck::Zeroable)]
pub struct Mission {
    /// Stamp; the frame is [`Frame::Map`].
    pub header: Header,
    /// The mission's id, counted by the source.
    pub id: u32,
    /// The corridor to stay in.
    pub corridor: Corridor,
    /// Where the control point must stop.
    pub goal: Point2,
    /// Cruise speed, m/s.
    pub cruise_mps: f64,
    /// Forward or reverse.
    pub direction: Direction,
    /// Whether the forks carry a load (bigger footprint).
    pub loaded: bool,
    /// How close the control point must come to the goal to have arrived, m; 0 for the FSM's
    /// own tolerance. Docking at a station asks for a tight one.
    pub goal_tolerance_m: f64,
}

/// What the tracker is doing, sent with each velocity command.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DriveStatus {
    /// Not driving: no mission, or arrived.
    #[default]
    Idle = 0,
    /// Following the reference path.
    Tracking = 1,
    /// Turning in place (Rotate).
    Rotating = 2,
    /// Predictive safety stop: no command keeps the footprint in the corridor over the horizon.
    SafetyStop = 3,
    /// Stopped on request (Stop state, watchdog, emergency stop).
    Stopped = 4,
}

// SAFETY: discriminant 0 is a valid value.
unsafe impl bytemuck::Zeroable for DriveStatus {}

/// A velocity command for the drive.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, bytemuck::Zeroable)]
pub struct DriveCmd {
    /// Stamp of the input that produced it.
    pub header: Header,
    /// Forward speed, m/s (negative: reverse).
    pub v_mps: f64,
    /// Yaw rate, rad/s, counter-clockwise.
    pub omega_rps: f64,
    /// What the tracker is doing.
    pub status: DriveStatus,
}

/// The states of the navigation finite-state machine (section 4.2.3 of the paper).
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NavState {
    /// No mission.
    #[default]
    Idle = 0,
    /// Turning in place to the corridor's heading.
    Rotate = 1,
    /// Following the corridor centre with the tracker alone.
    Move = 2,
    /// Following the local planner's path inside a dynamic corridor.
    Avoid = 3,
    /// Stopped, waiting for the way to clear.
    Stop = 4,
    /// At the goal.
    Arrived = 5,
    /// Standing still while the forks lift or lower (a mission step at a station): nothing
    /// drives until the fork work is done.
    Forks = 6,
    /// Backing out along the driven path, forks first, to try again from there (stuck in front
    /// of a gap, or too close to something to plan).
    Recover = 7,
}

// SAFETY: discriminant 0 is a valid value.
unsafe impl bytemuck::Zeroable for NavState {}

impl NavState {
    /// The state's name, as in logs and JSON.
    pub fn name(self) -> &'static str {
        match self {
            NavState::Idle => "idle",
            NavState::Rotate => "rotate",
            NavState::Move => "move",
            NavState::Avoid => "avoid",
            NavState::Stop => "stop",
            NavState::Arrived => "arrived",
            NavState::Forks => "forks",
            NavState::Recover => "recover",
        }
    }
}

/// The FSM's state, and why it last changed.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, bytemuck::Zeroable)]
pub struct FsmState {
    /// Stamp of the input that caused the current state.
    pub header: Header,
    /// The current state.
    pub state: NavState,
    /// The state before the last transition.
    pub previous: NavState,
    /// Why the last transition happened.
    pub cause: Text<96>,
    /// The mission being carried out.
    pub mission_id: u32,
    /// In [`NavState::Rotate`]: the yaw rate to turn in place with, rad/s (0 otherwise).
    pub rotate_rps: f64,
}

/// The forks: a command to lift or lower them (to the bridge), or their state (from the
/// bridge): where they are and whether a bin is on them.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, bytemuck::Zeroable)]
pub struct Forks {
    /// Stamp.
    pub header: Header,
    /// Lifted (1) or lowered (0): the position asked for (command) or reached (state).
    pub lifted: u32,
    /// A bin is on the forks (state; 0 in a command).
    pub loaded: u32,
}

/// Most nodes in a fleet manager's path for one forklift.
pub const MAX_FLEET_PATH: usize = 96;
/// No task in [`FleetOrders`].
pub const NO_TASK: u32 = u32::MAX;

/// A fleet manager's orders to one forklift: the granted path and how far along it the
/// forklift may drive now (see `roadmap::orders`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, bytemuck::Zeroable)]
pub struct FleetOrders {
    /// Stamp.
    pub header: Header,
    /// Counts the grants: a new value is a new path (0: none yet).
    pub grant: u64,
    /// How far along the path the forklift may drive now, m.
    pub limit_m: f64,
    /// Path index (into `nodes`) of the pick station to take a bin at, or [`NO_TASK`].
    pub pick_at: u32,
    /// Path index of the drop station to set it down at, or [`NO_TASK`].
    pub drop_at: u32,
    /// The path's nodes (indices into the road map), from the one the forklift stands on.
    pub nodes: FixedVec<u32, MAX_FLEET_PATH>,
    /// `edges[i]` (indices into the road map) goes from `nodes[i]` to `nodes[i + 1]`.
    pub edges: FixedVec<u32, MAX_FLEET_PATH>,
}

/// A forklift's progress along its fleet grant.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, bytemuck::Zeroable)]
pub struct FleetProgress {
    /// Stamp.
    pub header: Header,
    /// The grant being driven (0: none).
    pub grant: u64,
    /// How far along its path, m.
    pub along_m: f64,
    /// The path driven to its end and its tasks done (1) or not (0).
    pub done: u32,
    /// Tasks done since the start.
    pub tasks_done: u32,
}

/// What the safety layer did with a drive command.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SafetyAction {
    /// Passed on unchanged.
    #[default]
    Pass = 0,
    /// Passed on slower (or turning slower).
    Capped = 1,
    /// Replaced by zero.
    Stopped = 2,
}

// SAFETY: discriminant 0 is a valid value.
unsafe impl bytemuck::Zeroable for SafetyAction {}

/// Why the safety layer changed a drive command.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SafetyReason {
    /// Nothing: the command was within every limit and every field clear.
    #[default]
    None = 0,
    /// A scan return inside the protective field: the truck could not stop before it.
    ProtectiveField = 1,
    /// A scan return inside the warning field: the speed is capped.
    WarningField = 2,
    /// A limit of the truck (speed, yaw rate, or how fast either may grow).
    Limit = 3,
    /// The command, or the latest scan or odometry, is too old.
    Stale = 4,
    /// A protective stop holds until the field has been clear for the hold time.
    Latched = 5,
    /// Driving where the scanner does not see (reversing behind a front scanner): slow.
    Blind = 6,
    /// An emergency stop was engaged: zero until it is released and explicitly reset.
    EmergencyStop = 7,
}

// SAFETY: discriminant 0 is a valid value.
unsafe impl bytemuck::Zeroable for SafetyReason {}

/// The safety layer's word on the last drive command: what it did and why, and its counts.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, bytemuck::Zeroable)]
pub struct SafetyStatus {
    /// Stamp of the command (or scan) decided on.
    pub header: Header,
    /// What was done.
    pub action: SafetyAction,
    /// Why.
    pub reason: SafetyReason,
    /// The command as asked, m/s and rad/s.
    pub v_in_mps: f64,
    /// The command as asked, rad/s.
    pub omega_in_rps: f64,
    /// The command as passed on, m/s.
    pub v_out_mps: f64,
    /// The command as passed on, rad/s.
    pub omega_out_rps: f64,
    /// How far the protective field reaches beyond the footprint in the direction of travel, m.
    pub field_m: f64,
    /// Decisions that stopped the truck, since the start.
    pub stops: u64,
    /// Decisions that capped a command, since the start.
    pub caps: u64,
}

/// The truck's emergency-stop circuit as its drive reports it (from the bridge, every tick): whether
/// a stop is engaged and whether the reset button is pressed. Sent as a state, not as an event, so
/// a lost message loses nothing; a safety layer that stops hearing it stops the truck.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, bytemuck::Zeroable)]
pub struct EmergencyStop {
    /// Stamp.
    pub header: Header,
    /// An emergency stop is engaged (the circuit is open) (1) or not (0).
    pub engaged: u32,
    /// The reset button is pressed (1) or not (0): the deliberate act that lets the truck drive
    /// again once the stop is released.
    pub reset: u32,
}

/// Where localization stands: tracking (its pose is published) or lost (it is not).
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LocalizationState {
    /// No estimate yet (no initial pose, or no scan matched yet).
    #[default]
    Initializing = 0,
    /// The scans match the map: the pose is valid and published.
    Tracking = 1,
    /// The scans have not matched the map for the hold time: no pose is published until they
    /// match again.
    Lost = 2,
}

// SAFETY: discriminant 0 is a valid value.
unsafe impl bytemuck::Zeroable for LocalizationState {}

/// The localization node's word on its estimate, once per scan: its state, how well the scan
/// matched the map, and the estimate's covariance. The FSM stops on `Lost` and says so.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, bytemuck::Zeroable)]
pub struct LocalizationStatus {
    /// Stamp of the scan decided on; the frame is [`Frame::Map`].
    pub header: Header,
    /// Tracking, lost or initializing.
    pub state: LocalizationState,
    /// Beams of the scan used in the match.
    pub beams: u32,
    /// Match quality in [0, 1]: the share of the used beams that fall on the map's obstacles.
    pub quality: f64,
    /// For how long the quality has been under the node's threshold, s (0 while it matches).
    pub poor_for_s: f64,
    /// Variance of x, m².
    pub var_x: f64,
    /// Variance of y, m².
    pub var_y: f64,
    /// Covariance of x and y, m².
    pub cov_xy: f64,
    /// Variance of the heading, rad².
    pub var_yaw: f64,
}

/// How a node is doing, published by every node once a second.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, bytemuck::Zeroable)]
pub struct Health {
    /// Stamp.
    pub header: Header,
    /// The node's id.
    pub node: Text<32>,
    /// Messages received since start.
    pub msgs_in: u64,
    /// Messages sent since start.
    pub msgs_out: u64,
    /// Times the node was restarted.
    pub restarts: u32,
    /// The last error, empty if none.
    pub last_error: Text<128>,
    /// The node's process id (0 in process).
    pub pid: u32,
    /// Control-loop latency seen by this node (from one of its outputs to an input carrying the
    /// same stamp back, e.g. the bridge's scan → command), median over the run, µs; 0 if none.
    pub loop_p50_us: u32,
    /// The same, 99th percentile, µs.
    pub loop_p99_us: u32,
    /// How many loops those figures are over.
    pub loop_samples: u64,
    /// Inputs its operator refused since start (`flow::Counters::rejected`).
    pub rejected: u64,
    /// Messages or frames its operator dropped on arrival since start.
    pub dropped: u64,
    /// Cycles its operator stopped the forklift for safety since start.
    pub stops: u64,
    /// Cycles its operator slowed the forklift (a limit, a warning field) since start.
    pub caps: u64,
    /// Payloads its inputs dropped as malformed (not decodable, of another kind, bad fields)
    /// since start.
    pub malformed: u64,
    /// Messages its inputs lost since start: the oldest dropped from a full queue, or never
    /// seen (a local link's newest-wins buffer overflowed).
    pub overflowed: u64,
}

macro_rules! messages {
    ($( $(#[$doc:meta])* $variant:ident($ty:ty) = $name:literal ),* $(,)?) => {
        /// Any one message, owned.
        #[derive(Debug, Clone, PartialEq, Serialize)]
        pub enum Msg {
            $( $(#[$doc])* $variant(Box<$ty>), )*
        }

        /// What is decoded before a [`Msg`] is built: large messages arrive as vectors on the heap
        /// and are copied into their flat block on the heap, never through the stack.
        #[derive(Deserialize)]
        #[allow(clippy::large_enum_variant)] // transient, decoded once then boxed
        enum MsgRepr {
            $( $variant(<$ty as wire::Wire>::Repr), )*
        }

        impl<'de> Deserialize<'de> for Msg {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Msg, D::Error> {
                Ok(match MsgRepr::deserialize(d)? {
                    $( MsgRepr::$variant(r) => Msg::$variant(wire::Wire::from_repr(r).map_err(serde::de::Error::custom)?), )*
                })
            }
        }

        /// Any one message, borrowed: what an operator receives.
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub enum MsgRef<'a> {
            $( $(#[$doc])* $variant(&'a $ty), )*
        }

        /// The type of a message, as named in a dataflow file.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum MsgKind {
            $( $(#[$doc])* $variant, )*
        }

        impl MsgKind {
            /// Every kind.
            pub const ALL: &'static [MsgKind] = &[$(MsgKind::$variant),*];

            /// The name used in dataflow files.
            pub fn name(self) -> &'static str {
                match self { $(MsgKind::$variant => $name,)* }
            }

            /// The kind called `name` in dataflow files.
            pub fn from_name(name: &str) -> Option<MsgKind> {
                match name { $($name => Some(MsgKind::$variant),)* _ => None }
            }

            /// The size in bytes of the message's flat in-memory layout.
            pub fn size_of(self) -> usize {
                match self { $(MsgKind::$variant => std::mem::size_of::<$ty>(),)* }
            }
        }

        impl Msg {
            /// Borrows the message.
            pub fn as_ref(&self) -> MsgRef<'_> {
                match self { $(Msg::$variant(m) => MsgRef::$variant(m),)* }
            }

            /// The message's kind.
            pub fn kind(&self) -> MsgKind {
                self.as_ref().kind()
            }

            /// The message's header.
            pub fn header(&self) -> &Header {
                self.as_ref().header()
            }
        }

        impl<'a> MsgRef<'a> {
            /// The message's kind.
            pub fn kind(self) -> MsgKind {
                match self { $(MsgRef::$variant(_) => MsgKind::$variant,)* }
            }

            /// The message's header.
            pub fn header(self) -> &'a Header {
                match self { $(MsgRef::$variant(m) => &m.header,)* }
            }

            /// Copies the message into an owned [`Msg`] (on the heap, without a stack copy).
            pub fn to_owned(self) -> Msg {
                match self { $(MsgRef::$variant(m) => Msg::$variant(boxed_copy(m)),)* }
            }
        }

        $(
            impl From<$ty> for Msg {
                fn from(m: $ty) -> Msg { Msg::$variant(Box::new(m)) }
            }
            impl From<Box<$ty>> for Msg {
                fn from(m: Box<$ty>) -> Msg { Msg::$variant(m) }
            }
            impl<'a> From<&'a $ty> for MsgRef<'a> {
                fn from(m: &'a $ty) -> MsgRef<'a> { MsgRef::$variant(m) }
            }
        )*
    };
}

messages! {
    /// [`Odometry`]: odometry or a localized pose.
    Odometry(Odometry) = "odometry",
    /// [`LaserScan`].
    Scan(LaserScan) = "scan",
    /// [`ObstaclePoints`].
    Points(ObstaclePoints) = "points",
    /// [`CostGrid`].
    Grid(CostGrid) = "grid",
    /// [`Path`].
    Path(Path) = "path",
    /// [`Mission`].
    Mission(Mission) = "mission",
    /// [`DriveCmd`].
    DriveCmd(DriveCmd) = "drive_cmd",
    /// [`FsmState`].
    FsmState(FsmState) = "fsm_state",
    /// [`Health`].
    Health(Health) = "health",
    /// [`Forks`].
    Forks(Forks) = "forks",
    /// [`FleetOrders`].
    FleetOrders(FleetOrders) = "fleet_orders",
    /// [`FleetProgress`].
    FleetProgress(FleetProgress) = "fleet_progress",
    /// [`SafetyStatus`].
    Safety(SafetyStatus) = "safety_status",
    /// [`EmergencyStop`].
    EmergencyStop(EmergencyStop) = "emergency_stop",
    /// [`LocalizationStatus`].
    Localization(LocalizationStatus) = "localization_status",
}

impl std::fmt::Display for MsgKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A boxed, zeroed message: large messages are built in place on the heap, never on the stack.
pub fn zeroed_box<T: bytemuck::Zeroable>() -> Box<T> {
    bytemuck::zeroed_box()
}

/// A heap copy of `value`, written straight into the allocation (no temporary on the stack, which
/// matters for the 160 KB grid in debug builds and on small thread stacks).
pub fn boxed_copy<T: Copy + bytemuck::Zeroable>(value: &T) -> Box<T> {
    let mut b = zeroed_box::<T>();
    // SAFETY: `b` is a valid, distinct allocation of one `T`; `T: Copy`, so a bitwise copy is a
    // valid value and nothing needs dropping.
    unsafe { std::ptr::copy_nonoverlapping(value as *const T, &mut *b as *mut T, 1) };
    b
}

/// Copies `src` over `dst` in place (no temporary on the stack; see [`boxed_copy`]).
pub fn copy_into<T: Copy>(dst: &mut T, src: &T) {
    // SAFETY: `dst` and `src` are valid for one `T` and cannot overlap (`&mut` is exclusive);
    // `T: Copy`, so a bitwise copy is a valid value and the overwritten one needs no drop.
    unsafe { std::ptr::copy_nonoverlapping(src as *const T, dst as *mut T, 1) };
}

/// Keeps a copy of `value` in `slot`, reusing the allocation already there (operators keep the
/// latest grid this way without allocating 160 KB every cycle).
pub fn keep_latest<T: Copy + bytemuck::Zeroable>(slot: &mut Option<Box<T>>, value: &T) {
    match slot {
        Some(b) => copy_into(&mut **b, value),
        None => *slot = Some(boxed_copy(value)),
    }
}
