//! What the deployment commands share: the bank arguments, the transport a
//! process of the bank opens on this host, and the signals that stop it.

use anyhow::{Context as _, Result};
use clap::Args;
use std::path::PathBuf;
use std::time::Duration;
use vinebank_config::BankConfig;
use vinebank_node::StopFlag;
use vinebank_zenoh::{Role, ZenohTransport, zenoh_config};

/// The bank config every deployment command reads.
#[derive(Debug, Args)]
pub struct DeployArgs {
    /// Bank configuration (TOML). Default: the compiled-in config/bank-4.toml.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// A Zenoh JSON5 file laid over the bank's `[zenoh]` section: this
    /// process's credentials, or the router's access control (see
    /// `config/secure/`).
    #[arg(long, value_name = "FILE")]
    pub zenoh_file: Option<PathBuf>,
}

/// How long a process keeps trying to reach its router when it opens its
/// Zenoh session (a lost handshake on a radio link is not a reason to exit).
#[derive(Clone, Copy)]
pub enum Patience<'a> {
    /// Until the process is told to stop: every process of the bank that
    /// runs until SIGINT or SIGTERM (agent, gateway, coordinator, scene,
    /// recorder, `up`'s watcher).
    UntilStopped(&'a StopFlag),
    /// A one-shot tool's bound (`status`, `estop`): then it fails, saying
    /// where it tried and why nothing answered.
    Within(Duration),
}

/// Opens the bank's Zenoh session as its `[zenoh]` section says, trying
/// again while the router cannot be reached, as `patience` allows; `who`
/// (`agent 1234`, say) names the process in the one line said while it waits.
pub fn open_transport(bank: &BankConfig, who: &str, patience: Patience<'_>) -> Result<ZenohTransport> {
    let config = zenoh_config(&bank.zenoh, Role::AsConfigured)?;
    let mut keep_trying = |waited: Duration| match patience {
        Patience::UntilStopped(stop) => !stop.is_set(),
        Patience::Within(limit) => waited < limit,
    };
    let mut t = vinebank_zenoh::open_reaching(&config, &bank.name, &mut keep_trying, &mut |line| say!("{who}: {line}"))
        .with_context(|| format!("bank {}", bank.name))?;
    // Unset keys: the transport's own bounds.
    t.set_inbox_bounds(bank.transport.inbox_max_bytes, bank.transport.inbox_max_samples);
    Ok(t)
}

/// The bank's iceoryx2 bus settings on this host.
pub fn bus_settings(bank: &BankConfig) -> vinebank_iceoryx2::BusSettings {
    let prefix = std::env::var(vinebank_iceoryx2::PREFIX_ENV).unwrap_or_else(|_| bank.transport.iceoryx2_prefix.clone());
    let settings = vinebank_iceoryx2::BusSettings::new(&bank.name)
        .with_prefix(&prefix)
        .with_max_message_bytes(usize::try_from(bank.transport.max_message_bytes).unwrap_or(usize::MAX));
    // Unset keys: the bus's own bounds.
    let age = bank.transport.fragment_max_age_ms.map_or(settings.fragment_max_age, Duration::from_millis);
    let tracked = bank.transport.publishers_tracked.map_or(settings.publishers_tracked, |n| n as usize);
    settings.with_reader_bounds(age, tracked)
}

/// Opens the bank's iceoryx2 bus on this host.
pub fn open_local_bus(bank: &BankConfig) -> Result<vinebank_iceoryx2::IpcTransport> {
    let settings = bus_settings(bank);
    vinebank_iceoryx2::IpcTransport::open(&settings).with_context(|| format!("bank {} on iceoryx2 prefix {}", bank.name, settings.prefix))
}

/// Runs `$run` with the transport a bank process uses on this host:
/// iceoryx2 or Zenoh, as `[transport] local` says (Zenoh: trying to reach
/// the router until `$stop` is set; `$who` names the process).
macro_rules! with_local_transport {
    ($bank:expr, $who:expr, $stop:expr, |$t:ident| $run:expr) => {
        match $bank.transport.local {
            vinebank_config::LocalTransport::Zenoh => {
                let $t = $crate::shared::deploy::open_transport($bank, $who, $crate::shared::deploy::Patience::UntilStopped($stop))?;
                $run
            }
            vinebank_config::LocalTransport::Iceoryx2 => {
                let $t = $crate::shared::deploy::open_local_bus($bank)?;
                $run
            }
        }
    };
}
pub(crate) use with_local_transport;

/// What a process calls its transport in its log lines.
pub fn transport_name(bank: &BankConfig) -> &'static str {
    match bank.transport.local {
        vinebank_config::LocalTransport::Zenoh => "Zenoh",
        vinebank_config::LocalTransport::Iceoryx2 => "iceoryx2",
    }
}

/// A stop flag set by SIGINT or SIGTERM (a tokio runtime on its own thread).
pub fn stop_on_signals() -> Result<StopFlag> {
    let stop = StopFlag::new();
    let flag = stop.clone();
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().context("signal runtime")?;
    std::thread::Builder::new().name("signals".into()).spawn(move || {
        rt.block_on(async move {
            use tokio::signal::unix::{SignalKind, signal};
            let (Ok(mut term), Ok(mut int)) = (signal(SignalKind::terminate()), signal(SignalKind::interrupt())) else {
                return;
            };
            tokio::select! {
                _ = term.recv() => {}
                _ = int.recv() => {}
            }
            flag.stop();
            // A second signal means now: no clean-up.
            tokio::select! {
                _ = term.recv() => {}
                _ = int.recv() => {}
            }
            std::process::exit(130);
        });
    })?;
    Ok(stop)
}

#[cfg(test)]
mod tests {
    use super::bus_settings;
    use std::time::Duration;
    use vinebank_config::BankConfig;

    #[test]
    fn the_banks_reader_bounds_reach_the_bus_and_unset_ones_keep_the_bus_defaults() {
        let base = include_str!("../../../../config/bank-4.toml");
        let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/bank-4.toml");
        let set = base.replace("[platform]", "[transport]\nfragment_max_age_ms = 700\npublishers_tracked = 16\n\n[platform]");
        let s = bus_settings(&BankConfig::from_toml_str(&set, &file).expect("a bank"));
        assert_eq!((s.fragment_max_age, s.publishers_tracked), (Duration::from_millis(700), 16));
        let d = bus_settings(&BankConfig::from_toml_str(base, &file).expect("a bank"));
        let defaults = vinebank_iceoryx2::BusSettings::new("x");
        assert_eq!((d.fragment_max_age, d.publishers_tracked), (defaults.fragment_max_age, defaults.publishers_tracked));
    }
}
