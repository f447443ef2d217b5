//! Mutual TLS for the zenoh links: a site's certificate authority, the certificates it issues,
//! and the identity a session presents.
//!
//! # A certificate directory
//!
//! [`CertDir::init`] makes a site CA in a directory of this user's (mode 0700):
//!
//! | file | what |
//! |---|---|
//! | `ca.pem` | the CA's certificate: every machine of the site trusts it, and nothing else |
//! | `ca.key` | its private key (mode 0600): only where certificates are issued |
//! | `NAME.pem` | the certificate of machine or tool `NAME` ([`CertDir::issue`]) |
//! | `NAME.key` | its private key (mode 0600) |
//!
//! A certificate's subject names it (common name `NAME`) and its role (organizational unit, one of
//! [`Role`]); its alternative names are `localhost`, `127.0.0.1`, `::1`, `NAME` where that is a
//! host name, and the addresses given when it was issued: a session checks that the router it
//! connects to presents a certificate for the address it dialled (zenoh's
//! `verify_name_on_connect`), and every router asks each session for a certificate of the same CA
//! (`enable_mtls`). ECDSA P-256 keys; a CA is good for 10 years, a certificate for 2.
//!
//! # The development CA
//!
//! So that the shipped graphs run on one computer with nothing set up, a machine that names no
//! certificate directory uses the *development CA* ([`development_dir`]), which is made on first
//! use and issues each identity asked of it. It is a CA like any other, but its key sits on every
//! computer that ran forkflow: a truck takes a site CA made with `forkflow certs init`.

use std::io::Write;
use std::net::{IpAddr, Ipv4Addr, Ipv6Addr};
use std::os::fd::AsRawFd;
use std::os::unix::fs::{OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};

use rcgen::{
    BasicConstraints, CertificateParams, DistinguishedName, DnType, ExtendedKeyUsagePurpose, IsCa,
    Issuer, KeyPair, KeyUsagePurpose, SanType,
};

/// The CA's certificate in a [`CertDir`].
pub const CA_CERT: &str = "ca.pem";
/// The CA's private key in a [`CertDir`].
pub const CA_KEY: &str = "ca.key";
/// How long a CA is good for, days.
pub const CA_DAYS: i64 = 3653;
/// How long an issued certificate is good for, days.
pub const CERT_DAYS: i64 = 731;

/// What a certificate is for: the access a machine or tool gets is decided by its role.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Role {
    /// A forklift's own computer.
    Robot,
    /// An offboard computer running part of a graph (a mission source, a monitor node).
    Offboard,
    /// A watching tool (`forkflow monitor`, `foxglove`, `record --attach`): reads, puts nothing.
    Monitor,
    /// The fleet manager.
    Fleet,
}

impl Role {
    /// Every role.
    pub const ALL: [Role; 4] = [Role::Robot, Role::Offboard, Role::Monitor, Role::Fleet];

    /// Its name, as written in a certificate and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Role::Robot => "robot",
            Role::Offboard => "offboard",
            Role::Monitor => "monitor",
            Role::Fleet => "fleet",
        }
    }
}

impl std::fmt::Display for Role {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for Role {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Role::ALL
            .into_iter()
            .find(|r| r.as_str() == s)
            .ok_or_else(|| format!("unknown role `{s}` (one of robot, offboard, monitor, fleet)"))
    }
}

/// What a session presents and whom it trusts: the files zenoh's TLS link reads (as a node's
/// parameters write it: `{ ca, cert, key }`).
#[derive(Debug, Clone, PartialEq, Eq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tls {
    /// The CA certificate every peer's certificate must be signed by.
    pub ca: PathBuf,
    /// This session's certificate.
    pub cert: PathBuf,
    /// Its private key.
    pub key: PathBuf,
}

/// One issued certificate, read back and checked.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Identity {
    /// Its common name.
    pub name: String,
    /// Its role.
    pub role: Role,
    /// Its alternative names (host names and addresses), as written.
    pub alt_names: Vec<String>,
    /// When it stops being good, seconds since the Unix epoch.
    pub not_after: i64,
    /// The files a session presents it with.
    pub tls: Tls,
}

