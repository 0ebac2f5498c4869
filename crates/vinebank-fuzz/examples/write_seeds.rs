//! Writes the fuzz targets' seeds (made in code, `src/seeds.rs`) into the
//! coverage corpus, so that a libFuzzer campaign starts from them:
//!
//! ```sh
//! cargo run -q -p vinebank-fuzz --example write_seeds -- [target...]
//! ```
//!
//! Every target when none is named. The folder is each target's
//! `vinebank_fuzz::corpus::coverage_dir` (`$VINEBANK_FUZZ_CORPUS/<target>/`,
//! else `crates/vinebank-fuzz/corpus/coverage/<target>/`). Prints the name of
//! each target it wrote, one a line, on stdout (`campaign.sh` reads them);
//! what it did goes to stderr. An unknown target is an error (exit 2).

use std::process::ExitCode;
use vinebank_fuzz::Target;
use vinebank_fuzz::corpus::{coverage_dir, write_seeds};

fn main() -> ExitCode {
    let names: Vec<String> = std::env::args().skip(1).collect();
    let mut targets = Vec::new();
    for name in &names {
        match Target::by_name(name) {
            Some(target) => targets.push(target),
            None => {
                let known: Vec<&str> = Target::ALL.iter().map(|t| t.name()).collect();
                eprintln!("write_seeds: no target {name:?} (the targets: {})", known.join(", "));
                return ExitCode::from(2);
            }
        }
    }
    if targets.is_empty() {
        targets = Target::ALL.to_vec();
    }
    for target in targets {
        let dir = coverage_dir(target);
        match write_seeds(target, &dir) {
            Ok(written) => {
                eprintln!("{target}: {written} of {} seeds written to {}", target.seeds().len(), dir.display());
                println!("{target}");
            }
            Err(e) => {
                eprintln!("write_seeds: {target}: {e}");
                return ExitCode::FAILURE;
            }
        }
    }
    ExitCode::SUCCESS
}
