//! The fuzz targets in the tests (CI's short run; `cargo fuzz` runs the long
//! ones): every seed from code, every kept regression
//! (`corpus/regressions/<target>/`), the coverage corpus when this machine
//! has one ([`crate::corpus::coverage_dir`]; none is no failure), and a
//! bounded mutation round over all three.

use crate::corpus::{coverage_dir, coverage_root, read_inputs, regressions_dir, regressions_root};
use crate::{Target, mutation_round, mutation_round_with, panic_message};
use std::path::{Path, PathBuf};

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// The files of `dir` ([`read_inputs`]: none when it does not exist).
fn inputs(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    read_inputs(dir).unwrap_or_else(|e| panic!("cannot read the inputs: {e}"))
}

/// Checks `input` against `target`'s property; a finding fails the test,
/// saying where the input came from (`from`) and what it is.
fn replay(target: Target, from: &str, input: &[u8]) {
    if let Err(why) = std::panic::catch_unwind(|| target.check(input)) {
        panic!(
            "{target}: {from} breaks the property: {}\ninput (hex): {}\ninput (text): {:?}",
            panic_message(&*why),
            hex(input),
            String::from_utf8_lossy(input)
        );
    }
}

/// What the mutation round starts from: the seeds, then the regressions,
/// then the coverage corpus (whichever of the last two exist).
fn round_corpus(target: Target) -> Vec<Vec<u8>> {
    let mut corpus = target.seeds();
    corpus.extend(inputs(&regressions_dir(target)).into_iter().map(|(_, bytes)| bytes));
    corpus.extend(inputs(&coverage_dir(target)).into_iter().map(|(_, bytes)| bytes));
    corpus
}

#[test]
fn every_target_has_seeds_and_each_keeps_its_property() {
    for target in Target::ALL {
        let seeds = target.seeds();
        assert!(!seeds.is_empty(), "{target} has no seeds");
        for (i, seed) in seeds.iter().enumerate() {
            replay(target, &format!("seed {i} (src/seeds.rs)"), seed);
        }
    }
}

#[test]
fn every_kept_regression_replays_without_a_finding() {
    // Every folder is a target's: a misspelt one would be skipped in silence.
    let root = regressions_root();
    for entry in std::fs::read_dir(&root).expect("corpus/regressions/ is kept in git") {
        let path = entry.expect("an entry of corpus/regressions/").path();
        if path.is_dir() {
            let name = path.file_name().and_then(|n| n.to_str()).unwrap_or_default();
            assert!(Target::by_name(name).is_some(), "{}: not a target's folder", path.display());
        }
    }
    let mut replayed = 0;
    for target in Target::ALL {
        for (path, input) in inputs(&regressions_dir(target)) {
            assert!(!input.is_empty(), "{}: an empty regression", path.display());
            replay(target, &format!("regression {}", path.display()), &input);
            replayed += 1;
        }
    }
    assert!(replayed > 0, "no regressions in {}", root.display());
}

#[test]
fn the_coverage_corpus_replays_without_a_finding_when_there_is_one() {
    let mut replayed = 0;
    for target in Target::ALL {
        for (path, input) in inputs(&coverage_dir(target)) {
            replay(target, &format!("coverage input {}", path.display()), &input);
            replayed += 1;
        }
    }
    if replayed == 0 {
        // The seeds and regressions are the floor; a campaign builds the rest.
        eprintln!(
            "no coverage corpus in {} (crates/vinebank-fuzz-libfuzzer/campaign.sh builds one): seeds and regressions only",
            coverage_root().display()
        );
    }
}

#[test]
fn a_bounded_mutation_round_finds_nothing() {
    // CI's short run: a few thousand mutants per target in a debug build,
    // from the seeds, the regressions and the coverage corpus if there is
    // one (so its mutants differ between machines: a finding prints its
    // input). More with VINEBANK_FUZZ_ITERATIONS, another round with
    // VINEBANK_FUZZ_SEED.
    let iterations = std::env::var("VINEBANK_FUZZ_ITERATIONS").ok().and_then(|v| v.parse().ok()).unwrap_or(3000);
    let seed = std::env::var("VINEBANK_FUZZ_SEED").ok().and_then(|v| v.parse().ok()).unwrap_or(2026);
    for target in Target::ALL {
        let corpus = round_corpus(target);
        let seeds = target.seeds();
        assert!(corpus.len() >= seeds.len() && corpus.starts_with(&seeds), "{target}: the round does not start from every seed");
        if let Some((input, why)) = mutation_round(target, &corpus, iterations, seed) {
            panic!(
                "{target}: mutant breaks the property: {why}\ninput (hex): {}\ninput (text): {:?}\n\
                 (once fixed, keep it minimised in {})",
                hex(&input),
                String::from_utf8_lossy(&input),
                regressions_dir(target).display()
            );
        }
    }
}

#[test]
fn the_mutation_round_reports_a_broken_property_with_its_input() {
    let corpus = vec![b"[1, 2, 3]".to_vec()];
    let found = mutation_round_with(&|d: &[u8]| assert!(!d.contains(&b'"'), "a quote"), &corpus, 10_000, 1);
    let (input, why) = found.expect("a mutant with a quote");
    assert!(input.contains(&b'"'));
    assert!(why.contains("a quote"), "{why}");
    assert_eq!(mutation_round_with(&|_: &[u8]| {}, &corpus, 1000, 1), None);
}
