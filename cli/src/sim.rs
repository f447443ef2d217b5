//! `forkflow sim`: scenarios through the whole graph, in process, as fast as the CPU allows; the
//! paper's Table 1 for the runs, a JSON line per scenario, a picture and a trace on request.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use config::Diagnostics;
use flow::Dataflow;
use sim::generate::{Case, Family, Shape};
use sim::{Report, Scenario};
use stack::{ScenarioRun, run_scenario};

use crate::exit;

/// What `forkflow sim` was asked.
#[derive(Debug, Clone)]
pub struct SimArgs {
    /// Scenario files.
    pub scenarios: Vec<PathBuf>,
    /// Instead of files (or besides them): this many cases of a generated family.
    pub random: Option<(usize, Family)>,
    /// With `random`: write each generated case's file into this folder first.
    pub save: Option<PathBuf>,
    /// Scenarios run at once (the results are the same, printed in order).
    pub jobs: usize,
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

/// One scenario to run: from a file, or a generated case.
struct Job {
    scenario: Scenario,
    case: Option<Case>,
}

/// How one scenario's run went, ready to be reported in order.
struct Done {
    run: ScenarioRun,
    /// Lines for stderr, in order (its error, the picture written).
    notes: Vec<String>,
}

/// `forkflow sim SCENARIO --export-map FILE.yaml`: the world's site map as a Nav2 map.
pub fn export_map(scenarios: &[std::path::PathBuf], yaml: &std::path::Path) -> u8 {
    let [path] = scenarios else {
        eprintln!(
            "error: --export-map takes one scenario (got {})",
            scenarios.len()
        );
        return exit::BAD_INPUT;
    };
    let scenario = match Scenario::load(path) {
        Ok(s) => s,
        Err(d) => return crate::exit::report(&d),
    };
    let written = stack::scenario::site_map(&sim::World::new(&scenario))
        .and_then(|m| localization::map::write(&m, yaml).map_err(|e| e.to_string()));
    match written {
        Ok(()) => {
            eprintln!(
                "wrote {} (the static world of {}, {} m cells)",
                yaml.display(),
                path.display(),
                stack::scenario::SITE_MAP_RESOLUTION_M
            );
            exit::OK
        }
        Err(e) => {
            eprintln!("error: --export-map {}: {e}", yaml.display());
            exit::BAD_INPUT
        }
    }
}

/// Runs the command; returns the exit code.
pub fn run(args: &SimArgs) -> u8 {
    if args.jobs == 0 {
        eprintln!("error: --jobs must be at least 1");
        return exit::BAD_INPUT;
    }
    // Everything is checked before anything runs.
    let mut errors = Vec::new();
    let mut jobs = Vec::new();
    for p in &args.scenarios {
        match Scenario::load(p) {
            Ok(scenario) => jobs.push(Job {
                scenario,
                case: None,
            }),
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
    if let Some((n, family)) = &args.random {
        for k in 0..*n as u64 {
            let case = family.case(k);
            jobs.push(Job {
                scenario: case.scenario(),
                case: Some(case),
            });
        }
        if let Some(dir) = &args.save
            && let Err(e) = save_cases(dir, &jobs)
        {
            eprintln!("error: --save {}: {e}", dir.display());
            return exit::BAD_INPUT;
        }
    }

    let several = jobs.len() > 1;
    let bar = (several && std::io::stderr().is_terminal()).then(|| {
        let b = indicatif::ProgressBar::new(jobs.len() as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} {msg}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    });
    let workers = args.jobs.min(jobs.len()).max(1);
    let mut runs: Vec<ScenarioRun> = Vec::new();
    let mut failed = 0usize;
    // Each scenario in its own lockstep run (deterministic: the same whatever runs beside it),
    // on `workers` threads; reported in the order given as each one's turn comes.
    let next = std::sync::atomic::AtomicUsize::new(0);
    let stop = std::sync::atomic::AtomicBool::new(false);
    let (tx, rx) = std::sync::mpsc::channel::<(usize, Result<Done, u8>)>();
    let code = std::thread::scope(|scope| {
        for _ in 0..workers {
            let (tx, next, stop, jobs, df, registry) =
                (tx.clone(), &next, &stop, &jobs, &df, &registry);
            scope.spawn(move || {
                use std::sync::atomic::Ordering::Relaxed;
                while !stop.load(Relaxed) {
                    let k = next.fetch_add(1, Relaxed);
                    let Some(job) = jobs.get(k) else { break };
                    if tx
                        .send((k, run_one(args, df, registry, &job.scenario, several)))
                        .is_err()
                    {
                        break;
                    }
                }
            });
        }
        drop(tx);
        let mut waiting: std::collections::BTreeMap<usize, Result<Done, u8>> = Default::default();
        let mut turn = 0;
        for (k, done) in rx {
            if let Some(b) = &bar {
                b.inc(1);
            }
            waiting.insert(k, done);
            while let Some(done) = waiting.remove(&turn) {
                let job = &jobs[turn];
                turn += 1;
                let done = match done {
                    Ok(d) => d,
                    Err(code) => {
                        stop.store(true, std::sync::atomic::Ordering::Relaxed);
                        return Some(code);
                    }
                };
                for line in &done.notes {
                    match &bar {
                        Some(b) => b.println(line),
                        None => eprintln!("{line}"),
                    }
                }
                if !done.run.report.success {
                    failed += 1;
                }
                if let Some(b) = &bar {
                    b.set_message(if failed > 0 {
                        format!("{failed} failed so far")
                    } else {
                        String::new()
                    });
                } else if several && !args.json && args.random.is_none() {
                    eprintln!("ran {} …", job.scenario.name);
                }
                if args.json {
                    json_line(&done.run.report, job.case.as_ref());
                }
                runs.push(done.run);
            }
        }
        None
    });
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    if let Some(code) = code {
        return code;
    }
    if !args.json {
        match &args.random {
            Some((_, family)) => print!("{}", random_summary(family, &jobs, &runs, args)),
            None => print!("{}", table(&runs)),
        }
    }
    if runs.iter().all(|r| r.report.success) {
        exit::OK
    } else {
        exit::FAILED
    }
}

/// One scenario through the graph, its picture, trace and recording written: what to report,
/// or the exit code that ends the command (said why on stderr).
fn run_one(
    args: &SimArgs,
    df: &Dataflow,
    registry: &flow::Registry,
    s: &Scenario,
    several: bool,
) -> Result<Done, u8> {
    let mut recorder = match &args.record {
        Some(p) => {
            match crate::record::SimRecorder::create(&per_scenario(p, &s.name, several), df.robot())
            {
                Ok(r) => Some(r),
                Err(e) => {
                    eprintln!("error: {e}");
                    return Err(exit::BAD_INPUT);
                }
            }
        }
        None => None,
    };
    let run = match &mut recorder {
        Some(r) => run_scenario(df, registry, s, r),
        None => run_scenario(
            df,
            registry,
            s,
            &mut |_: u64, _: &str, _: &str, _: &msgs::Msg| {},
        ),
    };
    let run = match run {
        Ok(r) => r,
        Err(e) => return Err(crate::exit::report(&e)),
    };
    if let Some(r) = recorder
        && let Err(e) = r.finish()
    {
        eprintln!("error: {e}");
        return Err(exit::FAILED);
    }
    let mut notes = Vec::new();
    if let Some(e) = &run.error {
        notes.push(format!("{}: {e}", s.name));
    }
    match write_outputs(args, s, &run, several) {
        Ok(Some(picture)) if !args.json => notes.push(format!("picture: {}", picture.display())),
        Ok(_) => {}
        Err(e) => {
            eprintln!("error: {e}");
            return Err(exit::FAILED);
        }
    }
    // The world (its whole trace) and the nodes' per-tick times are not needed past the picture,
    // the trace and the table: a batch of a thousand keeps only the reports.
    let run = ScenarioRun {
        world: None,
        compute: Vec::new(),
        ..run
    };
    Ok(Done { run, notes })
}

/// A scenario's JSON line: its report, and for a generated case what it was drawn to test
/// (`"generated": {"name", "narrowest_gap_m", "closed", "loaded", "shape", "moving_box"}`).
fn json_line(report: &Report, case: Option<&Case>) {
    let mut v = match serde_json::to_value(report) {
        Ok(v) => v,
        Err(e) => {
            eprintln!("error: {e}");
            return;
        }
    };
    if let (Some(o), Some(c)) = (v.as_object_mut(), case) {
        o.insert(
            "generated".into(),
            serde_json::to_value(c).unwrap_or_default(),
        );
    }
    println!("{v}");
}

/// Writes each generated case's scenario file into `dir` (made if missing), before anything runs.
fn save_cases(dir: &Path, jobs: &[Job]) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| e.to_string())?;
    for c in jobs.iter().filter_map(|j| j.case.as_ref()) {
        let p = dir.join(format!("{}.yml", c.name));
        std::fs::write(&p, &c.yaml).map_err(|e| format!("{}: {e}", p.display()))?;
    }
    Ok(())
}

/// Writes the picture and the trace asked for; the picture's path, if one was written.
fn write_outputs(
    args: &SimArgs,
    s: &Scenario,
    run: &ScenarioRun,
    several: bool,
) -> Result<Option<PathBuf>, String> {
    let Some(world) = &run.world else {
        return Ok(None);
    };
    let mut picture = None;
    if let Some(p) = &args.svg {
        let p = per_scenario(p, &s.name, several);
        std::fs::write(&p, sim::render_svg(s, world.trace()))
            .map_err(|e| format!("{}: {e}", p.display()))?;
        picture = Some(p);
    }
    if let Some(p) = &args.csv {
        let p = per_scenario(p, &s.name, several);
        std::fs::write(&p, sim::write_csv(world.trace()))
            .map_err(|e| format!("{}: {e}", p.display()))?;
    }
    Ok(picture)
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
        ("back-outs", |r| r.report.recoveries.len().to_string()),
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

/// The buckets of the narrowest gap a generated case leaves, m: from each lower bound up to the
/// next.
const GAP_BUCKETS: &[(f64, &str)] = &[
    (1.2, "1.2 m"),
    (1.3, "1.3 m"),
    (1.4, "1.4 m"),
    (1.5, "1.5 m"),
    (1.6, "1.6–1.7 m"),
    (1.8, "≥ 1.8 m"),
];

/// What `forkflow sim --random` prints instead of the table: the runs by narrowest gap (the
/// closed cases apart), by kind, and the failed ones by name with how to rerun them.
fn random_summary(family: &Family, jobs: &[Job], runs: &[ScenarioRun], args: &SimArgs) -> String {
    let cases: Vec<(&Case, &Report)> = jobs
        .iter()
        .zip(runs)
        .filter_map(|(j, r)| j.case.as_ref().map(|c| (c, &r.report)))
        .collect();
    let count = |f: &dyn Fn(&Case, &Report) -> bool| cases.iter().filter(|(c, r)| f(c, r)).count();
    let feasible = count(&|c, _| !c.closed);
    let reached = count(&|c, r| !c.closed && r.success);
    let closed = cases.len() - feasible;
    let stopped = count(&|c, r| c.closed && r.success);
    let collisions: u64 = cases.iter().map(|(_, r)| r.collisions).sum();
    let violations: u64 = cases.iter().map(|(_, r)| r.corridor_violations).sum();
    let pct = |a: usize, b: usize| {
        if b == 0 {
            "—".to_string()
        } else {
            format!("{:.1} %", 100.0 * a as f64 / b as f64)
        }
    };
    let mut s = format!(
        "{} generated corridors (family seed {}, narrowest gap from {:.2} m): {reached} of {feasible} feasible reached the goal ({}), {stopped} of {closed} closed stopped safely; {collisions} collision steps, {violations} corridor violations\n\n",
        cases.len(),
        family.seed,
        family.min_gap_m,
        pct(reached, feasible),
    );
    s += "narrowest gap   cases   reached   failed\n";
    for (i, (lo, label)) in GAP_BUCKETS.iter().enumerate() {
        let hi = GAP_BUCKETS.get(i + 1).map_or(f64::INFINITY, |b| b.0);
        let inside =
            |c: &Case| !c.closed && c.narrowest_gap_m >= lo - 1e-9 && c.narrowest_gap_m < hi - 1e-9;
        let n = count(&|c, _| inside(c));
        if n == 0 {
            continue;
        }
        let ok = count(&|c, r| inside(c) && r.success);
        s += &format!("{label:<14} {n:>6} {ok:>9} {:>8}\n", n - ok);
    }
    if closed > 0 {
        s += &format!(
            "{:<14} {closed:>6} {stopped:>9} {:>8}\n",
            "closed",
            closed - stopped
        );
    }
    type Kind = (&'static str, fn(&Case) -> bool);
    let kinds: [Kind; 5] = [
        ("straight", |c| c.shape == Shape::Straight),
        ("bend", |c| c.shape == Shape::Bend),
        ("L-shaped", |c| c.shape == Shape::L),
        ("loaded", |c| c.loaded),
        ("moving box", |c| c.moving_box),
    ];
    let by: Vec<String> = kinds
        .iter()
        .map(|(name, f)| {
            let n = count(&|c, _| f(c));
            let bad = count(&|c, r| f(c) && !r.success);
            format!("{name} {n} ({bad} failed)")
        })
        .collect();
    s += &format!("\nby kind: {}\n", by.join(", "));
    if closed > 0 {
        s += "closed: a gap narrower than the truck; stopping safely short of it is the success\n";
    }
    let touched = |r: &Report| r.collisions > 0 || r.corridor_violations > 0;
    let failures: Vec<&(&Case, &Report)> = cases.iter().filter(|(_, r)| !r.success).collect();
    if !failures.is_empty() {
        s += "\nfailed (those that touched something first):\n";
        let mut ordered = failures.clone();
        ordered.sort_by_key(|(_, r)| !touched(r));
        for (c, r) in ordered {
            let marks = if touched(r) {
                format!(
                    "; {} collision steps, {} corridor violations",
                    r.collisions, r.corridor_violations
                )
            } else {
                String::new()
            };
            s += &format!(
                "  {} ({:?}{}, narrowest gap {:.2} m): {}{marks}\n",
                c.name,
                c.shape,
                if c.loaded { ", loaded" } else { "" },
                c.narrowest_gap_m,
                r.reason
            );
        }
        s += &match &args.save {
            Some(d) => format!(
                "rerun one by name: forkflow sim {}/<name>.yml --svg run.svg\n",
                d.display()
            ),
            None => "rerun one by name: add --save DIR to write their files, then forkflow sim DIR/<name>.yml --svg run.svg\n".to_string(),
        };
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
                    compute: Vec::new(),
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
