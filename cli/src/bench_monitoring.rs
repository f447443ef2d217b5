//! `forkflow bench monitoring`: what watching costs the control loop. The same graph runs four
//! times, one after the other in one invocation: with nobody watching, with `forkflow monitor`
//! attached over zenoh, with `forkflow record` attached (every output encoded, sent and
//! written), and as `forkflow run --record` (every output and every node's trace, nothing
//! dropped: the recording that replays exactly); each run's bridge measures its loop (scan →
//! command) and the four are printed side by side, with the p99 of each against the unwatched
//! one.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::exit;

/// One run's loop latency.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Row {
    /// `none`, `monitor`, `record` or `traced` (`forkflow run --record`).
    pub mode: &'static str,
    /// Median, µs.
    pub p50_us: f64,
    /// 99th percentile, µs.
    pub p99_us: f64,
    /// Loops measured, all rounds.
    pub loops: u64,
    /// Runs of this mode (the figures are the medians over them).
    pub rounds: usize,
}

/// Reads `loop latency → cmd  p50 X µs, p99 Y µs, max Z µs (N loops)` from `forkflow run`'s output.
pub(crate) fn parse_loop(out: &str) -> Option<(f64, f64, u64)> {
    let line = out.lines().find(|l| l.contains("loop latency → cmd"))?;
    let words: Vec<&str> = line.split_whitespace().collect();
    let after = |w: &str| -> Option<f64> {
        let i = words.iter().position(|x| *x == w)?;
        words.get(i + 1)?.parse().ok()
    };
    let loops = words
        .iter()
        .find_map(|w| w.strip_prefix('('))
        .and_then(|n| n.parse().ok())?;
    Some((after("p50")?, after("p99")?, loops))
}

/// Keeps `args` running against the run's router: started again while it exits at once (the
/// router is not up yet); stopped by the caller.
fn attach(program: &Path, args: &[String], until: Instant) -> Option<Child> {
    while Instant::now() < until {
        let mut c = Command::new(program)
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .ok()?;
        std::thread::sleep(Duration::from_millis(300));
        match c.try_wait() {
            Ok(None) => return Some(c),
            _ => std::thread::sleep(Duration::from_millis(100)),
        }
    }
    None
}

/// What every benchmark of whole runs checks first (a pace above 0, a round at least) and the
/// program it runs them with (this one); the exit code to give up with otherwise.
pub(crate) fn runs_program(speed: f64, rounds: usize) -> Result<std::path::PathBuf, u8> {
    if !(speed.is_finite() && speed > 0.0) || rounds == 0 {
        eprintln!("error: --speed must be a positive number and --rounds at least 1");
        return Err(exit::BAD_INPUT);
    }
    std::env::current_exe().map_err(|e| {
        eprintln!("error: cannot find the forkflow program: {e}");
        exit::FAILED
    })
}

/// One mode's figures over its runs `(mode, p50, p99, loops)`: the medians of the p50s and the
/// p99s, and the loops of all of them.
pub(crate) fn mode_figures(runs: &[(&str, f64, f64, u64)], mode: &str) -> (f64, f64, u64) {
    let of: Vec<_> = runs.iter().filter(|r| r.0 == mode).collect();
    let median = |xs: Vec<f64>| stack::bench::sim::median(&xs).unwrap_or(0.0);
    (
        median(of.iter().map(|r| r.1).collect()),
        median(of.iter().map(|r| r.2).collect()),
        of.iter().map(|r| r.3).sum(),
    )
}

