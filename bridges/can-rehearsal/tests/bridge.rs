//! The `can_bridge` operator on the virtual bus: its clock, its odometry, its safety.

mod common;

use can_bridge::{
    BridgeConfig, CanFrame, CanId, MessageKind, Payload, StopReason, Wheel, WheelFeedback,
};
use common::{can, drive_tick, heard_commands, outputs, rehearsal, scenario, silent_tick, truth_v};
use flow::Operator;
use msgs::{Frame, MsgRef};

#[test]
fn each_tick_is_one_period_of_the_drives_world_and_the_odometry_follows_the_wheels() {
    let mut b = can_rehearsal::bridge(
        can(),
        &scenario("right_obstacle"),
        BridgeConfig::default(),
        None,
    );
    let mut out = outputs();
    let mut stamps = Vec::new();
    let mut scans = 0;
    let mut odom = None;
    for k in 0..100 {
        if k > 0 {
            let now = b.time_ns();
            // A gentle left arc: 0.6 m/s, 0.2 rad/s.
            b.on_input(
                forklift::bridge::CMD,
                MsgRef::DriveCmd(&common::cmd(now, 0.6, 0.2)),
                &mut out,
            )
            .unwrap();
        }
        b.on_tick(&mut out).unwrap();
        for (name, m) in out.drain() {
            match (name, m.as_ref()) {
                ("pose", MsgRef::Odometry(o)) => {
                    assert_eq!(o.header.frame, Frame::Map);
                    stamps.push(o.header.stamp_ns);
                }
                ("odom", MsgRef::Odometry(o)) => {
                    assert_eq!(o.header.frame, Frame::Odom);
                    odom = Some(*o);
                }
                ("scan", MsgRef::Scan(s)) => {
                    assert_eq!(s.ranges.len(), 1081);
                    scans += 1;
                }
                // The forks' state, once the drive has reported one: not this test's subject.
                ("forks", MsgRef::Forks(_)) => {}
                // The stop circuit as the drive reported it: closed all along.
                ("estop", MsgRef::EmergencyStop(e)) => {
                    assert_eq!((e.engaged, e.reset), (0, 0));
                    assert!(e.header.stamp_ns <= b.time_ns(), "{e:?}");
                }
                (n, m) => panic!("unexpected {n}: {:?}", m.kind()),
            }
        }
    }
    // As sim_bridge: the start at t = 0, then 50 ms per tick; the lidar at 20 Hz.
    assert_eq!(&stamps[..3], [0, 50_000_000, 100_000_000]);
    assert_eq!(*stamps.last().unwrap(), 99 * 50_000_000);
    assert_eq!(scans, 100);
    // The odometry from the encoder ticks that crossed the bus tracks the ground truth (the drive
    // counts the true wheel motion; the bridge integrates 10 ms arcs of 0.15 mm ticks).
    let odom = odom.unwrap();
    let truth = b.plant().drive().world().truth();
    let start = b.plant().drive().world().scenario().start;
    let driven = ((truth.x - start.x).powi(2) + (truth.y - start.y).powi(2)).sqrt();
    assert!(driven > 2.0, "drove only {driven} m");
    let err = ((odom.pose.x - truth.x).powi(2) + (odom.pose.y - truth.y).powi(2)).sqrt();
    assert!(err < 0.002, "odometry {:?} vs truth {truth:?}", odom.pose);
    assert!((odom.pose.yaw - truth.yaw).abs() < 0.002);
    let tw = b.plant().drive().world().truth_twist();
    assert!((odom.twist.v - tw.v).abs() < 0.005 && (odom.twist.omega - tw.omega).abs() < 0.005);
    // The encoders started 8192 ticks below their wrap: this run crossed it.
    let s = b.stats();
    assert_eq!(s.dropped(), 0);
    assert_eq!(s.stop_ticks.total(), 0, "{s:?}");
    let d = b.plant().drive().stats();
    assert_eq!(d.commands_accepted, 99);
    assert_eq!(
        (d.dropped_checksum, d.dropped_counter, d.heartbeat_trips),
        (0, 0, 0)
    );
    // 100 Hz feedback (two frames), 10 Hz status (with the forks') over 4.95 s.
    assert_eq!(d.feedback_sent, 2 * 495);
    assert_eq!(d.status_sent, 50);
    assert_eq!(s.frames_used, 2 * 495 + 2 * 50);
}