impl Identity {
    /// The day it stops being good, `YYYY-MM-DD` (UTC).
    pub fn until(&self) -> String {
        time::OffsetDateTime::from_unix_timestamp(self.not_after)
            .map(|t| t.date().to_string())
            .unwrap_or_else(|_| format!("{} s after 1970", self.not_after))
    }
}

/// A certificate directory could not be made, read or used.
#[derive(Debug, thiserror::Error)]
pub enum TlsError {
    /// A file or directory could not be read or written.
    #[error("{path}: {detail}")]
    Io {
        /// Which.
        path: PathBuf,
        /// The system's reason.
        detail: String,
    },
    /// There is no CA in the directory.
    #[error(
        "{dir}: no certificate authority here (no {CA_CERT}); make one with `forkflow certs init {dir}`"
    )]
    NoCa {
        /// The directory.
        dir: PathBuf,
    },
    /// `init` on a directory that already has a CA.
    #[error("{dir}: already holds a certificate authority ({CA_CERT}); nothing was changed")]
    CaExists {
        /// The directory.
        dir: PathBuf,
    },
    /// `issue` of a name that already has a certificate.
    #[error("{path}: `{name}` already has a certificate; nothing was changed")]
    Exists {
        /// The name.
        name: String,
        /// Its certificate.
        path: PathBuf,
    },
    /// No certificate for a name.
    #[error(
        "{path}: no certificate for `{name}`; issue one with `forkflow certs issue {dir} {name} --role ROLE`"
    )]
    NoIdentity {
        /// The name.
        name: String,
        /// Where it was looked for.
        path: PathBuf,
        /// The directory.
        dir: String,
    },
    /// A name that cannot be a certificate's.
    #[error(
        "`{0}`: a certificate's name is 1 to 64 of A-Z a-z 0-9 . _ - and starts with a letter or digit"
    )]
    BadName(String),
    /// A certificate or key that is not what it should be.
    #[error("{path}: {detail}")]
    Bad {
        /// Which file.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
    /// The key or certificate could not be generated.
    #[error("generating the {what}: {detail}")]
    Generate {
        /// What.
        what: String,
        /// rcgen's reason.
        detail: String,
    },
}

/// [`crate::private::private_dir`], its refusal as a [`TlsError`].
fn private(dir: &Path) -> Result<(), TlsError> {
    crate::private::private_dir(dir).map_err(|detail| TlsError::Io {
        path: dir.to_path_buf(),
        detail,
    })
}

/// The private key in `path`.
fn read_key(path: &Path) -> Result<KeyPair, TlsError> {
    KeyPair::from_pem(&read_string(path)?).map_err(|e| TlsError::Bad {
        path: path.to_path_buf(),
        detail: format!("not a private key: {e}"),
    })
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> TlsError + '_ {
    move |e| TlsError::Io {
        path: path.to_path_buf(),
        detail: e.to_string(),
    }
}

fn generate(what: &str) -> impl FnOnce(rcgen::Error) -> TlsError + '_ {
    move |e| TlsError::Generate {
        what: what.to_string(),
        detail: e.to_string(),
    }
}

/// Whether `name` may name a certificate (and so a file of the directory).
pub fn valid_name(name: &str) -> bool {
    (1..=64).contains(&name.len())
        && name.as_bytes()[0].is_ascii_alphanumeric()
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'.' | b'_' | b'-'))
}

/// A certificate of a [`CertDir::list`]: its name, and it read back or why it does not check out.
pub type Listed = (String, Result<Identity, TlsError>);

/// A directory holding a site CA and the certificates it issued.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CertDir {
    dir: PathBuf,
}

