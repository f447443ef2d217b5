//! The certificate each zenoh session of the runtime presents ([`transport::tls`]): a machine's
//! supervisor and nodes present the machine's, a watching tool its own; a machine set
//! `insecure: true` presents none and speaks plain TCP.

use std::net::IpAddr;
use std::path::Path;

use flow::{Dataflow, MachineIndex, Security};
use transport::tls::{self, CertDir, DevMade, Role, Tls};

/// The name the development CA issues watching tools (`forkflow monitor`, `echo`, `record`, …).
pub const TOOL_IDENTITY: &str = "monitor";

/// The certificate machine `m` of `df` presents, or [`None`] for plain TCP; and a line to say
/// when the development CA was made or issued it.
pub fn machine_tls(
    df: &Dataflow,
    m: MachineIndex,
) -> Result<(Option<Tls>, Option<String>), String> {
    let machine = &df.machines()[m.0];
    let Security::Tls { certs, .. } = &machine.security else {
        return Ok((None, None));
    };
    let Some(name) = machine.identity(df.robot()) else {
        return Ok((None, None));
    };
    let ctx = |e: tls::TlsError| format!("machine `{}`: {e}", machine.name);
    match certs {
        Some(dir) => {
            let id = CertDir::open(dir)
                .and_then(|cd| cd.identity(&name))
                .map_err(ctx)?;
            Ok((Some(id.tls), None))
        }
        None => {
            // The file's first machine is the robot's own computer.
            let role = if m.0 == 0 {
                Role::Robot
            } else {
                Role::Offboard
            };
            let ips = addresses(machine.listen.iter());
            development(&name, role, &ips).map_err(ctx)
        }
    }
}

/// The certificate the sessions a node opens itself present (a `fleet_link`, a shared world):
/// its machine's, or [`None`] for a machine set `insecure: true`. The supervisor made it before
/// it started the node.
pub fn node_tls(df: &Dataflow, node: flow::NodeIndex) -> Result<Option<Tls>, String> {
    machine_tls(df, df.node(node).machine).map(|(tls, _)| tls)
}

/// What [`node_tls`] would give, for checking the endpoints of the sessions node `node` opens
/// against its machine's security (`forkflow check`) without making a certificate: a stand-in
/// naming no files, or [`None`] for a machine set `insecure: true`.
pub fn node_tls_unmade(df: &Dataflow, node: flow::NodeIndex) -> Option<Tls> {
    df.machines()[df.node(node).machine.0]
        .identity(df.robot())
        .map(|_| Tls {
            ca: Default::default(),
            cert: Default::default(),
            key: Default::default(),
        })
}

/// The name the fleet manager's certificate has unless told otherwise.
pub const FLEET_IDENTITY: &str = "fleet-manager";

/// The certificate the fleet manager's router presents on `listen`: none for a `tcp/` endpoint;
/// else `identity` (default [`FLEET_IDENTITY`]) of the directory `certs`, or of the development
/// CA (role fleet, good for `listen`'s address); and a line to say when the development CA made
/// it.
pub fn fleet_tls(
    listen: &str,
    certs: Option<&Path>,
    identity: Option<&str>,
) -> Result<(Option<Tls>, Option<String>), String> {
    let ips = addresses(std::iter::once(&listen.to_string()));
    endpoint_tls(
        listen,
        certs,
        identity.unwrap_or(FLEET_IDENTITY),
        Role::Fleet,
        &ips,
    )
}

/// Checks the certificate of every machine of `df` that names a certificate directory (the
/// development CA's are made when a machine runs): present, of that directory's CA, good now.
pub fn check_certificates(df: &Dataflow) -> Vec<String> {
    let mut out = Vec::new();
    for machine in df.machines() {
        if let (
            Security::Tls {
                certs: Some(dir), ..
            },
            Some(name),
        ) = (&machine.security, machine.identity(df.robot()))
            && let Err(e) = CertDir::open(dir).and_then(|cd| cd.identity(&name))
        {
            out.push(format!("machine `{}`: {e}", machine.name));
        }
    }
    out
}

/// The certificate a watching tool presents to the router at `endpoint`: none for a `tcp/` one;
/// else `identity` (default [`TOOL_IDENTITY`]) of the directory `certs`, or of the development CA.
pub fn tool_tls(
    endpoint: &str,
    certs: Option<&Path>,
    identity: Option<&str>,
) -> Result<(Option<Tls>, Option<String>), String> {
    endpoint_tls(
        endpoint,
        certs,
        identity.unwrap_or(TOOL_IDENTITY),
        Role::Monitor,
        &[],
    )
}

