//! A secure bank's own keys (`vinebank keys`): a certificate authority, the
//! router's TLS certificate for the names its clients reach it by, and a
//! fresh password for every credential, filled into the shipped templates
//! of `config/secure/` (embedded here, so an installed binary needs no
//! source tree). The templates carry example passwords, which the exposure
//! check refuses off loopback; what this writes passes it.
//!
//! Every secret (private keys, passwords, the files that hold them) is
//! written mode 0600 in a folder of mode 0700, and nothing already there is
//! overwritten: making keys again must never silently cut a running bank
//! off its own credentials.

use std::io::Write as _;
use std::os::unix::fs::{DirBuilderExt as _, OpenOptionsExt as _, PermissionsExt as _};
use std::path::{Path, PathBuf};

/// The bank name the templates are written for (`vinebank/secure/...`).
pub const TEMPLATE_BANK: &str = "secure";

/// The credentials dictionary's template: `user:example-password` lines.
const CREDENTIALS: (&str, &str) = ("credentials.txt", include_str!("../../../config/secure/credentials.txt"));

/// The router's template (access control, the dictionary's path).
const ROUTER: (&str, &str) = ("router.json5", include_str!("../../../config/secure/router.json5"));

/// The agent's template, for arm [`TEMPLATE_ARM`]: one file per arm is made from it.
const AGENT: (&str, &str) = ("agent-1.json5", include_str!("../../../config/secure/agent-1.json5"));

/// The arm the agent's template is written for.
const TEMPLATE_ARM: u16 = 1;

/// One client file per other credential: user and password for one process kind.
const CLIENTS: [(&str, &str); 7] = [
    ("coordinator.json5", include_str!("../../../config/secure/coordinator.json5")),
    ("gateway.json5", include_str!("../../../config/secure/gateway.json5")),
    ("gateway-a.json5", include_str!("../../../config/secure/gateway-a.json5")),
    ("gateway-c.json5", include_str!("../../../config/secure/gateway-c.json5")),
    ("scene.json5", include_str!("../../../config/secure/scene.json5")),
    ("vision.json5", include_str!("../../../config/secure/vision.json5")),
    ("operator.json5", include_str!("../../../config/secure/operator.json5")),
];

/// The certificate authority's certificate (public: every client trusts it).
pub const CA_CERT: &str = "ca.pem";
/// The authority's private key: needed only to certify another router name; keep it offline.
pub const CA_KEY: &str = "ca-key.pem";
/// The router's certificate, for the names in [`KeysPlan::hosts`].
pub const ROUTER_CERT: &str = "router.pem";
/// The router's private key.
pub const ROUTER_KEY: &str = "router-key.pem";

/// Bytes of randomness in each password (128 bits, written as hex).
const PASSWORD_BYTES: usize = 16;

/// What to make.
#[derive(Debug, Clone)]
pub struct KeysPlan {
    /// The bank's name (its key prefix `vinebank/<bank>/`).
    pub bank: String,
    /// The bank's arm ids: an agent credential and the access rules of each
    /// (the templates' arms 1 to 3 are replaced by these).
    pub arms: Vec<u16>,
    /// The names and addresses the clients reach the router by (the host
    /// part of their `tls/HOST:PORT` endpoints): the certificate's names.
    pub hosts: Vec<String>,
    /// How long the certificates are valid, years (of 365 days) from now.
    pub years: u16,
    /// Now, s since the Unix epoch (the caller's clock): the certificates
    /// are valid from a day before (a host whose clock lags a little still
    /// takes them).
    pub now_unix_s: i64,
    /// Where the files will be read from on the bank's hosts (the paths
    /// written into the Zenoh files); `None`: where they are written.
    pub install_dir: Option<PathBuf>,
}

/// What was made.
#[derive(Debug, Clone)]
pub struct BankKeys {
    /// Every file written, in the order written.
    pub files: Vec<PathBuf>,
    /// The credentials made (user names), in the dictionary's order.
    pub users: Vec<String>,
}