impl CertDir {
    /// Makes a new CA in `dir` (made mode 0700 if missing; it must be this user's own). Refuses a
    /// directory that already has one.
    pub fn init(dir: &Path) -> Result<CertDir, TlsError> {
        private(dir)?;
        let cd = CertDir {
            dir: dir.to_path_buf(),
        };
        if cd.path(CA_CERT).exists() || cd.path(CA_KEY).exists() {
            return Err(TlsError::CaExists {
                dir: dir.to_path_buf(),
            });
        }
        let key = KeyPair::generate().map_err(generate("CA key"))?;
        let params = ca_params();
        let cert = params
            .self_signed(&key)
            .map_err(generate("CA certificate"))?;
        write_new(&cd.path(CA_KEY), key.serialize_pem().as_bytes(), 0o600)?;
        write_new(&cd.path(CA_CERT), cert.pem().as_bytes(), 0o644)?;
        Ok(cd)
    }

    /// The CA in `dir`, which must have its certificate (its key only to issue).
    pub fn open(dir: &Path) -> Result<CertDir, TlsError> {
        let cd = CertDir {
            dir: dir.to_path_buf(),
        };
        if !cd.path(CA_CERT).is_file() {
            return Err(TlsError::NoCa {
                dir: dir.to_path_buf(),
            });
        }
        Ok(cd)
    }

    /// The directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn path(&self, file: &str) -> PathBuf {
        self.dir.join(file)
    }

    /// Issues a certificate for `name` with `role`, good also for the addresses `ips` and host
    /// names `hosts` (besides the loopback ones), signed with the CA's key. Refuses a name that
    /// already has a certificate.
    pub fn issue(
        &self,
        name: &str,
        role: Role,
        ips: &[IpAddr],
        hosts: &[String],
    ) -> Result<Identity, TlsError> {
        if !valid_name(name) {
            return Err(TlsError::BadName(name.to_string()));
        }
        let cert_path = self.path(&format!("{name}.pem"));
        if cert_path.exists() {
            return Err(TlsError::Exists {
                name: name.to_string(),
                path: cert_path,
            });
        }
        self.issue_over(name, role, ips, hosts)
    }

    /// [`CertDir::issue`] that replaces an earlier certificate of the name (the development CA's
    /// when a machine's addresses changed). The key is written before the certificate, each by
    /// renaming a finished file into place.
    fn issue_over(
        &self,
        name: &str,
        role: Role,
        ips: &[IpAddr],
        hosts: &[String],
    ) -> Result<Identity, TlsError> {
        let ca_key = read_key(&self.path(CA_KEY))?;
        let ca_cert_path = self.path(CA_CERT);
        let ca_pem = read_string(&ca_cert_path)?;
        let issuer = Issuer::from_ca_cert_pem(&ca_pem, &ca_key).map_err(|e| TlsError::Bad {
            path: ca_cert_path.clone(),
            detail: format!("not a CA certificate: {e}"),
        })?;
        let key = KeyPair::generate().map_err(generate("key"))?;
        let params = leaf_params(name, role, ips, hosts)?;
        let cert = params
            .signed_by(&key, &issuer)
            .map_err(generate("certificate"))?;
        let key_path = self.path(&format!("{name}.key"));
        let cert_path = self.path(&format!("{name}.pem"));
        replace(&key_path, key.serialize_pem().as_bytes(), 0o600)?;
        replace(&cert_path, cert.pem().as_bytes(), 0o644)?;
        self.identity(name)
    }

    /// The certificate of `name`, read back and checked: it and its key are there, it is signed
    /// by this directory's CA, names `name`, carries a role, is good now, and the key is its own.
    pub fn identity(&self, name: &str) -> Result<Identity, TlsError> {
        if !valid_name(name) {
            return Err(TlsError::BadName(name.to_string()));
        }
        let cert_path = self.path(&format!("{name}.pem"));
        let key_path = self.path(&format!("{name}.key"));
        if !cert_path.is_file() {
            return Err(TlsError::NoIdentity {
                name: name.to_string(),
                path: cert_path,
                dir: self.dir.display().to_string(),
            });
        }
        let ca_path = self.path(CA_CERT);
        let ca_bytes = read_bytes(&ca_path)?;
        let ca = parse_pem(&ca_path, &ca_bytes)?;
        let ca_cert = parse_cert(&ca_path, &ca)?;
        let bytes = read_bytes(&cert_path)?;
        let pem = parse_pem(&cert_path, &bytes)?;
        let cert = parse_cert(&cert_path, &pem)?;
        let bad = |detail: String| TlsError::Bad {
            path: cert_path.clone(),
            detail,
        };
        cert.verify_signature(Some(ca_cert.public_key()))
            .map_err(|_| bad(format!("not signed by the CA in {}", ca_path.display())))?;
        let cn = first_str(cert.subject().iter_common_name());
        if cn.as_deref() != Some(name) {
            return Err(bad(format!(
                "its subject names `{}`, not `{name}`",
                cn.unwrap_or_default()
            )));
        }
        let role = first_str(cert.subject().iter_organizational_unit())
            .ok_or_else(|| bad("its subject has no role (organizational unit)".into()))?
            .parse::<Role>()
            .map_err(bad)?;
        if !cert.validity().is_valid() {
            return Err(bad(format!(
                "not good now: good from {} to {}",
                cert.validity().not_before,
                cert.validity().not_after
            )));
        }
        let key = read_key(&key_path)?;
        if key.public_key_raw() != cert.public_key().subject_public_key.data.as_ref() {
            return Err(TlsError::Bad {
                path: key_path.clone(),
                detail: format!("not the key of {}", cert_path.display()),
            });
        }
        let alt_names = match cert.subject_alternative_name() {
            Ok(Some(ext)) => ext
                .value
                .general_names
                .iter()
                .filter_map(|g| match g {
                    x509_parser::extensions::GeneralName::DNSName(d) => Some(d.to_string()),
                    x509_parser::extensions::GeneralName::IPAddress(b) => ip_of(b),
                    _ => None,
                })
                .collect(),
            _ => Vec::new(),
        };
        Ok(Identity {
            name: name.to_string(),
            role,
            alt_names,
            not_after: cert.validity().not_after.timestamp(),
            tls: Tls {
                ca: ca_path.clone(),
                cert: cert_path.clone(),
                key: key_path,
            },
        })
    }

    /// Every certificate issued into the directory, by name (those that do not check out with
    /// why).
    pub fn list(&self) -> Result<Vec<Listed>, TlsError> {
        let mut names: Vec<String> = std::fs::read_dir(&self.dir)
            .map_err(io(&self.dir))?
            .filter_map(|e| e.ok())
            .filter_map(|e| {
                let f = e.file_name().into_string().ok()?;
                let n = f.strip_suffix(".pem")?;
                (f != CA_CERT && valid_name(n)).then(|| n.to_string())
            })
            .collect();
        names.sort();
        Ok(names
            .into_iter()
            .map(|n| {
                let id = self.identity(&n);
                (n, id)
            })
            .collect())
    }
}

