//! The process supervisor: one child process per node, started in dependency order, their output
//! prefixed with the node's id, failures logged with the exit status and restarted by policy, and
//! everything stopped — politely (SIGTERM), then firmly (SIGKILL) — so that nothing is left
//! running.
//!
//! It knows nothing of transports or operators: it is given one [`ChildSpec`] per node (the
//! command to run and the restart policy) and reports [`Event`]s.

use std::io::{BufRead, BufReader, Read, Write};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::descriptor::Restart;

/// Where prefixed output lines go (the terminal, or a buffer in tests).
pub type Sink = Arc<Mutex<dyn Write + Send>>;

/// How to run one node.
pub struct ChildSpec {
    /// The node's id: the prefix of its output lines.
    pub id: String,
    /// The program and its arguments and environment.
    pub command: Command,
    /// What to do when it fails.
    pub restart: Restart,
}

/// Something that happened to a child.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Event {
    /// The child exited with success.
    Finished {
        /// Its id.
        id: String,
    },
    /// The child failed (non-zero status or killed by a signal).
    Failed {
        /// Its id.
        id: String,
        /// The status, in words ("exit status 3", "killed by signal 9 (SIGKILL)").
        status: String,
        /// Whether it is being restarted (and how many restarts it has used, counting this one).
        restart: Option<u32>,
    },
}

/// A child could not be started.
#[derive(Debug, thiserror::Error)]
#[error("node `{id}`: cannot start `{program}`: {source}")]
pub struct SpawnError {
    /// The node.
    pub id: String,
    /// The program.
    pub program: String,
    /// Why.
    #[source]
    pub source: std::io::Error,
}

struct Running {
    spec: ChildSpec,
    child: Option<Child>,
    restarts: u32,
    pumps: Vec<JoinHandle<()>>,
    /// A failed child waiting out the restart delay.
    restart_at: Option<Instant>,
}

/// The running children of one machine's part of a graph.
pub struct Supervisor {
    children: Vec<Running>,
    out: Sink,
    err: Sink,
    restart_delay: Duration,
}

/// How long a failed node waits before it is started again: a node that crashes at once does
/// not spin the machine, and the bridge's watchdog holds the forklift meanwhile.
pub const RESTART_DELAY: Duration = Duration::from_millis(500);

/// A status in words.
pub fn describe(status: ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    if let Some(code) = status.code() {
        return format!("exit status {code}");
    }
    match status.signal() {
        Some(sig) => format!(
            "killed by signal {sig}{}",
            signal_name(sig)
                .map(|n| format!(" ({n})"))
                .unwrap_or_default()
        ),
        None => format!("{status}"),
    }
}

fn signal_name(sig: i32) -> Option<&'static str> {
    Some(match sig {
        libc::SIGKILL => "SIGKILL",
        libc::SIGTERM => "SIGTERM",
        libc::SIGINT => "SIGINT",
        libc::SIGSEGV => "SIGSEGV",
        libc::SIGABRT => "SIGABRT",
        _ => return None,
    })
}

/// Sends `sig` to the child's process group (the child and what it started).
fn signal_group(c: &Child, sig: libc::c_int) {
    // SAFETY: kill(2) on the process group our unreaped child leads (it was spawned with
    // process_group(0), so its pid is the group id and still ours).
    unsafe { libc::kill(-(c.id() as libc::pid_t), sig) };
}

fn pump(id: String, stream: impl Read + Send + 'static, sink: Sink) -> JoinHandle<()> {
    std::thread::spawn(move || {
        for line in BufReader::new(stream).lines() {
            let Ok(line) = line else { break };
            if let Ok(mut w) = sink.lock() {
                let _ = writeln!(w, "[{id}] {line}");
            }
        }
    })
}

impl Supervisor {
    /// Starts every child, in the order given (dependency order), their stdout and stderr
    /// prefixed with `[id] ` into `out` and `err`. If one cannot start, those already started are
    /// stopped and the error returned: nothing is left half-started.
    pub fn start(specs: Vec<ChildSpec>, out: Sink, err: Sink) -> Result<Self, SpawnError> {
        let mut sup = Supervisor {
            children: Vec::new(),
            out,
            err,
            restart_delay: RESTART_DELAY,
        };
        for spec in specs {
            sup.children.push(Running {
                spec,
                child: None,
                restart_at: None,
                restarts: 0,
                pumps: Vec::new(),
            });
            let last = sup.children.len() - 1;
            if let Err(e) = sup.spawn(last) {
                sup.stop(Duration::from_millis(500));
                return Err(e);
            }
        }
        Ok(sup)
    }