/// Why keys could not be made.
#[derive(Debug, thiserror::Error)]
pub enum KeysError {
    /// A file it would write is already there.
    #[error("{0} already exists: keys are never overwritten (move the old ones away, or choose another --out)")]
    Exists(PathBuf),
    /// The output folder may be read by others.
    #[error("{path} may be read by others (mode {mode:o}): chmod 700 it, or choose another --out")]
    OpenFolder {
        /// The folder.
        path: PathBuf,
        /// Its mode bits.
        mode: u32,
    },
    /// A bad request.
    #[error("{0}")]
    Invalid(String),
    /// Reading or writing a file.
    #[error("{path}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// Making a key or a certificate.
    #[error("making the {what}")]
    Certificate {
        /// Which.
        what: &'static str,
        /// Why.
        #[source]
        source: rcgen::Error,
    },
    /// The system's random generator failed.
    #[error("the system's random generator: {0}")]
    Random(String),
    /// A template that no longer has the shape this fills.
    #[error("template {file}: {reason}")]
    Template {
        /// The template's file name.
        file: &'static str,
        /// What is missing.
        reason: &'static str,
    },
}

/// Makes a bank's certificates and credentials in the folder `out` (made
/// mode 0700 if missing). Returns the files written.
///
/// # Errors
/// [`KeysError`]: a file already there, a folder others may read, a bank
/// name that is not one key segment, no host, or an I/O or crypto failure.
pub fn make(out: &Path, plan: &KeysPlan) -> Result<BankKeys, KeysError> {
    check_plan(plan)?;
    let agents: Vec<String> = plan.arms.iter().map(|arm| format!("agent-{arm}.json5")).collect();
    let mut targets: Vec<&str> = vec![CA_CERT, CA_KEY, ROUTER_CERT, ROUTER_KEY, CREDENTIALS.0, ROUTER.0];
    targets.extend(CLIENTS.iter().map(|(name, _)| *name));
    targets.extend(agents.iter().map(String::as_str));
    prepare_folder(out, &targets)?;
    let out = out.canonicalize().map_err(|source| KeysError::Io { path: out.to_owned(), source })?;
    let installed = plan.install_dir.clone().unwrap_or_else(|| out.clone());
    let at = |name: &str| installed.join(name).display().to_string();

    let certs = certificates(plan)?;
    let users = credentials(&plan.arms)?;
    // Every text first, then the files: a template that no longer fits
    // leaves nothing half written behind.
    let mut texts: Vec<(String, String, u32)> = vec![
        (CA_CERT.into(), certs.ca_cert, 0o644),
        (CA_KEY.into(), certs.ca_key, 0o600),
        (ROUTER_CERT.into(), certs.router_cert, 0o644),
        (ROUTER_KEY.into(), certs.router_key, 0o600),
        (CREDENTIALS.0.into(), users.iter().map(|u| format!("{}:{}\n", u.user, u.password)).collect(), 0o600),
    ];
    let tls = serde_json::json!({
        "root_ca_certificate": at(CA_CERT),
        "listen_certificate": at(ROUTER_CERT),
        "listen_private_key": at(ROUTER_KEY),
    });
    texts.push((ROUTER.0.into(), router_file(plan, &users, &at(CREDENTIALS.0), tls)?, 0o600));
    let client_tls = format!("root_ca_certificate: {},", serde_json::to_string(&at(CA_CERT)).unwrap_or_default());
    for u in &users {
        let (file, template) = match u.arm {
            Some(_) => (AGENT.0, AGENT.1),
            None => CLIENTS
                .iter()
                .copied()
                .find(|(name, _)| name.strip_suffix(".json5") == Some(u.user.as_str()))
                .ok_or(KeysError::Template { file: CREDENTIALS.0, reason: "a user with no <user>.json5 template" })?,
        };
        let mut text = renamed(template, &plan.bank).replace(&u.example, &u.password);
        if let Some(arm) = u.arm {
            text = for_arm(&text, arm);
        }
        if text.contains("example-") {
            return Err(KeysError::Template { file, reason: "an example password that is not its user's" });
        }
        let text = text
            .replace(
                "// Example credentials (see credentials.txt): replace before real use and keep this file private (chmod 600).",
                "// Made by `vinebank keys`: this file's password is secret; keep it private (mode 0600).",
            )
            .replace("--zenoh-file config/secure/<this file>", "--zenoh-file <this file>");
        texts.push((format!("{}.json5", u.user), with_tls(file, &text, &client_tls)?, 0o600));
    }
    let mut files = Vec::new();
    for (name, text, mode) in texts {
        write_new(&out.join(&name), &text, mode)?;
        files.push(out.join(name));
    }
    Ok(BankKeys { files, users: users.into_iter().map(|u| u.user).collect() })
}