#[test]
fn without_a_fresh_command_the_bridge_sends_zero_and_counts_its_watchdog() {
    let (mut b, mut out) = rehearsal("lateral_offset");
    for _ in 0..40 {
        drive_tick(&mut b, &mut out, 0.5, 0.0);
    }
    assert!(truth_v(&b) > 0.45);
    let mut sniffer = b.plant().bus().endpoint();
    for _ in 0..40 {
        silent_tick(&mut b, &mut out);
    }
    // As sim_bridge: 200 ms of grace (4 ticks) and then every tick trips it.
    let s = b.stats();
    assert_eq!(s.stop_ticks.watchdog, 40 - 4);
    assert_eq!(s.reason, Some(StopReason::Watchdog));
    let heard = heard_commands(&mut sniffer, &can());
    assert_eq!(heard.len(), 40);
    assert!(heard[..4].iter().all(|c| c.enable && c.left_radps > 4.9));
    assert!(
        heard[4..]
            .iter()
            .all(|c| !c.enable && c.left_radps == 0.0 && c.right_radps == 0.0)
    );
    assert!(truth_v(&b).abs() < 0.01);
}

#[test]
fn an_emergency_stop_mid_run_stops_the_forklift_and_the_bridge_says_why() {
    let (mut b, mut out) = rehearsal("right_obstacle");
    for _ in 0..60 {
        drive_tick(&mut b, &mut out, 1.0, 0.0);
    }
    assert!(truth_v(&b) > 0.95, "{}", truth_v(&b));
    let button = b.plant().drive().estop_button();
    let mut sniffer = b.plant().bus().endpoint();
    button.press();
    let pressed_at = b.time_ns();
    let mut at_rest_after = None;
    for _ in 0..60 {
        // The tracker knows nothing of it and keeps asking for 1 m/s.
        drive_tick(&mut b, &mut out, 1.0, 0.0);
        if at_rest_after.is_none() && truth_v(&b).abs() < 0.01 {
            at_rest_after = Some((b.time_ns() - pressed_at) as f64 * 1e-9);
        }
    }
    // 1 m/s at 0.5 m/s²: 2 s, and the lag's tail: at rest within 2.5 s of the press.
    let t = at_rest_after.expect("never came to rest");
    assert!(t <= 2.5, "at rest only {t:.2} s after the press");
    assert!(
        t >= 1.9,
        "stopped faster than the drive can brake: {t:.2} s"
    );
    let s = b.stats();
    assert_eq!(s.reason, Some(StopReason::EmergencyStop));
    assert!(matches!(
        s.last_reason,
        Some((StopReason::EmergencyStop, _))
    ));
    assert!(s.drive_status.unwrap().estop);
    // The status comes at 10 Hz: the bridge knew within 100 ms + one tick, and from then on
    // every command it sent was zero with the enable bit clear.
    assert!(s.stop_ticks.emergency_stop >= 60 - 3, "{:?}", s.stop_ticks);
    let heard = heard_commands(&mut sniffer, &can());
    assert_eq!(heard.len(), 60);
    assert!(heard[3..].iter().all(|c| !c.enable && c.left_radps == 0.0));

    // Released: nothing restarts the truck on its own, however long it waits.
    button.release();
    for _ in 0..200 {
        drive_tick(&mut b, &mut out, 1.0, 0.0);
    }
    assert_eq!(b.stats().reason, Some(StopReason::NotReset));
    assert!(truth_v(&b).abs() < 0.01, "restarted on its own");
    // The reset button, pressed once after the release: the truck goes again.
    button.hold_reset(true);
    for _ in 0..4 {
        drive_tick(&mut b, &mut out, 1.0, 0.0);
    }
    button.hold_reset(false);
    for _ in 0..60 {
        drive_tick(&mut b, &mut out, 1.0, 0.0);
    }
    assert_eq!(b.stats().reason, None);
    assert!(truth_v(&b) > 0.5, "did not resume: {}", truth_v(&b));
}

#[test]
fn a_drive_fault_stops_the_forklift_with_its_code() {
    let (mut b, mut out) = rehearsal("right_obstacle");
    for _ in 0..40 {
        drive_tick(&mut b, &mut out, 0.8, 0.0);
    }
    b.plant_mut().drive_mut().set_fault(Some(2));
    for _ in 0..50 {
        drive_tick(&mut b, &mut out, 0.8, 0.0);
    }
    let s = b.stats();
    assert_eq!(s.reason, Some(StopReason::DriveFault { code: 2 }));
    assert!(s.stop_ticks.drive_fault >= 47, "{:?}", s.stop_ticks);
    assert_eq!(s.drive_status.unwrap().fault_code, 2);
    assert!(truth_v(&b).abs() < 0.01);
}

