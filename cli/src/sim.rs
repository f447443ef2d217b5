//! `forkflow sim`: scenarios through the whole graph, in process, as fast as the CPU allows; the
//! paper's Table 1 for the runs, a JSON line per scenario, a picture and a trace on request.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use config::Diagnostics;
use flow::Dataflow;
use sim::{Report, Scenario};
use stack::{ScenarioRun, run_scenario};

use crate::exit;

/// What `forkflow sim` was asked.
#[derive(Debug, Clone)]
pub struct SimArgs {
    /// Scenario files.
    pub scenarios: Vec<PathBuf>,
    /// The graph.
    pub dataflow: PathBuf,
    /// One JSON object per scenario on stdout instead of the table.
    pub json: bool,
    /// Write an SVG picture of each run here.
    pub svg: Option<PathBuf>,
    /// Write a CSV trace of each run here.
    pub csv: Option<PathBuf>,
    /// Record every message of each run as MCAP here.
    pub record: Option<PathBuf>,
}

/// `out.svg` for one scenario; `out-<name>.svg` for each of several.
fn per_scenario(path: &Path, name: &str, several: bool) -> PathBuf {
    if !several {
        return path.to_path_buf();
    }
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    path.with_file_name(format!("{stem}-{name}{ext}"))
}

/// Runs the command; returns the exit code.
pub fn run(args: &SimArgs) -> u8 {
    // Everything is checked before anything runs.
    let mut errors = Vec::new();
    let mut scenarios = Vec::new();
    for p in &args.scenarios {
        match Scenario::load(p) {
            Ok(s) => scenarios.push(s),
            Err(Diagnostics(d)) => errors.extend(d),
        }
    }
    let registry = crate::registry();
    let df = match Dataflow::load(&args.dataflow, &registry) {
        Ok(df) => Some(df),
        Err(Diagnostics(d)) => {
            errors.extend(d);
            None
        }
    };
    let (Some(df), true) = (df, errors.is_empty()) else {
        return crate::exit::report(&Diagnostics(errors));
    };

    let several = scenarios.len() > 1;
    let bar = (several && std::io::stderr().is_terminal()).then(|| {
        let b = indicatif::ProgressBar::new(scenarios.len() as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} {msg}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    });
    let mut runs: Vec<ScenarioRun> = Vec::new();
    for s in &scenarios {
        if let Some(b) = &bar {
            b.set_message(s.name.clone());
        } else if several && !args.json {
            eprintln!("running {} …", s.name);
        }
        let mut recorder = match &args.record {
            Some(p) => match crate::record::SimRecorder::create(
                &per_scenario(p, &s.name, several),
                df.robot(),
            ) {
                Ok(r) => Some(r),
                Err(e) => {
                    eprintln!("error: {e}");
                    return exit::BAD_INPUT;
                }
            },
            None => None,
        };
        let run = match &mut recorder {
            Some(r) => run_scenario(&df, &registry, s, r),
            None => run_scenario(
                &df,
                &registry,
                s,
                &mut |_: u64, _: &str, _: &str, _: &msgs::Msg| {},
            ),
        };
        let run = match run {
            Ok(r) => r,
            Err(e) => return crate::exit::report(&e),
        };
        if let Some(r) = recorder
            && let Err(e) = r.finish()
        {
            eprintln!("error: {e}");
            return exit::FAILED;
        }
        if let Some(e) = &run.error {
            eprintln!("{}: {e}", s.name);
        }
        if let Err(e) = write_outputs(args, s, &run, several) {
            eprintln!("error: {e}");
            return exit::FAILED;
        }
        if args.json {
            match serde_json::to_string(&run.report) {
                Ok(line) => println!("{line}"),
                Err(e) => eprintln!("error: {e}"),
            }
        }
        if let Some(b) = &bar {
            b.inc(1);
        }
        runs.push(run);
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    if !args.json {
        print!("{}", table(&runs));
    }
    if runs.iter().all(|r| r.report.success) {
        exit::OK
    } else {
        exit::FAILED
    }
}

fn write_outputs(
    args: &SimArgs,
    s: &Scenario,
    run: &ScenarioRun,
    several: bool,
) -> Result<(), String> {
    let Some(world) = &run.world else {
        return Ok(());
    };
    if let Some(p) = &args.svg {
        let p = per_scenario(p, &s.name, several);
        std::fs::write(&p, sim::render_svg(s, world.trace()))
            .map_err(|e| format!("{}: {e}", p.display()))?;
        if !args.json {
            eprintln!("picture: {}", p.display());
        }
    }
    if let Some(p) = &args.csv {
        let p = per_scenario(p, &s.name, several);
        std::fs::write(&p, sim::write_csv(world.trace()))
            .map_err(|e| format!("{}: {e}", p.display()))?;
    }
    Ok(())
}

fn opt(v: Option<f64>) -> String {
    v.map(|x| format!("{x:.3}")).unwrap_or_else(|| "-".into())
}

/// The runs side by side, one column a scenario, like the paper's Table 1.
pub fn table(runs: &[ScenarioRun]) -> String {
    type Row = (&'static str, fn(&ScenarioRun) -> String);
    let rows: &[Row] = &[
        ("success", |r| {
            if r.report.success {
                "yes".into()
            } else {
                "NO".into()
            }
        }),
        ("distance traveled (m)", |r| {
            format!("{:.3}", r.report.distance_m)
        }),
        ("energy expended (J)", |r| {
            format!("{:.1}", r.report.energy_j)
        }),
        ("time in avoid state (s)", |r| {
            format!("{:.2}", r.report.avoid_time_s)
        }),
        ("distance in avoid (m)", |r| {
            format!("{:.3}", r.report.avoid_distance_m)
        }),
        ("cumulative angle (rad)", |r| {
            format!("{:.3}", r.report.cumulative_yaw_rad)
        }),
        ("collisions (steps)", |r| r.report.collisions.to_string()),
        ("corridor violations", |r| {
            r.report.corridor_violations.to_string()
        }),
        ("min clearance (m)", |r| opt(r.report.min_clearance_m)),
        ("safety stops / caps", |r| {
            format!("{} / {}", r.report.safety_stops, r.report.safety_caps)
        }),
        ("max lateral error (m)", |r| {
            format!("{:.3}", r.report.max_lateral_error_m)
        }),
        ("sim time (s)", |r| format!("{:.2}", r.report.sim_time_s)),
        ("real-time factor", |r| {
            format!("{:.0}x", r.real_time_factor())
        }),
    ];
    let w0 = rows.iter().map(|r| r.0.len()).max().unwrap_or(0);
    let cells: Vec<Vec<String>> = runs
        .iter()
        .map(|run| rows.iter().map(|(_, f)| f(run)).collect())
        .collect();
    let widths: Vec<usize> = runs
        .iter()
        .zip(&cells)
        .map(|(run, c)| {
            c.iter()
                .map(String::len)
                .chain([run.report.scenario.len()])
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut s = format!("{:<w0$}", "");
    for (run, w) in runs.iter().zip(&widths) {
        s += &format!("  {:>w$}", run.report.scenario);
    }
    s += "\n";
    for (i, (name, _)) in rows.iter().enumerate() {
        s += &format!("{name:<w0$}");
        for (c, w) in cells.iter().zip(&widths) {
            s += &format!("  {:>w$}", c[i]);
        }
        s += "\n";
    }
    for run in runs {
        s += &format!("{}: {}\n", run.report.scenario, run.report.reason);
    }
    s
}

/// The reports of a run, for callers that want them without printing.
pub fn reports(runs: &[ScenarioRun]) -> Vec<&Report> {
    runs.iter().map(|r| &r.report).collect()
}

/// `forkflow sim --map …`: a fleet on a road map, in process; the table (one column a forklift)
/// or one JSON line per forklift (the keys of a scenario's line, plus `robot`, `missions`,
/// `missions_done`, `waited_s` and `waits`); an SVG of every forklift's run on request. Exit 0 when every forklift did
/// all its missions without touching anything, 1 otherwise, 2 for bad input.
pub fn fleet(dataflow: &Path, cfg: &stack::FleetSim, json: bool, svg: Option<&Path>) -> u8 {
    let registry = crate::registry();
    let df = match Dataflow::load(dataflow, &registry) {
        Ok(df) => df,
        Err(e) => return crate::exit::report(&e),
    };
    if !(cfg.time_limit_s.is_finite() && cfg.time_limit_s > 0.0) {
        eprintln!("error: --time-limit must be positive");
        return exit::BAD_INPUT;
    }
    let run = match stack::run_fleet(&df, &registry, cfg) {
        Ok(r) => r,
        Err(e) => return crate::exit::report(&e),
    };
    if let Some(e) = &run.error {
        eprintln!("fleet: {e}");
    }
    if let Some(p) = svg {
        let lanes: Vec<(&str, &sim::Scenario, &sim::Trace)> = run
            .forklifts
            .iter()
            .filter_map(|f| {
                f.world
                    .as_ref()
                    .map(|w| (f.robot.as_str(), &f.scenario, w.trace()))
            })
            .collect();
        if let Err(e) = std::fs::write(p, sim::render::render_fleet_svg(&lanes)) {
            eprintln!("error: {}: {e}", p.display());
            return exit::FAILED;
        }
        if !json {
            eprintln!("picture: {}", p.display());
        }
    }
    if json {
        for f in &run.forklifts {
            let mut v = match serde_json::to_value(&f.report) {
                Ok(v) => v,
                Err(e) => {
                    eprintln!("error: {e}");
                    continue;
                }
            };
            if let Some(o) = v.as_object_mut() {
                o.insert("robot".into(), f.robot.clone().into());
                o.insert("missions".into(), f.missions.into());
                o.insert("missions_done".into(), f.missions_done.into());
                let waited: f64 = f.waits.iter().map(|w| w.wait_s).sum();
                o.insert("waited_s".into(), waited.into());
                o.insert(
                    "waits".into(),
                    serde_json::to_value(&f.waits).unwrap_or_default(),
                );
            }
            println!("{v}");
        }
    } else {
        let runs: Vec<ScenarioRun> = run
            .forklifts
            .iter()
            .map(|f| {
                let mut report = f.report.clone();
                report.scenario = f.robot.clone();
                ScenarioRun {
                    report,
                    world: None,
                    ticks: 0,
                    error: None,
                }
            })
            .collect();
        print!("{}", table(&runs));
        for f in &run.forklifts {
            let waited: f64 = f.waits.iter().map(|w| w.wait_s).sum();
            let longest = f.waits.iter().max_by(|a, b| a.wait_s.total_cmp(&b.wait_s));
            match longest {
                Some(w) => println!(
                    "{}: waited {waited:.1} s in {} stops; the longest {w}",
                    f.robot,
                    f.waits.len(),
                ),
                None => println!("{}: never waited", f.robot),
            }
        }
        println!(
            "fleet: {:.1} s of sim time; the closest two forklifts came: {:.2} m",
            run.sim_time_s, run.min_gap_m
        );
    }
    if run.forklifts.iter().all(|f| f.report.success) {
        exit::OK
    } else {
        exit::FAILED
    }
}
