//! The simulated drive controller on its own, judged by the world's ground truth.

mod common;

use can_bridge::{
    BridgeConfig, CanBridge, CanBus, CanFrame, CanId, DriveCommand, Payload, VirtualBus,
};
use can_rehearsal::{DriveConfig, SimDrive};
use common::{can, cmd, outputs, scenario};
use flow::Operator;
use msgs::{MsgRef, Pose2};
use sim::World;

const MS: u64 = 1_000_000;

#[test]
fn the_drive_stops_the_wheels_by_itself_when_the_bridge_goes_silent() {
    let bus = VirtualBus::new();
    let world = World::new(&scenario("right_obstacle"));
    let cfg = DriveConfig::for_world(&world);
    let mut drive = SimDrive::new(world, Box::new(bus.endpoint()), can(), cfg);
    // A real bridge on the same bus (its own clock): 0.8 m/s straight, every 50 ms, for 4 s.
    let mut bridge = CanBridge::new(
        can(),
        Box::new(bus.endpoint()),
        BridgeConfig::default(),
        Pose2::default(),
    );
    let mut out = outputs();
    bridge.on_tick(&mut out).unwrap();
    for _ in 0..80 {
        let now = bridge.time_ns();
        bridge
            .on_input(
                forklift::bridge::CMD,
                MsgRef::DriveCmd(&cmd(now, 0.8, 0.0)),
                &mut out,
            )
            .unwrap();
        bridge.on_tick(&mut out).unwrap();
        let _ = out.drain().count();
        drive.step(50 * MS);
    }
    let v0 = drive.world().truth_twist().v;
    assert!((v0 - 0.8).abs() < 0.01, "cruising at {v0}");
    assert_eq!(drive.stats().heartbeat_trips, 0);
    assert!(drive.stats().commands_accepted >= 79);
    // The bridge's last command was read by the drive in the first substep of its last step,
    // i.e. 50 ms ago (the drive's commands come every 50 ms).
    let last_cmd_s = drive.world().time_s() - 0.05;

    // The bridge is gone: no more commands.
    drop(bridge);
    let mut stopped_at = None;
    let mut v_at_stop = 0.0;
    while drive.world().time_s() < last_cmd_s + 3.0 {
        drive.step(10 * MS);
        if stopped_at.is_none() && drive.heartbeat_lost() {
            stopped_at = Some(drive.world().time_s());
            v_at_stop = drive.world().truth_twist().v;
        }
    }
    let stopped_at = stopped_at.expect("the heartbeat never tripped");
    // Timeout 100 ms: the wheels are commanded to rest in the first substep past it (10 ms
    // substeps, +1 for the substep that applies it).
    let after = stopped_at - last_cmd_s;
    assert!(
        after > 0.1 && after <= 0.1 + 0.0201,
        "stopped {after:.3} s after the last command"
    );
    assert!(v_at_stop > 0.7, "it had not slowed before: {v_at_stop}");
    assert_eq!(drive.stats().heartbeat_trips, 1);
    // Ground truth: 0.8 m/s at 0.5 m/s² is 1.6 s of braking (plus the actuator lag).
    let v = drive.world().truth_twist();
    assert!(
        v.v.abs() < 0.01 && v.omega.abs() < 0.01,
        "still moving: {v:?}"
    );
}

#[test]
fn the_truck_is_at_rest_1_8_s_after_the_heartbeat_stops() {
    // The same, timed from ground truth: speed after the trip, sampled.
    let bus = VirtualBus::new();
    let world = World::new(&scenario("right_obstacle"));
    let cfg = DriveConfig::for_world(&world);
    let mut drive = SimDrive::new(world, Box::new(bus.endpoint()), can(), cfg);
    let mut cmd_ep = bus.endpoint();
    let c = can();
    let mut ctr = 0u8;
    let send = |ep: &mut dyn CanBus, ctr: &mut u8, radps: f64| {
        let f = c.encode(
            &Payload::DriveCommand(DriveCommand {
                left_radps: radps,
                right_radps: radps,
                enable: true,
            }),
            *ctr,
        );
        *ctr = (*ctr + 1) & 0x0F;
        ep.send(&f).unwrap();
    };
    for _ in 0..80 {
        send(&mut cmd_ep, &mut ctr, 8.0); // 8 rad/s × 0.1 m = 0.8 m/s
        drive.step(50 * MS);
    }
    drop(cmd_ep);
    let t0 = drive.world().time_s();
    let mut samples = Vec::new();
    while drive.world().time_s() < t0 + 2.5 {
        drive.step(10 * MS);
        samples.push((drive.world().time_s() - t0, drive.world().truth_twist().v));
    }
    let at = |t: f64| {
        samples
            .iter()
            .find(|(s, _)| *s >= t - 1e-9)
            .map(|s| s.1)
            .unwrap()
    };
    // Last command 50 ms before t0 was still in force until 100 ms after it: at t0 + 0.05 the
    // truck still cruises; 0.3 s later it has lost about 0.3 × 0.5 = 0.15 m/s.
    assert!(at(0.05) > 0.78, "{}", at(0.05));
    assert!(at(0.35) < 0.72 && at(0.35) > 0.6, "{}", at(0.35));
    assert!(at(1.8).abs() < 0.01, "not at rest 1.8 s on: {}", at(1.8));
}

