//! `forkflow certs init | issue | list`: a site's CA and the certificates it issues
//! ([`transport::tls`]).

use std::net::IpAddr;
use std::path::Path;

use transport::tls::{CertDir, Identity, Role, TlsError};

use crate::cli::CertsAction;
use crate::exit;

/// Runs one `forkflow certs` action.
pub fn run(action: CertsAction) -> u8 {
    match action {
        CertsAction::Init { dir } => init(&dir),
        CertsAction::Issue {
            dir,
            name,
            role,
            ips,
            hosts,
        } => issue(&dir, &name, &role, &ips, &hosts),
        CertsAction::List { dir, json } => list(&dir, json),
    }
}

/// Refusals of what was asked (a directory that has a CA, a name taken) are bad input; a file
/// the system would not write is a failure.
fn code(e: &TlsError) -> u8 {
    match e {
        TlsError::Io { .. } | TlsError::Generate { .. } => exit::FAILED,
        _ => exit::BAD_INPUT,
    }
}

fn init(dir: &Path) -> u8 {
    match CertDir::init(dir) {
        Ok(cd) => {
            println!(
                "made a site CA in {}: {} (give it to every machine) and {} (keep it where certificates are issued, off the trucks)",
                cd.dir().display(),
                transport::tls::CA_CERT,
                transport::tls::CA_KEY
            );
            println!(
                "next: forkflow certs issue {} forklift-1.robot --role robot --ip <the truck's address>",
                dir.display()
            );
            exit::OK
        }
        Err(e) => {
            eprintln!("error: {e}");
            code(&e)
        }
    }
}

fn issue(dir: &Path, name: &str, role: &str, ips: &[String], hosts: &[String]) -> u8 {
    let role: Role = match role.parse() {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: --role {role}: {e}");
            return exit::BAD_INPUT;
        }
    };
    let mut addrs: Vec<IpAddr> = Vec::new();
    for ip in ips {
        match ip.parse() {
            Ok(a) => addrs.push(a),
            Err(_) => {
                eprintln!("error: --ip {ip}: not an IP address");
                return exit::BAD_INPUT;
            }
        }
    }
    match CertDir::open(dir).and_then(|cd| cd.issue(name, role, &addrs, hosts)) {
        Ok(id) => {
            println!(
                "issued `{}` ({}), good for {} until {}: {} and {}",
                id.name,
                id.role,
                id.alt_names.join(", "),
                id.until(),
                id.tls.cert.display(),
                id.tls.key.display()
            );
            exit::OK
        }
        Err(e) => {
            eprintln!("error: {e}");
            code(&e)
        }
    }
}

fn list(dir: &Path, json: bool) -> u8 {
    let cd = match CertDir::open(dir) {
        Ok(cd) => cd,
        Err(e) => {
            eprintln!("error: {e}");
            return code(&e);
        }
    };
    let all = match cd.list() {
        Ok(l) => l,
        Err(e) => {
            eprintln!("error: {e}");
            return code(&e);
        }
    };
    let mut bad = 0;
    for (name, id) in &all {
        match id {
            Ok(
                id @ Identity {
                    role, alt_names, ..
                },
            ) => {
                if json {
                    let v = serde_json::json!({
                        "name": name, "role": role.as_str(), "alt_names": alt_names,
                        "until": id.until(), "ok": true,
                    });
                    println!("{v}");
                } else {
                    println!(
                        "{name:<24} {role:<9} until {}  {}",
                        id.until(),
                        alt_names.join(", ")
                    );
                }
            }
            Err(e) => {
                bad += 1;
                if json {
                    let v = serde_json::json!({"name": name, "ok": false, "error": e.to_string()});
                    println!("{v}");
                } else {
                    println!("{name:<24} REFUSED: {e}");
                }
            }
        }
    }
    if all.is_empty() && !json {
        println!("no certificates issued in {} yet", dir.display());
    }
    if bad > 0 { exit::FAILED } else { exit::OK }
}
