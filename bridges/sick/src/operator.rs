//! The dataflow operators: `sick_scanner` (a SICK scanner over TCP as the `scan` source) and
//! `sick_emulator` (the `scan` it is given served as a SICK scanner on loopback). Only the
//! conversion between the graph and the library is here: what is published and when is
//! [`Scanner`]'s, the telegrams the emulator's.

use flow::{In, NodeContext, OpError, Operator, OperatorSpec, Out, Outputs, Port, Registry};
use msgs::{MsgKind, MsgRef};

use crate::emulator::Emulator;
use crate::params::{EmulatorParams, ScannerParams};
use crate::scanner::Scanner;

/// Ports of `sick_scanner`.
pub const SCANNER: OperatorSpec = OperatorSpec {
    name: "sick_scanner",
    summary: "a SICK LMS1xx/LMS5xx/TiM5xx/TiM7xx over TCP (CoLa-B or CoLa-A): scans out, none once stale",
    inputs: &[Port::optional("clock", MsgKind::Odometry)],
    outputs: &[Port::required("scan", MsgKind::Scan)],
};

/// Ports of `sick_emulator`.
pub const EMULATOR: OperatorSpec = OperatorSpec {
    name: "sick_emulator",
    summary: "serves the scans it is given as a SICK scanner on loopback (CoLa-B and CoLa-A)",
    inputs: &[Port::required("scan", MsgKind::Scan)],
    outputs: &[],
};

const SCAN_OUT: Out = SCANNER.output_id("scan");
const CLOCK: In = SCANNER.input_id("clock");
const SCAN_IN: In = EMULATOR.input_id("scan");

/// Registers `sick_scanner` and `sick_emulator`; both open sockets, so `forkflow check` checks
/// their parameters instead of building them.
pub fn register(r: &mut Registry) {
    r.register_io(SCANNER, build_scanner, check_scanner);
    r.register_io(EMULATOR, build_emulator, check_emulator);
}

fn scanner_params(
    ctx: &NodeContext<'_>,
) -> Result<crate::scanner::ScannerConfig, flow::Diagnostic> {
    let p: ScannerParams = ctx.params()?;
    p.config()
        .map_err(|e| ctx.error(format!("node `{}`: {e}", ctx.id())))
}

fn emulator_params(
    ctx: &NodeContext<'_>,
) -> Result<crate::emulator::EmulatorConfig, flow::Diagnostic> {
    let p: EmulatorParams = ctx.params()?;
    p.config()
        .map_err(|e| ctx.error(format!("node `{}`: {e}", ctx.id())))
}

fn check_scanner(ctx: &NodeContext<'_>) -> Result<(), flow::Diagnostic> {
    scanner_params(ctx).map(drop)
}

fn check_emulator(ctx: &NodeContext<'_>) -> Result<(), flow::Diagnostic> {
    emulator_params(ctx).map(drop)
}

fn build_scanner(ctx: &NodeContext<'_>) -> Result<Box<dyn Operator>, flow::Diagnostic> {
    let cfg = scanner_params(ctx)?;
    let scanner = Scanner::start(cfg)
        .map_err(|e| ctx.error(format!("node `{}`: cannot start the driver: {e}", ctx.id())))?;
    Ok(Box::new(ScannerOp {
        id: ctx.id().to_string(),
        scanner,
    }))
}

fn build_emulator(ctx: &NodeContext<'_>) -> Result<Box<dyn Operator>, flow::Diagnostic> {
    let cfg = emulator_params(ctx)?;
    let emulator =
        Emulator::start(cfg).map_err(|e| ctx.error(format!("node `{}`: {e}", ctx.id())))?;
    Ok(Box::new(EmulatorOp {
        emulator,
        rejected: 0,
    }))
}

/// `sick_scanner`: each tick, the scans the [`Scanner`] gives.
struct ScannerOp {
    id: String,
    scanner: Scanner,
}

impl Operator for ScannerOp {
    fn on_input(&mut self, input: In, msg: MsgRef<'_>, _out: &mut Outputs) -> Result<(), OpError> {
        match (input, msg) {
            // The drive's odometry: its stamps are the clock the scans are stamped on.
            (CLOCK, MsgRef::Odometry(o)) => {
                self.scanner
                    .clock_reference(std::time::Instant::now(), o.header.stamp_ns);
                Ok(())
            }
            (_, m) => Err(SCANNER.unexpected(input, m)),
        }
    }

    fn on_tick(&mut self, out: &mut Outputs) -> Result<(), OpError> {
        let polled = self.scanner.poll();
        if let Some(why) = &polled.went_stale {
            eprintln!("sick_scanner `{}`: publishing no scans: {why}", self.id);
        }
        if polled.resumed {
            eprintln!("sick_scanner `{}`: scans again", self.id);
        }
        for scan in polled.scans {
            out.send(SCAN_OUT, scan);
        }
        Ok(())
    }

    /// Dropped: frames (checksum, length, malformed, queue full) and scans too old to publish;
    /// rejected: scans the conversion refused; stops: ticks with stale scans.
    fn counters(&self) -> flow::Counters {
        let s = self.scanner.status();
        flow::Counters {
            dropped: s.driver.dropped() + s.stale_dropped,
            rejected: s.refused,
            stops: s.stale_polls,
            ..flow::Counters::default()
        }
    }
}

/// `sick_emulator`: each scan served.
struct EmulatorOp {
    emulator: Emulator,
    rejected: u64,
}

impl Operator for EmulatorOp {
    fn on_input(&mut self, input: In, msg: MsgRef<'_>, _out: &mut Outputs) -> Result<(), OpError> {
        match (input, msg) {
            (SCAN_IN, MsgRef::Scan(s)) => {
                // A scan no telegram can carry (no beams, an increment out of range) is refused
                // and counted; the emulated scanner then stays silent, as a broken one would.
                if self.emulator.publish(s).is_err() {
                    self.rejected += 1;
                }
                Ok(())
            }
            (_, m) => Err(EMULATOR.unexpected(input, m)),
        }
    }

    fn counters(&self) -> flow::Counters {
        flow::Counters {
            rejected: self.rejected,
            ..flow::Counters::default()
        }
    }
}
