//! SICK 2D laser scanners (LMS1xx, LMS5xx, TiM5xx, TiM7xx) for the forkflow stack.
//!
//! - [`cola`]: the CoLa-B and CoLa-A telegrams — framing, a streaming decoder, the commands the
//!   driver sends and the `LMDscandata` scan telegram, every field of it.
//! - [`convert`]: a scan telegram to the stack's [`msgs::LaserScan`] and back (the angle
//!   convention, units, no-return beams, an upside-down mount).
//! - [`driver`]: a TCP client that logs in, starts the stream, decodes it on a thread into a
//!   bounded queue and reconnects with backoff; [`scanner::Scanner`] on top of it decides what to
//!   publish and stops when the scans go stale.
//! - [`emulator`]: a scanner on loopback that serves the scans it is given, for rehearsal and
//!   tests.
//! - [`forklift::clock`]: the drive's clock at the moment a scan was decoded, for its stamp.
//! - [`operator`]: the `sick_scanner` and `sick_emulator` dataflow operators.
#![warn(missing_docs)]

pub mod cola;
pub mod convert;
pub mod driver;
pub mod emulator;
pub mod operator;
pub mod params;
pub mod scanner;

pub use operator::register;