fn ca_params() -> CertificateParams {
    let mut p = CertificateParams::default();
    let mut dn = DistinguishedName::new();
    dn.push(DnType::CommonName, "forkflow site CA");
    dn.push(DnType::OrganizationName, "forkflow");
    p.distinguished_name = dn;
    p.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    p.key_usages = vec![
        KeyUsagePurpose::KeyCertSign,
        KeyUsagePurpose::CrlSign,
        KeyUsagePurpose::DigitalSignature,
    ];
    let now = time::OffsetDateTime::now_utc();
    p.not_before = now - time::Duration::days(1);
    p.not_after = now + time::Duration::days(CA_DAYS);
    p
}

fn leaf_params(
    name: &str,
    role: Role,
    ips: &[IpAddr],
    hosts: &[String],
) -> Result<CertificateParams, TlsError> {
    let mut p = CertificateParams::default();
    let mut dn = DistinguishedName::new();
    dn.push(DnType::CommonName, name);
    dn.push(DnType::OrganizationalUnitName, role.as_str());
    dn.push(DnType::OrganizationName, "forkflow");
    p.distinguished_name = dn;
    p.is_ca = IsCa::ExplicitNoCa;
    p.key_usages = vec![KeyUsagePurpose::DigitalSignature];
    p.extended_key_usages = vec![
        ExtendedKeyUsagePurpose::ServerAuth,
        ExtendedKeyUsagePurpose::ClientAuth,
    ];
    p.use_authority_key_identifier_extension = true;
    let mut dns = vec!["localhost".to_string()];
    if is_host_name(name) {
        dns.push(name.to_string());
    }
    for h in hosts {
        if !is_host_name(h) {
            return Err(TlsError::BadName(h.clone()));
        }
        dns.push(h.clone());
    }
    let mut addrs = vec![
        IpAddr::V4(Ipv4Addr::LOCALHOST),
        IpAddr::V6(Ipv6Addr::LOCALHOST),
    ];
    addrs.extend(ips.iter().copied());
    dns.dedup();
    addrs.dedup();
    for d in dns {
        let ia5 = d.clone().try_into().map_err(|_| TlsError::BadName(d))?;
        p.subject_alt_names.push(SanType::DnsName(ia5));
    }
    for a in addrs {
        if !p.subject_alt_names.contains(&SanType::IpAddress(a)) {
            p.subject_alt_names.push(SanType::IpAddress(a));
        }
    }
    let now = time::OffsetDateTime::now_utc();
    p.not_before = now - time::Duration::days(1);
    p.not_after = now + time::Duration::days(CERT_DAYS);
    Ok(p)
}

