//! Local links over iceoryx2 between two processes: every message in order, a 1 MB payload
//! intact, and large messages read in place from shared memory.

mod common;

use std::time::{Duration, Instant};

use common::{ChildProc, NS, ROLE, fnv1a, mapping_of, namespace, tell, wait_for_parent};
use msgs::{CostGrid, DriveCmd, Frame, LaserScan, MsgKind, MsgRef};
use transport::{LinkName, Local, LocalConfig, LocalQos};

const SEQ_COUNT: u64 = 3000;
const BIG: usize = 1 << 20;
const BIG_COUNT: u64 = 4;

fn lossless() -> LocalQos {
    LocalQos {
        lossless: true,
        block_timeout: Duration::from_secs(5),
        ..LocalQos::default()
    }
}

fn cmd_link() -> LinkName {
    LinkName::new("test", "clmpc", "cmd").unwrap()
}

fn big_link() -> LinkName {
    LinkName::new("test", "blob", "bytes").unwrap()
}

fn grid_link() -> LinkName {
    LinkName::new("test", "costmap", "grid").unwrap()
}

fn scan_link() -> LinkName {
    LinkName::new("test", "bridge", "scan").unwrap()
}

/// The bytes of the `i`th big payload: 8 bytes of checksum, then a pattern that depends on `i`.
fn fill_big(buf: &mut [u8], i: u64) {
    let mut x = 0x9e37_79b9_7f4a_7c15u64 ^ i;
    for chunk in buf[8..].chunks_mut(8) {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let b = x.to_le_bytes();
        chunk.copy_from_slice(&b[..chunk.len()]);
    }
    let sum = fnv1a(&buf[8..]);
    buf[..8].copy_from_slice(&sum.to_le_bytes());
}

/// The child's roles: the tests here start this binary with `--ignored --exact child_role` and the
/// role in the environment; a default run shows it ignored.
#[test]
#[ignore = "the child process the other tests here start (with --ignored), not a test of its own"]
fn child_role() {
    let Ok(role) = std::env::var(ROLE) else {
        return;
    };
    let ns = std::env::var(NS).unwrap();
    let local = Local::open(&LocalConfig::new(&ns).unwrap(), "child").unwrap();
    match role.as_str() {
        "sequence" => {
            let cmd = local
                .publisher(&cmd_link(), MsgKind::DriveCmd, &lossless())
                .unwrap();
            let big = local
                .bytes_publisher(&big_link(), BIG, &lossless())
                .unwrap();
            tell("ready");
            wait_for_parent(Duration::from_secs(20)); // "go": the parent is connected
            for i in 0..SEQ_COUNT {
                let mut m = cmd.loan::<DriveCmd>().unwrap();
                m.header.seq = i;
                m.header.stamp_ns = i * 50_000_000;
                m.v_mps = i as f64 * 0.001;
                m.send().unwrap();
            }
            for i in 0..BIG_COUNT {
                let mut b = big.loan(BIG).unwrap();
                fill_big(&mut b, i);
                b.send().unwrap();
            }
            tell("sent");
            wait_for_parent(Duration::from_secs(60));
        }
        "in_place" => {
            let grids = local
                .publisher(&grid_link(), MsgKind::Grid, &lossless())
                .unwrap();
            let scans = local
                .publisher(&scan_link(), MsgKind::Scan, &lossless())
                .unwrap();
            tell("ready");
            let mut g = grids.loan::<CostGrid>().unwrap();
            g.header.seq = 7;
            g.header.frame = Frame::Odom;
            g.width = 400;
            g.height = 400;
            g.resolution_m = 0.05;
            g.cells.resize(400 * 400, 0).unwrap();
            for (i, c) in g.cells.iter_mut().enumerate() {
                *c = (i % 251) as u8;
            }
            assert_eq!(g.send().unwrap(), 1, "the grid reached no subscriber");
            let mut s = scans.loan::<LaserScan>().unwrap();
            s.header.seq = 9;
            s.header.frame = Frame::Laser;
            s.angle_increment = 0.25f32.to_radians();
            s.ranges.resize(1081, 0.0).unwrap();
            for (i, r) in s.ranges.iter_mut().enumerate() {
                *r = i as f32 * 0.01;
            }
            assert_eq!(s.send().unwrap(), 1, "the scan reached no subscriber");
            tell("sent");
            // The publishers (and their samples) live until the parent is done.
            wait_for_parent(Duration::from_secs(60));
        }
        other => panic!("unknown role {other}"),
    }
}