/// One credential to make.
struct Credential {
    user: String,
    /// Its template's example password (replaced in its file).
    example: String,
    password: String,
    /// The arm, for an agent.
    arm: Option<u16>,
}

/// The credentials of the template dictionary, its agents replaced by one
/// per arm of `arms`, each with a fresh password.
fn credentials(arms: &[u16]) -> Result<Vec<Credential>, KeysError> {
    let mut out = Vec::new();
    let template_agent = format!("agent-{TEMPLATE_ARM}");
    for line in CREDENTIALS.1.lines().filter(|l| !l.trim().is_empty()) {
        let Some((user, example)) = line.split_once(':') else {
            return Err(KeysError::Template { file: CREDENTIALS.0, reason: "a line that is not user:password" });
        };
        if user == template_agent {
            for &arm in arms {
                out.push(Credential { user: format!("agent-{arm}"), example: example.to_owned(), password: password()?, arm: Some(arm) });
            }
        } else if !user.starts_with("agent-") {
            out.push(Credential { user: user.to_owned(), example: example.to_owned(), password: password()?, arm: None });
        }
    }
    Ok(out)
}

/// A fresh password: [`PASSWORD_BYTES`] from the system's generator, as hex.
fn password() -> Result<String, KeysError> {
    let mut bytes = [0u8; PASSWORD_BYTES];
    getrandom::fill(&mut bytes).map_err(|e| KeysError::Random(e.to_string()))?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

/// A template's text with the bank's name for the template's.
fn renamed(text: &str, bank: &str) -> String {
    text.replace(&format!("vinebank/{TEMPLATE_BANK}/"), &format!("vinebank/{bank}/"))
        .replace(&format!("bank \"{TEMPLATE_BANK}\""), &format!("bank \"{bank}\""))
}

/// The agent template's text (or a key) for arm `arm`.
fn for_arm(text: &str, arm: u16) -> String {
    let a = TEMPLATE_ARM;
    let mut text = text
        .replace(&format!("/arm/{a}/"), &format!("/arm/{arm}/"))
        .replace(&format!(" arm/{a}/"), &format!(" arm/{arm}/"))
        .replace(&format!("alive/arm/{a}."), &format!("alive/arm/{arm}."))
        .replace(&format!("of arm {a}:"), &format!("of arm {arm}:"))
        .replace(&format!("\"agent-{a}\""), &format!("\"agent-{arm}\""));
    if let Some(stem) = text.strip_suffix(&format!("/arm/{a}")) {
        text = format!("{stem}/arm/{arm}");
    }
    text
}

/// The router's file: the template's access control for the bank's name
/// and arms, the dictionary at `dictionary`, and `tls`; JSON (which JSON5
/// reads) under the template's header.
fn router_file(plan: &KeysPlan, users: &[Credential], dictionary: &str, tls: serde_json::Value) -> Result<String, KeysError> {
    let fail = |reason| KeysError::Template { file: ROUTER.0, reason };
    let text = renamed(ROUTER.1, &plan.bank);
    let mut value: serde_json::Value = json5::from_str(&text).map_err(|_| fail("not JSON5"))?;
    let acl = value.get_mut("access_control").ok_or(fail("no access_control"))?;
    access_for_arms(acl, &plan.arms, users).ok_or(fail("access_control without rules, subjects and policies of arm 1"))?;
    let transport = value.get_mut("transport").and_then(serde_json::Value::as_object_mut).ok_or(fail("no transport"))?;
    transport.insert("link".into(), serde_json::json!({ "tls": tls }));
    let usrpwd = transport.get_mut("auth").and_then(|a| a.get_mut("usrpwd")).and_then(serde_json::Value::as_object_mut);
    usrpwd.ok_or(fail("no transport.auth.usrpwd"))?.insert("dictionary_file".into(), dictionary.into());
    let header: String = text.lines().take_while(|l| l.starts_with("//")).map(|l| format!("{l}\n")).collect();
    let arms: Vec<String> = plan.arms.iter().map(u16::to_string).collect();
    let body = serde_json::to_string_pretty(&value).map_err(|_| fail("not writable as JSON"))?;
    Ok(format!(
        "{header}//\n// Made by `vinebank keys` for bank {:?}, arms {}: the template's rules of arm {TEMPLATE_ARM} made for each \
         arm, the dictionary and TLS by absolute path. Secret-free, but keep it with its keys.\n{body}\n",
        plan.bank,
        arms.join(", ")
    ))
}

/// Replaces the template's arms in an access-control object by `arms`:
/// the rules of arm 1 (`arm-1`, `arm-1-...`) made for each arm, the other
/// arms' rules dropped; one agent subject and policy per arm; a policy that
/// granted arm 1's rules (a gateway's) granted them for every arm; the
/// all-credentials subject naming `users`. `None` if the shape is not the template's.
fn access_for_arms(acl: &mut serde_json::Value, arms: &[u16], users: &[Credential]) -> Option<()> {
    let a = TEMPLATE_ARM;
    let arm_rule = |id: &str| id.strip_prefix("arm-").and_then(|r| r.split('-').next()).and_then(|n| n.parse::<u16>().ok());
    let id_of = |v: &serde_json::Value| v.get("id").and_then(serde_json::Value::as_str).map(str::to_owned);
    let rename_id = |id: &str, arm: u16| format!("arm-{arm}{}", &id[format!("arm-{a}").len()..]);

    let rules = acl.get_mut("rules")?.as_array_mut()?;
    let template: Vec<serde_json::Value> = rules.iter().filter(|r| id_of(r).is_some_and(|id| arm_rule(&id) == Some(a))).cloned().collect();
    if template.is_empty() {
        return None;
    }
    rules.retain(|r| id_of(r).is_none_or(|id| arm_rule(&id).is_none()));
    for &arm in arms {
        for rule in &template {
            let mut rule = rule.clone();
            let id = rename_id(&id_of(&rule)?, arm);
            rule["id"] = id.into();
            let keys = rule.get_mut("key_exprs")?.as_array_mut()?;
            for k in keys.iter_mut() {
                *k = for_arm(k.as_str()?, arm).into();
            }
            rules.push(rule);
        }
    }

    let subjects = acl.get_mut("subjects")?.as_array_mut()?;
    subjects.retain(|s| id_of(s).is_none_or(|id| !id.starts_with("agent-")));
    for &arm in arms {
        subjects.push(serde_json::json!({ "id": format!("agent-{arm}"), "usernames": [format!("agent-{arm}")] }));
    }
    let everyone: Vec<&str> = users.iter().map(|u| u.user.as_str()).collect();
    for s in subjects.iter_mut() {
        // The subject of every credential: the one that names them all.
        if s.get("usernames").and_then(serde_json::Value::as_array).is_some_and(|u| u.len() > 1) {
            s["usernames"] = serde_json::json!(everyone);
        }
    }

    let policies = acl.get_mut("policies")?.as_array_mut()?;
    let agent_template = policies.iter().find(|p| id_of(p).as_deref() == Some(&format!("agent-{a}")))?.clone();
    policies.retain(|p| id_of(p).is_none_or(|id| !id.starts_with("agent-")));
    let rules_of = |p: &serde_json::Value| -> Vec<String> {
        p.get("rules").and_then(serde_json::Value::as_array).into_iter().flatten().filter_map(|r| r.as_str().map(str::to_owned)).collect()
    };
    for p in policies.iter_mut() {
        let granted = rules_of(p);
        let of_template: Vec<&String> = granted.iter().filter(|r| arm_rule(r) == Some(a)).collect();
        if of_template.is_empty() {
            continue;
        }
        let mut kept: Vec<String> = granted.iter().filter(|r| arm_rule(r).is_none()).cloned().collect();
        let per_arm = arms.iter().flat_map(|&arm| of_template.iter().map(move |r| rename_id(r, arm)));
        let mut all: Vec<String> = per_arm.collect();
        all.append(&mut kept);
        p["rules"] = serde_json::json!(all);
    }
    for &arm in arms {
        let rules: Vec<String> =
            rules_of(&agent_template).iter().map(|r| if arm_rule(r) == Some(a) { rename_id(r, arm) } else { r.clone() }).collect();
        let id = format!("agent-{arm}");
        policies.push(serde_json::json!({ "id": id, "subjects": [id], "rules": rules }));
    }
    Some(())
}

fn check_plan(plan: &KeysPlan) -> Result<(), KeysError> {
    let segment = |s: &str| !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
    if !segment(&plan.bank) {
        return Err(KeysError::Invalid(format!(
            "bank name {:?}: one key segment of letters, digits, '-' and '_' (the bank config's `name`)",
            plan.bank
        )));
    }
    if plan.hosts.is_empty() || plan.hosts.iter().any(|h| h.trim().is_empty()) {
        return Err(KeysError::Invalid("name at least one host the clients reach the router by (--host)".into()));
    }
    let mut arms = plan.arms.clone();
    arms.sort_unstable();
    arms.dedup();
    if arms.is_empty() || arms.len() != plan.arms.len() {
        return Err(KeysError::Invalid(format!("arms {:?}: at least one, each once", plan.arms)));
    }
    if plan.years == 0 {
        return Err(KeysError::Invalid("certificates valid for 0 years".into()));
    }
    Ok(())
}

/// Makes `out` (0700) if missing, refuses one others may read, and any of
/// `names` already in it.
fn prepare_folder(out: &Path, names: &[&str]) -> Result<(), KeysError> {
    let io = |source| KeysError::Io { path: out.to_owned(), source };
    if !out.exists() {
        std::fs::DirBuilder::new().recursive(true).mode(0o700).create(out).map_err(io)?;
    }
    let meta = std::fs::symlink_metadata(out).map_err(io)?;
    if !meta.is_dir() {
        return Err(KeysError::Invalid(format!("{} is not a folder", out.display())));
    }
    let mode = meta.permissions().mode() & 0o777;
    if mode & 0o077 != 0 {
        return Err(KeysError::OpenFolder { path: out.to_owned(), mode });
    }
    match names.iter().map(|n| out.join(n)).find(|p| p.exists()) {
        Some(there) => Err(KeysError::Exists(there)),
        None => Ok(()),
    }
}

/// Writes `text` to a new file `path` with `mode` (never over one there).
fn write_new(path: &Path, text: &str, mode: u32) -> Result<(), KeysError> {
    let io = |source| KeysError::Io { path: path.to_owned(), source };
    let mut f = std::fs::OpenOptions::new().write(true).create_new(true).mode(mode).open(path).map_err(io)?;
    f.write_all(text.as_bytes()).map_err(io)?;
    // (The process's umask may have taken bits away, never added them; set exactly.)
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(mode)).map_err(io)
}

