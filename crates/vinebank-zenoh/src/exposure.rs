//! Secure off loopback: a bank whose Zenoh endpoints are not all on this
//! host (or that scouts by multicast) must encrypt every link (TLS or
//! QUIC) and authenticate every process (user and password; the router:
//! access control with a credentials dictionary), with credential files
//! only their owner may read and no example password; unless the process
//! was started with `--insecure`. On loopback nothing is required, so the
//! README's commands and the loopback tests run as they are.

use crate::ZenohError;

/// Whose configuration is checked: the bank's router has rules of its own.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// A client of the router (every other process and tool).
    Client,
    /// The router.
    Router,
}

/// Why a configuration may not run off loopback, or `None` if it may.
fn refusal(config: &zenoh::Config, side: Side, files: &[&std::path::Path]) -> Option<(String, String)> {
    let get = |key: &str| config.get_json(key).ok().and_then(|j| serde_json::from_str::<serde_json::Value>(&j).ok());
    let mode = get("mode").and_then(|m| m.as_str().map(str::to_owned)).unwrap_or_else(|| "peer".into());
    // (Zenoh's default listens on `tcp/[::]:0` in peer mode and nowhere as a client.)
    let mut endpoints = crate::endpoints::endpoints_in(get("connect/endpoints").as_ref(), Some(&mode));
    endpoints.extend(crate::endpoints::endpoints_in(get("listen/endpoints").as_ref(), Some(&mode)));
    let multicast = get("scouting/multicast/enabled").and_then(|v| v.as_bool()).unwrap_or(true);
    let off_host: Vec<&String> = endpoints.iter().filter(|e| !is_loopback(e)).collect();
    if off_host.is_empty() && !multicast {
        return None;
    }
    let why_exposed =
        if off_host.is_empty() { "multicast scouting is on".to_owned() } else { format!("{} is not on this host", off_host[0]) };
    let refuse = |key: &str, what: String| Some((key.to_owned(), format!("{why_exposed}: {what} (or start it with --insecure)")));
    if let Some(plain) = endpoints.iter().find(|e| !(e.starts_with("tls/") || e.starts_with("quic/"))) {
        return refuse("connect.endpoints", format!("{plain} is not encrypted: use tls/ (or quic/) endpoints and transport.link.tls"));
    }
    let text = |key: &str| get(key).and_then(|v| v.as_str().map(str::to_owned));
    match side {
        Side::Router => {
            if get("access_control/enabled").and_then(|v| v.as_bool()) != Some(true) {
                return refuse("access_control.enabled", "the router needs access control".into());
            }
            let Some(dictionary) = text("transport/auth/usrpwd/dictionary_file") else {
                return refuse("transport.auth.usrpwd.dictionary_file", "the router needs a credentials dictionary".into());
            };
            if std::fs::read_to_string(&dictionary).is_ok_and(|d| d.contains(":example-")) {
                return refuse("transport.auth.usrpwd.dictionary_file", format!("{dictionary} holds example passwords: make your own"));
            }
            if let Some(why) = readable_by_others(std::path::Path::new(&dictionary)) {
                return refuse("transport.auth.usrpwd.dictionary_file", why);
            }
            if let Some(key) = text("transport/link/tls/listen_private_key")
                && let Some(why) = readable_by_others(std::path::Path::new(&key))
            {
                return refuse("transport.link.tls.listen_private_key", why);
            }
        }
        Side::Client => {
            if text("transport/auth/usrpwd/user").is_none() {
                return refuse("transport.auth.usrpwd.user", "every process needs its own user and password".into());
            }
            if text("transport/auth/usrpwd/password").is_some_and(|p| p.starts_with("example-")) {
                return refuse("transport.auth.usrpwd.password", "an example password: make your own".into());
            }
        }
    }
    for f in files {
        if let Some(why) = readable_by_others(f) {
            return refuse("(file)", why);
        }
    }
    None
}

/// Whether others than the owner may read `file` (a credential file must
/// be chmod 600); the reason if so.
fn readable_by_others(file: &std::path::Path) -> Option<String> {
    use std::os::unix::fs::PermissionsExt;
    let mode = std::fs::metadata(file).ok()?.permissions().mode();
    (mode & 0o077 != 0).then(|| format!("{} may be read by others (mode {:o}): chmod 600 it", file.display(), mode & 0o777))
}

/// Whether a Zenoh endpoint (`proto/host:port[#...]`) stays on this host.
fn is_loopback(endpoint: &str) -> bool {
    let Some((proto, _)) = endpoint.split_once('/') else { return false };
    if proto.starts_with("unixsock") {
        return true;
    }
    crate::endpoint_host(endpoint)
        .is_some_and(|host| host == "localhost" || host.parse::<std::net::IpAddr>().is_ok_and(|ip| ip.is_loopback()))
}

