//! The configs every command reads: the global `--arm-config`, loaded once,
//! and each command's bank.

use super::deploy::DeployArgs;
use anyhow::{Result, bail};
use std::path::{Path, PathBuf};
use vinebank_config::{ArmConfig, BankConfig};

/// What every command gets besides its own arguments: the global
/// `--arm-config`, read once here (so a bad file fails every command the
/// same way) instead of threaded through each command by hand.
#[derive(Debug, Clone)]
pub struct Context {
    arm_config: Option<PathBuf>,
    arm: ArmConfig,
    insecure: bool,
}

impl Context {
    /// Reads the command line's `--arm-config` (none: the embedded arm).
    pub fn load(arm_config: Option<PathBuf>) -> Result<Self> {
        let arm = match &arm_config {
            Some(path) => ArmConfig::load(path)?,
            None => ArmConfig::embedded_default(),
        };
        Ok(Self { arm_config, arm, insecure: false })
    }

    /// The same, with `--insecure`: a bank off loopback may run without TLS
    /// and credentials.
    #[must_use]
    pub fn insecure(mut self, insecure: bool) -> Self {
        self.insecure = insecure;
        self
    }

    /// Whether `--insecure` was given (child processes get it too).
    pub fn is_insecure(&self) -> bool {
        self.insecure
    }

    /// The `--arm-config` file, if one was given (child processes get it too).
    pub fn arm_config_path(&self) -> Option<&Path> {
        self.arm_config.as_deref()
    }

    /// The arm config: the `--arm-config` file's, or the embedded default.
    pub fn arm(&self) -> &ArmConfig {
        &self.arm
    }

    /// Loads the bank a command names (`--config`, with `--arm-config` in
    /// place of the bank's arm file; the embedded default without either).
    pub fn bank(&self, config: Option<&Path>) -> Result<BankConfig> {
        Ok(match (config, self.arm_config_path()) {
            (path, Some(arm)) => BankConfig::load_with_arm(path, arm)?,
            (Some(path), None) => BankConfig::load(path)?,
            (None, None) => BankConfig::embedded_default(),
        })
    }

    /// Loads the bank of a deployment command, with its `--zenoh-file` (laid
    /// over the `[zenoh]` section by every Zenoh session this process opens).
    pub fn deploy_bank(&self, args: &DeployArgs) -> Result<BankConfig> {
        let mut bank = self.bank(args.config.as_deref())?;
        bank.zenoh.insecure = self.insecure;
        if let Some(file) = &args.zenoh_file {
            if !file.is_file() {
                bail!("--zenoh-file {}: no such file", file.display());
            }
            bank.zenoh.overlay = Some(file.clone());
        }
        Ok(bank)
    }
}

/// Fails unless `bank` has arm `arm`, naming the arms it has.
pub fn check_arm(bank: &BankConfig, arm: u16) -> Result<()> {
    if bank.arm(arm).is_none() {
        let ids: Vec<u16> = bank.arms.iter().map(|a| a.id).collect();
        bail!("bank {} has no arm {arm} (its arms: {ids:?})", bank.name);
    }
    Ok(())
}
