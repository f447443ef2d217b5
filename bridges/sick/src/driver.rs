//! The TCP client of a SICK scanner: connects, logs in if configured, starts the scan stream
//! (`sEN LMDscandata 1`), decodes it on its own thread into a bounded queue (the oldest scan
//! dropped and counted when the reader falls behind), and on any error — refused connection,
//! closed socket, a login or stream request refused or unanswered, no bytes for
//! [`DriverConfig::stall`] — drops the connection and connects again after a backoff that
//! doubles from [`DriverConfig::backoff_min`] up to [`DriverConfig::backoff_max`] (back to the
//! minimum once a connection delivered a scan).
//!
//! It decides nothing about the scans: [`crate::scanner::Scanner`] does.

use std::collections::VecDeque;
use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::cola::{Command, DEFAULT_MAX_PAYLOAD, FrameDecoder, Framing, Login, ScanData, Telegram};

/// The driver's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct DriverConfig {
    /// The scanner's address. Default `127.0.0.1:2112` (CoLa-B's port on loopback).
    pub address: SocketAddr,
    /// The framing of the port. Default CoLa-B.
    pub framing: Framing,
    /// Log in before starting the stream. Default none.
    pub login: Option<Login>,
    /// Scans held for the reader; the oldest is dropped beyond. Default 4.
    pub queue_len: usize,
    /// How long a connection attempt may take. Default 1 s.
    pub connect_timeout: Duration,
    /// How long the scanner may take to answer the login and the stream request. Default 2 s.
    pub reply_timeout: Duration,
    /// A connection that brought no byte for this long is dropped and made again. Default 2 s.
    pub stall: Duration,
    /// Backoff after the first failure. Default 100 ms.
    pub backoff_min: Duration,
    /// Longest backoff. Default 5 s.
    pub backoff_max: Duration,
    /// Largest telegram payload accepted, bytes. Default [`DEFAULT_MAX_PAYLOAD`].
    pub max_payload: usize,
}

impl Default for DriverConfig {
    fn default() -> Self {
        Self {
            address: SocketAddr::from(([127, 0, 0, 1], 2112)),
            framing: Framing::Binary,
            login: None,
            queue_len: 4,
            connect_timeout: Duration::from_secs(1),
            reply_timeout: Duration::from_secs(2),
            stall: Duration::from_secs(2),
            backoff_min: Duration::from_millis(100),
            backoff_max: Duration::from_secs(5),
            max_payload: DEFAULT_MAX_PAYLOAD,
        }
    }
}

/// Why a connection ended.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DriverError {
    /// The connection could not be made.
    #[error("connecting to {address}: {message}")]
    Connect {
        /// Where.
        address: SocketAddr,
        /// The system's words.
        message: String,
    },
    /// Reading or writing failed.
    #[error("{0}")]
    Io(String),
    /// The scanner closed the connection.
    #[error("the scanner closed the connection")]
    Closed,
    /// `SetAccessMode` was answered with a refusal.
    #[error("login refused (wrong user level or password hash)")]
    LoginRefused,
    /// The stream request was answered with 0, or refused (`sFA`).
    #[error("the scanner refused to stream scans: {0}")]
    StreamRefused(String),
    /// No answer to a request in time.
    #[error("no answer to {0} within the reply timeout")]
    NoReply(&'static str),
    /// No byte for the stall period.
    #[error("no data for {0} ms")]
    Stalled(u64),
}

/// What the driver saw and did, since it started.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct DriverStats {
    /// Connected now.
    pub connected: bool,
    /// Connections made.
    pub connects: u64,
    /// Connections made after the first (after an error).
    pub reconnects: u64,
    /// Connection attempts that failed.
    pub connect_failures: u64,
    /// Scan telegrams decoded and queued.
    pub frames_ok: u64,
    /// Frames dropped: checksum mismatch.
    pub dropped_checksum: u64,
    /// Frames dropped: length field zero or beyond the bound.
    pub dropped_length: u64,
    /// CoLa-A frames dropped (no ETX within the bound, cut short).
    pub dropped_ascii: u64,
    /// Frames whose framing was sound but whose fields were not (a scan telegram that does not
    /// parse, a reply that makes no sense).
    pub dropped_malformed: u64,
    /// Scans dropped because the queue was full (the reader fell behind).
    pub dropped_queue_full: u64,
    /// Bytes skipped while looking for a telegram's start.
    pub junk_bytes: u64,
    /// Telegrams that were neither scans nor the replies waited for.
    pub other_telegrams: u64,
    /// Why the last connection ended, if one did.
    pub last_error: Option<String>,
    /// Why the last malformed frame was dropped.
    pub last_malformed: Option<String>,
}

