//! A SICK scanner on loopback, for rehearsal and tests: it answers `SetAccessMode`,
//! `sEN LMDscandata 1`/`0` and `sRN LMDscandata` in the framing each request came in, and
//! streams each scan it is given ([`Emulator::publish`]) once to every client that streams.
//!
//! A client that starts streaming gets the scans published after its request, never an older
//! one: a scan that stops coming is not replayed as if it were fresh.
//!
//! It listens on a loopback address only ([`check_loopback`]): nothing it does leaves the
//! machine. Port 0 picks a free port ([`Emulator::local_addr`]).

use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::Duration;

use msgs::LaserScan;

use crate::cola::{
    Command, FrameDecoder, Framing, Login, ScanData, ScanKind, Telegram, encode_login_reply,
    encode_stream_reply,
};
use crate::convert::{ConvertError, DeviceInfo, from_laser_scan};

/// The emulator's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct EmulatorConfig {
    /// Where to listen: a loopback address. Default `127.0.0.1:2112`.
    pub listen: SocketAddr,
    /// What it says about itself in each scan.
    pub device: DeviceInfo,
    /// The login it accepts; `None` (the default): any.
    pub login: Option<Login>,
    /// Clients served at once; more are closed at once. Default 4.
    pub max_clients: usize,
}

impl Default for EmulatorConfig {
    fn default() -> Self {
        Self {
            listen: SocketAddr::from(([127, 0, 0, 1], 2112)),
            device: DeviceInfo::default(),
            login: None,
            max_clients: 4,
        }
    }
}

/// Why the emulator could not start.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum EmulatorError {
    /// Not a loopback address.
    #[error(
        "{0} is not a loopback address: the emulator listens on 127.0.0.1 (or ::1) only, so that nothing leaves the machine"
    )]
    NotLoopback(SocketAddr),
    /// The address could not be bound (in use, …).
    #[error("cannot listen on {addr}: {message}")]
    Bind {
        /// Where.
        addr: SocketAddr,
        /// The system's words.
        message: String,
    },
    /// Its thread could not start.
    #[error("cannot start the emulator's thread: {0}")]
    Thread(String),
}

/// Refuses an address that is not loopback.
pub fn check_loopback(addr: SocketAddr) -> Result<(), EmulatorError> {
    if addr.ip().is_loopback() {
        Ok(())
    } else {
        Err(EmulatorError::NotLoopback(addr))
    }
}

/// What the emulator did, since it started.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct EmulatorStats {
    /// Clients connected now.
    pub clients: u64,
    /// Clients accepted in all.
    pub accepted: u64,
    /// Clients closed at once because `max_clients` were connected.
    pub turned_away: u64,
    /// Scans given to it.
    pub published: u64,
    /// Scan telegrams sent, over all clients.
    pub scans_sent: u64,
    /// Logins accepted / refused.
    pub logins_ok: u64,
    /// Logins refused.
    pub logins_refused: u64,
    /// Frames from clients dropped (framing) or not understood.
    pub bad_requests: u64,
}

struct Shared {
    stop: AtomicBool,
    /// The latest scan and its generation (1 for the first).
    latest: Mutex<(u64, Option<Arc<ScanData>>)>,
    stats: Mutex<EmulatorStats>,
    login: Option<Login>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// A running emulator; dropping it stops it.
pub struct Emulator {
    addr: SocketAddr,
    device: DeviceInfo,
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

impl Emulator {
    /// Binds (loopback only) and starts serving.
    pub fn start(cfg: EmulatorConfig) -> Result<Self, EmulatorError> {
        check_loopback(cfg.listen)?;
        let bind = |e: std::io::Error| EmulatorError::Bind {
            addr: cfg.listen,
            message: e.to_string(),
        };
        let listener = TcpListener::bind(cfg.listen).map_err(bind)?;
        listener.set_nonblocking(true).map_err(bind)?;
        let addr = listener.local_addr().map_err(bind)?;
        let shared = Arc::new(Shared {
            stop: AtomicBool::new(false),
            latest: Mutex::new((0, None)),
            stats: Mutex::new(EmulatorStats::default()),
            login: cfg.login,
        });
        let s = shared.clone();
        let max = cfg.max_clients.max(1);
        let thread = std::thread::Builder::new()
            .name("sick-emulator".into())
            .spawn(move || accept_loop(listener, &s, max))
            .map_err(|e| EmulatorError::Thread(e.to_string()))?;
        Ok(Self {
            addr,
            device: cfg.device,
            shared,
            thread: Some(thread),
        })
    }

