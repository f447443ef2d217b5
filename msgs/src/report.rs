//! How a run went, judged from the simulator's ground truth: the report a bridge that owns a
//! simulated world ends a run with ([`crate`] holds it so that the executors, the process
//! supervisor and the fleet launcher carry it typed; the simulator fills it in).

use serde::{Deserialize, Serialize};

/// A state change in a [`Report`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReportState {
    /// When, s of sim time.
    pub t: f64,
    /// The state's name ([`crate::NavState::name`]).
    pub state: String,
    /// Why the FSM entered it ([`crate::FsmState::cause`]); empty where nothing said.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub cause: String,
}

/// A back-out in a [`Report`] (the FSM's Recover state), measured from ground truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReportRecovery {
    /// When it started, s of sim time.
    pub started_s: f64,
    /// Why (the FSM's cause for entering Recover).
    pub why: String,
    /// When it ended, s; `null` if it had not when the run ended.
    pub ended_s: Option<f64>,
    /// How far the control point came back, m (straight line, ground truth); `null` if it had
    /// not ended.
    pub backed_m: Option<f64>,
    /// How it ended (the FSM's cause for leaving Recover); empty if it had not.
    pub outcome: String,
}

/// How a run went, judged from ground truth. Serialized with exactly these keys.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// The scenario's name.
    pub scenario: String,
    /// Whether the run did what the scenario expects (see the simulator's `World::report`).
    pub success: bool,
    /// Why, in words.
    pub reason: String,
    /// Steps in collision.
    pub collisions: u64,
    /// Steps with a footprint corner outside the corridor.
    pub corridor_violations: u64,
    /// Distance driven, m.
    pub distance_m: f64,
    /// Distance driven in Avoid, m.
    pub avoid_distance_m: f64,
    /// Time in Avoid, s.
    pub avoid_time_s: f64,
    /// Energy (the paper's integral), J.
    pub energy_j: f64,
    /// Cumulative yaw, rad.
    pub cumulative_yaw_rad: f64,
    /// Smallest footprint clearance, m; `null` when there was nothing to measure against.
    pub min_clearance_m: Option<f64>,
    /// Largest lateral error, m.
    pub max_lateral_error_m: f64,
    /// Sim time at the report, s.
    pub sim_time_s: f64,
    /// Wall-clock time of the run, s, as the caller measured it.
    pub wall_time_s: f64,
    /// Every state change.
    pub states: Vec<ReportState>,
    /// Every back-out (the FSM's Recover): when, why, how far and how it ended.
    #[serde(default)]
    pub recoveries: Vec<ReportRecovery>,
    /// Every stretch in which the bridge's watchdog held the drive at zero because no fresh
    /// command came (a stage of the stack died or stalled), with the ground truth of the stop.
    #[serde(default)]
    pub watchdog_stops: Vec<WatchdogStop>,
    /// Bins the forks took at pick stations.
    #[serde(default)]
    pub pickups: u32,
    /// Bins set down at drop stations.
    #[serde(default)]
    pub deliveries: u32,
    /// Decisions of the safety layer that stopped the truck (its latest status's count; 0
    /// without a safety layer in the graph).
    #[serde(default)]
    pub safety_stops: u64,
    /// Decisions of the safety layer that slowed a command.
    #[serde(default)]
    pub safety_caps: u64,
    /// On a world shared with other forklifts (a fleet): the robot ids of the others it saw;
    /// absent otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub forklifts_seen: Option<Vec<String>>,
    /// On a shared world: the other forklifts' messages it refused (malformed, or not from a
    /// forklift of the fleet); absent otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub world_messages_refused: Option<u64>,
    /// Under a fleet manager: the closest another forklift's footprint came, m (ground truth on
    /// every tick); absent when it never saw one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub closest_forklift_m: Option<f64>,
    /// With a localization node in the graph: its poses against the ground truth at their
    /// stamps; absent otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub localization: Option<LocalizationError>,
}

/// How far a localization node's poses were from the ground truth, over a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LocalizationError {
    /// Poses judged.
    pub poses: u64,
    /// Position error, median, m.
    pub p50_m: f64,
    /// Position error, 99th percentile, m.
    pub p99_m: f64,
    /// Position error, largest, m.
    pub max_m: f64,
    /// Heading error, median, degrees.
    pub p50_deg: f64,
    /// Heading error, 99th percentile, degrees.
    pub p99_deg: f64,
    /// Heading error, largest, degrees.
    pub max_deg: f64,
}

impl LocalizationError {
    /// The figures of `errors` (position m, heading rad); `None` when empty.
    pub fn of(errors: &[(f64, f64)]) -> Option<Self> {
        if errors.is_empty() {
            return None;
        }
        let sorted = |f: &dyn Fn(&(f64, f64)) -> f64| {
            let mut v: Vec<f64> = errors.iter().map(f).collect();
            v.sort_by(f64::total_cmp);
            v
        };
        let q = |v: &[f64], p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
        let pos = sorted(&|e| e.0);
        let yaw = sorted(&|e| e.1.abs().to_degrees());
        Some(Self {
            poses: errors.len() as u64,
            p50_m: q(&pos, 0.5),
            p99_m: q(&pos, 0.99),
            max_m: q(&pos, 1.0),
            p50_deg: q(&yaw, 0.5),
            p99_deg: q(&yaw, 0.99),
            max_deg: q(&yaw, 1.0),
        })
    }
}

/// A stretch in which the bridge's watchdog held the drive at zero, judged from ground truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WatchdogStop {
    /// Stamp of the last fresh command, s of sim time.
    pub last_command_s: f64,
    /// When the watchdog zeroed the drive, s.
    pub tripped_s: f64,
    /// True speed then, m/s.
    pub speed_at_trip_mps: f64,
    /// When the forklift stood still (as the scenario's judgement means it), s; `null` if it
    /// never did before commands came back.
    pub standstill_s: Option<f64>,
    /// When fresh commands came back, s; `null` if they never did.
    pub resumed_s: Option<f64>,
    /// True speed then, m/s.
    pub speed_at_resume_mps: Option<f64>,
}