/// Inserts `tls` (JSON5 fields) as `transport.link.tls` into a template's
/// `transport` object.
fn with_tls(file: &'static str, text: &str, tls: &str) -> Result<String, KeysError> {
    const TRANSPORT: &str = "\n  transport: {\n";
    let Some(at) = text.find(TRANSPORT) else {
        return Err(KeysError::Template { file, reason: "no top-level `transport: {` object to add TLS to" });
    };
    let at = at + TRANSPORT.len();
    let block = format!(
        "    // TLS: the bank's own certificate authority (vinebank keys).\n    link: {{\n      tls: {{\n        {tls}\n      }},\n    }},\n"
    );
    Ok(format!("{}{block}{}", &text[..at], &text[at..]))
}

/// The PEM texts of the authority and the router.
struct Certificates {
    ca_cert: String,
    ca_key: String,
    router_cert: String,
    router_key: String,
}

fn certificates(plan: &KeysPlan) -> Result<Certificates, KeysError> {
    use rcgen::{BasicConstraints, CertificateParams, DnType, IsCa, Issuer, KeyPair, KeyUsagePurpose};
    let fail = |what| move |source| KeysError::Certificate { what, source };
    const DAY_S: i64 = 86_400;
    let date = |s: i64| time::OffsetDateTime::from_unix_timestamp(s).map_err(|_| KeysError::Invalid(format!("a time out of range: {s} s")));
    let (from, to) = (date(plan.now_unix_s - DAY_S)?, date(plan.now_unix_s + i64::from(plan.years) * 365 * DAY_S)?);
    let valid = |p: &mut CertificateParams| {
        p.not_before = from;
        p.not_after = to;
    };
    let ca_key = KeyPair::generate().map_err(fail("authority's key"))?;
    let mut ca = CertificateParams::default();
    ca.distinguished_name.push(DnType::CommonName, format!("vinebank bank {} authority", plan.bank));
    ca.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    ca.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign, KeyUsagePurpose::DigitalSignature];
    valid(&mut ca);
    let ca_cert = ca.self_signed(&ca_key).map_err(fail("authority's certificate"))?;
    let ca_key_pem = ca_key.serialize_pem();
    let issuer = Issuer::new(ca, ca_key);

    let router_key = KeyPair::generate().map_err(fail("router's key"))?;
    let mut router = CertificateParams::new(plan.hosts.clone()).map_err(fail("router's names"))?;
    router.distinguished_name.push(DnType::CommonName, format!("vinebank bank {} router", plan.bank));
    router.is_ca = IsCa::ExplicitNoCa;
    router.extended_key_usages = vec![rcgen::ExtendedKeyUsagePurpose::ServerAuth];
    valid(&mut router);
    let router_cert = router.signed_by(&router_key, &issuer).map_err(fail("router's certificate"))?;
    Ok(Certificates { ca_cert: ca_cert.pem(), ca_key: ca_key_pem, router_cert: router_cert.pem(), router_key: router_key.serialize_pem() })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(hosts: &[&str]) -> KeysPlan {
        KeysPlan {
            bank: "orchard-7".into(),
            arms: vec![0, 1, 5],
            hosts: hosts.iter().map(|h| (*h).to_owned()).collect(),
            years: 2,
            now_unix_s: 1_798_000_000,
            install_dir: None,
        }
    }

    fn folder(tag: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("vinebank-keys-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn keys_fill_every_template_with_fresh_secrets_the_exposure_check_accepts_off_loopback() {
        let dir = folder("fill");
        let made = make(&dir, &plan(&["router.farm", "10.0.0.1"])).expect("keys");
        assert_eq!(made.files.len(), 6 + CLIENTS.len() + 3);
        assert_eq!(made.users.len(), CLIENTS.len() + 3, "{:?}", made.users);
        for user in ["agent-0", "agent-1", "agent-5", "gateway-c", "operator"] {
            assert!(made.users.iter().any(|u| u == user), "{user}: {:?}", made.users);
        }
        assert_eq!(std::fs::metadata(&dir).expect("dir").permissions().mode() & 0o777, 0o700);
        for f in &made.files {
            let mode = std::fs::metadata(f).expect("file").permissions().mode() & 0o777;
            let public = f.ends_with(CA_CERT) || f.ends_with(ROUTER_CERT);
            assert_eq!(mode, if public { 0o644 } else { 0o600 }, "{}", f.display());
            let text = std::fs::read_to_string(f).expect("read");
            assert!(!text.contains("example-") && !text.contains("vinebank/secure/"), "{}", f.display());
        }
        // Every password is new, and each differs from the others.
        let dictionary = std::fs::read_to_string(dir.join(CREDENTIALS.0)).expect("dictionary");
        let secrets: std::collections::BTreeSet<&str> = dictionary.lines().filter_map(|l| l.split_once(':')).map(|(_, p)| p).collect();
        assert_eq!(secrets.len(), made.users.len());
        assert!(secrets.iter().all(|p| p.len() == 2 * PASSWORD_BYTES));

        // Off loopback, over TLS: the router and every client pass the exposure check.
        let off = |mode: &str| {
            let mut c = zenoh::Config::default();
            c.insert_json5("mode", &format!("\"{mode}\"")).expect("mode");
            let key = if mode == "router" { "listen/endpoints" } else { "connect/endpoints" };
            c.insert_json5(key, "[\"tls/10.0.0.1:7447\"]").expect("endpoints");
            c.insert_json5("scouting/multicast/enabled", "false").expect("scouting");
            c
        };
        let router = dir.join(ROUTER.0);
        let mut c = off("router");
        crate::config::lay_over(&mut c, &router).expect("the router file is valid Zenoh");
        assert_eq!(c.get_json("access_control/enabled").expect("acl"), "true");
        assert!(c.get_json("transport/link/tls/listen_certificate").expect("tls").contains(ROUTER_CERT));
        crate::exposure::check(&c, crate::exposure::Side::Router, "bank.toml", &[&router]).expect("router passes");
        // Its private key readable by others is refused.
        std::fs::set_permissions(dir.join(ROUTER_KEY), std::fs::Permissions::from_mode(0o644)).expect("chmod");
        let why = crate::exposure::check(&c, crate::exposure::Side::Router, "bank.toml", &[&router]).expect_err("refused");
        assert!(why.to_string().contains("listen_private_key"), "{why}");
        std::fs::set_permissions(dir.join(ROUTER_KEY), std::fs::Permissions::from_mode(0o600)).expect("chmod");
        for user in &made.users {
            let name = format!("{user}.json5");
            let file = dir.join(&name);
            let mut c = off("client");
            crate::config::lay_over(&mut c, &file).expect("valid Zenoh");
            assert!(c.get_json("transport/link/tls/root_ca_certificate").expect("tls").contains(CA_CERT), "{name}");
            assert_eq!(c.get_json("transport/auth/usrpwd/user").expect("user"), format!("{user:?}"));
            crate::exposure::check(&c, crate::exposure::Side::Client, "bank.toml", &[&file]).expect("client passes");
        }
        // The template itself is refused there (example passwords).
        let template = dir.join("template-agent.json5");
        write_new(&template, AGENT.1, 0o600).expect("write");
        let mut c = off("client");
        crate::config::lay_over(&mut c, &template).expect("valid");
        assert!(crate::exposure::check(&c, crate::exposure::Side::Client, "bank.toml", &[&template]).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn keys_are_never_overwritten_and_never_put_where_others_read() {
        let dir = folder("again");
        make(&dir, &plan(&["127.0.0.1"])).expect("first");
        let before = std::fs::read_to_string(dir.join(CREDENTIALS.0)).expect("dictionary");
        assert!(matches!(make(&dir, &plan(&["127.0.0.1"])), Err(KeysError::Exists(_))));
        assert_eq!(std::fs::read_to_string(dir.join(CREDENTIALS.0)).expect("dictionary"), before, "the first keys stay");
        let open = folder("open");
        std::fs::create_dir_all(&open).expect("dir");
        std::fs::set_permissions(&open, std::fs::Permissions::from_mode(0o755)).expect("chmod");
        assert!(matches!(make(&open, &plan(&["127.0.0.1"])), Err(KeysError::OpenFolder { mode: 0o755, .. })));
        assert!(std::fs::read_dir(&open).expect("dir").next().is_none(), "nothing written");
        let bad_plans = [
            KeysPlan { bank: "a/b".into(), ..plan(&["h"]) },
            plan(&[]),
            KeysPlan { years: 0, ..plan(&["h"]) },
            KeysPlan { arms: vec![], ..plan(&["h"]) },
            KeysPlan { arms: vec![2, 2], ..plan(&["h"]) },
        ];
        for bad in bad_plans {
            assert!(matches!(make(&folder("bad"), &bad), Err(KeysError::Invalid(_))), "{bad:?}");
        }
        let _ = std::fs::remove_dir_all(&dir);
        let _ = std::fs::remove_dir_all(&open);
    }

    #[test]
    fn the_routers_rules_are_made_for_the_banks_arms_and_every_name_they_use_exists() {
        let dir = folder("arms");
        let made = make(&dir, &plan(&["127.0.0.1"])).expect("keys");
        let text = std::fs::read_to_string(dir.join(ROUTER.0)).expect("router");
        let router: serde_json::Value = json5::from_str(&text).expect("JSON5");
        let acl = &router["access_control"];
        let ids = |key: &str| -> Vec<String> {
            acl[key].as_array().expect("list").iter().map(|v| v["id"].as_str().expect("id").to_owned()).collect()
        };
        let rules = ids("rules");
        for arm in [0, 1, 5] {
            for suffix in ["", "-assignment", "-serve", "-alive"] {
                assert!(rules.contains(&format!("arm-{arm}{suffix}")), "arm-{arm}{suffix}: {rules:?}");
            }
        }
        assert!(!rules.iter().any(|r| r.starts_with("arm-2") || r.starts_with("arm-3")), "{rules:?}");
        let arm5 = acl["rules"].as_array().expect("rules").iter().find(|r| r["id"] == "arm-5-alive").expect("arm-5-alive");
        assert_eq!(arm5["key_exprs"], serde_json::json!(["vinebank/orchard-7/alive/arm/5"]));
        let arm5 = acl["rules"].as_array().expect("rules").iter().find(|r| r["id"] == "arm-5").expect("arm-5");
        assert!(arm5["key_exprs"].as_array().expect("keys").iter().all(|k| k.as_str().expect("key").contains("/arm/5/")), "{arm5}");
        // Every rule and subject a policy names exists; every credential is in a subject.
        let subjects = ids("subjects");
        for p in acl["policies"].as_array().expect("policies") {
            for r in p["rules"].as_array().expect("rules") {
                assert!(rules.iter().any(|id| id == r.as_str().expect("rule")), "{p}");
            }
            for s in p["subjects"].as_array().expect("subjects") {
                assert!(subjects.iter().any(|id| id == s.as_str().expect("subject")), "{p}");
            }
        }
        let named: Vec<&str> = acl["subjects"]
            .as_array()
            .expect("subjects")
            .iter()
            .flat_map(|s| s["usernames"].as_array().expect("names"))
            .filter_map(|u| u.as_str())
            .collect();
        assert!(made.users.iter().all(|u| named.contains(&u.as_str())), "{named:?}");
        let gateway = acl["policies"].as_array().expect("policies").iter().find(|p| p["id"] == "gateway-a").expect("gateway-a");
        let granted: Vec<&str> = gateway["rules"].as_array().expect("rules").iter().filter_map(|r| r.as_str()).collect();
        assert!(["arm-0", "arm-5-serve", "arm-1-alive", "gateway-read"].iter().all(|r| granted.contains(r)), "{granted:?}");
        // The files point where they will lie on the hosts, when told.
        let there = folder("there");
        let installed = make(&there, &KeysPlan { install_dir: Some("/etc/vinebank/keys".into()), ..plan(&["127.0.0.1"]) }).expect("keys");
        assert!(!installed.users.is_empty());
        let router = std::fs::read_to_string(there.join(ROUTER.0)).expect("router");
        let agent = std::fs::read_to_string(there.join("agent-0.json5")).expect("agent");
        for (name, text) in [("router", &router), ("agent", &agent)] {
            assert!(text.contains("/etc/vinebank/keys/ca.pem") && !text.contains(&there.display().to_string()), "{name}: {text}");
        }
        assert!(router.contains("/etc/vinebank/keys/credentials.txt") && router.contains("/etc/vinebank/keys/router-key.pem"));
        let _ = std::fs::remove_dir_all(&there);
        // The agent's file speaks for its own arm only.
        let agent = std::fs::read_to_string(dir.join("agent-5.json5")).expect("agent-5");
        assert!(agent.contains("\"agent-5\"") && agent.contains("arm/5/status") && !agent.contains("arm/1/"), "{agent}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
