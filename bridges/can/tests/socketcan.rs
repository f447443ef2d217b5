//! SocketCAN: the bridge's frames over a `vcan` interface. It needs the `socketcan` feature, root
//! and the vcan module, which a default test run has not: the test is ignored, with the reason,
//! and shows as ignored — never as passed. Run it where they are:
//! `cargo test -p can-bridge --features socketcan --test socketcan -- --ignored`; there it fails,
//! saying why, if the interface cannot be made. Never faked.

use std::process::Command;

/// Why this build cannot talk SocketCAN at all, if it cannot.
fn no_socketcan_build() -> Option<String> {
    if !cfg!(target_os = "linux") {
        return Some("SocketCAN is Linux only".into());
    }
    if !cfg!(feature = "socketcan") {
        return Some(
            "this build has no SocketCAN transport (run with `--features can-bridge/socketcan`)"
                .into(),
        );
    }
    None
}

/// What the machine says of the vcan module (for the skip message).
pub fn vcan_module_state() -> String {
    let in_sys = std::path::Path::new("/sys/module/vcan").exists();
    let in_proc = std::fs::read_to_string("/proc/modules")
        .map(|m| m.lines().any(|l| l.starts_with("vcan ")))
        .ok();
    let modprobe = match Command::new("modprobe").arg("vcan").output() {
        Ok(o) if o.status.success() => "`modprobe vcan` succeeded".to_string(),
        Ok(o) => format!(
            "`modprobe vcan` failed: {}",
            String::from_utf8_lossy(&o.stderr).trim()
        ),
        Err(e) => format!("no modprobe ({e})"),
    };
    format!(
        "/sys/module/vcan {}, /proc/modules {}, {modprobe}",
        if in_sys { "exists" } else { "absent" },
        match in_proc {
            Some(true) => "lists vcan",
            Some(false) => "does not list vcan",
            None => "absent",
        }
    )
}

#[test]
#[ignore = "needs the socketcan feature, root and the vcan module: cargo test -p can-bridge --features socketcan --test socketcan -- --ignored"]
fn frames_cross_a_vcan_interface() {
    if let Some(why) = no_socketcan_build() {
        panic!("asked to run, but {why}");
    }
    #[cfg(all(feature = "socketcan", target_os = "linux"))]
    with_vcan::run();
}

#[cfg(all(feature = "socketcan", target_os = "linux"))]
mod with_vcan {
    use std::process::Command;

    use can_bridge::{BusEvent, CanBus, DriveCommand, ForkliftCan, Payload};

    const IFACE: &str = "fkflowvcan0";

    struct Link;

    impl Link {
        fn add() -> Result<Link, String> {
            let _ = Command::new("ip").args(["link", "del", IFACE]).output();
            let run = |args: &[&str]| -> Result<(), String> {
                let o = Command::new("ip")
                    .args(args)
                    .output()
                    .map_err(|e| format!("ip: {e}"))?;
                if o.status.success() {
                    Ok(())
                } else {
                    Err(String::from_utf8_lossy(&o.stderr).trim().to_string())
                }
            };
            run(&["link", "add", "dev", IFACE, "type", "vcan"])?;
            run(&["link", "set", "up", IFACE])?;
            Ok(Link)
        }
    }

    impl Drop for Link {
        fn drop(&mut self) {
            let _ = Command::new("ip").args(["link", "del", IFACE]).output();
        }
    }

    pub fn run() {
        let _link = match Link::add() {
            Ok(l) => l,
            Err(why) => {
                let state = super::vcan_module_state();
                panic!(
                    "`ip link add dev {IFACE} type vcan` failed ({why}): no vcan here ({state})"
                );
            }
        };
        let can = ForkliftCan::shipped().unwrap();
        let mut a = can_bridge::socketcan::open(IFACE).unwrap();
        let mut b = can_bridge::socketcan::open(IFACE).unwrap();
        assert_eq!(b.recv().unwrap(), None, "non-blocking and empty");
        let f = can.encode(
            &Payload::DriveCommand(DriveCommand {
                left_radps: -0.5,
                right_radps: 1.234,
                enable: true,
            }),
            5,
        );
        a.send(&f).unwrap();
        let mut got = None;
        for _ in 0..1000 {
            if let Some(ev) = b.recv().unwrap() {
                got = Some(ev);
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
        assert_eq!(got, Some(BusEvent::Frame(f)));
        assert_eq!(
            got.map(|e| match e {
                BusEvent::Frame(f) => f.data().to_vec(),
                _ => vec![],
            }),
            Some(vec![0x18, 0xFC, 0xA4, 0x09, 0x01, 0x00, 0x05, 0x3B])
        );
    }
}