/// A host name a certificate may carry: labels of letters, digits and `-`, dot-separated.
fn is_host_name(s: &str) -> bool {
    !s.is_empty()
        && s.len() <= 253
        && s.split('.').all(|l| {
            !l.is_empty()
                && l.len() <= 63
                && !l.starts_with('-')
                && !l.ends_with('-')
                && l.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-')
        })
}

fn ip_of(b: &[u8]) -> Option<String> {
    match b.len() {
        4 => Some(IpAddr::from(<[u8; 4]>::try_from(b).ok()?).to_string()),
        16 => Some(IpAddr::from(<[u8; 16]>::try_from(b).ok()?).to_string()),
        _ => None,
    }
}

fn first_str<'a>(
    mut it: impl Iterator<Item = &'a x509_parser::x509::AttributeTypeAndValue<'a>>,
) -> Option<String> {
    it.next()
        .and_then(|a| a.as_str().ok())
        .map(|s| s.to_string())
}

fn read_bytes(path: &Path) -> Result<Vec<u8>, TlsError> {
    std::fs::read(path).map_err(io(path))
}

fn read_string(path: &Path) -> Result<String, TlsError> {
    std::fs::read_to_string(path).map_err(io(path))
}

fn parse_pem(path: &Path, bytes: &[u8]) -> Result<x509_parser::pem::Pem, TlsError> {
    x509_parser::pem::parse_x509_pem(bytes)
        .map(|(_, pem)| pem)
        .map_err(|e| TlsError::Bad {
            path: path.to_path_buf(),
            detail: format!("not a PEM certificate: {e}"),
        })
}

fn parse_cert<'a>(
    path: &Path,
    pem: &'a x509_parser::pem::Pem,
) -> Result<x509_parser::certificate::X509Certificate<'a>, TlsError> {
    pem.parse_x509().map_err(|e| TlsError::Bad {
        path: path.to_path_buf(),
        detail: format!("not an X.509 certificate: {e}"),
    })
}

/// Writes a file that must not exist yet (never through a link), with `mode`.
fn write_new(path: &Path, bytes: &[u8], mode: u32) -> Result<(), TlsError> {
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(mode)
        .custom_flags(libc::O_NOFOLLOW)
        .open(path)
        .map_err(io(path))?;
    f.write_all(bytes).map_err(io(path))?;
    f.sync_all().map_err(io(path))
}

/// Writes `path` whole or not at all: a new file beside it, renamed over it.
fn replace(path: &Path, bytes: &[u8], mode: u32) -> Result<(), TlsError> {
    let tmp = path.with_extension(format!("tmp-{}", std::process::id()));
    let _ = std::fs::remove_file(&tmp);
    write_new(&tmp, bytes, mode)?;
    std::fs::set_permissions(&tmp, std::fs::Permissions::from_mode(mode)).map_err(io(&tmp))?;
    std::fs::rename(&tmp, path).map_err(io(path))
}

