//! What the command-line tests share: the repository, running `forkflow`, its JSON line.
#![allow(dead_code)] // each test file uses its own part

use std::path::{Path, PathBuf};
use std::process::Command;

/// The repository's root (the tests run `forkflow` from there).
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The development CA the tests' runs use (`FORKFLOW_DEV_CA`): made by the first run that needs
/// it, like a user's first run, but in the build's own folder rather than the user's home.
pub fn dev_ca() -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join("dev-ca")
}

/// Runs `forkflow <args>` in the repository's root: (exit code, stdout, stderr).
pub fn forkflow(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_forkflow"))
        .env("FORKFLOW_DEV_CA", dev_ca())
        .args(args)
        .current_dir(root())
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A scenario's goal `(x, y)`, from its file's `goal: [x, y]` line.
pub fn goal_of(scenario: &str) -> (f64, f64) {
    let text = std::fs::read_to_string(root().join(scenario)).unwrap();
    let line = text.lines().find_map(|l| l.strip_prefix("goal:")).unwrap();
    let v: Vec<f64> = serde_json::from_str(line.trim()).unwrap();
    (v[0], v[1])
}

/// The first line of `out` that is a JSON object, parsed.
pub fn json_line(out: &str) -> serde_json::Value {
    let line = out
        .lines()
        .find(|l| l.starts_with('{'))
        .unwrap_or_else(|| panic!("no JSON line in:\n{out}"));
    serde_json::from_str(line).unwrap()
}

/// A copy of the shipped dataflow `src` as robot `robot`, scenario paths made absolute, with
/// `edits` (from, to) applied; written under the test's temporary directory.
pub fn variant(src: &str, robot: &str, edits: &[(&str, String)]) -> PathBuf {
    let text = std::fs::read_to_string(root().join(src)).unwrap();
    let scenarios = root().join("sim/scenarios/");
    let scenarios = scenarios.to_string_lossy();
    let mut text = text
        .replace("robot: forklift-1", &format!("robot: {robot}"))
        .replace(
            "scenario: ../sim/scenarios/",
            &format!("scenario: {scenarios}"),
        )
        .replace(
            "scenario: sim/scenarios/",
            &format!("scenario: {scenarios}"),
        );
    for (from, to) in edits {
        assert!(text.contains(from), "`{from}` not in {src}");
        text = text.replace(from, to);
    }
    let path = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("{robot}.yml"));
    std::fs::write(&path, text).unwrap();
    path
}

/// `dataflow.yml` as robot `<prefix>-<pid>` on a free loopback port: (robot, its router's
/// endpoint, the dataflow file).
pub fn default_graph(prefix: &str) -> (String, String, PathBuf) {
    let robot = format!("{prefix}-{}", std::process::id());
    let endpoint = format!("tls/127.0.0.1:{}", free_port());
    let dataflow = variant(
        "dataflow.yml",
        &robot,
        &[("tls/127.0.0.1:7457", endpoint.clone())],
    );
    (robot, endpoint, dataflow)
}

/// `forkflow replay RECORDING --json` gives every recorded output again, byte for byte (more
/// than `at_least` of them); its report.
pub fn assert_replays_identically(recording: &str, at_least: u64) -> serde_json::Value {
    let (code, out, err) = forkflow(&["replay", recording, "--json"]);
    assert_eq!(code, 0, "{out}{err}");
    let r = json_line(&out);
    let n = r["recorded"].as_u64().unwrap();
    assert!(n > at_least, "{r}");
    assert_eq!(r["identical"], n, "{r}");
    assert_eq!(r["first_difference"], serde_json::Value::Null, "{r}");
    r
}

