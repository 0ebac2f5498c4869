//! The fuzz targets in the tests: every seed, the kept corpus, and a
//! bounded mutation round (CI's short run; `cargo fuzz` runs the long ones).

use crate::{Target, fnv64, mutation_round, mutation_round_with};
use std::path::PathBuf;

/// `corpus/<target>/` in this crate.
fn corpus_dir(target: Target) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("corpus").join(target.name())
}

/// Every file of a target's kept corpus.
fn corpus(target: Target) -> Vec<Vec<u8>> {
    let Ok(dir) = std::fs::read_dir(corpus_dir(target)) else { return Vec::new() };
    let mut files: Vec<PathBuf> = dir.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.is_file()).collect();
    files.sort();
    files.iter().map(|p| std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))).collect()
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[test]
fn every_seed_keeps_its_property_and_is_kept_in_the_corpus() {
    // `VINEBANK_FUZZ_WRITE_SEEDS=1` writes missing seeds (after a message
    // or config change), as expect-test's UPDATE_EXPECT does.
    let write = std::env::var_os("VINEBANK_FUZZ_WRITE_SEEDS").is_some();
    for target in Target::ALL {
        let seeds = target.seeds();
        assert!(!seeds.is_empty(), "{target} has no seeds");
        for seed in seeds {
            target.check(&seed);
            let file = corpus_dir(target).join(format!("seed-{:016x}", fnv64(&seed)));
            if write && !file.exists() {
                std::fs::create_dir_all(corpus_dir(target)).expect("corpus folder");
                std::fs::write(&file, &seed).expect("seed file");
            }
            assert!(
                std::fs::read(&file).is_ok_and(|kept| kept == seed),
                "{target}: seed {} is not in the corpus (run `VINEBANK_FUZZ_WRITE_SEEDS=1 cargo test -p vinebank-fuzz`)",
                file.display()
            );
        }
    }
}

#[test]
fn the_kept_corpus_replays_without_a_finding() {
    for target in Target::ALL {
        let corpus = corpus(target);
        assert!(corpus.len() >= target.seeds().len(), "{target}: corpus smaller than its seeds");
        for input in &corpus {
            if let Err(why) = std::panic::catch_unwind(|| target.check(input)) {
                panic!("{target}: a kept input breaks the property ({why:?}): {}", hex(input));
            }
        }
    }
}

#[test]
fn a_bounded_mutation_round_over_the_corpus_finds_nothing() {
    // CI's short run: a few thousand mutants per target in a debug build.
    // More with VINEBANK_FUZZ_ITERATIONS, another round with VINEBANK_FUZZ_SEED.
    let iterations = std::env::var("VINEBANK_FUZZ_ITERATIONS").ok().and_then(|v| v.parse().ok()).unwrap_or(3000);
    let seed = std::env::var("VINEBANK_FUZZ_SEED").ok().and_then(|v| v.parse().ok()).unwrap_or(2026);
    for target in Target::ALL {
        if let Some((input, why)) = mutation_round(target, &corpus(target), iterations, seed) {
            panic!(
                "{target}: mutant breaks the property: {why}\ninput (hex): {}\ninput (text): {:?}",
                hex(&input),
                String::from_utf8_lossy(&input)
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
