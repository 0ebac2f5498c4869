//! `vinebank operator-key`: makes an operator's Ed25519 key for releasing
//! emergency stops, and prints the `[[operators]]` entry for the bank config.

use anyhow::{Context as _, Result, bail};
use clap::Args;
use std::io::Write as _;
use std::path::PathBuf;
use vinebank_msg::OperatorSecret;

/// `vinebank operator-key ...`
#[derive(Debug, Args)]
pub struct OperatorKeyArgs {
    /// Where to write the secret key (created, mode 0600; never overwritten).
    #[arg(long)]
    pub out: PathBuf,
    /// The operator's name in the bank config.
    #[arg(long)]
    pub name: String,
}

/// `vinebank operator-key`
pub fn run(args: &OperatorKeyArgs) -> Result<()> {
    if args.name.is_empty() {
        bail!("--name must not be empty");
    }
    let mut seed = [0u8; 32];
    getrandom::fill(&mut seed).map_err(|e| anyhow::anyhow!("the system's random generator: {e}"))?;
    let secret = OperatorSecret::from_seed(seed);
    let mut open = std::fs::OpenOptions::new();
    open.write(true).create_new(true);
    #[cfg(unix)]
    std::os::unix::fs::OpenOptionsExt::mode(&mut open, 0o600);
    let mut f = open.open(&args.out).with_context(|| format!("creating {} (an existing key is never overwritten)", args.out.display()))?;
    writeln!(f, "{}", secret.to_hex())?;
    say!("wrote the secret key to {} (keep it off the bank's hosts; anyone who has it can release a stop)", args.out.display());
    say!("add to the bank config:\n\n[[operators]]\nname = {:?}\npublic_key = {:?}", args.name, secret.public_hex());
    Ok(())
}