/// `forkflow bench monitoring`.
pub fn run(dataflow: &Path, speed: f64, rounds: usize, json: bool) -> u8 {
    let program = match runs_program(speed, rounds) {
        Ok(p) => p,
        Err(code) => return code,
    };
    let df = match crate::graph::load(dataflow) {
        Ok(df) => df,
        Err(code) => return code,
    };
    let machine = if df.machines().len() == 1 {
        &df.machines()[0]
    } else {
        eprintln!("error: the monitoring benchmark runs a graph of one machine");
        return exit::BAD_INPUT;
    };
    let Some(endpoint) = runtime::router_endpoint(machine) else {
        eprintln!(
            "error: machine `{}` has no zenoh endpoint to watch through",
            machine.name
        );
        return exit::BAD_INPUT;
    };
    let rec = match transport::private::runtime_dir() {
        Ok(d) => d.join(format!("bench-{}.mcap", std::process::id())),
        Err(e) => {
            eprintln!("error: {e}");
            return exit::FAILED;
        }
    };
    // (mode, the watcher to attach, what `forkflow run` is given besides).
    let modes: [(&'static str, Vec<String>, Vec<String>); 4] = [
        ("none", vec![], vec![]),
        (
            "monitor",
            vec!["monitor".into(), "--connect".into(), endpoint.clone()],
            vec![],
        ),
        (
            "record",
            vec![
                "record".into(),
                rec.to_string_lossy().into_owned(),
                "--connect".into(),
                endpoint.clone(),
            ],
            vec![],
        ),
        (
            "traced",
            vec![],
            vec!["--record".into(), rec.to_string_lossy().into_owned()],
        ),
    ];
    let mut runs: Vec<(&'static str, f64, f64, u64)> = Vec::new();
    // Rounds of the modes in turn, so a drift of the machine's load hits them all.
    for (round, (mode, args, run_args)) in
        (0..rounds).flat_map(|r| modes.iter().map(move |m| (r, m)))
    {
        let how = match *mode {
            "traced" => "recorded for replay (`run --record`)".to_string(),
            m => format!("with {m} attached"),
        };
        eprintln!(
            "bench monitoring: round {}/{rounds}: running {} {how} …",
            round + 1,
            dataflow.display()
        );
        let started = Instant::now();
        let run = Command::new(&program)
            .arg("run")
            .arg(dataflow)
            .args(["--speed", &speed.to_string()])
            .args(run_args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn();
        let run = match run {
            Ok(c) => c,
            Err(e) => {
                eprintln!("error: cannot start `forkflow run`: {e}");
                return exit::FAILED;
            }
        };
        let mut watcher = if args.is_empty() {
            None
        } else {
            let w = attach(&program, args, started + Duration::from_secs(20));
            if w.is_none() {
                eprintln!(
                    "error: `forkflow {}` could not attach to {endpoint}",
                    args[0]
                );
            }
            w
        };
        let out = match run.wait_with_output() {
            Ok(o) => String::from_utf8_lossy(&o.stdout).into_owned(),
            Err(e) => {
                eprintln!("error: {e}");
                return exit::FAILED;
            }
        };
        if let Some(w) = &mut watcher {
            // SAFETY: kill(2) on our own unreaped child.
            unsafe { libc::kill(w.id() as libc::pid_t, libc::SIGTERM) };
            let _ = w.wait();
        }
        let _ = std::fs::remove_file(&rec);
        let Some((p50, p99, loops)) = parse_loop(&out) else {
            eprintln!("error: the run with {mode} attached reported no loop latency:\n{out}");
            return exit::FAILED;
        };
        runs.push((mode, p50, p99, loops));
    }
    let rows: Vec<Row> = modes
        .iter()
        .map(|(mode, _, _)| {
            let (p50_us, p99_us, loops) = mode_figures(&runs, mode);
            Row {
                mode,
                p50_us,
                p99_us,
                loops,
                rounds,
            }
        })
        .collect();
    let base = rows[0].p99_us.max(1.0);
    if json {
        for r in &rows {
            println!("{}", serde_json::to_string(r).unwrap_or_default());
        }
    } else {
        println!(
            "the control loop (scan → command) at --speed {speed}, median of {rounds} run(s) each:"
        );
        println!(
            "{:<9} {:>9} {:>9} {:>8} {:>12}",
            "watching", "p50 µs", "p99 µs", "loops", "p99 vs none"
        );
        for r in &rows {
            println!(
                "{:<9} {:>9.0} {:>9.0} {:>8} {:>11.2}×",
                r.mode,
                r.p50_us,
                r.p99_us,
                r.loops,
                r.p99_us / base
            );
        }
        println!("goal: a remote subscriber adds under 10 % to the loop's p99");
    }
    exit::OK
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_loop_line_of_a_run_is_read() {
        let out = "success: …\n  loop latency → cmd     p50 1593 µs, p99 5398 µs, max 9757 µs (519 loops)\n  loop latency → path    p50 1 µs, p99 2 µs, max 3 µs (4 loops)\n";
        assert_eq!(parse_loop(out), Some((1593.0, 5398.0, 519)));
        assert_eq!(parse_loop("no such line"), None);
    }
}
