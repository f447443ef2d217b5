//! A fleet file (`dataflows/fleet.yml`, [`stack::fleet_file`]) on the command line: `forkflow
//! check` and `forkflow run` of one. `forkflow run FLEET` starts it all on this computer;
//! `--machine offboard` starts only the manager, `--machine <robot>` only that forklift (one truck
//! of a real deployment).

use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};

use stack::fleet_file::{self, OFFBOARD, load};

use crate::exit;

/// `forkflow check` of a fleet file: 0 and a summary, or 2 and every problem (the file's own,
/// then those of the forklifts' graph with each forklift's settings).
pub fn check(path: &Path) -> u8 {
    match load(path).and_then(|f| fleet_file::check_forklifts(&f).map(|()| f)) {
        Ok(f) => {
            println!(
                "fleet: manager on `{OFFBOARD}` at {}, {} mission(s) each on {}; forklifts {} running {}",
                f.manager.listen,
                f.manager.missions,
                f.manager.map.display(),
                f.manager.robots.join(", "),
                f.graph.display()
            );
            exit::OK
        }
        Err(e) => exit::report(&e),
    }
}

/// `forkflow run FLEET [--machine M]`: returns the exit code (0 every mission done and nothing
/// touched, 1 otherwise, 2 bad input).
pub fn run(path: &Path, machine: Option<&str>, speed: f64, tick_ms: u64, json: bool) -> u8 {
    if let Err(code) = crate::run::check_speed(speed, tick_ms) {
        return code;
    }
    let mut file = match load(path) {
        Ok(f) => f,
        Err(e) => return exit::report(&e),
    };
    file.manager.speed = speed;
    match machine {
        Some(OFFBOARD) => return crate::fleet::run(&file.manager),
        Some(m) => {
            let Some((_, o)) = file.forklifts.iter().find(|(id, _)| id == m) else {
                let mut known = vec![OFFBOARD.to_string()];
                known.extend(file.forklifts.iter().map(|(id, _)| id.clone()));
                eprintln!(
                    "error: no machine `{m}` in {} (machines: {})",
                    path.display(),
                    known.join(", ")
                );
                return exit::BAD_INPUT;
            };
            return crate::run::run_graph_file(&file.graph, None, speed, tick_ms, json, None, o);
        }
        None => {}
    }
    let Ok(program) = std::env::current_exe() else {
        eprintln!("error: cannot find the forkflow program to start the forklifts with");
        return exit::FAILED;
    };
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        let _ = signal_hook::flag::register(sig, stop.clone());
    }
    let out = Mutex::new(());
    let log = Arc::new(move |who: &str, line: &str| {
        let _g = out.lock();
        eprintln!("{who:>10} | {line}");
    });
    let end = match fleet_file::launch(&file, &program, speed, tick_ms, stop, log) {
        Ok(e) => e,
        Err(e @ fleet_file::LaunchError::BadInput(_)) => {
            eprintln!("error: {e}");
            return exit::BAD_INPUT;
        }
        Err(e) => {
            eprintln!("error: {e}");
            return exit::FAILED;
        }
    };
    let served = end.served;
    let reports: Vec<_> = end
        .forklifts
        .into_iter()
        .map(|f| (f.robot, f.code, f.report))
        .collect();
    let mut all = served.done;
    for (k, (id, code, report)) in reports.iter().enumerate() {
        let done = served.missions_done.get(k).copied().unwrap_or(0);
        let ok = *code == Some(0) && done == file.manager.missions;
        all &= ok;
        match report {
            Some(r) if json => {
                let mut r = r.clone();
                if let Some(m) = r.as_object_mut() {
                    m.insert("robot".into(), id.clone().into());
                    m.insert("missions".into(), file.manager.missions.into());
                    m.insert("missions_done".into(), done.into());
                    m.insert("success".into(), ok.into());
                }
                println!("{r}");
            }
            Some(r) => {
                let m = |k: &str| r[k].as_f64().map_or("—".to_string(), |x| format!("{x:.3}"));
                let pace = runtime::pace::describe(&r["pacing"])
                    .map_or(String::new(), |p| format!("; pace {p}"));
                println!(
                    "{id}: {} — {done}/{} missions; {} collision steps, {} corridor violations, {:.1} m driven, min clearance {} m, closest forklift {} m{pace}",
                    if ok { "success" } else { "FAILED" },
                    file.manager.missions,
                    r["collisions"],
                    r["corridor_violations"],
                    r["distance_m"].as_f64().unwrap_or(0.0),
                    m("min_clearance_m"),
                    m("closest_forklift_m"),
                )
            }
            None => println!(
                "{id}: FAILED — no report (exit {code:?}), {done}/{} missions",
                file.manager.missions
            ),
        }
    }
    if all { exit::OK } else { exit::FAILED }
}
