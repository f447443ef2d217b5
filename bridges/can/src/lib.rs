//! The forklift's drive over CAN.
//!
//! - [`dbc`]: a DBC file parsed by `can-dbc`, messages and signals looked up by name once, and a
//!   generic codec from their layout (bit position, length, byte order, signedness, factor,
//!   offset, range). The shipped file is `bridges/can/forklift.dbc`.
//! - [`protocol`]: the forklift's frames on that layout ([`ForkliftCan`]): the drive command,
//!   both wheels' feedback, the drive's status, the fork command and status, each sealed with a
//!   4-bit rolling counter and a CRC-8; a receiver's [`protocol::Counters`].
//! - [`kinematics`]: v, ω ↔ wheel speeds ([`DiffDrive`]) and odometry from encoder ticks,
//!   integrated as exact arcs ([`TickOdometry`]).
//! - [`bus`]: the [`CanBus`] trait (non-blocking send and receive) and the in-process
//!   [`VirtualBus`] with fault injection; [`socketcan`]: Linux SocketCAN behind the `socketcan`
//!   feature.
//! - [`supervisor`]: why the command must be zero now ([`supervisor::Supervisor`]): the
//!   watchdog, the drive's emergency stop and faults, bus-off and error frames, a silent drive.
//! - [`operator`]: the `can_bridge` operator ([`CanBridge`], registered by [`register`]), and the
//!   [`Plant`] on the other side of its bus: nothing on a truck ([`Truck`]); a simulated drive
//!   and world in a rehearsal, which the `can-rehearsal` crate builds (this crate never links
//!   the simulator).
#![warn(missing_docs)]

pub mod bus;
pub mod dbc;
pub mod kinematics;
pub mod operator;
pub mod protocol;
pub mod socketcan;
pub mod supervisor;

pub use bus::{BusError, BusEvent, CanBus, CanFrame, CanId, VirtualBus, VirtualEndpoint};
pub use dbc::{ByteOrder, Database, MessageLayout, SignalLayout};
pub use kinematics::{DiffDrive, TickOdometry, WheelRates, arc};
pub use operator::{
    BridgeConfig, BridgeStats, BusKind, CAN_BRIDGE, CanBridge, CanBridgeParams, Plant, Setup,
    StatsHandle, StopReason, StopTicks, Truck, build_truck, register, setup,
};
pub use protocol::{
    CounterCheck, Counters, DriveCommand, DriveStatusFrame, ForkAction, ForkCommand, ForkStatus,
    ForkliftCan, FrameError, MessageKind, Payload, Wheel, WheelFeedback, crc8,
};
