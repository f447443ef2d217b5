//! Mutual TLS between zenoh sessions on loopback (multicast scouting off): a session with a
//! certificate of the site CA reaches the router and a message crosses; a client with no
//! certificate, with one of another CA, or on plain TCP opens no session; a router whose
//! certificate is not for the address dialled is refused by the session dialling it.

use std::net::IpAddr;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use msgs::{DriveCmd, Msg, MsgKind, zeroed_box};
use transport::remote::Mode;
use transport::tls::{CertDir, Role, Tls};
use transport::{LinkName, RemoteConfig, RemoteSession, zenoh_config};
use zenoh::Wait;

fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ff-mtls-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn identity(ca: &CertDir, name: &str, role: Role, ips: &[IpAddr]) -> Tls {
    ca.issue(name, role, ips, &[]).unwrap().tls
}

/// A router on `tls/<ip>:0` with `tls`; returns it and its endpoint.
fn router(tls: Tls, ip: &str) -> (RemoteSession, String) {
    let r = RemoteSession::open(&RemoteConfig {
        listen: vec![format!("tls/{ip}:0")],
        mode: Mode::Router,
        tls: Some(tls),
        ..RemoteConfig::default()
    })
    .unwrap();
    let port = r.listen_port().expect("no port");
    (r, format!("tls/{ip}:{port}"))
}

fn client(endpoint: &str, tls: Option<Tls>) -> Result<RemoteSession, String> {
    RemoteSession::open(&RemoteConfig {
        connect: vec![endpoint.to_string()],
        mode: Mode::Client,
        tls,
        ..RemoteConfig::default()
    })
    .map_err(|e| e.to_string())
}

#[test]
fn a_session_of_the_site_ca_reaches_the_router_and_a_message_crosses() {
    let d = scratch("ok");
    let ca = CertDir::init(&d).unwrap();
    let (r, at) = router(identity(&ca, "robot", Role::Robot, &[]), "127.0.0.1");
    let c = client(&at, Some(identity(&ca, "mission", Role::Offboard, &[]))).unwrap();
    let cfg = zenoh_config(&RemoteConfig {
        connect: vec![at.clone()],
        tls: Some(ca.identity("mission").unwrap().tls),
        ..RemoteConfig::default()
    })
    .unwrap();
    assert_eq!(
        cfg.get_json("transport/link/tls/enable_mtls").unwrap(),
        "true"
    );
    assert_eq!(cfg.get_json("scouting/multicast/enabled").unwrap(), "false");
    let link = LinkName::new("forklift-1", "clmpc", "cmd").unwrap();
    let sub = r.subscriber(&link, MsgKind::DriveCmd, 8).unwrap();
    let publisher = c.publisher(&link, MsgKind::DriveCmd).unwrap();
    let deadline = Instant::now() + Duration::from_secs(10);
    while !publisher.has_subscribers() {
        assert!(Instant::now() < deadline, "the subscriber never matched");
        std::thread::sleep(Duration::from_millis(5));
    }
    let mut cmd = zeroed_box::<DriveCmd>();
    cmd.v_mps = 0.25;
    publisher.publish((&*cmd).into()).unwrap();
    let got = loop {
        if let Some(m) = sub.try_recv() {
            break m;
        }
        assert!(Instant::now() < deadline, "nothing arrived over TLS");
        sub.wait(Duration::from_millis(100)).unwrap();
    };
    assert_eq!(got, Msg::from(cmd));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn no_certificate_another_cas_certificate_or_plain_tcp_opens_no_session() {
    let d = scratch("site");
    let other = scratch("other");
    let ca = CertDir::init(&d).unwrap();
    let foreign = CertDir::init(&other).unwrap();
    let (_r, at) = router(identity(&ca, "robot", Role::Robot, &[]), "127.0.0.1");
    let port = at.rsplit(':').next().unwrap().to_string();

    // Another CA's certificate, presented properly.
    let e = client(&at, Some(identity(&foreign, "intruder", Role::Robot, &[])));
    assert!(e.is_err(), "a certificate of another CA opened a session");

    // TLS that trusts the site CA but presents no certificate (zenoh's own config: loopback,
    // multicast off, as every config here).
    let mut c = zenoh::Config::default();
    for (k, v) in [
        ("mode", "\"client\"".to_string()),
        ("scouting/multicast/enabled", "false".into()),
        ("scouting/gossip/enabled", "false".into()),
        ("connect/endpoints", format!("[\"{at}\"]")),
        (
            "transport/link/tls/root_ca_certificate",
            format!("{:?}", d.join("ca.pem").to_str().unwrap()),
        ),
        ("transport/link/tls/enable_mtls", "false".into()),
    ] {
        c.insert_json5(k, &v).unwrap();
    }
    assert!(
        zenoh::open(c).wait().is_err(),
        "a client without a certificate opened a session"
    );

    // Plain TCP to the TLS port.
    let e = client(&format!("tcp/127.0.0.1:{port}"), None);
    assert!(e.is_err(), "plain TCP opened a session on the TLS port");

    // A session of the CA is still taken: the refusals were the certificates', not the router's.
    assert!(client(&at, Some(identity(&ca, "monitor", Role::Monitor, &[]))).is_ok());
    let _ = std::fs::remove_dir_all(&d);
    let _ = std::fs::remove_dir_all(&other);
}

#[test]
fn a_router_whose_certificate_is_not_for_the_address_dialled_is_refused() {
    let d = scratch("name");
    let ca = CertDir::init(&d).unwrap();
    // Good for 127.0.0.1 only, listening on 127.0.0.2.
    let (_r, at) = router(identity(&ca, "robot", Role::Robot, &[]), "127.0.0.2");
    let e = client(&at, Some(identity(&ca, "mission", Role::Offboard, &[])));
    assert!(
        e.is_err(),
        "a router's certificate for another address was taken"
    );
    // Issued for that address too: taken.
    let (_r2, at2) = router(
        identity(&ca, "robot2", Role::Robot, &["127.0.0.2".parse().unwrap()]),
        "127.0.0.2",
    );
    assert!(client(&at2, Some(ca.identity("mission").unwrap().tls)).is_ok());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn endpoints_say_their_protocol_and_it_must_match_the_session() {
    let d = scratch("scheme");
    let ca = CertDir::init(&d).unwrap();
    let tls = identity(&ca, "robot", Role::Robot, &[]);
    let e = zenoh_config(&RemoteConfig {
        listen: vec!["tcp/127.0.0.1:0".into()],
        tls: Some(tls),
        ..RemoteConfig::default()
    })
    .unwrap_err()
    .to_string();
    assert!(e.contains("write `tls/127.0.0.1:0`"), "{e}");
    let e = zenoh_config(&RemoteConfig {
        listen: vec!["tls/127.0.0.1:0".into()],
        ..RemoteConfig::default()
    })
    .unwrap_err()
    .to_string();
    assert!(e.contains("needs a certificate"), "{e}");
    let _ = std::fs::remove_dir_all(&d);
}
