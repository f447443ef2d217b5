//! `forkflow fleet`: runs the fleet manager ([`stack::fleet_manager`]) until its missions are
//! done, Ctrl-C or `--for`, and says how it ended.

use std::sync::atomic::AtomicBool;

use roadmap::RoadMap;
use stack::fleet_manager::{FleetArgs, serve};

use crate::exit;

/// Runs the command (until done, Ctrl-C or `--for`); returns the exit code: 0 every mission
/// done, 1 not, 2 bad input.
pub fn run(args: &FleetArgs) -> u8 {
    let map = match RoadMap::load(&args.map) {
        Ok(m) => m,
        Err(e) => return crate::exit::report(&e),
    };
    if !(args.speed.is_finite() && args.speed > 0.0) {
        eprintln!("error: --speed must be a positive number");
        return exit::BAD_INPUT;
    }
    if let Err(e) = transport::remote::check_endpoint(&args.listen, false, true) {
        eprintln!("error: --listen {}: {e}", args.listen);
        return exit::BAD_INPUT;
    }
    let stop = std::sync::Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        let _ = signal_hook::flag::register(sig, stop.clone());
    }
    let mut ready = |port: Option<u16>| {
        eprintln!(
            "fleet: listening on {} for {}",
            port.map_or(args.listen.clone(), |p| format!("tcp/127.0.0.1:{p}")),
            args.robots.join(", ")
        );
    };
    let served = serve(&map, args, &stop, &mut ready, &mut |l| {
        eprintln!("fleet: {l}")
    });
    match served {
        Ok(s) if s.done => exit::OK,
        Ok(s) => {
            eprintln!(
                "fleet: stopped with missions left (done: {:?})",
                s.missions_done
            );
            exit::FAILED
        }
        Err(e) => {
            eprintln!("error: {}: {e}", args.map.display());
            exit::BAD_INPUT
        }
    }
}