#[test]
fn two_processes_deliver_every_message_in_order_and_a_1mb_payload_intact() {
    let ns = namespace("seq");
    let local = Local::open(&LocalConfig::new(&ns).unwrap(), "parent").unwrap();
    let cmd = local
        .subscriber(&cmd_link(), MsgKind::DriveCmd, &lossless())
        .unwrap();
    let big = local.bytes_subscriber(&big_link(), &lossless()).unwrap();
    let mut child = ChildProc::spawn("child_role", "sequence", &ns);
    assert_eq!(child.line(Duration::from_secs(20)), "ready");
    cmd.connect().unwrap();
    big.connect().unwrap();
    child.say("go");

    let deadline = Instant::now() + Duration::from_secs(30);
    let mut next = 0u64;
    let mut big_next = 0u64;
    while (next < SEQ_COUNT || big_next < BIG_COUNT) && Instant::now() < deadline {
        while let Some(r) = cmd.receive().unwrap() {
            let MsgRef::DriveCmd(m) = r.msg() else {
                panic!("not a command: {:?}", r.msg().kind())
            };
            assert_eq!(m.header.seq, next, "out of order");
            assert_eq!(r.seq(), next, "link sequence number");
            assert_eq!(m.v_mps, next as f64 * 0.001);
            next += 1;
        }
        while let Some(b) = big.receive().unwrap() {
            assert_eq!(b.len(), BIG);
            assert_eq!(b.seq(), big_next);
            let sum = u64::from_le_bytes(b[..8].try_into().unwrap());
            assert_eq!(fnv1a(&b[8..]), sum, "1 MB payload {big_next} corrupt");
            let mut expected = vec![0u8; BIG];
            fill_big(&mut expected, big_next);
            assert!(b[..] == expected[..], "1 MB payload {big_next} differs");
            big_next += 1;
        }
        if next < SEQ_COUNT {
            cmd.wait(Duration::from_millis(100)).unwrap();
        } else if big_next < BIG_COUNT {
            big.wait(Duration::from_millis(100)).unwrap();
        }
    }
    assert_eq!(next, SEQ_COUNT, "messages delivered");
    assert_eq!(big_next, BIG_COUNT, "1 MB payloads delivered");
    assert_eq!(cmd.stats().malformed, 0);
    assert_eq!(cmd.stats().missed, 0);
    assert_eq!(child.line(Duration::from_secs(10)), "sent");
    assert!(child.finish(Duration::from_secs(10)), "child failed");
    drop((cmd, big, local));
    let purged = Local::purge_namespace(&LocalConfig::new(&ns).unwrap()).unwrap();
    assert!(purged.is_some(), "a node is left in the namespace");
}

