//! A command's graph: the dataflow file loaded against the built-in operators, and the
//! command line's overrides of it.

use std::path::Path;

use clap::{Args, Parser};
use flow::Dataflow;

use crate::exit::{BAD_INPUT, report};

/// One graph file run as one of several forklifts: its robot id, node parameters and router
/// endpoint changed for this run (`forkflow run` hands them to every node it starts).
#[derive(Debug, Clone, Default, Args)]
pub struct OverrideArgs {
    /// The robot id in place of the file's (the namespace of every zenoh key).
    #[arg(long)]
    pub robot: Option<String>,
    /// A node parameter, NODE.KEY=VALUE (VALUE read as JSON when it is, else as a string);
    /// repeatable.
    #[arg(long = "set", value_name = "NODE.KEY=VALUE")]
    pub set: Vec<String>,
    /// The machine's zenoh listen endpoint in place of the file's (a graph of one machine);
    /// repeatable.
    #[arg(long)]
    pub listen: Vec<String>,
    /// An endpoint the machine's router connects to as well (a graph of one machine);
    /// repeatable.
    #[arg(long)]
    pub connect: Vec<String>,
    /// Run node NODE in process NAME with the other nodes of its machine put there
    /// (`process:` in the file; `*` for every built-in node: one process for the machine);
    /// repeatable.
    #[arg(long = "process", value_name = "NODE=NAME")]
    pub process: Vec<String>,
}

impl OverrideArgs {
    /// [`flow::Overrides::to_args`] read back (a recorded run's overrides).
    pub fn from_args(args: &[String]) -> Result<flow::Overrides, String> {
        /// The overrides alone, as a command line.
        #[derive(Parser)]
        struct Only {
            #[command(flatten)]
            o: OverrideArgs,
        }
        Only::try_parse_from(std::iter::once("forkflow").chain(args.iter().map(String::as_str)))
            .map_err(|e| e.kind().to_string())?
            .o
            .overrides()
    }

    /// The overrides, or the error for a malformed `--set` or `--process`.
    pub fn overrides(&self) -> Result<flow::Overrides, String> {
        Ok(flow::Overrides {
            robot: self.robot.clone(),
            sets: self
                .set
                .iter()
                .map(|s| flow::Overrides::parse_set(s))
                .collect::<Result<_, _>>()?,
            listen: self.listen.clone(),
            connect: self.connect.clone(),
            processes: self
                .process
                .iter()
                .map(|s| flow::Overrides::parse_process(s))
                .collect::<Result<_, _>>()?,
        })
    }
}

/// Loads and validates a dataflow file against the built-in operators, printing every error.
pub fn load(path: &Path) -> Result<Dataflow, u8> {
    Dataflow::load(path, &crate::registry()).map_err(|e| report(&e))
}

/// [`load`], then the command line's overrides applied (exit 2 when they do not fit).
pub fn load_with(path: &Path, o: &flow::Overrides) -> Result<Dataflow, u8> {
    let mut df = load(path)?;
    if let Err(e) = df.apply(o) {
        eprintln!("error: {}: {e}", path.display());
        return Err(BAD_INPUT);
    }
    Ok(df)
}
