//! `forkflow record`, `forkflow replay`, and the recording of `forkflow sim --record`.

use std::path::Path;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use msgs::Msg;
use runtime::recording::RecordingWriter;
use runtime::watch::split_key;
use stack::replay::{NodeReplay, ReplayError, replay_file};

use crate::exit;

/// `forkflow record`: every output of the robot(s) reachable through `endpoint` (or only
/// `topics`, as `node/output`) into `out`, until Ctrl-C, `for_s`, or the run's end.
pub fn record(
    out: &Path,
    endpoint: &str,
    robot: Option<&str>,
    topics: &[String],
    for_s: Option<f64>,
) -> u8 {
    for t in topics {
        if t.split('/').count() != 2 || t.contains(['*', '$', '#', '?']) {
            eprintln!("error: --topics {t}: expected `node/output` (e.g. `bridge/pose`)");
            return exit::BAD_INPUT;
        }
    }
    if let Some(s) = for_s
        && !(s.is_finite() && s > 0.0)
    {
        eprintln!("error: --for {s}: must be a positive number of seconds");
        return exit::BAD_INPUT;
    }
    // The recorder gives way to the graph it records: when both want the CPU, the control
    // loop's processes go first (the recording is buffered, never the loop). Set before zenoh
    // starts its threads, which inherit it.
    runtime::background_thread();
    let w = match crate::watch::connect(endpoint) {
        Ok(w) => w,
        Err(code) => return code,
    };
    let (outputs, ended) = match (
        w.subscribe_outputs(robot),
        w.subscribe(&runtime::report_key(robot.unwrap_or("*"))),
    ) {
        (Ok(a), Ok(b)) => (a, b),
        (Err(e), _) | (_, Err(e)) => {
            eprintln!("error: {e}");
            return exit::FAILED;
        }
    };
    let mut writer = match RecordingWriter::create(out) {
        Ok(w) => w,
        Err(e) => {
            eprintln!("error: {e}");
            return exit::BAD_INPUT;
        }
    };
    let stop = runtime::node::stop_flag();
    let started = Instant::now();
    let until = for_s.map(|s| started + Duration::from_secs_f64(s));
    let mut next_progress = started + Duration::from_secs(1);
    let mut malformed = 0u64;
    let (mut first_s, mut last_s) = (f64::INFINITY, 0.0f64);
    let why = loop {
        if stop.load(Ordering::Relaxed) {
            break "interrupted";
        }
        if until.is_some_and(|u| Instant::now() >= u) {
            break "--for elapsed";
        }
        if ended.next(Duration::ZERO).is_some() {
            // The run ended: take what is still queued, then stop.
            while let Some(seen) = outputs.next(Duration::from_millis(200)) {
                if let Err(code) = keep(&mut writer, &seen, topics, &mut malformed) {
                    return code;
                }
            }
            break "the run ended";
        }
        if let Some(seen) = outputs.next(Duration::from_millis(100)) {
            if let Ok(m) = &seen.msg {
                let t = m.header().stamp_ns as f64 * 1e-9;
                first_s = first_s.min(t);
                last_s = last_s.max(t);
            }
            if let Err(code) = keep(&mut writer, &seen, topics, &mut malformed) {
                return code;
            }
        }
        if Instant::now() >= next_progress {
            eprintln!(
                "recording: {} messages on {} topics",
                writer.messages(),
                writer.channels()
            );
            next_progress += Duration::from_secs(1);
        }
    };
    let (n, k) = (writer.messages(), writer.channels());
    match writer.finish() {
        Ok(path) => {
            let span = if n > 0 {
                format!(", graph time {first_s:.2}–{last_s:.2} s")
            } else {
                String::new()
            };
            println!(
                "wrote {}: {n} messages on {k} topics{span} ({why}; {malformed} malformed dropped)",
                path.display()
            );
            if n == 0 {
                eprintln!(
                    "warning: nothing was recorded (no robot publishing through {endpoint}?)"
                );
            }
            exit::OK
        }
        Err(e) => {
            eprintln!("error: {e}");
            exit::FAILED
        }
    }
}