/// Refuses `config` if it reaches beyond this host without encryption and
/// authentication (see the module), naming the bank file and the key.
///
/// # Errors
/// [`ZenohError::Exposed`].
pub fn check(config: &zenoh::Config, side: Side, origin: &str, files: &[&std::path::Path]) -> Result<(), ZenohError> {
    match refusal(config, side, files) {
        Some((key, reason)) => Err(ZenohError::Exposed { file: origin.to_owned(), key, reason }),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(pairs: &[(&str, &str)]) -> zenoh::Config {
        let mut c = zenoh::Config::default();
        for (k, v) in pairs {
            c.insert_json5(k, v).expect("key");
        }
        c
    }

    const LOOPBACK: [(&str, &str); 3] =
        [("mode", "\"client\""), ("connect/endpoints", "[\"tcp/127.0.0.1:7447\"]"), ("scouting/multicast/enabled", "false")];

    #[test]
    fn loopback_needs_nothing_and_every_loopback_spelling_counts() {
        assert_eq!(refusal(&config(&LOOPBACK), Side::Client, &[]), None);
        // A peer listens on every interface by Zenoh's default: not loopback.
        let peer = [("mode", "\"peer\""), ("connect/endpoints", "[]"), ("scouting/multicast/enabled", "false")];
        assert!(refusal(&config(&peer), Side::Client, &[]).expect("refused").1.contains("tcp/[::]:0 is not on this host"));
        for e in ["tcp/127.0.0.1:7447", "tcp/[::1]:7447", "tcp/localhost:7447", "tls/127.0.0.2:7447#iface=lo", "unixsock-stream//tmp/z"] {
            assert!(is_loopback(e), "{e}");
        }
        for e in ["tcp/10.0.0.1:7447", "tcp/0.0.0.0:7447", "tcp/[::]:7447", "tcp/router.farm:7447", "tls/192.168.1.5:7447"] {
            assert!(!is_loopback(e), "{e}");
        }
    }

    #[test]
    fn off_loopback_a_plain_link_no_credentials_or_an_example_password_is_refused() {
        let off = [("mode", "\"client\""), ("connect/endpoints", "[\"tcp/10.0.0.1:7447\"]"), ("scouting/multicast/enabled", "false")];
        let (key, why) = refusal(&config(&off), Side::Client, &[]).expect("refused");
        assert_eq!(key, "connect.endpoints");
        assert!(why.contains("tcp/10.0.0.1:7447 is not on this host") && why.contains("--insecure"), "{why}");
        let tls = [("mode", "\"client\""), ("connect/endpoints", "[\"tls/10.0.0.1:7447\"]"), ("scouting/multicast/enabled", "false")];
        assert_eq!(refusal(&config(&tls), Side::Client, &[]).expect("refused").0, "transport.auth.usrpwd.user");
        let mut with_example = tls.to_vec();
        with_example
            .extend([("transport/auth/usrpwd/user", "\"agent-1\""), ("transport/auth/usrpwd/password", "\"example-agent-1-480d64d3\"")]);
        assert_eq!(refusal(&config(&with_example), Side::Client, &[]).expect("refused").0, "transport.auth.usrpwd.password");
        let mut good = tls.to_vec();
        good.extend([("transport/auth/usrpwd/user", "\"agent-1\""), ("transport/auth/usrpwd/password", "\"a-long-secret\"")]);
        assert_eq!(refusal(&config(&good), Side::Client, &[]), None);
        // Multicast scouting reaches off the host too.
        let scouting = [("mode", "\"client\""), ("connect/endpoints", "[\"tcp/127.0.0.1:7447\"]"), ("scouting/multicast/enabled", "true")];
        assert!(refusal(&config(&scouting), Side::Client, &[]).expect("refused").1.contains("multicast"));
    }

    /// A file `name` holding `text` with `mode` in a scratch folder of the
    /// test `tag`: (the folder, to remove at the end; the file).
    fn scratch_file(tag: &str, name: &str, text: &str, mode: u32) -> (std::path::PathBuf, std::path::PathBuf) {
        use std::os::unix::fs::PermissionsExt;
        let dir = std::env::temp_dir().join(format!("vinebank-exposure-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join(name);
        std::fs::write(&file, text).unwrap();
        std::fs::set_permissions(&file, std::fs::Permissions::from_mode(mode)).unwrap();
        (dir, file)
    }

    #[test]
    fn off_loopback_a_credential_file_others_may_read_is_refused() {
        use std::os::unix::fs::PermissionsExt;
        let (dir, file) = scratch_file("client", "agent-1.json5", "{}", 0o644);
        let mut good =
            vec![("mode", "\"client\""), ("connect/endpoints", "[\"tls/10.0.0.1:7447\"]"), ("scouting/multicast/enabled", "false")];
        good.extend([("transport/auth/usrpwd/user", "\"agent-1\""), ("transport/auth/usrpwd/password", "\"a-long-secret\"")]);
        let why = refusal(&config(&good), Side::Client, &[&file]).expect("refused").1;
        assert!(why.contains("chmod 600"), "{why}");
        std::fs::set_permissions(&file, std::fs::Permissions::from_mode(0o600)).unwrap();
        assert_eq!(refusal(&config(&good), Side::Client, &[&file]), None);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn off_loopback_a_router_needs_access_control_and_its_own_dictionary() {
        let (dir, dictionary) = scratch_file("router", "credentials.txt", "agent-1:example-agent-1-480d64d3\n", 0o600);
        let d = serde_json::to_string(&dictionary.display().to_string()).unwrap();
        let base = [("mode", "\"router\""), ("listen/endpoints", "[\"tls/0.0.0.0:7447\"]"), ("scouting/multicast/enabled", "false")];
        assert_eq!(refusal(&config(&base), Side::Router, &[]).expect("refused").0, "access_control.enabled");
        let mut acl = base.to_vec();
        acl.extend([("access_control/enabled", "true"), ("transport/auth/usrpwd/dictionary_file", d.as_str())]);
        assert!(refusal(&config(&acl), Side::Router, &[]).expect("refused").1.contains("example passwords"));
        std::fs::write(&dictionary, "agent-1:a-long-secret\n").unwrap();
        assert_eq!(refusal(&config(&acl), Side::Router, &[]), None);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