/// The certificate a session of its own (not a graph machine's) presents on `endpoint`: none
/// for a `tcp/` one; else `name` of the directory `certs`, or of the development CA (with `role`,
/// good for `ips`), and a line to say when the development CA made it.
fn endpoint_tls(
    endpoint: &str,
    certs: Option<&Path>,
    name: &str,
    role: Role,
    ips: &[IpAddr],
) -> Result<(Option<Tls>, Option<String>), String> {
    if !transport::remote::is_tls(endpoint) {
        return Ok((None, None));
    }
    match certs {
        Some(dir) => {
            let id = CertDir::open(dir)
                .and_then(|cd| cd.identity(name))
                .map_err(|e| e.to_string())?;
            Ok((Some(id.tls), None))
        }
        None => development(name, role, ips).map_err(|e| e.to_string()),
    }
}

fn development(
    name: &str,
    role: Role,
    ips: &[IpAddr],
) -> Result<(Option<Tls>, Option<String>), tls::TlsError> {
    let (id, made) = tls::development_identity(name, role, ips)?;
    // The CA's certificate sits in the development CA's directory.
    let dir = id.tls.ca.parent().unwrap_or(Path::new(".")).to_path_buf();
    let note = match made {
        DevMade::Nothing => None,
        DevMade::Ca => Some(format!(
            "made the development CA in {} and issued `{name}` ({role}) from it: good for this computer's rehearsals; a truck takes a site CA (`forkflow certs init`)",
            dir.display()
        )),
        DevMade::Identity => Some(format!(
            "issued `{name}` ({role}) from the development CA in {}",
            dir.display()
        )),
    };
    Ok((Some(id.tls), note))
}

/// The addresses of endpoints `<proto>/<ip>:<port>` other than loopback (a certificate is
/// always good for those).
fn addresses<'a>(endpoints: impl Iterator<Item = &'a String>) -> Vec<IpAddr> {
    let mut out = Vec::new();
    for e in endpoints {
        let Some((_, rest)) = e.split_once('/') else {
            continue;
        };
        if let Ok(a) = rest.parse::<std::net::SocketAddr>()
            && !a.ip().is_loopback()
            && !out.contains(&a.ip())
        {
            out.push(a.ip());
        }
    }
    out
}

/// Who a grant of a router's access control is for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Grantee {
    /// Any session with a certificate of the CA (a watching tool, another forklift, a machine of
    /// the graph).
    AnyCertificate,
    /// The sessions presenting the certificate of machine `machine`: its supervisor and nodes.
    Machine {
        /// The machine.
        machine: String,
        /// The certificate's name.
        identity: String,
    },
}

/// What a grant lets its grantee send into the router.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Grant {
    /// Subscribe, query and watch liveliness (read).
    Read,
    /// Put samples.
    Put,
    /// Hold liveliness tokens.
    Token,
    /// Answer queries.
    Answer,
}

impl Grant {
    /// zenoh's message kinds for it.
    fn messages(self) -> &'static [&'static str] {
        match self {
            Grant::Read => &[
                "declare_subscriber",
                "declare_liveliness_subscriber",
                "liveliness_query",
                "query",
            ],
            Grant::Put => &["put"],
            Grant::Token => &["liveliness_token"],
            Grant::Answer => &["declare_queryable", "reply"],
        }
    }

    fn name(self) -> &'static str {
        match self {
            Grant::Read => "read",
            Grant::Put => "put",
            Grant::Token => "token",
            Grant::Answer => "answer",
        }
    }
}

/// One rule of a router's access control: `who` may send `grant` messages on `keys`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rule {
    /// For whom.
    pub who: Grantee,
    /// What.
    pub grant: Grant,
    /// On which keys (zenoh key expressions).
    pub keys: Vec<String>,
}

impl Rule {
    /// Any certificate of the CA may read every forkflow key: the first rule of every router.
    fn anyone_reads() -> Rule {
        Rule {
            who: Grantee::AnyCertificate,
            grant: Grant::Read,
            keys: FORKFLOW_KEYS.iter().map(|k| k.to_string()).collect(),
        }
    }
}

