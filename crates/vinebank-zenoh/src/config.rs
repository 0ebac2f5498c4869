//! The bank config's `[zenoh]` section -> a Zenoh configuration.
//!
//! The section passes through: every leaf key is handed to Zenoh's own
//! `insert_json5` under its slash path (`scouting.multicast.enabled` ->
//! `scouting/multicast/enabled`), so whatever Zenoh can configure (mode,
//! endpoints, scouting, TLS, user/password, access control) can be set, and
//! Zenoh's own error says why a key is wrong.

use crate::ZenohError;
use vinebank_config::ZenohSection;

/// What a process is in the Zenoh network.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// As the section says (agents, coordinator, scene, tools).
    AsConfigured,
    /// The bank's router: mode `router`, listening where the others connect.
    Router,
}

/// Builds the Zenoh configuration for `role` from a bank's `[zenoh]` section.
pub fn zenoh_config(section: &ZenohSection, role: Role) -> Result<zenoh::Config, ZenohError> {
    let origin = section.origin.display().to_string();
    let mut config = match &section.file {
        Some(file) => zenoh::Config::from_file(file).map_err(|source| ZenohError::Config {
            file: file.display().to_string(),
            key: "file".into(),
            source,
        })?,
        None => zenoh::Config::default(),
    };
    let mut leaves = Vec::new();
    flatten("", &toml::Value::Table(section.settings.clone()), &mut leaves);
    for (path, value) in &leaves {
        let key = || format!("zenoh.{}", path.replace('/', "."));
        let json = serde_json::to_string(value).map_err(|e| ZenohError::Config { file: origin.clone(), key: key(), source: e.into() })?;
        config.insert_json5(path, &json).map_err(|source| ZenohError::Config { file: origin.clone(), key: key(), source })?;
    }
    if role == Role::Router {
        // From the built config, so endpoints named in a Zenoh file count too.
        let connect: Vec<serde_json::Value> = endpoints_of(&config).into_iter().map(serde_json::Value::String).collect();
        if connect.is_empty() {
            return Err(ZenohError::ConfigRule {
                file: origin,
                key: "zenoh.connect.endpoints".into(),
                reason: "the router listens where the others connect: name at least one endpoint",
            });
        }
        let set = |config: &mut zenoh::Config, key: &str, json: String| {
            config.insert_json5(key, &json).map_err(|source| ZenohError::Config { file: origin.clone(), key: key.into(), source })
        };
        set(&mut config, "mode", "\"router\"".into())?;
        set(&mut config, "listen/endpoints", serde_json::Value::Array(connect).to_string())?;
        set(&mut config, "connect/endpoints", "[]".into())?;
    }
    if let Some(path) = &section.overlay {
        lay_over(&mut config, path)?;
    }
    if !section.insecure {
        let files: Vec<&std::path::Path> = section.overlay.iter().chain(section.file.iter()).map(std::path::PathBuf::as_path).collect();
        let side = if role == Role::Router { crate::exposure::Side::Router } else { crate::exposure::Side::Client };
        crate::exposure::check(&config, side, &origin, &files)?;
    }
    Ok(config)
}

/// Lays the JSON5 file at `path` over `config`: each leaf (a value that is
/// not an object; lists whole) is inserted at its slash path, so the file
/// says only what it changes (credentials, access control) and the bank's
/// endpoints stay the bank's.
pub(crate) fn lay_over(config: &mut zenoh::Config, path: &std::path::Path) -> Result<(), ZenohError> {
    let file = path.display().to_string();
    let fail = |key: &str, source: vinebank_transport::BoxError| ZenohError::Config { file: file.clone(), key: key.to_owned(), source };
    let text = std::fs::read_to_string(path).map_err(|e| fail("(file)", e.into()))?;
    let value: serde_json::Value = json5::from_str(&text).map_err(|e| fail("(file)", e.into()))?;
    if !value.is_object() {
        return Err(ZenohError::ConfigRule {
            file: file.clone(),
            key: "(file)".into(),
            reason: "a Zenoh configuration file is one JSON5 object",
        });
    }
    let mut leaves = Vec::new();
    flatten_json("", &value, &mut leaves);
    for (key, leaf) in leaves {
        config.insert_json5(&key, &leaf.to_string()).map_err(|e| fail(&key.replace('/', "."), e))?;
    }
    Ok(())
}

