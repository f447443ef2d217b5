//! The command line's changes to a dataflow (`--robot`, `--set`, `--listen`, `--connect`,
//! `--process`), and
//! the same as arguments again.

use super::is_key_safe;

/// Changes to a dataflow given on the command line (`forkflow run FILE --robot ID --set
/// NODE.KEY=VALUE --listen EP --connect EP`): one graph file serves several forklifts, each run
/// with its own id, parameters and router endpoint. `forkflow run` hands the same to every node
/// it starts ([`Overrides::to_args`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    /// The robot id in place of the file's.
    pub robot: Option<String>,
    /// Node parameters set: (node id, key, value).
    pub sets: Vec<(String, String, serde_json::Value)>,
    /// The machine's listen endpoints in place of the file's.
    pub listen: Vec<String>,
    /// Endpoints the machine connects to as well as the file's.
    pub connect: Vec<String>,
    /// Processes nodes run in: (node id or `*` for every built-in node, process name).
    pub processes: Vec<(String, String)>,
}

impl Overrides {
    /// Parses `NODE.KEY=VALUE`; VALUE is read as JSON when it is JSON (a number, `true`, a
    /// list…), else taken as a string.
    pub fn parse_set(s: &str) -> Result<(String, String, serde_json::Value), String> {
        let Some((path, value)) = s.split_once('=') else {
            return Err(format!("--set `{s}`: expected NODE.KEY=VALUE"));
        };
        let Some((node, key)) = path.split_once('.') else {
            return Err(format!("--set `{s}`: expected NODE.KEY=VALUE"));
        };
        if !is_key_safe(node) || key.is_empty() {
            return Err(format!("--set `{s}`: expected NODE.KEY=VALUE"));
        }
        let value = serde_json::from_str(value)
            .unwrap_or_else(|_| serde_json::Value::String(value.to_string()));
        Ok((node.to_string(), key.to_string(), value))
    }

    /// Parses `NODE=NAME` (`--process`): node NODE (`*`: every built-in node) runs in process
    /// NAME.
    pub fn parse_process(s: &str) -> Result<(String, String), String> {
        match s.split_once('=') {
            Some((node, name)) if (node == "*" || is_key_safe(node)) && is_key_safe(name) => {
                Ok((node.to_string(), name.to_string()))
            }
            _ => Err(format!(
                "--process `{s}`: expected NODE=NAME (NODE a node id or `*`; NAME of letters, digits, `_` and `-`)"
            )),
        }
    }

    /// Nothing to change.
    pub fn is_empty(&self) -> bool {
        self == &Self::default()
    }

    /// The same overrides as command-line arguments.
    pub fn to_args(&self) -> Vec<String> {
        let mut a = Vec::new();
        if let Some(r) = &self.robot {
            a.extend(["--robot".to_string(), r.clone()]);
        }
        for (n, k, v) in &self.sets {
            // A string goes bare unless it would read back as something else (`"7"`, `"true"`).
            let v = match v {
                serde_json::Value::String(s)
                    if serde_json::from_str::<serde_json::Value>(s).is_err() =>
                {
                    s.clone()
                }
                v => v.to_string(),
            };
            a.extend(["--set".to_string(), format!("{n}.{k}={v}")]);
        }
        for e in &self.listen {
            a.extend(["--listen".to_string(), e.clone()]);
        }
        for e in &self.connect {
            a.extend(["--connect".to_string(), e.clone()]);
        }
        for (n, p) in &self.processes {
            a.extend(["--process".to_string(), format!("{n}={p}")]);
        }
        a
    }

    /// [`Overrides::to_args`] read back (a recorded run's overrides): `--robot R`, `--set
    /// NODE.KEY=VALUE`, `--listen E`, `--connect E` and `--process NODE=NAME`, each flag followed by its value (also as
    /// `--flag=value`); anything else is an error that names it.
    pub fn from_args(args: &[String]) -> Result<Self, String> {
        let mut o = Overrides::default();
        let mut it = args.iter();
        while let Some(a) = it.next() {
            let (flag, inline) = match a.split_once('=') {
                Some((f, v)) if f.starts_with("--") => (f, Some(v.to_string())),
                _ => (a.as_str(), None),
            };
            let mut value = || -> Result<String, String> {
                match &inline {
                    Some(v) => Ok(v.clone()),
                    None => it
                        .next()
                        .cloned()
                        .ok_or(format!("`{flag}` without its value")),
                }
            };
            match flag {
                "--robot" => o.robot = Some(value()?),
                "--set" => o.sets.push(Overrides::parse_set(&value()?)?),
                "--listen" => o.listen.push(value()?),
                "--connect" => o.connect.push(value()?),
                "--process" => o.processes.push(Overrides::parse_process(&value()?)?),
                other => return Err(format!("unexpected argument `{other}`")),
            }
        }
        Ok(o)
    }
}
