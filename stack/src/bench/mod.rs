//! Benchmarks that need more than one process or the whole stack, run by `forkflow bench`.
//!
//! - [`transport`]: the local link (iceoryx2) beside zenoh over TCP, zenoh's shared memory and
//!   the bare wake-up floor, publisher and subscriber in separate processes (the program
//!   re-executes itself as the subscriber: its `main` calls [`transport::main_hook`] first).

pub mod sim;
pub mod transport;