fn flatten_json(prefix: &str, value: &serde_json::Value, out: &mut Vec<(String, serde_json::Value)>) {
    match value {
        serde_json::Value::Object(m) if !m.is_empty() || prefix.is_empty() => {
            for (k, v) in m {
                let path = if prefix.is_empty() { k.clone() } else { format!("{prefix}/{k}") };
                flatten_json(&path, v, out);
            }
        }
        other => out.push((prefix.to_owned(), other.clone())),
    }
}

/// The endpoints a configuration connects to (a plain list, or every list of
/// a per-mode map), as strings.
pub(crate) fn endpoints_of(config: &zenoh::Config) -> Vec<String> {
    let value = config.get_json("connect/endpoints").ok().and_then(|j| serde_json::from_str::<serde_json::Value>(&j).ok());
    crate::endpoints::endpoints_in(value.as_ref(), None)
}

/// Where the processes of a bank connect (where its router must listen).
pub fn connect_endpoints(section: &ZenohSection) -> Result<Vec<String>, ZenohError> {
    Ok(endpoints_of(&zenoh_config(section, Role::AsConfigured)?))
}

/// The Zenoh configuration of a test or bench session: peer, no multicast,
/// listening on `listen` (loopback) and connecting to `connect`.
pub fn loopback_config(listen_port: u16, connect_ports: &[u16]) -> Result<zenoh::Config, ZenohError> {
    let mut config = zenoh::Config::default();
    let connect: Vec<String> = connect_ports.iter().map(|p| format!("tcp/127.0.0.1:{p}")).collect();
    let pairs = [
        ("mode", "\"peer\"".to_owned()),
        ("scouting/multicast/enabled", "false".to_owned()),
        ("listen/endpoints", serde_json::json!([format!("tcp/127.0.0.1:{listen_port}")]).to_string()),
        ("connect/endpoints", serde_json::json!(connect).to_string()),
    ];
    for (key, json) in pairs {
        config.insert_json5(key, &json).map_err(|source| ZenohError::Config {
            file: "<loopback config>".into(),
            key: key.into(),
            source,
        })?;
    }
    Ok(config)
}

/// A `[zenoh]` section for one host without multicast: a client of the
/// router at `127.0.0.1:router_port` (the embedded bank's default, on
/// another port). For tests and benchmarks that start their own router.
#[must_use]
pub fn loopback_section(router_port: u16) -> ZenohSection {
    let text = format!("mode = \"client\"\nconnect.endpoints = [\"tcp/127.0.0.1:{router_port}\"]\nscouting.multicast.enabled = false\n");
    // The text above is valid TOML by construction.
    let settings: toml::Table = toml::from_str(&text).unwrap_or_default();
    ZenohSection { origin: "<loopback section>".into(), file: None, settings, overlay: None, insecure: false }
}

/// A free TCP port on 127.0.0.1 (bound, read, released).
pub fn free_port() -> std::io::Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?.local_addr()?.port())
}

