//! Fuzzing vinebank's decoders: the wire codec, the two JSON forms, the
//! topic keys and the config parser.
//!
//! Each [`Target`] is a property over arbitrary bytes that panics when the
//! decoder breaks it (a panic inside the decoder breaks it too). The same
//! targets run under libFuzzer (`crates/vinebank-fuzz-libfuzzer`, driven by
//! `cargo fuzz`) for long coverage-guided campaigns, and in this crate's
//! tests, so that CI exercises them too. The tests replay three sets of
//! inputs ([`corpus`] says where each lives) and run a bounded, seeded
//! mutation round over all of them:
//!
//! - the seeds, made in code ([`seeds`]): valid inputs of each decoder;
//! - the regressions, kept in git (`corpus/regressions/<target>/`):
//!   minimised inputs that once broke a property, named after what they
//!   broke;
//! - the coverage corpus, when this machine has one: a cache outside git
//!   (`$VINEBANK_FUZZ_CORPUS/<target>/`, else `corpus/coverage/<target>/`,
//!   `.gitignore`d) that `crates/vinebank-fuzz-libfuzzer/campaign.sh`
//!   rebuilds. Without it the seeds and regressions are the floor.

pub mod corpus;
pub mod mutate;
pub mod properties;
pub mod seeds;

pub use mutate::{Mutator, fnv64};

/// One decoder under test, with the property it must keep.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Target {
    /// `vinebank_msg::decode`: postcard messages behind a wire version.
    Wire,
    /// `vinebank_msg::decode_json_detections`: a vision tool's JSON.
    JsonDetections,
    /// The coordinator's status report as JSON (`.../coordinator/status`).
    CoordinatorStatus,
    /// An arm's status report as JSON (`.../arm/<id>/status`).
    ArmStatus,
    /// `Topic::from_key_expr`: which topic a Zenoh key names.
    TopicKey,
    /// `BankConfig::from_toml_str`: a bank file.
    BankConfig,
    /// `ArmConfig::from_toml_str`: an arm file.
    ArmConfig,
}

impl Target {
    /// Every target.
    pub const ALL: [Self; 7] =
        [Self::Wire, Self::JsonDetections, Self::CoordinatorStatus, Self::ArmStatus, Self::TopicKey, Self::BankConfig, Self::ArmConfig];

    /// The target's name: its corpus folders and its libFuzzer binary.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Wire => "wire",
            Self::JsonDetections => "json_detections",
            Self::CoordinatorStatus => "coordinator_status",
            Self::ArmStatus => "arm_status",
            Self::TopicKey => "topic_key",
            Self::BankConfig => "bank_config",
            Self::ArmConfig => "arm_config",
        }
    }

    /// The target called `name` (its [`Target::name`]), if there is one.
    #[must_use]
    pub fn by_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|t| t.name() == name)
    }

    /// Runs the decoder on `data` and checks its property.
    ///
    /// # Panics
    /// When the decoder panics or breaks the property: that is a finding.
    pub fn check(self, data: &[u8]) {
        match self {
            Self::Wire => properties::wire(data),
            Self::JsonDetections => properties::json_detections(data),
            Self::CoordinatorStatus => properties::status_json::<vinebank_msg::CoordinatorStatusReport>(data),
            Self::ArmStatus => properties::status_json::<vinebank_msg::ArmStatusReport>(data),
            Self::TopicKey => properties::topic_key(data),
            Self::BankConfig => properties::bank_config(data),
            Self::ArmConfig => properties::arm_config(data),
        }
    }

    /// The built-in seeds: valid inputs of this decoder, made by the code
    /// that makes them in a running bank.
    #[must_use]
    pub fn seeds(self) -> Vec<Vec<u8>> {
        seeds::seeds(self)
    }
}

impl std::fmt::Display for Target {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Runs `iterations` mutants of `corpus` through `target`, seeded by
/// `seed`, and returns the first input that broke the property with the
/// panic's message, if any. Deterministic for one corpus and seed.
#[must_use]
pub fn mutation_round(target: Target, corpus: &[Vec<u8>], iterations: u64, seed: u64) -> Option<(Vec<u8>, String)> {
    mutation_round_with(&|data: &[u8]| target.check(data), corpus, iterations, seed)
}

/// [`mutation_round`] over any property `check`.
#[must_use]
pub fn mutation_round_with(
    check: &(dyn Fn(&[u8]) + std::panic::RefUnwindSafe),
    corpus: &[Vec<u8>],
    iterations: u64,
    seed: u64,
) -> Option<(Vec<u8>, String)> {
    let mut m = Mutator::new(seed);
    let empty = Vec::new();
    for _ in 0..iterations {
        let base = if corpus.is_empty() { &empty } else { &corpus[m.below(corpus.len())] };
        let other = if corpus.is_empty() { &empty } else { &corpus[m.below(corpus.len())] };
        let input = m.mutate(base, other);
        if let Err(why) = std::panic::catch_unwind(|| check(&input)) {
            return Some((input, panic_message(&*why)));
        }
    }
    None
}

/// The message a caught panic carried (`"a panic"` when it was no string).
pub(crate) fn panic_message(why: &(dyn std::any::Any + Send)) -> String {
    why.downcast_ref::<String>()
        .cloned()
        .or_else(|| why.downcast_ref::<&str>().map(|s| (*s).to_owned()))
        .unwrap_or_else(|| "a panic".to_owned())
}

#[cfg(test)]
mod replay;
