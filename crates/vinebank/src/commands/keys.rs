//! `vinebank keys`: makes a secure bank's certificates and credentials
//! (a certificate authority, the router's TLS certificate, a password per
//! process) from the templates of `config/secure/`, ready to run off
//! loopback.

use crate::shared::Context;
use anyhow::{Context as _, Result};
use clap::Args;
use std::path::PathBuf;
use vinebank_zenoh::keys::{self, KeysPlan};

/// `vinebank keys ...`
#[derive(Debug, Args)]
pub struct KeysArgs {
    /// The folder to write them in (made mode 0700; nothing in it is overwritten).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Bank configuration (TOML): its `name`, and the hosts its `[zenoh] connect.endpoints` name.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// The bank's name (default: the config's).
    #[arg(long)]
    pub bank: Option<String>,
    /// A name or address the clients reach the router by (repeat; default: the hosts of the config's endpoints).
    #[arg(long = "host", value_name = "HOST")]
    pub hosts: Vec<String>,
    /// Years (of 365 days) the certificates are valid, from now.
    #[arg(long, default_value_t = 5)]
    pub years: u16,
    /// Where the files will lie on the bank's hosts (the paths written into
    /// the Zenoh files; default: --out), e.g. /etc/vinebank/keys.
    #[arg(long, value_name = "DIR")]
    pub install_dir: Option<PathBuf>,
}

/// `vinebank keys`
pub fn run(ctx: &Context, args: &KeysArgs) -> Result<()> {
    let mut bank = ctx.bank(args.config.as_deref())?;
    // (Only read here: a bank without keys yet is what this is for.)
    bank.zenoh.insecure = true;
    let hosts = if args.hosts.is_empty() {
        let endpoints = vinebank_zenoh::connect_endpoints(&bank.zenoh)?;
        let mut hosts: Vec<String> = endpoints.iter().filter_map(|e| vinebank_zenoh::endpoint_host(e)).map(str::to_owned).collect();
        hosts.sort();
        hosts.dedup();
        hosts
    } else {
        args.hosts.clone()
    };
    let since_1970 = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).context("the clock is before 1970")?;
    let plan = KeysPlan {
        bank: args.bank.clone().unwrap_or_else(|| bank.name.clone()),
        arms: bank.arms.iter().map(|a| a.id).collect(),
        hosts,
        years: args.years,
        now_unix_s: i64::try_from(since_1970.as_secs()).unwrap_or(i64::MAX),
        install_dir: args.install_dir.clone(),
    };
    let made = keys::make(&args.out, &plan).with_context(|| format!("making the keys of bank {:?}", plan.bank))?;
    let dir = args.out.display();
    let there = args.install_dir.as_ref().map_or_else(|| dir.to_string(), |d| d.display().to_string());
    say!(
        "made the keys of bank {:?} in {dir} ({} credentials, agents of arms {:?}; the router's certificate for {}; valid for {} years):",
        plan.bank,
        made.users.len(),
        plan.arms,
        plan.hosts.join(", "),
        plan.years
    );
    for f in &made.files {
        say!("  {}", f.display());
    }
    say!(
        "next:\n  - the bank file's endpoints: tls/HOST:PORT, with HOST one of the names above;\n  \
         - the router: vinebank router --config BANK.toml --zenoh-file {there}/router.json5;\n  \
         - every other process: --zenoh-file {there}/<its kind>.json5 (copy to each host, into {there}, only its own files and {ca});\n  \
         - {key}: keep it off the bank's hosts (it certifies another router name); the router's key stays on its host.",
        ca = keys::CA_CERT,
        key = keys::CA_KEY,
    );
    Ok(())
}
