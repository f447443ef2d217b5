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
    use stack::fleet_manager::{SecurityFault, insecure_refused, security_faults};
    let tls = transport::remote::is_tls(&args.listen);
    let named = args.certs.is_some() || args.identity.is_some();
    if let Some(&fault) = security_faults(&args.listen, args.insecure, named).first() {
        match fault {
            SecurityFault::PlainWithoutInsecure => eprintln!(
                "error: --listen {} (add --insecure)",
                insecure_refused(&args.listen)
            ),
            SecurityFault::InsecureOnTls => eprintln!(
                "error: --insecure with --listen {}: plain TCP is `tcp/…`",
                args.listen
            ),
            SecurityFault::CertificateOnPlain => {
                eprintln!("error: --certs/--identity on a plain-TCP (--insecure) manager")
            }
        }
        return exit::BAD_INPUT;
    }
    if let Err(e) = runtime::security::fleet_tls(
        &args.listen,
        args.certs.as_deref(),
        args.identity.as_deref(),
    ) {
        eprintln!("error: the manager's certificate: {e}");
        return exit::BAD_INPUT;
    }
    let stop = std::sync::Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        let _ = signal_hook::flag::register(sig, stop.clone());
    }
    let mut ready = |port: Option<u16>| {
        eprintln!(
            "fleet: listening on {} for {}",
            // With `:0` the port it got.
            match (
                port,
                transport::remote::check_endpoint(&args.listen, false, true)
            ) {
                (Some(p), Ok(mut addr)) => {
                    addr.set_port(p);
                    format!("{}/{addr}", if tls { "tls" } else { "tcp" })
                }
                _ => args.listen.clone(),
            },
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
            eprintln!("error: {e}");
            exit::BAD_INPUT
        }
    }
}
