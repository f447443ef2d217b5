//! The simulated truck on the other side of the bridge's bus.
//!
//! The bridge makes a virtual bus and a simulated drive controller ([`SimDrive`]) on it, which
//! owns the scenario's world; each tick the bridge steps that drive by one period (the drive runs
//! its own 10 ms substeps), so every command and every measurement crosses the CAN path. The
//! world's localization and lidar stand in for the localization and lidar nodes of a truck, and
//! the run ends with the simulator's report, as `sim_bridge`'s does.

use std::sync::{Arc, Mutex};

use can_bridge::{
    BridgeConfig, BusKind, CAN_BRIDGE, CanBridge, ForkliftCan, Plant, Setup, VirtualBus,
};
use flow::{NodeContext, OpError, Operator, Outputs, Registry};
use msgs::{LaserScan, MsgRef};
use sim::{Scenario, World};
use sim_bridge::WorldSlot;

use crate::drive::{DriveConfig, DriveStats, SimDrive};

/// A rehearsal's bridge.
pub type RehearsalBridge = CanBridge<SimPlant>;

/// The simulated drive, its virtual bus and the world it moves.
pub struct SimPlant {
    drive: SimDrive,
    bus: VirtualBus,
    scan: Box<LaserScan>,
    slot: Option<WorldSlot>,
    stats: Option<Arc<Mutex<DriveStats>>>,
}

impl SimPlant {
    /// The simulated drive.
    pub fn drive(&self) -> &SimDrive {
        &self.drive
    }

    /// The simulated drive, to press its emergency stop or raise a fault.
    pub fn drive_mut(&mut self) -> &mut SimDrive {
        &mut self.drive
    }

    /// The virtual bus, to inject faults and forged frames.
    pub fn bus(&self) -> &VirtualBus {
        &self.bus
    }

    /// Leaves the world in `slot` when the run ends.
    pub fn set_slot(&mut self, slot: WorldSlot) {
        self.slot = Some(slot);
    }

    /// Copies the drive's counts into `handle` after every step.
    pub fn set_stats(&mut self, handle: Arc<Mutex<DriveStats>>) {
        self.stats = Some(handle);
    }
}

impl Plant for SimPlant {
    fn time_ns(&self) -> Option<u64> {
        Some(self.drive.world().time_ns())
    }

    fn step(&mut self, period_ns: u64) {
        self.drive.step(period_ns);
        if let Some(h) = &self.stats
            && let Ok(mut s) = h.lock()
        {
            *s = self.drive.stats();
        }
    }

    fn send_pose(&mut self, out: &mut Outputs) -> bool {
        out.send(
            forklift::bridge::POSE,
            self.drive.world_mut().localization(),
        );
        true
    }

    fn send_scan(&mut self, out: &mut Outputs) -> Option<u64> {
        let world = self.drive.world_mut();
        if !world.scan_due() {
            return None;
        }
        world.fill_scan(&mut self.scan);
        out.send(forklift::bridge::SCAN, msgs::boxed_copy(&*self.scan));
        Some(self.scan.header.stamp_ns)
    }

    fn observe(&mut self, msg: MsgRef<'_>) {
        sim_bridge::observe(self.drive.world_mut(), msg);
    }

    fn watchdog_tripped(&mut self, last_command_ns: u64) {
        self.drive.world_mut().watchdog_tripped(last_command_ns);
    }

    fn command_fresh(&mut self) {
        self.drive.world_mut().command_fresh();
    }

    fn finish(&mut self, out: &mut Outputs) -> Result<bool, OpError> {
        if self.drive.world().finished().is_none() {
            return Ok(false);
        }
        sim_bridge::finish_run(self.drive.world(), self.slot.as_ref(), out)?;
        Ok(true)
    }

    fn abandon(&mut self) {
        sim_bridge::hand_over(self.drive.world(), self.slot.as_ref());
    }
}

/// A rehearsal: a virtual bus, a simulated drive controller (`drive`, by default the one for the
/// scenario's truck) on it that owns a fresh world of `scenario`, and the bridge on the same bus.
pub fn bridge(
    can: ForkliftCan,
    scenario: &Scenario,
    cfg: BridgeConfig,
    drive: Option<DriveConfig>,
) -> RehearsalBridge {
    let bus = VirtualBus::new();
    let world = World::new(scenario);
    let dcfg = drive.unwrap_or_else(|| DriveConfig::for_world(&world));
    let start = world.scenario().start;
    let drive = SimDrive::new(world, Box::new(bus.endpoint()), can.clone(), dcfg);
    let endpoint = Box::new(bus.endpoint());
    let plant = SimPlant {
        drive,
        bus,
        scan: msgs::zeroed_box(),
        slot: None,
        stats: None,
    };
    CanBridge::with_plant(can, endpoint, cfg, start, plant)
}

/// Builds a `bus: virtual` node's rehearsal bridge from its [`Setup`].
pub fn build_bridge(
    ctx: &NodeContext<'_>,
    setup: Setup,
) -> Result<RehearsalBridge, flow::Diagnostic> {
    let id = ctx.id();
    let Some(path) = &setup.params.scenario else {
        return Err(ctx.error(format!(
            "node `{id}`: `bus: virtual` rehearses on a simulated truck: `params: {{ scenario: <file> }}` is needed"
        )));
    };
    let full = ctx.resolve_path(path);
    let scenario = Scenario::load(&full).map_err(|e| {
        e.0.into_iter().next().unwrap_or_else(|| {
            ctx.error(format!(
                "node `{id}`: scenario {} could not be read",
                full.display()
            ))
        })
    })?;
    Ok(bridge(setup.can, &scenario, setup.cfg, None))
}

/// Registers `can_bridge` on either bus: the virtual one rehearses on a simulated truck, the
/// SocketCAN one is `can_bridge`'s own. The SocketCAN one opens its bus when built, so
/// `forkflow check` runs [`check`] instead.
pub fn register(r: &mut Registry) {
    r.register_io(CAN_BRIDGE, build, check);
}

/// A `can_bridge` node tried without opening a bus (what `forkflow check` runs): its parameters
/// and DBC on either bus; on the virtual bus the whole rehearsal is built (it only reads its
/// scenario), on SocketCAN the interface is not opened.
pub fn check(ctx: &NodeContext<'_>) -> Result<(), flow::Diagnostic> {
    let setup = can_bridge::setup(ctx)?;
    match setup.params.bus {
        BusKind::Virtual => build_bridge(ctx, setup).map(drop),
        BusKind::Socketcan => Ok(()),
    }
}

fn build(ctx: &NodeContext<'_>) -> Result<Box<dyn Operator>, flow::Diagnostic> {
    let setup = can_bridge::setup(ctx)?;
    Ok(match setup.params.bus {
        BusKind::Virtual => Box::new(build_bridge(ctx, setup)?),
        BusKind::Socketcan => Box::new(can_bridge::build_truck(ctx, setup)?),
    })
}