    /// The address it listens on (the port chosen when 0 was asked).
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// Serves `scan` as the next scan (converted by [`from_laser_scan`]).
    pub fn publish(&self, scan: &LaserScan) -> Result<(), ConvertError> {
        let data = from_laser_scan(scan, &self.device)?;
        self.publish_data(data);
        Ok(())
    }

    /// Serves `data` as the next scan, as it is.
    pub fn publish_data(&self, data: ScanData) {
        {
            let mut l = lock(&self.shared.latest);
            l.0 += 1;
            l.1 = Some(Arc::new(data));
        }
        lock(&self.shared.stats).published += 1;
    }

    /// What it did so far.
    pub fn stats(&self) -> EmulatorStats {
        *lock(&self.shared.stats)
    }
}

impl Drop for Emulator {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn accept_loop(listener: TcpListener, shared: &Arc<Shared>, max: usize) {
    let mut clients: Vec<JoinHandle<()>> = Vec::new();
    while !shared.stop.load(Ordering::SeqCst) {
        clients.retain(|h| !h.is_finished());
        match listener.accept() {
            Ok((stream, _)) => {
                if clients.len() >= max {
                    lock(&shared.stats).turned_away += 1;
                    drop(stream);
                    continue;
                }
                let s = shared.clone();
                let spawned = std::thread::Builder::new()
                    .name("sick-emulator-client".into())
                    .spawn(move || {
                        {
                            let mut st = lock(&s.stats);
                            st.accepted += 1;
                            st.clients += 1;
                        }
                        serve(stream, &s);
                        lock(&s.stats).clients -= 1;
                    });
                if let Ok(h) = spawned {
                    clients.push(h);
                }
            }
            Err(e) if e.kind() == ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(5))
            }
            Err(_) => std::thread::sleep(Duration::from_millis(20)),
        }
    }
    for h in clients {
        let _ = h.join();
    }
}

/// One client, until it leaves, a write fails or the emulator stops.
fn serve(mut stream: TcpStream, shared: &Shared) {
    if stream.set_nonblocking(false).is_err()
        || stream
            .set_read_timeout(Some(Duration::from_millis(5)))
            .is_err()
        || stream
            .set_write_timeout(Some(Duration::from_secs(1)))
            .is_err()
    {
        return;
    }
    let _ = stream.set_nodelay(true);
    let mut decoder = FrameDecoder::default();
    let mut framing = Framing::Binary;
    let mut streaming = false;
    let mut sent_gen = 0;
    let mut buf = [0u8; 4096];
    while !shared.stop.load(Ordering::SeqCst) {
        match stream.read(&mut buf) {
            Ok(0) => return,
            Ok(n) => decoder.push(&buf[..n]),
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
            Err(e) if e.kind() == ErrorKind::Interrupted => {}
            Err(_) => return,
        }
        while let Some(f) = decoder.next_frame() {
            let Ok(frame) = f else {
                lock(&shared.stats).bad_requests += 1;
                continue;
            };
            framing = frame.framing;
            let reply = match Telegram::parse(&frame) {
                Ok(Telegram::Request(Command::Login(l))) => {
                    let ok = shared.login.is_none_or(|want| want == l);
                    let mut st = lock(&shared.stats);
                    if ok {
                        st.logins_ok += 1;
                    } else {
                        st.logins_refused += 1;
                    }
                    Some(encode_login_reply(framing, ok))
                }
                Ok(Telegram::Request(Command::Stream(on))) => {
                    streaming = on;
                    // Only scans published from now on.
                    sent_gen = lock(&shared.latest).0;
                    Some(encode_stream_reply(framing, on))
                }
                Ok(Telegram::Request(Command::Poll)) => {
                    let latest = lock(&shared.latest).1.clone();
                    latest.map(|d| {
                        let mut d = (*d).clone();
                        d.kind = ScanKind::Answer;
                        d.encode(framing)
                    })
                }
                _ => {
                    lock(&shared.stats).bad_requests += 1;
                    None
                }
            };
            if let Some(r) = reply
                && stream.write_all(&r).is_err()
            {
                return;
            }
        }
        if streaming {
            let (g, data) = {
                let l = lock(&shared.latest);
                (l.0, l.1.clone())
            };
            if g > sent_gen
                && let Some(d) = data
            {
                sent_gen = g;
                if stream.write_all(&d.encode(framing)).is_err() {
                    return;
                }
                lock(&shared.stats).scans_sent += 1;
            }
        }
    }
}