    fn spawn(&mut self, i: usize) -> Result<(), SpawnError> {
        let (out, err) = (self.out.clone(), self.err.clone());
        let r = &mut self.children[i];
        // A restarted node says in its health how many times it was restarted.
        r.spec
            .command
            .env("FORKFLOW_RESTARTS", r.restarts.to_string());
        // Each node leads its own process group, so that stopping it stops whatever it started.
        std::os::unix::process::CommandExt::process_group(&mut r.spec.command, 0);
        // If the supervisor itself dies (even by SIGKILL), each node is told to stop (SIGTERM: the
        // bridge commands zero velocity) instead of running on as an orphan.
        // SAFETY: the closure runs in the child between fork and exec and only calls `prctl` and
        // `getppid`, which are async-signal-safe.
        unsafe {
            std::os::unix::process::CommandExt::pre_exec(&mut r.spec.command, || {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                if libc::getppid() == 1 {
                    // The supervisor died before the prctl took effect.
                    return Err(std::io::Error::other("the supervisor is gone"));
                }
                Ok(())
            });
        }
        r.spec
            .command
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        let mut child = r.spec.command.spawn().map_err(|source| SpawnError {
            id: r.spec.id.clone(),
            program: r.spec.command.get_program().to_string_lossy().into_owned(),
            source,
        })?;
        if let Some(s) = child.stdout.take() {
            r.pumps.push(pump(r.spec.id.clone(), s, out));
        }
        if let Some(s) = child.stderr.take() {
            r.pumps.push(pump(r.spec.id.clone(), s, err));
        }
        r.child = Some(child);
        Ok(())
    }

    /// The process id of a running child.
    pub fn pid(&self, id: &str) -> Option<u32> {
        self.children
            .iter()
            .find(|r| r.spec.id == id)
            .and_then(|r| r.child.as_ref())
            .map(Child::id)
    }

    /// Sets the delay before a failed node is started again (default [`RESTART_DELAY`]).
    pub fn set_restart_delay(&mut self, delay: Duration) {
        self.restart_delay = delay;
    }

    /// How many children are running (or waiting to be restarted).
    pub fn running(&self) -> usize {
        self.children
            .iter()
            .filter(|r| r.child.is_some() || r.restart_at.is_some())
            .count()
    }

    /// Reaps the children that exited since the last call, restarting failed ones within their
    /// policy; never blocks.
    pub fn poll(&mut self) -> Vec<Event> {
        let mut events = Vec::new();
        let now = Instant::now();
        for i in 0..self.children.len() {
            if self.children[i].restart_at.is_some_and(|t| t <= now) {
                self.children[i].restart_at = None;
                if self.spawn(i).is_err() {
                    events.push(Event::Failed {
                        id: self.children[i].spec.id.clone(),
                        status: "could not be restarted".into(),
                        restart: None,
                    });
                }
            }
        }
        for i in 0..self.children.len() {
            let status = match self.children[i].child.as_mut().map(Child::try_wait) {
                Some(Ok(Some(status))) => status,
                _ => continue,
            };
            let r = &mut self.children[i];
            // Whatever the node left running in its group goes with it (and its pipes close).
            if let Some(c) = r.child.take() {
                signal_group(&c, libc::SIGKILL);
            }
            for p in r.pumps.drain(..) {
                let _ = p.join();
            }
            let id = r.spec.id.clone();
            if status.success() {
                events.push(Event::Finished { id });
                continue;
            }
            let again = match r.spec.restart {
                Restart::OnFailure { max } if r.restarts < max => {
                    r.restarts += 1;
                    Some(r.restarts)
                }
                _ => None,
            };
            events.push(Event::Failed {
                id: id.clone(),
                status: describe(status),
                restart: again,
            });
            if again.is_some() {
                self.children[i].restart_at = Some(now + self.restart_delay);
            }
        }
        events
    }

    /// The delay before a failed node is started again.
    pub fn restart_delay(&self) -> Duration {
        self.restart_delay
    }

    /// Stops every child: SIGTERM in reverse start order, then SIGKILL for those still running
    /// after `grace`; waits for all of them. Nothing is left running.
    pub fn stop(&mut self, grace: Duration) {
        for r in &mut self.children {
            r.restart_at = None;
        }
        for r in self.children.iter().rev() {
            if let Some(c) = &r.child {
                signal_group(c, libc::SIGTERM);
            }
        }
        let deadline = Instant::now() + grace;
        while self.running() > 0 && Instant::now() < deadline {
            let _ = self.poll_exits();
            std::thread::sleep(Duration::from_millis(10));
        }
        for r in &mut self.children {
            if let Some(mut c) = r.child.take() {
                signal_group(&c, libc::SIGKILL);
                let _ = c.wait();
            }
            for p in r.pumps.drain(..) {
                let _ = p.join();
            }
        }
    }

    /// Reaps exits without restarting (used while stopping).
    fn poll_exits(&mut self) -> usize {
        let mut n = 0;
        for r in &mut self.children {
            if let Some(c) = r.child.as_mut()
                && let Ok(Some(_)) = c.try_wait()
            {
                // The leader is gone; anything it left in its group goes too.
                signal_group(c, libc::SIGKILL);
                r.child = None;
                n += 1;
            }
        }
        n
    }
}

impl Drop for Supervisor {
    fn drop(&mut self) {
        if self.running() > 0 {
            self.stop(Duration::from_millis(500));
        }
    }
}