fn flatten(prefix: &str, value: &toml::Value, out: &mut Vec<(String, toml::Value)>) {
    match value {
        toml::Value::Table(t) if !t.is_empty() || prefix.is_empty() => {
            for (k, v) in t {
                let path = if prefix.is_empty() { k.clone() } else { format!("{prefix}/{k}") };
                flatten(&path, v, out);
            }
        }
        other => out.push((prefix.to_owned(), other.clone())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn section(toml_text: &str) -> ZenohSection {
        ZenohSection {
            origin: "bank.toml".into(),
            file: None,
            settings: toml::from_str(toml_text).expect("toml"),
            overlay: None,
            insecure: true, // (what may run off loopback: the exposure module's tests)
        }
    }

    #[test]
    fn keys_pass_through_to_zenoh() {
        let c = zenoh_config(
            &section("mode = \"client\"\nconnect.endpoints = [\"tcp/127.0.0.1:7999\"]\nscouting.multicast.enabled = false"),
            Role::AsConfigured,
        )
        .expect("valid");
        let text = c.to_string();
        assert!(text.contains("client"), "{text}");
        assert!(text.contains("tcp/127.0.0.1:7999"), "{text}");
    }

    #[test]
    fn endpoints_are_read_from_a_zenoh_file_too() {
        let dir = std::env::temp_dir().join(format!("vinebank-zenoh-file-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let file = dir.join("z.json5");
        std::fs::write(&file, r#"{ mode: "client", connect: { endpoints: ["tcp/127.0.0.1:7123"] } }"#).expect("write");
        let s = ZenohSection {
            origin: "bank.toml".into(),
            file: Some(file.clone()),
            settings: toml::Table::new(),
            overlay: None,
            insecure: true, // (what may run off loopback: the exposure module's tests)
        };
        assert_eq!(connect_endpoints(&s).expect("valid"), vec!["tcp/127.0.0.1:7123".to_owned()]);
        assert!(zenoh_config(&s, Role::Router).expect("the router listens there").to_string().contains("7123"));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_loopback_section_is_valid_zenoh() {
        let s = loopback_section(7001);
        let text = zenoh_config(&s, Role::AsConfigured).expect("valid").to_string();
        assert!(text.contains("tcp/127.0.0.1:7001"), "{text}");
        assert!(zenoh_config(&s, Role::Router).expect("valid").to_string().contains("router"));
    }

    #[test]
    fn a_wrong_key_names_file_and_key() {
        let err = zenoh_config(&section("scouting.multicast.enabld = false"), Role::AsConfigured).expect_err("unknown key");
        let text = err.to_string();
        assert!(text.contains("bank.toml") && text.contains("zenoh.scouting.multicast.enabld"), "{text}");
        let err = zenoh_config(&section("mode = \"sideways\""), Role::AsConfigured).expect_err("bad mode");
        assert!(err.to_string().contains("zenoh.mode"), "{err}");
    }

    #[test]
    fn the_router_listens_where_the_others_connect() {
        let c = zenoh_config(&section("mode = \"peer\"\nconnect.endpoints = [\"tcp/127.0.0.1:7998\"]"), Role::Router).expect("valid");
        let text = c.to_string();
        assert!(text.contains("router"), "{text}");
        let err = zenoh_config(&section("mode = \"peer\""), Role::Router).expect_err("nowhere to listen");
        assert!(err.to_string().contains("connect.endpoints"), "{err}");
    }

    #[test]
    fn an_overlay_adds_credentials_and_keeps_the_banks_endpoints_and_names_its_bad_keys() {
        let dir = std::env::temp_dir().join(format!("vinebank-zenoh-overlay-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let file = dir.join("agent-1.json5");
        std::fs::write(&file, "// credentials\n{ transport: { auth: { usrpwd: { user: \"agent-1\", password: \"pw\" } } } }")
            .expect("write");
        let mut s = section("mode = \"client\"\nconnect.endpoints = [\"tcp/127.0.0.1:7997\"]");
        s.overlay = Some(file.clone());
        let c = zenoh_config(&s, Role::AsConfigured).expect("valid");
        assert_eq!(c.get_json("transport/auth/usrpwd/user").expect("set"), "\"agent-1\"");
        assert!(c.to_string().contains("7997"), "the bank's endpoints stay");
        std::fs::write(&file, "{ transport: { auth: { usrpwd: { usr: \"x\" } } } }").expect("write");
        let err = zenoh_config(&s, Role::AsConfigured).expect_err("unknown key");
        assert!(err.to_string().contains("agent-1.json5") && err.to_string().contains("transport.auth.usrpwd.usr"), "{err}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
