//! `forkflow`: parse the command line, run the command, map the outcome to an exit code.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = forkflow::cli::Cli::parse();
    ExitCode::from(forkflow::cli::run(cli))
}
