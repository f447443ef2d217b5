//! `forkflow`: parse the command line, run the command, map the outcome to an exit code.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    // The transport benchmark re-runs this program as its subscriber process; that child mode is
    // dispatched here, before argument parsing, and exits.
    stack::bench::transport::main_hook();
    let cli = forkflow::cli::Cli::parse();
    ExitCode::from(forkflow::cli::run(cli))
}
