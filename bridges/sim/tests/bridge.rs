//! The simulated forklift as a node: its clock, its watchdog, its mission source.

use flow::{Operator, Outputs};
use msgs::{DriveCmd, DriveStatus, Frame, Header, Msg, MsgRef};
use sim::Scenario;
use sim_bridge::{MissionSource, SimBridge};

fn scenario() -> Scenario {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../sim/scenarios/lateral_offset.yml");
    Scenario::load(path).unwrap_or_else(|e| panic!("{e}"))
}

fn outputs() -> Outputs {
    // Every bridge output declared (the forks' state too).
    sim_bridge::SIM_BRIDGE.outputs()
}

fn cmd(stamp_ns: u64, v: f64) -> DriveCmd {
    DriveCmd {
        header: Header::new(stamp_ns, 0, Frame::Base),
        v_mps: v,
        omega_rps: 0.0,
        status: DriveStatus::Tracking,
    }
}

#[test]
fn each_tick_advances_the_world_by_one_period_and_publishes_pose_odom_and_scans() {
    let mut b = SimBridge::new(&scenario(), 50, 200);
    let mut out = outputs();
    let mut stamps = Vec::new();
    let mut scans = 0;
    for _ in 0..5 {
        b.on_tick(&mut out).unwrap();
        for (name, m) in out.drain() {
            match (name, m.as_ref()) {
                ("pose", MsgRef::Odometry(o)) => {
                    assert_eq!(o.header.frame, Frame::Map);
                    stamps.push(o.header.stamp_ns);
                }
                ("scan", MsgRef::Scan(s)) => {
                    assert_eq!(s.ranges.len(), 1081);
                    scans += 1;
                }
                ("odom", MsgRef::Odometry(o)) => assert_eq!(o.header.frame, Frame::Odom),
                // Empty forks, down, every tick.
                ("forks", MsgRef::Forks(f)) => assert_eq!((f.lifted, f.loaded), (0, 0)),
                // No emergency stop in the scenario: the circuit closed, every tick, stamped by the
                // world's clock.
                ("estop", MsgRef::EmergencyStop(e)) => {
                    assert_eq!((e.engaged, e.reset), (0, 0));
                    assert_eq!(e.header.stamp_ns, b.world().time_ns());
                }
                (n, m) => panic!("unexpected {n}: {:?}", m.kind()),
            }
        }
    }
    // The first tick publishes the start (t = 0), then 50 ms per tick; the lidar runs at 20 Hz.
    assert_eq!(
        stamps,
        [0, 50_000_000, 100_000_000, 150_000_000, 200_000_000]
    );
    assert_eq!(scans, 5);
}

/// A command of 0.5 m/s stamped `stamp_ns`, on the bridge's `cmd`.
fn command(b: &mut SimBridge, out: &mut Outputs, stamp_ns: u64) {
    b.on_input(
        forklift::bridge::CMD,
        MsgRef::DriveCmd(&cmd(stamp_ns, 0.5)),
        out,
    )
    .unwrap();
}

/// A bridge (50 ms ticks, 200 ms watchdog) after its start and 2 s at 0.5 m/s, re-commanded
/// every tick.
fn driving_for_two_seconds() -> (SimBridge, Outputs) {
    let mut b = SimBridge::new(&scenario(), 50, 200);
    let mut out = outputs();
    b.on_tick(&mut out).unwrap();
    for _ in 0..40 {
        let now = b.world().time_ns();
        command(&mut b, &mut out, now);
        b.on_tick(&mut out).unwrap();
    }
    (b, out)
}

#[test]
fn a_command_stamped_in_the_future_is_refused_and_the_last_one_goes_stale() {
    let (mut b, mut out) = driving_for_two_seconds();
    // One command stamped u64::MAX, one a second ahead, then nothing: both refused.
    for stamp in [u64::MAX, b.world().time_ns() + 1_000_000_000] {
        command(&mut b, &mut out, stamp);
    }
    for _ in 0..40 {
        b.on_tick(&mut out).unwrap();
    }
    assert_eq!(b.counters().rejected, 2);
    assert_eq!(b.watchdog_trips, 40 - 4);
    assert!(b.world().truth_twist().v.abs() < 0.01);
}

#[test]
fn without_a_fresh_command_the_watchdog_stops_the_forklift() {
    let (mut b, mut out) = driving_for_two_seconds();
    assert!(
        b.world().truth_twist().v > 0.45,
        "{:?}",
        b.world().truth_twist()
    );
    assert_eq!(b.watchdog_trips, 0);
    // The commander goes silent: its last command ages past 200 ms.
    for _ in 0..40 {
        b.on_tick(&mut out).unwrap();
    }
    assert!(
        b.world().truth_twist().v.abs() < 0.01,
        "still moving: {:?}",
        b.world().truth_twist()
    );
    // 200 ms of grace (4 ticks at 50 ms) and then every tick trips it.
    assert_eq!(b.watchdog_trips, 40 - 4);
    // The world keeps the stop for the report: the last command was stamped 1.95 s (the 40th
    // tick's time), and the first tick more than 200 ms later is at 2.2 s.
    let report = b.world().report(0.0);
    assert_eq!(
        report.watchdog_stops.len(),
        1,
        "{:?}",
        report.watchdog_stops
    );
    let w = &report.watchdog_stops[0];
    assert!((w.last_command_s - 1.95).abs() < 1e-9, "{w:?}");
    assert!((w.tripped_s - 2.2).abs() < 1e-9, "{w:?}");
    assert!(w.speed_at_trip_mps > 0.45, "{w:?}");
    // From 0.5 m/s at the 0.5 m/s² limit: about 1 s to stand still.
    let still = w.standstill_s.expect("never stood still");
    assert!(
        still > w.tripped_s + 0.9 && still < w.tripped_s + 1.5,
        "{w:?}"
    );
    assert_eq!(w.resumed_s, None);
    // A fresh command closes it.
    let now = b.world().time_ns();
    command(&mut b, &mut out, now);
    b.on_tick(&mut out).unwrap();
    let w = b.world().report(0.0).watchdog_stops[0].clone();
    // The tick that applies it, at the command's own time.
    assert_eq!(w.resumed_s, Some(now as f64 * 1e-9), "{w:?}");
    assert!(
        w.speed_at_resume_mps.is_some_and(|v| v.abs() < 0.01),
        "{w:?}"
    );
    let _ = out.drain().count();
}

#[test]
fn the_mission_source_sends_the_scenarios_corridor_once_a_second() {
    let s = scenario();
    let mut m = MissionSource::new(&s, 1.0);
    let mut out = sim_bridge::MISSION_SOURCE.outputs();
    let mut sent = Vec::new();
    for k in 0..41u64 {
        let pose = msgs::Odometry {
            header: Header::new(k * 50_000_000, k, Frame::Map),
            ..Default::default()
        };
        m.on_input(
            sim_bridge::MISSION_SOURCE.input_id("pose"),
            MsgRef::Odometry(&pose),
            &mut out,
        )
        .unwrap();
        for (_, msg) in out.drain() {
            let Msg::Mission(mission) = msg else { panic!() };
            sent.push((
                mission.header.stamp_ns,
                mission.goal,
                mission.corridor.width_m,
                mission.id,
            ));
        }
    }
    let stamps: Vec<u64> = sent.iter().map(|s| s.0).collect();
    assert_eq!(stamps, [0, 1_000_000_000, 2_000_000_000]);
    assert!(
        sent.iter()
            .all(|&(_, goal, width, id)| goal == s.goal && width == s.corridor.width_m && id == 0)
    );
}