#[test]
fn grid_and_scan_are_read_in_place_from_shared_memory() {
    let ns = namespace("inplace");
    let local = Local::open(&LocalConfig::new(&ns).unwrap(), "parent").unwrap();
    let grids = local
        .subscriber(&grid_link(), MsgKind::Grid, &lossless())
        .unwrap();
    let scans = local
        .subscriber(&scan_link(), MsgKind::Scan, &lossless())
        .unwrap();
    let child = ChildProc::spawn("child_role", "in_place", &ns);
    assert_eq!(child.line(Duration::from_secs(20)), "ready");

    let deadline = Instant::now() + Duration::from_secs(20);
    let (mut grid, mut scan) = (None, None);
    while (grid.is_none() || scan.is_none()) && Instant::now() < deadline {
        if grid.is_none() {
            grid = grids.receive().unwrap();
        }
        if scan.is_none() {
            scan = scans.receive().unwrap();
        }
        if grid.is_none() {
            grids.wait(Duration::from_millis(50)).unwrap();
        } else if scan.is_none() {
            scans.wait(Duration::from_millis(50)).unwrap();
        }
    }
    let grid = grid.unwrap_or_else(|| panic!("no grid: {:?}", grids.stats()));
    let scan = scan.unwrap_or_else(|| panic!("no scan: {:?}", scans.stats()));

    let MsgRef::Grid(g) = grid.msg() else {
        panic!("not a grid")
    };
    assert_eq!((g.width, g.height, g.header.seq), (400, 400, 7));
    assert_eq!(g.header.frame, Frame::Odom);
    assert!(
        g.cells
            .iter()
            .enumerate()
            .all(|(i, c)| *c == (i % 251) as u8)
    );
    let MsgRef::Scan(s) = scan.msg() else {
        panic!("not a scan")
    };
    assert_eq!((s.ranges.len(), s.header.seq), (1081, 9));
    assert!(
        s.ranges
            .iter()
            .enumerate()
            .all(|(i, r)| *r == i as f32 * 0.01)
    );

    // The references are the samples themselves: same address, same extent, and that memory is
    // a shared-memory mapping (not a copy on this process's heap).
    for (name, addr, size, range) in [
        (
            "grid",
            g as *const CostGrid as usize,
            size_of::<CostGrid>(),
            grid.shm_range(),
        ),
        (
            "scan",
            s as *const LaserScan as usize,
            size_of::<LaserScan>(),
            scan.shm_range(),
        ),
    ] {
        assert_eq!(
            addr, range.start,
            "{name}: the reference is not at the sample"
        );
        assert_eq!(
            size,
            range.len(),
            "{name}: the sample is not exactly one message"
        );
        let map = mapping_of(addr).expect("no mapping holds the message");
        assert!(
            map.contains("/dev/shm/"),
            "{name} at {addr:#x} is not in shared memory: {map}"
        );
        let end_map = mapping_of(addr + size - 1).expect("no mapping holds the message's end");
        assert_eq!(map, end_map, "{name} spans two mappings");
    }
    assert_eq!(child.line(Duration::from_secs(10)), "sent");
    drop((grid, scan));
    assert!(child.finish(Duration::from_secs(10)), "child failed");
    drop((grids, scans, local));
    let purged = Local::purge_namespace(&LocalConfig::new(&ns).unwrap()).unwrap();
    assert!(purged.is_some(), "a node is left in the namespace");
}

/// A publisher told its readers run on its own thread sends without waking them: the message is
/// there to receive, a wait does not return for it; told otherwise, the next send wakes the
/// reader again. Copies into blocks that held bigger messages before arrive as sent, with
/// nothing of the earlier ones.
#[test]
fn a_quiet_send_wakes_no_reader_and_copies_overwrite_reused_blocks_whole() {
    let ns = namespace("quiet");
    let local = Local::open(&LocalConfig::new(&ns).unwrap(), "one").unwrap();
    let publisher = local
        .publisher(&grid_link(), MsgKind::Grid, &lossless())
        .unwrap();
    let sub = local
        .subscriber(&grid_link(), MsgKind::Grid, &lossless())
        .unwrap();
    let grid = |n: usize, fill: u8| {
        let mut g = msgs::zeroed_box::<CostGrid>();
        g.width = n as u32;
        g.height = 1;
        g.header.seq = n as u64;
        g.cells.resize(n, fill).unwrap();
        g
    };
    // Let the subscriber see the publisher first (a send before that reaches nobody).
    let deadline = Instant::now() + Duration::from_secs(5);
    while publisher.send_copy(MsgRef::Grid(&grid(1, 1))).unwrap() == 0 {
        assert!(Instant::now() < deadline, "the subscriber never connected");
        std::thread::sleep(Duration::from_millis(10));
    }
    while sub.receive().unwrap().is_some() {}
    while sub.wait(Duration::from_millis(1)).unwrap() {}
    // Big messages, then small ones through the same blocks.
    for (n, fill) in [(160_000, 9u8), (160_000, 8), (100, 3), (7, 4)] {
        publisher.set_notify(false);
        publisher.send_copy(MsgRef::Grid(&grid(n, fill))).unwrap();
        assert!(
            !sub.wait(Duration::from_millis(30)).unwrap(),
            "a quiet send woke the reader"
        );
        let got = sub.receive().unwrap().expect("the message is there");
        let MsgRef::Grid(g) = got.msg() else {
            panic!("not a grid")
        };
        assert_eq!(
            (g.width, g.header.seq, g.cells.len()),
            (n as u32, n as u64, n)
        );
        assert!(g.cells.iter().all(|&c| c == fill));
        drop(got);
        publisher.set_notify(true);
        publisher.send_copy(MsgRef::Grid(&grid(n, fill))).unwrap();
        assert!(
            sub.wait(Duration::from_secs(2)).unwrap(),
            "a send did not wake the reader"
        );
        assert!(sub.receive().unwrap().is_some());
    }
}
