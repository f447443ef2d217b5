//! The exit codes every command returns, and the one way bad input is reported.

use flow::Diagnostics;

/// Success.
pub const OK: u8 = 0;
/// The mission (or the command's job) failed.
pub const FAILED: u8 = 1;
/// Bad input (a file that does not validate, a bad argument).
pub const BAD_INPUT: u8 = 2;

/// Prints every diagnostic and the closing line; returns the bad-input exit code.
pub fn report(e: &Diagnostics) -> u8 {
    eprintln!("{e}");
    let n = e.0.len();
    eprintln!(
        "error: {n} problem{} found; nothing was started",
        if n == 1 { "" } else { "s" }
    );
    BAD_INPUT
}