#[test]
fn error_frames_and_bus_off_zero_the_command_and_are_reported() {
    let (mut b, mut out) = rehearsal("right_obstacle");
    for _ in 0..40 {
        drive_tick(&mut b, &mut out, 0.8, 0.0);
    }
    let bus = b.plant().bus().clone();
    let mut sniffer = bus.endpoint();
    bus.error_frame();
    for _ in 0..6 {
        drive_tick(&mut b, &mut out, 0.8, 0.0);
    }
    let s = b.stats();
    assert_eq!(s.error_frames, 1);
    // Seen at the end of the tick it came in; held for 200 ms = 4 ticks.
    assert_eq!(s.stop_ticks.error_frames, 4, "{:?}", s.stop_ticks);
    assert_eq!(s.reason, None, "held longer than the watchdog period");
    let heard = heard_commands(&mut sniffer, &can());
    let zeros = heard.iter().filter(|c| !c.enable).count();
    assert_eq!((heard.len(), zeros), (6, 4));

    // Bus-off for 1 s: nothing gets through, the drive's heartbeat stops the wheels, the bridge
    // reports bus-off; 200 ms after the recovery it drives again.
    bus.set_bus_off(true);
    for _ in 0..20 {
        drive_tick(&mut b, &mut out, 0.8, 0.0);
    }
    let s = b.stats();
    assert_eq!(s.reason, Some(StopReason::BusOff));
    assert_eq!(s.bus_off_events, 1);
    assert!(s.send_failures >= 19, "{s:?}");
    assert!(b.plant().drive().stats().heartbeat_trips >= 1);
    let v_off = truth_v(&b);
    assert!(v_off < 0.5, "the drive did not stop the wheels: {v_off}");
    bus.set_bus_off(false);
    for _ in 0..60 {
        drive_tick(&mut b, &mut out, 0.8, 0.0);
    }
    assert_eq!(b.stats().reason, None);
    assert!(truth_v(&b) > 0.7, "did not resume: {}", truth_v(&b));
}

#[test]
fn forged_feedback_is_dropped_counted_and_never_moves_the_odometry() {
    let (mut b, mut out) = rehearsal("right_obstacle");
    for _ in 0..30 {
        drive_tick(&mut b, &mut out, 0.5, 0.0);
    }
    let can = can();
    let bus = b.plant().bus().clone();
    let last = b.counters().last(MessageKind::WheelLeft).unwrap();
    let (real_l, real_r) = b.plant().drive().encoder_ticks();
    // Half a million ticks ahead: 77 m of wheel travel, if it were believed.
    let forged = |ctr: u8| {
        can.encode(
            &Payload::Wheel(
                Wheel::Left,
                WheelFeedback {
                    speed_radps: 30.0,
                    ticks: real_l.wrapping_add(500_000),
                },
            ),
            ctr,
        )
    };
    // 1. Bad checksum (with the next counter, so that only the checksum can refuse it).
    let mut f = forged(last + 1);
    f.data_mut()[7] ^= 0xFF;
    bus.inject(&f).unwrap();
    // 2. Wrong length.
    let f = forged(last + 1);
    bus.inject(&CanFrame::new(CanId::Standard(0x180), &f.data()[..6]).unwrap())
        .unwrap();
    // 3. Stale counter: a good checksum, the last counter again (a replay).
    bus.inject(&forged(last)).unwrap();
    // 4. Genuine frames corrupted on the wire: the next two carried are the bridge's command
    //    (sent first in its tick) and the drive's next left wheel feedback.
    bus.corrupt_next(2, 3, 0x10);
    let before = b.stats();
    let pose_before = b.odometry_pose();
    drive_tick(&mut b, &mut out, 0.5, 0.0);
    let s = b.stats();
    assert_eq!(s.dropped_checksum - before.dropped_checksum, 2, "{s:?}");
    assert_eq!(s.dropped_length - before.dropped_length, 1);
    assert_eq!(s.dropped_counter - before.dropped_counter, 1);
    // The drive dropped the corrupted command (and the forged feedback is not for it).
    assert_eq!(b.plant().drive().stats().dropped_checksum, 1);
    // The odometry moved by one tick of driving (0.5 m/s × 50 ms = 25 mm), not by 77 m.
    let p = b.odometry_pose();
    let moved = ((p.x - pose_before.x).powi(2) + (p.y - pose_before.y).powi(2)).sqrt();
    assert!((moved - 0.025).abs() < 0.002, "odometry moved {moved} m");
    let truth = b.plant().drive().world().truth();
    assert!((p.x - truth.x).abs() < 0.002, "{p:?} vs {truth:?}");
    assert_ne!(b.plant().drive().encoder_ticks(), (real_l, real_r));
    // No stop: a frame dropped is not a fault; the next ones were good.
    assert_eq!(s.reason, None);
}