impl DriverStats {
    /// Frames dropped for any reason (framing, fields, a full queue).
    pub fn dropped(&self) -> u64 {
        self.dropped_checksum
            + self.dropped_length
            + self.dropped_ascii
            + self.dropped_malformed
            + self.dropped_queue_full
    }
}

/// A scan as it came off the wire.
#[derive(Debug, Clone, PartialEq)]
pub struct Received {
    /// The telegram.
    pub data: Box<ScanData>,
    /// When it was decoded, by the monotonic clock.
    pub at: Instant,
}

#[derive(Default)]
struct Shared {
    stop: AtomicBool,
    queue: Mutex<VecDeque<Received>>,
    arrived: Condvar,
    stats: Mutex<DriverStats>,
    last_scan: Mutex<Option<Instant>>,
    /// Backoff sleeps wait on this, so that a stop ends them at once.
    wake: Condvar,
    wake_lock: Mutex<()>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panic on the driver thread while holding a lock leaves plain data: keep using it.
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// The driver: a thread owning the connection, and the queue it fills.
pub struct Driver {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

/// How often a blocked read wakes up to look at the stop flag and the stall clock.
const POLL: Duration = Duration::from_millis(20);

impl Driver {
    /// Starts the driver's thread; it connects at once.
    pub fn start(cfg: DriverConfig) -> std::io::Result<Self> {
        let shared = Arc::new(Shared::default());
        let s = shared.clone();
        let thread = std::thread::Builder::new()
            .name("sick-driver".into())
            .spawn(move || run(&cfg, &s))?;
        Ok(Self {
            shared,
            thread: Some(thread),
        })
    }

    /// Every scan queued, oldest first.
    pub fn drain(&self) -> Vec<Received> {
        lock(&self.shared.queue).drain(..).collect()
    }

    /// The oldest scan queued, waiting up to `timeout` for one.
    pub fn recv_timeout(&self, timeout: Duration) -> Option<Received> {
        let deadline = Instant::now() + timeout;
        let mut q = lock(&self.shared.queue);
        loop {
            if let Some(r) = q.pop_front() {
                return Some(r);
            }
            let left = deadline.checked_duration_since(Instant::now())?;
            q = self
                .shared
                .arrived
                .wait_timeout(q, left)
                .map(|(g, _)| g)
                .unwrap_or_else(|p| p.into_inner().0);
        }
    }

    /// What it saw and did so far.
    pub fn stats(&self) -> DriverStats {
        lock(&self.shared.stats).clone()
    }

    /// How long ago the last scan was decoded, if one was.
    pub fn last_scan_age(&self) -> Option<Duration> {
        lock(&self.shared.last_scan).map(|t| t.elapsed())
    }
}

impl Drop for Driver {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        {
            let _g = lock(&self.shared.wake_lock);
            self.shared.wake.notify_all();
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn stopped(s: &Shared) -> bool {
    s.stop.load(Ordering::SeqCst)
}

fn run(cfg: &DriverConfig, shared: &Shared) {
    let mut decoder = FrameDecoder::only(cfg.framing, cfg.max_payload);
    let mut backoff = cfg.backoff_min;
    let mut first = true;
    while !stopped(shared) {
        let mut session = Session {
            cfg,
            shared,
            decoder: &mut decoder,
            scans: 0,
        };
        let result = session.run(&mut first);
        let delivered = session.scans > 0;
        {
            let mut st = lock(&shared.stats);
            st.connected = false;
            if let Err(e) = &result {
                st.last_error = Some(e.to_string());
            }
        }
        if result.is_ok() || stopped(shared) {
            break;
        }
        if delivered {
            backoff = cfg.backoff_min;
        }
        let g = lock(&shared.wake_lock);
        let _ = shared
            .wake
            .wait_timeout_while(g, backoff, |_| !stopped(shared));
        backoff = (backoff * 2).min(cfg.backoff_max);
    }
}

struct Session<'a> {
    cfg: &'a DriverConfig,
    shared: &'a Shared,
    decoder: &'a mut FrameDecoder,
    scans: u64,
}

impl Session<'_> {
    /// One connection, until an error (`Err`) or a stop (`Ok`).
    fn run(&mut self, first: &mut bool) -> Result<(), DriverError> {
        let cfg = self.cfg;
        let mut stream =
            TcpStream::connect_timeout(&cfg.address, cfg.connect_timeout).map_err(|e| {
                lock(&self.shared.stats).connect_failures += 1;
                DriverError::Connect {
                    address: cfg.address,
                    message: e.to_string(),
                }
            })?;
        let io = |e: std::io::Error| DriverError::Io(e.to_string());
        stream.set_nodelay(true).map_err(io)?;
        stream.set_read_timeout(Some(POLL)).map_err(io)?;
        stream
            .set_write_timeout(Some(cfg.reply_timeout))
            .map_err(io)?;
        {
            let mut st = lock(&self.shared.stats);
            st.connected = true;
            st.connects += 1;
            if !*first {
                st.reconnects += 1;
            }
        }
        *first = false;
        self.decoder.reset();
        if let Some(login) = cfg.login {
            send(&mut stream, Command::Login(login), cfg.framing)?;
            match self.wait_reply(&mut stream, "the login")? {
                Telegram::LoginReply(true) => {}
                _ => return Err(DriverError::LoginRefused),
            }
        }
        send(&mut stream, Command::Stream(true), cfg.framing)?;
        match self.wait_reply(&mut stream, "sEN LMDscandata 1")? {
            Telegram::StreamReply(true) => {}
            Telegram::StreamReply(false) => {
                return Err(DriverError::StreamRefused("it answered 0".into()));
            }
            other => return Err(DriverError::StreamRefused(format!("{other:?}"))),
        }
        let mut quiet_since = Instant::now();
        loop {
            if stopped(self.shared) {
                // Politely stop the stream; the connection closes anyway.
                let _ = send(&mut stream, Command::Stream(false), cfg.framing);
                return Ok(());
            }
            if self.read(&mut stream)? {
                quiet_since = Instant::now();
            } else if quiet_since.elapsed() > cfg.stall {
                return Err(DriverError::Stalled(cfg.stall.as_millis() as u64));
            }
            // Replies after the start (a stray `sEA`) are not scans.
            while self.next_telegram().is_some() {
                lock(&self.shared.stats).other_telegrams += 1;
            }
        }
    }