/// The development CA's directory named by the program itself ([`set_development_dir`]).
static DEVELOPMENT_DIR: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();

/// Names the development CA's directory for this process, ahead of `$FORKFLOW_DEV_CA` (a
/// program that runs graphs in process, such as a test, without touching its environment).
/// Only the first call counts; returns whether it did.
pub fn set_development_dir(dir: PathBuf) -> bool {
    DEVELOPMENT_DIR.set(dir).is_ok()
}

/// Where the development CA lives: the directory the program named ([`set_development_dir`]),
/// else `$FORKFLOW_DEV_CA` if set, else `$XDG_DATA_HOME/forkflow/dev-ca`, else
/// `~/.local/share/forkflow/dev-ca`.
pub fn development_dir() -> Result<PathBuf, TlsError> {
    if let Some(d) = DEVELOPMENT_DIR.get() {
        return Ok(d.clone());
    }
    if let Some(d) = std::env::var_os("FORKFLOW_DEV_CA").filter(|d| !d.is_empty()) {
        return Ok(PathBuf::from(d));
    }
    let data = match std::env::var_os("XDG_DATA_HOME").filter(|d| !d.is_empty()) {
        Some(d) => PathBuf::from(d),
        None => match std::env::var_os("HOME").filter(|d| !d.is_empty()) {
            Some(h) => PathBuf::from(h).join(".local").join("share"),
            None => {
                return Err(TlsError::Io {
                    path: PathBuf::from("~"),
                    detail: "no HOME to keep the development CA in: name a certificate directory (`certs:`) or set FORKFLOW_DEV_CA".into(),
                });
            }
        },
    };
    Ok(data.join("forkflow").join("dev-ca"))
}

/// What [`development_identity`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DevMade {
    /// Both were there.
    Nothing,
    /// It issued the identity (new, or again for new addresses).
    Identity,
    /// It made the CA, and issued the identity.
    Ca,
}

/// The identity `name` of the development CA ([`development_dir`]), with `role` and good for
/// `ips`: made (the CA too) when missing, issued again when it lacks one of `ips` or has another
/// role. Processes that ask at once take turns (a lock beside the directory).
pub fn development_identity(
    name: &str,
    role: Role,
    ips: &[IpAddr],
) -> Result<(Identity, DevMade), TlsError> {
    development_identity_in(&development_dir()?, name, role, ips)
}