#[test]
fn bad_checksum_wrong_length_and_stale_counter_frames_never_move_the_wheels() {
    let bus = VirtualBus::new();
    let world = World::new(&scenario("right_obstacle"));
    let cfg = DriveConfig::for_world(&world);
    let mut drive = SimDrive::new(world, Box::new(bus.endpoint()), can(), cfg);
    let c = can();
    let go = |ctr: u8, radps: f64| {
        c.encode(
            &Payload::DriveCommand(DriveCommand {
                left_radps: radps,
                right_radps: radps,
                enable: true,
            }),
            ctr,
        )
    };
    // Counter 0 with zero setpoints: a valid first frame, the counter's reference.
    bus.inject(&go(0, 0.0)).unwrap();
    drive.step(10 * MS);
    assert_eq!(drive.stats().commands_accepted, 1);

    // 1. 10 rad/s, counter 1, one bit of the checksum flipped.
    let mut f = go(1, 10.0);
    f.data_mut()[7] ^= 0x01;
    bus.inject(&f).unwrap();
    // 2. 10 rad/s, counter 1, a byte short (the checksum recomputed over what is left).
    let f = go(1, 10.0);
    let short = CanFrame::new(CanId::Standard(0x100), &f.data()[..7]).unwrap();
    bus.inject(&short).unwrap();
    // 3. 10 rad/s with a good checksum but counter 0 again (a repeat) and 8 (a jump of 8).
    bus.inject(&go(0, 10.0)).unwrap();
    bus.inject(&go(8, 10.0)).unwrap();
    // 4. A corruption on the wire the CAN CRC would have missed: counter 1, byte 0 flipped.
    bus.corrupt_next(1, 0, 0x40);
    bus.inject(&go(1, 10.0)).unwrap();
    // Keep the heartbeat alive with valid zero commands so that only the bad frames could move
    // the wheels.
    for k in 0..20u8 {
        bus.inject(&go(1 + k % 15, 0.0)).unwrap();
        drive.step(10 * MS);
    }
    let s = drive.stats();
    assert_eq!(s.dropped_checksum, 2, "{s:?}");
    assert_eq!(s.dropped_length, 1, "{s:?}");
    assert_eq!(s.dropped_counter, 2, "{s:?}");
    let t = drive.world().truth_twist();
    assert_eq!((t.v, t.omega), (0.0, 0.0), "the wheels moved");
    assert_eq!(drive.world().truth(), drive.world().scenario().start);

    // The same command, valid, does move them: the test could fail.
    let next = (1 + 19 % 15 + 1) & 0x0F;
    bus.inject(&go(next, 10.0)).unwrap();
    drive.step(50 * MS);
    assert!(drive.world().truth_twist().v > 0.01);
}

#[test]
fn the_emergency_stop_stops_the_wheels_and_a_deliberate_disable_re_arms_them() {
    let bus = VirtualBus::new();
    let world = World::new(&scenario("right_obstacle"));
    let cfg = DriveConfig::for_world(&world);
    let mut drive = SimDrive::new(world, Box::new(bus.endpoint()), can(), cfg);
    let button = drive.estop_button();
    let c = can();
    let mut ctr = 0u8;
    let mut send = |enable: bool, radps: f64| {
        let f = c.encode(
            &Payload::DriveCommand(DriveCommand {
                left_radps: radps,
                right_radps: radps,
                enable,
            }),
            ctr,
        );
        ctr = (ctr + 1) & 0x0F;
        bus.inject(&f).unwrap();
    };
    for _ in 0..60 {
        send(true, 5.0);
        drive.step(50 * MS);
    }
    assert!((drive.world().truth_twist().v - 0.5).abs() < 0.01);
    button.press();
    for _ in 0..30 {
        send(true, 5.0); // the commander insists
        drive.step(50 * MS);
    }
    // 0.5 m/s at 0.5 m/s²: at rest after 1 s (plus the lag), well within 1.5 s.
    assert!(drive.world().truth_twist().v.abs() < 0.01);
    button.release();
    for _ in 0..20 {
        send(true, 5.0);
        drive.step(50 * MS);
    }
    assert!(
        drive.world().truth_twist().v.abs() < 0.01,
        "restarted without a re-enable"
    );
    send(false, 0.0);
    drive.step(50 * MS);
    for _ in 0..40 {
        send(true, 5.0);
        drive.step(50 * MS);
    }
    assert!(drive.world().truth_twist().v > 0.45);
}