/// The access control of one machine's router, generated from the graph: everything a session
/// sends into the router is refused unless a rule allows it. Any certificate of the CA may read
/// (subscribe, query, watch liveliness) under `forkflow/**`; a machine's certificate may put
/// only its own nodes' outputs, their health and the run's report, hold only its nodes' and its
/// own liveliness tokens, and answer only its own node-list query. What the router sends out is
/// not restricted (a session only gets what it asked for and was allowed to ask).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Acl {
    /// The rules, grantee by grantee.
    pub rules: Vec<Rule>,
}

/// Every key of forkflow's: `**` matches no chunk that starts with `@` (zenoh's verbatim chunks),
/// so the health, machine and report keys, and a shared simulated world's
/// ([`crate::world_key`]), are named beside it.
pub const FORKFLOW_KEYS: [&str; 5] = [
    "forkflow/**",
    "forkflow/*/@health/**",
    "forkflow/*/@machine/**",
    "forkflow/*/@report",
    "forkflow/@world/*",
];

/// The access control of machine `m`'s router ([`None`] for a machine set `insecure: true`:
/// plain TCP carries no certificate to grant by).
pub fn machine_acl(df: &Dataflow, m: MachineIndex) -> Option<Acl> {
    df.machines()[m.0].identity(df.robot())?;
    let robot = df.robot();
    let mut rules = vec![Rule::anyone_reads()];
    for (i, machine) in df.machines().iter().enumerate() {
        let Some(identity) = machine.identity(robot) else {
            continue;
        };
        let who = Grantee::Machine {
            machine: machine.name.clone(),
            identity,
        };
        let nodes: Vec<&flow::Node> = df.nodes_on(MachineIndex(i)).map(|n| df.node(n)).collect();
        let mut put: Vec<String> = nodes
            .iter()
            .flat_map(|n| {
                n.outputs
                    .iter()
                    .map(move |o| format!("forkflow/{robot}/{}/{}", n.id(), o.name))
            })
            .collect();
        let health: Vec<String> = nodes
            .iter()
            .map(|n| crate::health_key(robot, n.id()))
            .collect();
        put.extend(health.iter().cloned());
        put.push(crate::report_key(robot));
        let mut tokens = health;
        tokens.push(crate::machine_key(robot, &machine.name));
        rules.push(Rule {
            who: who.clone(),
            grant: Grant::Put,
            keys: put,
        });
        rules.push(Rule {
            who: who.clone(),
            grant: Grant::Token,
            keys: tokens,
        });
        rules.push(Rule {
            who,
            grant: Grant::Answer,
            keys: vec![format!(
                "{}/nodes",
                crate::machine_key(robot, &machine.name)
            )],
        });
    }
    Some(Acl { rules })
}

/// One forklift under the fleet manager, for the manager's access control.
#[derive(Debug, Clone, Copy)]
pub struct FleetMember<'a> {
    /// Its robot id.
    pub robot: &'a str,
    /// Its graph, with its robot id set, when the manager knows it (a fleet file): its machines'
    /// routers connect to the manager's and bring their taps, health and report.
    pub graph: Option<&'a Dataflow>,
}

/// The machine name a forklift's graph runs its truck as (`dataflows/fleet_robot.yml`'s), so the
/// certificate the manager expects of a forklift whose graph it does not know: `<robot>.robot`.
pub const FORKLIFT_MACHINE: &str = "robot";

