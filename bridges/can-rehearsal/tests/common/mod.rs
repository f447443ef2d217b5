//! Helpers shared by the behaviour tests.
#![allow(dead_code)]

use can_bridge::{
    BridgeConfig, BusEvent, CanBus, DriveCommand, ForkliftCan, Payload, VirtualEndpoint,
};
use can_rehearsal::RehearsalBridge;
use flow::{Operator, Outputs};
use msgs::{DriveCmd, DriveStatus, Frame, Header, MsgRef};
use sim::Scenario;

pub fn scenario(name: &str) -> Scenario {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../sim/scenarios")
        .join(format!("{name}.yml"));
    Scenario::load(path).unwrap_or_else(|e| panic!("{e}"))
}

pub fn can() -> ForkliftCan {
    ForkliftCan::shipped().unwrap_or_else(|e| panic!("{e}"))
}

pub fn outputs() -> Outputs {
    // Every bridge output declared (the forks' state too).
    can_bridge::CAN_BRIDGE.outputs()
}

pub fn cmd(stamp_ns: u64, v: f64, omega: f64) -> DriveCmd {
    DriveCmd {
        header: Header::new(stamp_ns, 0, Frame::Base),
        v_mps: v,
        omega_rps: omega,
        status: DriveStatus::Tracking,
    }
}

/// A rehearsal bridge on `name`, its first tick (the start) done.
pub fn rehearsal(name: &str) -> (RehearsalBridge, Outputs) {
    let mut b = can_rehearsal::bridge(can(), &scenario(name), BridgeConfig::default(), None);
    let mut out = outputs();
    b.on_tick(&mut out).unwrap();
    let _ = out.drain().count();
    (b, out)
}

/// One tick with a fresh command `v`, `omega` (as the tracker would send every cycle).
pub fn drive_tick(b: &mut RehearsalBridge, out: &mut Outputs, v: f64, omega: f64) {
    let now = b.time_ns();
    b.on_input(
        forklift::bridge::CMD,
        MsgRef::DriveCmd(&cmd(now, v, omega)),
        out,
    )
    .unwrap();
    b.on_tick(out).unwrap();
    let _ = out.drain().count();
}

/// One tick without a new command.
pub fn silent_tick(b: &mut RehearsalBridge, out: &mut Outputs) {
    b.on_tick(out).unwrap();
    let _ = out.drain().count();
}

pub fn truth_v(b: &RehearsalBridge) -> f64 {
    b.plant().drive().world().truth_twist().v
}

/// Every `DriveCommand` a listening endpoint heard since the last call.
pub fn heard_commands(sniffer: &mut VirtualEndpoint, can: &ForkliftCan) -> Vec<DriveCommand> {
    let mut v = Vec::new();
    while let Ok(Some(ev)) = sniffer.recv() {
        if let BusEvent::Frame(f) = ev
            && let Ok((Payload::DriveCommand(c), _)) = can.decode(&f)
        {
            v.push(c);
        }
    }
    v
}