/// `forkflow run FILE --speed SPEED ARGS` in the background, its output kept.
pub fn spawn_run(path: &str, speed: &str, args: &[&str]) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_forkflow"))
        .env("FORKFLOW_DEV_CA", dev_ca())
        .args(["run", path, "--speed", speed])
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits for a [`spawn_run`] to end: its exit code, stdout and stderr.
pub fn finish(run: std::process::Child) -> (Option<i32>, String, String) {
    let o = run.wait_with_output().unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// The pid of the process whose command line holds `words`, once it runs (30 s at most).
pub fn wait_for(words: &[&str]) -> u32 {
    let t0 = std::time::Instant::now();
    loop {
        if let Some(&pid) = pids_running(words).first() {
            return pid;
        }
        assert!(
            t0.elapsed() < std::time::Duration::from_secs(30),
            "{words:?} never started"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// Kills (`-9`) the process whose command line holds `words` once it has run for `after`, then
/// waits for `run` to end: its exit code, stdout and stderr.
pub fn kill_mid_run(
    run: std::process::Child,
    words: &[&str],
    after: std::time::Duration,
) -> (Option<i32>, String, String) {
    let pid = wait_for(words);
    std::thread::sleep(after);
    assert!(kill(pid), "{words:?} could not be killed");
    finish(run)
}

/// `kill -9 PID`; whether it was sent.
pub fn kill(pid: u32) -> bool {
    Command::new("kill")
        .args(["-9", &pid.to_string()])
        .status()
        .is_ok_and(|s| s.success())
}

/// A TCP port of 127.0.0.1 that was free a moment ago.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// The processes whose command line holds `words` in a row (from `/proc`).
pub fn pids_running(words: &[&str]) -> Vec<u32> {
    let mut found = Vec::new();
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return found;
    };
    for e in dir.flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else {
            continue;
        };
        let Ok(raw) = std::fs::read(e.path().join("cmdline")) else {
            continue;
        };
        let args: Vec<&[u8]> = raw.split(|b| *b == 0).collect();
        if args
            .windows(words.len())
            .any(|w| w.iter().zip(words).all(|(a, b)| *a == b.as_bytes()))
        {
            found.push(pid);
        }
    }
    found
}

/// A third-party npm client of the tests (`cli/tests/clients/<name>`: its package.json, lock
/// and script), installed with `npm ci` under the target directory the first time and whenever
/// its lock changes; returns the directory to run it from. `Err` says why it cannot be had (no
/// Node or npm, or the registry unreachable): the caller skips, saying so where it is seen, or
/// fails where `FORKFLOW_REQUIRE_CLIENTS` is set (CI, which installs them first).
pub fn npm_client(name: &str) -> Result<PathBuf, String> {
    let src = root().join("cli/tests/clients").join(name);
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("third-party")
        .join(name);
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let lock = std::fs::read(src.join("package-lock.json")).map_err(|e| e.to_string())?;
    let installed = std::fs::read(dir.join("node_modules/.forkflow-lock")).ok();
    for f in std::fs::read_dir(&src)
        .map_err(|e| e.to_string())?
        .flatten()
    {
        std::fs::copy(f.path(), dir.join(f.file_name())).map_err(|e| e.to_string())?;
    }
    if installed.as_deref() != Some(&lock[..]) {
        let out = Command::new("npm")
            .args(["ci", "--no-audit", "--no-fund", "--loglevel=error"])
            .current_dir(&dir)
            .output()
            .map_err(|e| format!("no npm ({e})"))?;
        if !out.status.success() {
            return Err(format!(
                "`npm ci` failed: {}",
                String::from_utf8_lossy(&out.stderr).trim()
            ));
        }
        std::fs::write(dir.join("node_modules/.forkflow-lock"), &lock)
            .map_err(|e| e.to_string())?;
    }
    Command::new("node")
        .arg("--version")
        .output()
        .map_err(|e| format!("no node ({e})"))?;
    Ok(dir)
}

/// A third-party Python client of the tests (`cli/tests/clients/<name>`: its pinned
/// `requirements.txt` and scripts), installed with `pip` into a venv under the target directory the
/// first time and whenever the requirements change; returns the venv's `python` and the directory
/// the scripts are in. `Err` says why it cannot be had (no Python with venv, or the registry
/// unreachable), for [`skip`].
pub fn pip_client(name: &str) -> Result<(PathBuf, PathBuf), String> {
    let src = root().join("cli/tests/clients").join(name);
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("third-party")
        .join(name);
    let reqs = std::fs::read(src.join("requirements.txt")).map_err(|e| e.to_string())?;
    let python = dir.join("venv/bin/python");
    let stamp = dir.join("venv/.forkflow-requirements");
    if std::fs::read(&stamp).ok().as_deref() != Some(&reqs[..]) {
        let _ = std::fs::remove_dir_all(dir.join("venv"));
        std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let run = |cmd: &mut Command, what: &str| -> Result<(), String> {
            let out = cmd.output().map_err(|e| format!("{what}: {e}"))?;
            if out.status.success() {
                Ok(())
            } else {
                Err(format!(
                    "{what} failed: {}",
                    String::from_utf8_lossy(&out.stderr).trim()
                ))
            }
        };
        run(
            Command::new("python3")
                .args(["-m", "venv"])
                .arg(dir.join("venv")),
            "`python3 -m venv`",
        )?;
        run(
            Command::new(&python)
                .args([
                    "-m",
                    "pip",
                    "install",
                    "--quiet",
                    "--disable-pip-version-check",
                    "-r",
                ])
                .arg(src.join("requirements.txt")),
            "`pip install`",
        )?;
        std::fs::write(&stamp, &reqs).map_err(|e| e.to_string())?;
    }
    Ok((python, src))
}

/// Says on the terminal (past the test harness's capture) that `test` was skipped and why —
/// or fails it where `FORKFLOW_REQUIRE_CLIENTS` is set.
pub fn skip(test: &str, why: &str) {
    use std::io::Write;
    if std::env::var_os("FORKFLOW_REQUIRE_CLIENTS").is_some() {
        panic!(
            "{test}: its third-party client is required here (FORKFLOW_REQUIRE_CLIENTS) but {why}"
        );
    }
    let _ = writeln!(std::io::stderr(), "SKIPPED {test}: {why}");
}

/// A zenoh client session to the router at `endpoint`, presenting the tests' development CA's
/// certificate `name` (issued with `role` if it is new), waiting for the router if need be.
pub fn session_as(
    endpoint: &str,
    name: &str,
    role: transport::tls::Role,
) -> transport::RemoteSession {
    let (id, _) = transport::tls::development_identity_in(&dev_ca(), name, role, &[]).unwrap();
    transport::RemoteSession::open(&transport::RemoteConfig {
        connect: vec![endpoint.to_string()],
        mode: transport::Mode::Client,
        wait_to_connect: true,
        tls: Some(id.tls),
        ..transport::RemoteConfig::default()
    })
    .unwrap()
}