/// The access control of the fleet manager's router: any certificate of the CA may read; each
/// forklift's certificate may put only its own progress and its own footprint in a shared
/// simulated world and, where its graph is known, what its graph's machines may put on their
/// own routers ([`machine_acl`]). Nobody may put orders: the manager puts them itself, inside
/// its router. So one forklift's certificate cannot steer another, or release the other's
/// reservations with a made-up progress.
pub fn fleet_acl(members: &[FleetMember<'_>]) -> Acl {
    let mut rules = vec![Rule::anyone_reads()];
    for m in members {
        // (A robot id that makes no key has no progress to put.)
        let mut own: Vec<String> = crate::fleet_link::progress_key(m.robot)
            .map(|k| k.key())
            .into_iter()
            .collect();
        own.push(crate::world_key(m.robot));
        let graph_rules = m
            .graph
            .and_then(|df| machine_acl(df, MachineIndex(0)))
            .map(|a| a.rules)
            .unwrap_or_default();
        let mut first: Option<String> = None;
        for mut r in graph_rules {
            let Grantee::Machine { identity, .. } = &r.who else {
                continue;
            };
            if r.grant == Grant::Put && first.get_or_insert(identity.clone()) == identity {
                r.keys.extend(own.iter().cloned());
            }
            rules.push(r);
        }
        if first.is_none() {
            rules.push(Rule {
                who: Grantee::Machine {
                    machine: FORKLIFT_MACHINE.into(),
                    identity: format!("{}.{FORKLIFT_MACHINE}", m.robot),
                },
                grant: Grant::Put,
                keys: own,
            });
        }
    }
    Acl { rules }
}

impl Acl {
    /// zenoh's `access_control` section for it.
    pub fn to_zenoh(&self) -> serde_json::Value {
        use serde_json::json;
        let mut rules = vec![json!({
            "id": "out",
            "messages": [
                "put", "delete", "declare_subscriber", "query", "declare_queryable", "reply",
                "liveliness_token", "declare_liveliness_subscriber", "liveliness_query",
            ],
            "flows": ["egress"],
            "permission": "allow",
            "key_exprs": FORKFLOW_KEYS,
        })];
        let mut subjects = vec![json!({ "id": "any", "link_protocols": ["tls"] })];
        let mut policies = vec![json!({ "rules": ["out"], "subjects": ["any"] })];
        for (i, r) in self.rules.iter().enumerate() {
            let rule = format!("r{i}");
            rules.push(json!({
                "id": rule,
                "messages": r.grant.messages(),
                "flows": ["ingress"],
                "permission": "allow",
                "key_exprs": r.keys,
            }));
            let subject = match &r.who {
                Grantee::AnyCertificate => "any".to_string(),
                Grantee::Machine { identity, .. } => {
                    let id = format!("cn-{identity}");
                    if !subjects.iter().any(|s| s["id"] == id.as_str()) {
                        subjects.push(json!({ "id": id, "cert_common_names": [identity] }));
                    }
                    id
                }
            };
            policies.push(json!({ "rules": [rule], "subjects": [subject] }));
        }
        json!({
            "enabled": true,
            "default_permission": "deny",
            "rules": rules,
            "subjects": subjects,
            "policies": policies,
        })
    }

    /// The rules as `forkflow check --acl` prints them.
    pub fn describe(&self) -> String {
        let mut out = String::new();
        for r in &self.rules {
            let who = match &r.who {
                Grantee::AnyCertificate => "any certificate of the CA".to_string(),
                Grantee::Machine { machine, identity } => {
                    format!("machine `{machine}` (certificate `{identity}`)")
                }
            };
            out.push_str(&format!("  allow {who} to {}:\n", r.grant.name()));
            for k in &r.keys {
                out.push_str(&format!("    {k}\n"));
            }
        }
        out.push_str("  deny everything else sent into the router\n");
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_forklift_may_put_on_the_managers_router_only_its_progress_and_its_footprint() {
        let acl = fleet_acl(&[
            FleetMember {
                robot: "forklift-1",
                graph: None,
            },
            FleetMember {
                robot: "forklift-2",
                graph: None,
            },
        ]);
        let puts: Vec<(String, Vec<String>)> = acl
            .rules
            .iter()
            .filter(|r| r.grant == Grant::Put)
            .map(|r| match &r.who {
                Grantee::Machine { identity, .. } => (identity.clone(), r.keys.clone()),
                Grantee::AnyCertificate => ("any".into(), r.keys.clone()),
            })
            .collect();
        assert_eq!(
            puts,
            [
                (
                    "forklift-1.robot".to_string(),
                    vec![
                        "forkflow/forklift-1/fleet-link/progress".to_string(),
                        "forkflow/@world/forklift-1".to_string()
                    ]
                ),
                (
                    "forklift-2.robot".to_string(),
                    vec![
                        "forkflow/forklift-2/fleet-link/progress".to_string(),
                        "forkflow/@world/forklift-2".to_string()
                    ]
                ),
            ]
        );
        // Nobody is granted anything on an orders key; everyone reads.
        let z = acl.to_zenoh();
        let ingress: Vec<&serde_json::Value> = z["rules"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|r| r["flows"][0] == "ingress")
            .collect();
        assert!(
            ingress
                .iter()
                .flat_map(|r| r["key_exprs"].as_array().unwrap())
                .all(|k| !k.as_str().unwrap().contains("fleet-manager")),
            "{z}"
        );
        assert_eq!(z["default_permission"], "deny");
        assert!(acl.rules.iter().any(|r| r.who == Grantee::AnyCertificate
            && r.grant == Grant::Read
            && r.keys.contains(&"forkflow/@world/*".to_string())));
    }
}