    /// Reads what is there; `Ok(true)` if bytes came.
    fn read(&mut self, stream: &mut TcpStream) -> Result<bool, DriverError> {
        let mut buf = [0u8; 16 * 1024];
        match stream.read(&mut buf) {
            Ok(0) => Err(DriverError::Closed),
            Ok(n) => {
                self.decoder.push(&buf[..n]);
                Ok(true)
            }
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => Ok(false),
            Err(e) if e.kind() == ErrorKind::Interrupted => Ok(false),
            Err(e) => Err(DriverError::Io(e.to_string())),
        }
    }

    /// The next telegram that is not a scan; scans are queued, bad frames counted.
    fn next_telegram(&mut self) -> Option<Telegram> {
        loop {
            let next = self.decoder.next_frame();
            self.sync_counts();
            let frame = match next? {
                Ok(f) => f,
                Err(_) => continue, // counted by the decoder
            };
            match Telegram::parse(&frame) {
                Ok(Telegram::Scan(data)) => self.queue(data),
                Ok(t) => return Some(t),
                Err(e) => {
                    let mut st = lock(&self.shared.stats);
                    st.dropped_malformed += 1;
                    st.last_malformed = Some(e.to_string());
                }
            }
        }
    }

    fn wait_reply(
        &mut self,
        stream: &mut TcpStream,
        what: &'static str,
    ) -> Result<Telegram, DriverError> {
        let deadline = Instant::now() + self.cfg.reply_timeout;
        loop {
            while let Some(t) = self.next_telegram() {
                match t {
                    Telegram::LoginReply(_) | Telegram::StreamReply(_) => return Ok(t),
                    Telegram::Refused(why) if what != "the login" => {
                        return Err(DriverError::StreamRefused(format!("sFA{why}")));
                    }
                    Telegram::Refused(_) => return Err(DriverError::LoginRefused),
                    _ => lock(&self.shared.stats).other_telegrams += 1,
                }
            }
            if stopped(self.shared) || Instant::now() > deadline {
                return Err(DriverError::NoReply(what));
            }
            self.read(stream)?;
        }
    }

    fn queue(&mut self, data: Box<ScanData>) {
        let now = Instant::now();
        self.scans += 1;
        {
            let mut q = lock(&self.shared.queue);
            if q.len() >= self.cfg.queue_len.max(1) {
                q.pop_front();
                lock(&self.shared.stats).dropped_queue_full += 1;
            }
            q.push_back(Received { data, at: now });
        }
        self.shared.arrived.notify_all();
        *lock(&self.shared.last_scan) = Some(now);
        lock(&self.shared.stats).frames_ok += 1;
    }

    fn sync_counts(&self) {
        let c = self.decoder.counts();
        let mut st = lock(&self.shared.stats);
        st.dropped_checksum = c.checksum;
        st.dropped_length = c.length;
        st.dropped_ascii = c.ascii;
        st.junk_bytes = c.junk_bytes;
    }
}

fn send(stream: &mut TcpStream, c: Command, framing: Framing) -> Result<(), DriverError> {
    stream
        .write_all(&c.encode(framing))
        .map_err(|e| DriverError::Io(format!("sending {c:?}: {e}")))
}