fn keep(
    writer: &mut RecordingWriter,
    seen: &runtime::watch::Seen,
    topics: &[String],
    malformed: &mut u64,
) -> Result<(), u8> {
    let Some((_, node, output)) = split_key(&seen.key) else {
        return Ok(());
    };
    if !topics.is_empty() && !topics.iter().any(|t| *t == format!("{node}/{output}")) {
        return Ok(());
    }
    match &seen.msg {
        Ok(m) => writer.write(&seen.key, m).map_err(|e| {
            eprintln!("error: {e}");
            exit::FAILED
        }),
        Err(_) => {
            *malformed += 1;
            Ok(())
        }
    }
}

/// Records an in-process run: the observer of `forkflow sim --record`.
pub struct SimRecorder {
    robot: String,
    writer: Option<RecordingWriter>,
    error: Option<String>,
}

impl SimRecorder {
    /// Starts recording robot `robot`'s run into `out`.
    pub fn create(out: &Path, robot: &str) -> Result<SimRecorder, String> {
        Ok(SimRecorder {
            robot: robot.to_string(),
            writer: Some(RecordingWriter::create(out)?),
            error: None,
        })
    }

    /// Completes the file: `(messages, topics)`.
    pub fn finish(mut self) -> Result<(u64, usize), String> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        let w = self.writer.take().ok_or("no recording")?;
        let (n, k) = (w.messages(), w.channels());
        w.finish()?;
        Ok((n, k))
    }
}

impl flow::Observer for SimRecorder {
    fn on_message(&mut self, _tick: u64, node: &str, output: &str, msg: &Msg) {
        if self.error.is_some() {
            return;
        }
        if let Some(w) = &mut self.writer
            && let Err(e) = w.write(&format!("forkflow/{}/{node}/{output}", self.robot), msg)
        {
            self.error = Some(e);
        }
    }
}

/// `forkflow replay`.
pub fn replay(
    recording: &Path,
    dataflow: Option<&Path>,
    bridge: &str,
    robot: Option<&str>,
    allow_active: bool,
    json: bool,
) -> u8 {
    match replay_file(recording, dataflow, bridge, robot, allow_active) {
        Ok(r) => {
            let all = r.identical == r.recorded
                && r.recorded > 0
                && r.nodes.iter().all(NodeReplay::exact);
            if json {
                println!("{}", serde_json::to_string(&r).unwrap_or_default());
            } else {
                println!(
                    "replayed {} ticks of robot `{}`: {} of {} recorded commands reproduced bit for bit ({} produced)",
                    r.ticks, r.robot, r.identical, r.recorded, r.replayed
                );
                if r.mode == "lockstep" && r.close != r.identical {
                    println!(
                        "  {} of {} within {} m/s and {} rad/s",
                        r.close,
                        r.recorded,
                        stack::replay::CLOSE_MPS,
                        stack::replay::CLOSE_RPS
                    );
                }
                if r.mode == "traced" {
                    println!(
                        "  as a stack in place of the bridge: {} inputs fed what the replayed nodes sent, {} as recorded (the bridge's, or whole in a trace)",
                        r.fed_replayed, r.fed_recorded
                    );
                }
                for n in &r.nodes {
                    println!(
                        "  {:<10} {:>6} trace events: {} of {} outputs reproduced ({} produced){}{}{}",
                        n.node,
                        n.events,
                        n.identical,
                        n.recorded,
                        n.replayed,
                        if n.starts > 1 {
                            format!(", {} starts", n.starts)
                        } else {
                            String::new()
                        },
                        if n.errors > 0 {
                            format!(", {} operator errors", n.errors)
                        } else {
                            String::new()
                        },
                        if n.lost > 0 {
                            format!(
                                ", {} sent after a killed life's last flush (not compared)",
                                n.lost
                            )
                        } else {
                            String::new()
                        }
                    );
                }
                if let Some(d) = &r.first_difference {
                    println!("first difference: {d}");
                }
            }
            if all { exit::OK } else { exit::FAILED }
        }
        Err(ReplayError::Graph(d)) => exit::report(&d),
        Err(ReplayError::BadInput(e)) => {
            eprintln!("error: {e}");
            exit::BAD_INPUT
        }
        Err(ReplayError::Failed(e)) => {
            eprintln!("error: {e}");
            exit::FAILED
        }
    }
}
