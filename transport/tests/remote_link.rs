//! Remote links over zenoh between two sessions on loopback (one listening on a free port of
//! 127.0.0.1, one connecting), multicast scouting off: a message crosses, a malformed payload is
//! dropped and counted, nothing is encoded without a matching subscriber, and one wait covers
//! local and remote inputs.

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use msgs::{CostGrid, DriveCmd, Msg, MsgKind, zeroed_box};
use transport::{
    LinkName, Local, LocalConfig, LocalQos, Published, RemoteConfig, RemoteSession,
    RemoteSubscriber, WaitOutcome, Waiter, zenoh_config,
};
use zenoh::Wait;

/// Two sessions: `a` listens on a free loopback port, `b` connects to it.
fn pair() -> (RemoteSession, RemoteSession) {
    let listen = RemoteConfig::listen_loopback(0);
    let a = RemoteSession::open(&listen).unwrap();
    let port = a.listen_port().expect("no listening port");
    let b = RemoteSession::open(&RemoteConfig::connect_loopback(port)).unwrap();
    for s in [&a, &b] {
        for l in s.locators() {
            let addr: SocketAddr = l.strip_prefix("tcp/").unwrap().parse().unwrap();
            assert!(
                matches!(addr.ip(), std::net::IpAddr::V4(v4) if v4.octets()[0] == 127),
                "a session listens off loopback: {l}"
            );
        }
    }
    assert!(b.locators().is_empty(), "the connecting session listens");
    // The configs these sessions were opened with.
    for cfg in [listen, RemoteConfig::connect_loopback(port)] {
        let c = zenoh_config(&cfg).unwrap();
        assert_eq!(c.get_json("scouting/multicast/enabled").unwrap(), "false");
    }
    (a, b)
}

