//! A process killed with SIGKILL leaves its iceoryx2 node and services behind; the next
//! `Local::open` in the namespace removes them.

mod common;

use std::time::{Duration, Instant};

use common::{ChildProc, NS, ROLE, namespace, tell, wait_for_parent};
use msgs::{DriveCmd, MsgKind, MsgRef};
use transport::{LinkName, Local, LocalConfig, LocalQos};

fn link() -> LinkName {
    LinkName::new("test", "victim", "cmd").unwrap()
}

#[test]
#[ignore = "the child process the other tests here start (with --ignored), not a test of its own"]
fn child_role() {
    let Ok(role) = std::env::var(ROLE) else {
        return;
    };
    assert_eq!(role, "victim");
    let ns = std::env::var(NS).unwrap();
    let local = Local::open(&LocalConfig::new(&ns).unwrap(), "victim").unwrap();
    let qos = LocalQos::default();
    let publisher = local.publisher(&link(), MsgKind::DriveCmd, &qos).unwrap();
    let _subscriber = local.subscriber(&link(), MsgKind::DriveCmd, &qos).unwrap();
    publisher.loan::<DriveCmd>().unwrap().send().unwrap();
    tell("ready");
    // Killed here by the parent.
    wait_for_parent(Duration::from_secs(60));
}

/// The files of a namespace in /dev/shm.
fn shm_files(prefix: &str) -> Vec<String> {
    std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with(prefix))
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn resources_of_a_killed_process_are_cleaned_at_the_next_start() {
    let ns = namespace("stale");
    let config = LocalConfig::new(&ns).unwrap();
    let mut child = ChildProc::spawn("child_role", "victim", &ns);
    assert_eq!(child.line(Duration::from_secs(20)), "ready");
    child.kill(); // SIGKILL: no destructor runs in the child.

    // What it left behind.
    assert_eq!(Local::dead_nodes(&config).unwrap(), 1, "the dead node");
    assert!(Local::link_exists(&config, &link()).unwrap(), "its service");
    assert!(!shm_files(&config.prefix()).is_empty(), "its shared memory");

    // The next start cleans it up.
    let local = Local::open(&config, "next").unwrap();
    assert_eq!(local.cleanup().cleaned, 1, "{:?}", local.cleanup());
    assert_eq!(local.cleanup().failed, 0);
    assert_eq!(Local::dead_nodes(&config).unwrap(), 0);
    assert!(
        !Local::link_exists(&config, &link()).unwrap(),
        "the stale service is still there"
    );

    // And the link works again, with fresh resources.
    let qos = LocalQos::default();
    let sub = local.subscriber(&link(), MsgKind::DriveCmd, &qos).unwrap();
    let publisher = local.publisher(&link(), MsgKind::DriveCmd, &qos).unwrap();
    let mut m = publisher.loan::<DriveCmd>().unwrap();
    m.v_mps = 0.5;
    assert_eq!(m.send().unwrap(), 1);
    let deadline = Instant::now() + Duration::from_secs(5);
    let got = loop {
        if let Some(r) = sub.receive().unwrap() {
            break r;
        }
        assert!(Instant::now() < deadline, "nothing received");
        sub.wait(Duration::from_millis(50)).unwrap();
    };
    let MsgRef::DriveCmd(c) = got.msg() else {
        panic!("not a command")
    };
    assert_eq!(c.v_mps, 0.5);
    drop((got, sub, publisher, local));
    // After a clean shutdown only iceoryx2's small global management segment is left; purging
    // the namespace removes it too.
    let left = shm_files(&config.prefix());
    assert!(
        left.iter().all(|f| f.ends_with(".global_mgmt")) && left.len() <= 1,
        "shared memory left after a clean shutdown: {left:?}"
    );
    assert!(Local::purge_namespace(&config).unwrap().is_some());
    assert_eq!(shm_files(&config.prefix()), Vec::<String>::new());
}
