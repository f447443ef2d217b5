//! The links of the forkflow process runtime.
//!
//! A link carries one output of one node (`<robot>/<node>/<output>`, see [`LinkName`]) to the
//! inputs that read it. Two kinds:
//!
//! - **local** ([`local`]): both ends on one machine, over iceoryx2 shared memory. The message
//!   types of `msgs` are flat `#[repr(C)]` blocks without pointers, so a publisher *loans* a block
//!   in shared memory and writes the message in place ([`LocalPublisher::loan`]), and a
//!   subscriber hands out a [`msgs::MsgRef`] that borrows the shared-memory sample
//!   ([`Received::msg`]): no copy and no encode/decode on a local hop, whatever the size.
//! - **remote** ([`remote`]): to another machine, over zenoh, key `forkflow/<robot>/<node>/<output>`,
//!   payload [`msgs::codec::encode`]. An output is encoded and put only while a remote subscriber
//!   matches; a malformed payload from the network is dropped and counted, never a panic. Every
//!   zenoh config comes from [`remote::zenoh_config`], which turns multicast scouting off and
//!   refuses endpoints off loopback unless the caller explicitly allows them.
//!
//! A process waits on all of its inputs at once, local and remote, with one blocking
//! [`Waiter`] (an iceoryx2 `WaitSet`; a remote input wakes it through an eventfd):
//!
//! ```no_run
//! use std::time::Duration;
//! use transport::{LinkName, Local, LocalConfig, LocalQos, Waiter};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let local = Local::open(&LocalConfig::new("forkflow")?, "costmap")?; // cleans dead nodes first
//! let points = local.subscriber(&LinkName::new("forklift-1", "lidar", "points")?,
//!                               msgs::MsgKind::Points, &LocalQos::default())?;
//! let grid = local.publisher(&LinkName::new("forklift-1", "costmap", "grid")?,
//!                            msgs::MsgKind::Grid, &LocalQos::default())?;
//! let waiter = Waiter::new()?;
//! let mut inputs = waiter.list();
//! let points_input = inputs.add_local(&points)?;
//! loop {
//!     inputs.wait(Duration::from_millis(200), |input| {
//!         if input == points_input {
//!             while let Ok(Some(sample)) = points.receive() {
//!                 let _in_place: msgs::MsgRef<'_> = sample.msg(); // borrows shared memory
//!                 if let Ok(mut out) = grid.loan::<msgs::CostGrid>() {
//!                     out.width = 200; // written in place in shared memory
//!                     let _ = out.send();
//!                 }
//!             }
//!         }
//!     })?;
//! #   break;
//! }
//! # Ok(())
//! # }
//! ```
//!
//! Their benchmark (`forkflow bench transport`) is `stack::bench::transport`.
#![warn(missing_docs)]

mod flat;
pub mod local;
pub mod private;
pub mod remote;
pub mod tls;
mod wait;

pub use flat::FlatMsg;
pub use local::{
    CleanupReport, Loan, Local, LocalBytesPublisher, LocalBytesSubscriber, LocalConfig, LocalError,
    LocalPublisher, LocalQos, LocalSubscriber, Received, ReceivedBytes,
};
pub use remote::{
    MAX_REMOTE_MESSAGE_BYTES, Mode, Published, RemoteConfig, RemoteError, RemotePublisher,
    RemoteSession, RemoteSubscriber, zenoh_config,
};
pub use wait::{WaitError, WaitList, WaitOutcome, Waiter};

/// The name of a link: the output `output` of node `node` of robot `robot`.
///
/// On zenoh the key is `forkflow/<robot>/<node>/<output>` ([`LinkName::key`]); the iceoryx2
/// services of a local link are named the same.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct LinkName {
    robot: String,
    node: String,
    output: String,
}

/// A part of a [`LinkName`] is empty or holds a character that is not allowed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("bad link name part `{part}`: {reason}")]
pub struct LinkNameError {
    /// The offending part.
    pub part: String,
    /// Why it is refused.
    pub reason: &'static str,
}

impl LinkName {
    /// The link of `robot`'s node `node`, output `output`. Each part must be non-empty and made of
    /// ASCII letters, digits, `-`, `_` and `.` (so that it is one chunk of a zenoh key expression
    /// and of an iceoryx2 service name, with no wildcard or separator in it).
    pub fn new(robot: &str, node: &str, output: &str) -> Result<Self, LinkNameError> {
        for part in [robot, node, output] {
            check_part(part)?;
        }
        Ok(Self {
            robot: robot.to_owned(),
            node: node.to_owned(),
            output: output.to_owned(),
        })
    }

    /// The key and service name: `forkflow/<robot>/<node>/<output>`.
    pub fn key(&self) -> String {
        format!("forkflow/{}/{}/{}", self.robot, self.node, self.output)
    }

    /// The robot.
    pub fn robot(&self) -> &str {
        &self.robot
    }

    /// The node that owns the output.
    pub fn node(&self) -> &str {
        &self.node
    }

    /// The output.
    pub fn output(&self) -> &str {
        &self.output
    }
}

impl std::fmt::Display for LinkName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.key())
    }
}

fn check_part(part: &str) -> Result<(), LinkNameError> {
    let err = |reason| LinkNameError {
        part: part.to_owned(),
        reason,
    };
    if part.is_empty() {
        return Err(err("empty"));
    }
    if part.len() > 64 {
        return Err(err("longer than 64 bytes"));
    }
    if !part
        .bytes()
        .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'-' | b'_' | b'.'))
    {
        return Err(err(
            "only ASCII letters, digits, `-`, `_` and `.` are allowed",
        ));
    }
    Ok(())
}

/// `CLOCK_MONOTONIC` in nanoseconds: the same clock in every process of the machine, so a
/// publisher's reading in a payload gives the subscriber the one-way latency.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    if rc != 0 {
        return 0;
    }
    (ts.tv_sec as u64)
        .saturating_mul(1_000_000_000)
        .saturating_add(ts.tv_nsec as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn link_key_is_the_documented_one() {
        let l = LinkName::new("forklift-1", "lidar", "points").unwrap();
        assert_eq!(l.key(), "forkflow/forklift-1/lidar/points");
        assert_eq!(l.to_string(), l.key());
    }

    #[test]
    fn link_parts_refuse_separators_and_wildcards() {
        for bad in ["", "a/b", "*", "a**", "$x", "a b", "é"] {
            assert!(LinkName::new("r", bad, "o").is_err(), "{bad:?} accepted");
        }
    }

    #[test]
    fn monotonic_clock_advances() {
        let a = monotonic_ns();
        let b = monotonic_ns();
        assert!(a > 0 && b >= a);
    }
}