#[test]
fn a_command_stamped_in_the_future_is_refused_and_the_last_one_goes_stale() {
    let (mut b, mut out) = rehearsal("lateral_offset");
    for _ in 0..40 {
        drive_tick(&mut b, &mut out, 0.5, 0.0);
    }
    // One command stamped u64::MAX, then nothing: before the gate, it never went stale.
    let far = common::cmd(u64::MAX, 0.5, 0.0);
    b.on_input(forklift::bridge::CMD, MsgRef::DriveCmd(&far), &mut out)
        .unwrap();
    for _ in 0..40 {
        silent_tick(&mut b, &mut out);
    }
    let s = b.stats();
    assert_eq!(s.refused_commands, 1);
    assert_eq!(s.stop_ticks.watchdog, 40 - 4);
    assert!(truth_v(&b).abs() < 0.01, "{}", truth_v(&b));
    assert_eq!(Operator::counters(&b).rejected, 1);
}

#[test]
fn a_turn_keeps_its_curvature_when_the_wheels_saturate() {
    let (mut b, mut out) = rehearsal("lateral_offset");
    let mut sniffer = b.plant().bus().endpoint();
    // 3 m/s and 2 rad/s: 26 and 34 rad/s at the wheels (r = 0.10 m, track 0.60 m), over the
    // DBC's 16 rad/s.
    drive_tick(&mut b, &mut out, 3.0, 2.0);
    let heard = heard_commands(&mut sniffer, &can());
    let c = heard.last().expect("a command");
    assert!((c.right_radps - 16.0).abs() < 0.01, "{c:?}");
    // ω/v = (R − L)·r/track ÷ (R + L)·r/2 = 2/3 as asked, within the signals' resolution.
    let k = 2.0 * (c.right_radps - c.left_radps) / (0.60 * (c.right_radps + c.left_radps));
    assert!((k - 2.0 / 3.0).abs() < 0.01, "curvature {k}, {c:?}");
}

#[test]
fn one_wheel_silent_stops_the_truck_and_a_tick_jump_is_refused() {
    let (mut b, mut out) = rehearsal("lateral_offset");
    for _ in 0..40 {
        drive_tick(&mut b, &mut out, 0.5, 0.0);
    }
    let before = b.odometry_pose();
    b.plant_mut().drive_mut().jump_encoder(0, 40_000.0);
    drive_tick(&mut b, &mut out, 0.5, 0.0);
    drive_tick(&mut b, &mut out, 0.5, 0.0);
    let s = b.stats();
    assert_eq!(s.implausible_ticks, 1);
    // 40 000 ticks are 6.1 m of wheel: the pose went on by what the truck drove, not jumped.
    let moved = (b.odometry_pose().x - before.x).hypot(b.odometry_pose().y - before.y);
    assert!(moved < 0.2, "{moved}");

    b.plant_mut().drive_mut().silence_wheel(Some(1));
    let mut stopped_after = None;
    for k in 1..=40 {
        drive_tick(&mut b, &mut out, 0.5, 0.0);
        if stopped_after.is_none() && b.stats().reason.is_some() {
            stopped_after = Some(k);
        }
    }
    assert_eq!(
        b.stats().reason,
        Some(StopReason::FeedbackLost { wheel: 1 })
    );
    // The watchdog period (200 ms, 4 ticks of 50 ms) after the last right frame, which came
    // within the tick before the silence; the verdict is given once a tick.
    assert!(matches!(stopped_after, Some(5 | 6)), "{stopped_after:?}");
    assert!(truth_v(&b).abs() < 0.01, "{}", truth_v(&b));
}