/// [`development_identity`] of the development CA in `dir`.
pub fn development_identity_in(
    dir: &Path,
    name: &str,
    role: Role,
    ips: &[IpAddr],
) -> Result<(Identity, DevMade), TlsError> {
    let dir = dir.to_path_buf();
    if let Some(parent) = dir.parent() {
        private(parent)?;
    }
    let lock_path = dir.with_extension("lock");
    let lock = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .mode(0o600)
        .custom_flags(libc::O_NOFOLLOW)
        .open(&lock_path)
        .map_err(io(&lock_path))?;
    // SAFETY: flock on a descriptor we own; released when `lock` is closed.
    if unsafe { libc::flock(lock.as_raw_fd(), libc::LOCK_EX) } != 0 {
        return Err(io(&lock_path)(std::io::Error::last_os_error()));
    }
    let mut made = DevMade::Nothing;
    let cd = match CertDir::open(&dir) {
        Ok(cd) => {
            private(&dir)?;
            cd
        }
        Err(TlsError::NoCa { .. }) => {
            made = DevMade::Ca;
            CertDir::init(&dir)?
        }
        Err(e) => return Err(e),
    };
    let wanted: Vec<String> = ips.iter().map(|i| i.to_string()).collect();
    let id = match cd.identity(name) {
        Ok(id) if id.role == role && wanted.iter().all(|w| id.alt_names.contains(w)) => id,
        _ => {
            if made == DevMade::Nothing {
                made = DevMade::Identity;
            }
            cd.issue_over(name, role, ips, &[])?
        }
    };
    drop(lock);
    Ok((id, made))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("ff-tls-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn a_ca_issues_certificates_that_read_back_with_their_name_role_and_addresses() {
        let d = scratch("issue");
        let ca = CertDir::init(&d).unwrap();
        assert_eq!(
            std::fs::metadata(d.join(CA_KEY))
                .unwrap()
                .permissions()
                .mode()
                & 0o777,
            0o600
        );
        let ip: IpAddr = "10.20.0.2".parse().unwrap();
        let id = ca
            .issue("forklift-1", Role::Robot, &[ip], &["truck1.site".into()])
            .unwrap();
        assert_eq!(id.name, "forklift-1");
        assert_eq!(id.role, Role::Robot);
        for n in [
            "localhost",
            "forklift-1",
            "truck1.site",
            "127.0.0.1",
            "::1",
            "10.20.0.2",
        ] {
            assert!(
                id.alt_names.iter().any(|a| a == n),
                "{n} in {:?}",
                id.alt_names
            );
        }
        let now = time::OffsetDateTime::now_utc().unix_timestamp();
        let days = (id.not_after - now) as f64 / 86400.0;
        assert!((days - CERT_DAYS as f64).abs() < 1.0, "{days}");
        assert_eq!(
            std::fs::metadata(&id.tls.key).unwrap().permissions().mode() & 0o777,
            0o600
        );
        // Again: refused, nothing changed.
        let before = std::fs::read(&id.tls.cert).unwrap();
        assert!(matches!(
            ca.issue("forklift-1", Role::Robot, &[], &[]),
            Err(TlsError::Exists { .. })
        ));
        assert_eq!(std::fs::read(&id.tls.cert).unwrap(), before);
        assert!(matches!(CertDir::init(&d), Err(TlsError::CaExists { .. })));
        let list = ca.list().unwrap();
        assert_eq!(list.len(), 1);
        assert!(list[0].1.is_ok());
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_certificate_of_another_ca_a_foreign_key_or_a_bad_name_is_refused() {
        let a = scratch("a");
        let b = scratch("b");
        let ca_a = CertDir::init(&a).unwrap();
        let ca_b = CertDir::init(&b).unwrap();
        ca_b.issue("intruder", Role::Robot, &[], &[]).unwrap();
        // B's certificate copied into A's directory: not signed by A.
        std::fs::copy(b.join("intruder.pem"), a.join("intruder.pem")).unwrap();
        std::fs::copy(b.join("intruder.key"), a.join("intruder.key")).unwrap();
        let e = ca_a.identity("intruder").unwrap_err().to_string();
        assert!(e.contains("not signed by the CA"), "{e}");
        // A's own certificate with B's key beside it.
        ca_a.issue("robot", Role::Robot, &[], &[]).unwrap();
        std::fs::copy(b.join("intruder.key"), a.join("robot.key")).unwrap();
        let e = ca_a.identity("robot").unwrap_err().to_string();
        assert!(e.contains("not the key of"), "{e}");
        // Renamed: the subject says otherwise.
        ca_a.issue("monitor", Role::Monitor, &[], &[]).unwrap();
        std::fs::copy(a.join("monitor.pem"), a.join("other.pem")).unwrap();
        std::fs::copy(a.join("monitor.key"), a.join("other.key")).unwrap();
        let e = ca_a.identity("other").unwrap_err().to_string();
        assert!(e.contains("names `monitor`, not `other`"), "{e}");
        for bad in ["", "../x", "a/b", "-x", &"x".repeat(65)] {
            assert!(matches!(
                ca_a.issue(bad, Role::Robot, &[], &[]),
                Err(TlsError::BadName(_))
            ));
        }
        assert!(matches!(
            CertDir::open(&scratch("none")),
            Err(TlsError::NoCa { .. })
        ));
        let _ = std::fs::remove_dir_all(&a);
        let _ = std::fs::remove_dir_all(&b);
    }

    #[test]
    fn roles_read_back_from_their_names() {
        for r in Role::ALL {
            assert_eq!(r.as_str().parse::<Role>(), Ok(r));
        }
        assert!("admin".parse::<Role>().is_err());
    }
}
