//! The recording reader (`forkflow replay`, `forkflow sim --replay`) on bytes from elsewhere:
//! random bytes, and a valid recording mutated (bytes flipped, cut, repeated, chunk and record
//! lengths overwritten) — each read back as a recording or refused with a message, never a
//! panic, and never one allocation far beyond the file's own size (a counting allocator watches
//! the read). `FORKFLOW_FUZZ_CASES=N` runs N cases of each instead of the default.

use msgs::{DriveCmd, DriveStatus, Frame, Header, Msg, Odometry, Pose2, Twist2};
use proptest::prelude::*;
use runtime::recording::{RecordingWriter, TraceEvent, recording_from_bytes};

#[global_allocator]
static ALLOC: msgs::alloc_watch::Counting = msgs::alloc_watch::Counting;

/// The most one read may allocate at once: the file's size several times over (it is read
/// whole, a chunk is decompressed whole), plus room for the largest message decoded.
fn bound(file: usize) -> usize {
    8 * file + 4 * msgs::codec::MAX_MESSAGE_BYTES
}

/// A small valid recording: poses, commands, a scan and a trace, in LZ4 chunks.
fn valid() -> Vec<u8> {
    let path = std::env::temp_dir().join(format!("forkflow-mcap-fuzz-{}.mcap", std::process::id()));
    let mut w = RecordingWriter::create(&path).expect("a recording");
    for k in 0..40u64 {
        let stamp = k * 50_000_000;
        let pose = Odometry {
            header: Header::new(stamp, k, Frame::Map),
            pose: Pose2::new(0.1 * k as f64, 1.0 / 3.0, 0.01 * k as f64),
            twist: Twist2 { v: 0.5, omega: 0.0 },
        };
        w.write("forkflow/r/bridge/pose", &Msg::from(pose))
            .expect("pose");
        let cmd = DriveCmd {
            header: Header::new(stamp, k, Frame::Base),
            v_mps: 0.5,
            omega_rps: -0.01,
            status: DriveStatus::Tracking,
        };
        w.write("forkflow/r/clmpc/cmd", &Msg::from(cmd))
            .expect("cmd");
        w.write_trace("forkflow/r/@trace/clmpc", &TraceEvent::Tick, stamp)
            .expect("trace");
    }
    let mut scan = msgs::zeroed_box::<msgs::LaserScan>();
    scan.range_max = 20.0;
    for i in 0..300 {
        let _ = scan.ranges.push(1.0 + i as f32 * 0.01);
    }
    w.write("forkflow/r/bridge/scan", &Msg::Scan(scan))
        .expect("scan");
    w.finish().expect("finished");
    let bytes = std::fs::read(&path).expect("read back");
    let _ = std::fs::remove_file(&path);
    bytes
}

/// Reads `bytes` as a recording while measuring: whether it read, and the largest allocation.
fn read_measured(bytes: &[u8]) -> (Result<usize, String>, usize) {
    msgs::alloc_watch::largest_allocation(|| {
        recording_from_bytes(bytes, "fuzzed.mcap").map(|r| r.messages.len() + r.traces.len())
    })
}

#[derive(Debug, Clone)]
enum Mutation {
    /// XOR the byte at (position mod length) with a non-zero mask.
    Flip(usize, u8),
    /// Overwrite 8 bytes at (position mod length) with a little-endian length.
    Length(usize, u64),
    /// Cut the file at (position mod length).
    Cut(usize),
    /// Repeat the bytes from (position mod length), up to 64 of them.
    Repeat(usize, usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        4 => (any::<usize>(), 1u8..=255).prop_map(|(p, m)| Mutation::Flip(p, m)),
        3 => (
            any::<usize>(),
            prop_oneof![Just(u64::MAX), Just(1 << 40), Just(1 << 31), 0u64..4096]
        )
            .prop_map(|(p, v)| Mutation::Length(p, v)),
        1 => any::<usize>().prop_map(Mutation::Cut),
        1 => (any::<usize>(), 1usize..64).prop_map(|(p, n)| Mutation::Repeat(p, n)),
    ]
}

fn apply(bytes: &mut Vec<u8>, m: &Mutation) {
    if bytes.is_empty() {
        return;
    }
    let at = |p: usize, len: usize| p % len;
    match *m {
        Mutation::Flip(p, mask) => {
            let i = at(p, bytes.len());
            bytes[i] ^= mask;
        }
        Mutation::Length(p, v) => {
            let i = at(p, bytes.len());
            for (k, b) in v.to_le_bytes().into_iter().enumerate() {
                if let Some(x) = bytes.get_mut(i + k) {
                    *x = b;
                }
            }
        }
        Mutation::Cut(p) => bytes.truncate(at(p, bytes.len())),
        Mutation::Repeat(p, n) => {
            let i = at(p, bytes.len());
            let piece: Vec<u8> = bytes[i..(i + n).min(bytes.len())].to_vec();
            bytes.splice(i..i, piece);
        }
    }
}

#[test]
fn the_valid_recording_reads_back_whole() {
    let bytes = valid();
    let (r, largest) = read_measured(&bytes);
    assert_eq!(r, Ok(40 * 3 + 1), "the unmutated file is read whole");
    assert!(largest <= bound(bytes.len()), "{largest} bytes at once");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(msgs::codec::fuzz_cases(300)))]

    #[test]
    fn random_bytes_are_refused_never_a_panic(
        body in proptest::collection::vec(any::<u8>(), 0..4096),
        magic in any::<bool>(),
    ) {
            // With MCAP's magic in front, the reader goes past its first check.
        let mut bytes = if magic { b"\x89MCAP0\r\n".to_vec() } else { Vec::new() };
        bytes.extend_from_slice(&body);
        let (r, largest) = read_measured(&bytes);
        prop_assert!(r.is_err() || bytes.len() > 8, "{r:?}");
        prop_assert!(largest <= bound(bytes.len()), "{largest} bytes at once for {} bytes", bytes.len());
    }

    #[test]
    fn a_mutated_recording_reads_or_is_refused_never_a_panic(
        mutations in proptest::collection::vec(mutation(), 1..6),
    ) {
            let mut bytes = valid_once().clone();
        for m in &mutations {
            apply(&mut bytes, m);
        }
        let (r, largest) = read_measured(&bytes);
        if let Err(e) = &r {
            prop_assert!(e.starts_with("fuzzed.mcap: "), "the message names the file: {e}");
        }
        prop_assert!(largest <= bound(bytes.len().max(valid_once().len())), "{largest} bytes at once");
    }
}

/// [`valid`], made once.
fn valid_once() -> &'static Vec<u8> {
    static V: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    V.get_or_init(valid)
}