fn wait_until(what: &str, timeout: Duration, mut cond: impl FnMut() -> bool) {
    let deadline = Instant::now() + timeout;
    while !cond() {
        assert!(Instant::now() < deadline, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn recv(sub: &RemoteSubscriber, timeout: Duration) -> Option<Msg> {
    let deadline = Instant::now() + timeout;
    loop {
        if let Some(m) = sub.try_recv() {
            return Some(m);
        }
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return None;
        }
        sub.wait(left.min(Duration::from_millis(100))).unwrap();
    }
}

fn grid() -> Box<CostGrid> {
    let mut g = zeroed_box::<CostGrid>();
    g.header.seq = 3;
    g.width = 100;
    g.height = 50;
    g.cells.resize(5000, 0).unwrap();
    for (i, c) in g.cells.iter_mut().enumerate() {
        *c = (i % 200) as u8;
    }
    g
}

#[test]
fn a_message_crosses_two_sessions_on_loopback() {
    let (a, b) = pair();
    let link = LinkName::new("cross", "costmap", "grid").unwrap();
    let sub = a.subscriber(&link, MsgKind::Grid, 8).unwrap();
    let publisher = b.publisher(&link, MsgKind::Grid).unwrap();
    assert_eq!(publisher.key(), "forkflow/cross/costmap/grid");
    wait_until("the subscriber to match", Duration::from_secs(10), || {
        publisher.has_subscribers()
    });
    let g = grid();
    let sent = publisher.publish((&*g).into()).unwrap();
    assert!(matches!(sent, Published::Sent { bytes } if bytes > 5000 && bytes < 6000));
    let got = recv(&sub, Duration::from_secs(10)).expect("nothing arrived");
    assert_eq!(got, Msg::from(g));
    assert_eq!(sub.stats().received, 1);
    assert_eq!(sub.stats().malformed, 0);
}

#[test]
fn a_malformed_payload_is_dropped_and_counted() {
    let (a, b) = pair();
    let link = LinkName::new("bad", "clmpc", "cmd").unwrap();
    let sub = a.subscriber(&link, MsgKind::DriveCmd, 8).unwrap();
    let raw = b.zenoh().declare_publisher(link.key()).wait().unwrap();
    wait_until("the subscriber to match", Duration::from_secs(10), || {
        raw.matching_status().wait().unwrap().matching()
    });

    // Garbage, a truncated message, and a valid message of another kind.
    let cmd: Msg = zeroed_box::<DriveCmd>().into();
    let good = msgs::codec::encode(&cmd).unwrap();
    let other = msgs::codec::encode(&Msg::from(grid())).unwrap();
    raw.put(vec![0xffu8; 37]).wait().unwrap();
    raw.put(good[..good.len() - 3].to_vec()).wait().unwrap();
    raw.put(other).wait().unwrap();
    raw.put(Vec::<u8>::new()).wait().unwrap();
    wait_until(
        "the malformed payloads to be counted",
        Duration::from_secs(10),
        || sub.stats().malformed == 4,
    );
    assert!(
        sub.try_recv().is_none(),
        "a malformed payload was delivered"
    );

    // The link still works.
    raw.put(good).wait().unwrap();
    assert_eq!(recv(&sub, Duration::from_secs(10)), Some(cmd));
    assert_eq!(sub.stats().received, 1);
    assert_eq!(sub.stats().malformed, 4);
}

/// zenoh's own default would take a 1 GiB message (and buffer it while it arrives): a session
/// takes at most [`transport::MAX_REMOTE_MESSAGE_BYTES`]. A 4 MiB put never reaches the
/// subscriber; the link still carries what fits.
#[test]
fn a_message_beyond_the_bound_is_refused_by_the_session() {
    let (a, b) = pair();
    let link = LinkName::new("big", "costmap", "grid").unwrap();
    let sub = a.subscriber(&link, MsgKind::Grid, 8).unwrap();
    let raw = b.zenoh().declare_publisher(link.key()).wait().unwrap();
    wait_until("the subscriber to match", Duration::from_secs(10), || {
        raw.matching_status().wait().unwrap().matching()
    });
    assert_eq!(
        zenoh_config(&RemoteConfig::default())
            .unwrap()
            .get_json("transport/link/rx/max_message_size")
            .unwrap(),
        transport::MAX_REMOTE_MESSAGE_BYTES.to_string()
    );
    raw.put(vec![0u8; 4 << 20]).wait().unwrap();
    let grid: Msg = grid().into();
    raw.put(msgs::codec::encode(&grid).unwrap()).wait().unwrap();
    // The grid after it arrives; the oversized one before it never did (not even as malformed).
    assert_eq!(recv(&sub, Duration::from_secs(10)), Some(grid));
    assert_eq!((sub.stats().received, sub.stats().malformed), (1, 0));
}

#[test]
fn nothing_is_encoded_without_a_matching_subscriber() {
    let (a, b) = pair();
    let link = LinkName::new("match", "fsm", "state").unwrap();
    let publisher = b.publisher(&link, MsgKind::DriveCmd).unwrap();
    let cmd = zeroed_box::<DriveCmd>();

    // Nobody listens: nothing is encoded.
    assert!(!publisher.has_subscribers());
    for _ in 0..10 {
        assert_eq!(
            publisher.publish((&*cmd).into()).unwrap(),
            Published::NoSubscriber
        );
    }
    assert_eq!(publisher.stats().encoded, 0);
    assert_eq!(publisher.stats().skipped, 10);

    // A subscriber on the other session: encoded and delivered.
    let sub = a.subscriber(&link, MsgKind::DriveCmd, 8).unwrap();
    wait_until("the subscriber to match", Duration::from_secs(10), || {
        publisher.has_subscribers()
    });
    assert!(matches!(
        publisher.publish((&*cmd).into()).unwrap(),
        Published::Sent { .. }
    ));
    assert_eq!(publisher.stats().encoded, 1);
    assert!(recv(&sub, Duration::from_secs(10)).is_some());

    // It goes away: encoding stops again.
    drop(sub);
    wait_until("the subscriber to unmatch", Duration::from_secs(10), || {
        !publisher.has_subscribers()
    });
    assert_eq!(
        publisher.publish((&*cmd).into()).unwrap(),
        Published::NoSubscriber
    );
    assert_eq!(publisher.stats().encoded, 1);

    // A message of another kind is refused, not sent.
    assert!(publisher.publish((&*grid()).into()).is_err());
}

#[test]
fn one_wait_covers_local_and_remote_inputs() {
    let (a, b) = pair();
    let remote_link = LinkName::new("wait", "mission", "mission").unwrap();
    let rsub = a.subscriber(&remote_link, MsgKind::DriveCmd, 8).unwrap();
    let rpub = b.publisher(&remote_link, MsgKind::DriveCmd).unwrap();

    let ns = format!("t{}wait", std::process::id());
    let local = Local::open(&LocalConfig::new(&ns).unwrap(), "waiter").unwrap();
    let local_link = LinkName::new("wait", "lidar", "points").unwrap();
    let qos = LocalQos::default();
    let lsub = local
        .subscriber(&local_link, MsgKind::DriveCmd, &qos)
        .unwrap();
    let lpub = local
        .publisher(&local_link, MsgKind::DriveCmd, &qos)
        .unwrap();

    let waiter = Waiter::new().unwrap();
    let mut inputs = waiter.list();
    let li = inputs.add_local(&lsub).unwrap();
    let ri = inputs.add_remote(&rsub).unwrap();
    assert_eq!((li, ri, inputs.len()), (0, 1, 2));

    // Nothing yet: the wait times out (and sleeps: it takes the whole timeout).
    let t = Instant::now();
    assert_eq!(
        inputs
            .wait(Duration::from_millis(50), |_| panic!("spurious"))
            .unwrap(),
        WaitOutcome::Timeout
    );
    assert!(t.elapsed() >= Duration::from_millis(45));

    // A local message wakes input 0 (drained in the callback, so it is handed over once).
    lpub.loan::<DriveCmd>().unwrap().send().unwrap();
    let mut seen = vec![];
    let mut got = 0;
    let out = inputs
        .wait(Duration::from_secs(5), |i| {
            seen.push(i);
            while lsub.receive().unwrap().is_some() {
                got += 1;
            }
        })
        .unwrap();
    assert_eq!((out, &seen[..], got), (WaitOutcome::Ready(1), &[li][..], 1));

    // Not drained in the callback: handed over a second time in the same wait.
    lpub.loan::<DriveCmd>().unwrap().send().unwrap();
    let mut seen = vec![];
    inputs
        .wait(Duration::from_secs(5), |i| seen.push(i))
        .unwrap();
    assert_eq!(seen, vec![li, li]);
    assert!(lsub.receive().unwrap().is_some());
    assert!(lsub.receive().unwrap().is_none());

    // A remote message wakes input 1.
    wait_until(
        "the remote subscriber to match",
        Duration::from_secs(10),
        || rpub.has_subscribers(),
    );
    rpub.publish((&*zeroed_box::<DriveCmd>()).into()).unwrap();
    let mut seen = vec![];
    let mut got = 0;
    let deadline = Instant::now() + Duration::from_secs(10);
    while seen.is_empty() && Instant::now() < deadline {
        inputs
            .wait(Duration::from_millis(200), |i| {
                seen.push(i);
                while rsub.try_recv().is_some() {
                    got += 1;
                }
            })
            .unwrap();
    }
    assert_eq!((&seen[..], got), (&[ri][..], 1));

    // Both drained: the next wait sleeps again.
    assert_eq!(
        inputs
            .wait(Duration::from_millis(20), |_| panic!("spurious"))
            .unwrap(),
        WaitOutcome::Timeout
    );
    drop(inputs);
    drop((lsub, lpub, local));
    assert!(
        Local::purge_namespace(&LocalConfig::new(&ns).unwrap())
            .unwrap()
            .is_some()
    );
}

/// The process runtime's topology: a router per machine (the second connecting to the first) and
/// a client node on each; a client's publisher learns that a client of the *other* router
/// subscribes (matching status through two routers), and the message crosses.
#[test]
fn clients_of_two_connected_routers_match_and_exchange() {
    use transport::Mode;
    let robot = RemoteSession::open(&RemoteConfig {
        mode: Mode::Router,
        ..RemoteConfig::listen_loopback(0)
    })
    .unwrap();
    let robot_port = robot.listen_port().unwrap();
    let offboard = RemoteSession::open(&RemoteConfig {
        mode: Mode::Router,
        connect: vec![format!("tcp/127.0.0.1:{robot_port}")],
        ..RemoteConfig::listen_loopback(0)
    })
    .unwrap();
    let offboard_port = offboard.listen_port().unwrap();
    let client = |port: u16| {
        RemoteSession::open(&RemoteConfig {
            mode: Mode::Client,
            ..RemoteConfig::connect_loopback(port)
        })
        .unwrap()
    };
    let bridge = client(robot_port);
    let monitor = client(offboard_port);
    let link = LinkName::new("r", "bridge", "cmd").unwrap();
    let publisher = bridge.publisher(&link, MsgKind::DriveCmd).unwrap();
    assert!(!publisher.has_subscribers());
    let sub = monitor.subscriber(&link, MsgKind::DriveCmd, 8).unwrap();
    wait_until(
        "the match through two routers",
        Duration::from_secs(5),
        || publisher.has_subscribers(),
    );
    let cmd = DriveCmd {
        v_mps: 0.75,
        ..DriveCmd::default()
    };
    let mut got = None;
    for _ in 0..50 {
        publisher.publish(msgs::MsgRef::DriveCmd(&cmd)).unwrap();
        got = recv(&sub, Duration::from_millis(100));
        if got.is_some() {
            break;
        }
    }
    match got {
        Some(Msg::DriveCmd(c)) => assert_eq!(c.v_mps, 0.75),
        other => panic!("expected the command, got {other:?}"),
    }
    drop(sub);
    wait_until("the unmatch", Duration::from_secs(5), || {
        !publisher.has_subscribers()
    });
}
