//! `--shard I/N`: one part of a sweep split over several machines (or
//! processes), so that N of them together run every run once.
//!
//! Runs are dealt round-robin by their index in the whole sweep (run `i`
//! goes to part `i mod N + 1`), so every part gets a share of every policy,
//! and of every cell of the grid, and the parts take about as long as each
//! other. A run's seed depends on its index alone, so a run gives the same
//! row in whatever part it runs.

use anyhow::{Result, bail};
use std::str::FromStr;

/// One part of a sweep: part `part` (from 1) of `parts`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// Which part, 1 to `parts`.
    pub part: usize,
    /// How many parts the sweep is split into.
    pub parts: usize,
}

impl Shard {
    /// The whole sweep: one part of one.
    pub const WHOLE: Self = Self { part: 1, parts: 1 };

    /// Whether the run at `index` of the whole sweep is this part's.
    #[must_use]
    pub fn holds(self, index: usize) -> bool {
        index % self.parts == self.part - 1
    }
}

impl FromStr for Shard {
    type Err = anyhow::Error;

    /// `I/N`, with 1 <= I <= N.
    fn from_str(s: &str) -> Result<Self> {
        let Some((i, n)) = s.split_once('/') else { bail!("`{s}` is not I/N (part I of N, as in 2/4)") };
        let (Ok(part), Ok(parts)) = (i.trim().parse::<usize>(), n.trim().parse::<usize>()) else {
            bail!("`{s}` is not I/N with whole numbers I and N (as in 2/4)")
        };
        if parts == 0 || part == 0 || part > parts {
            bail!("`{s}`: the part I must be between 1 and the number of parts N");
        }
        Ok(Self { part, parts })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.part, self.parts)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_parts_of_a_sweep_hold_every_run_exactly_once() {
        for parts in 1..=7 {
            for index in 0..100 {
                let holders = (1..=parts).filter(|&part| Shard { part, parts }.holds(index)).count();
                assert_eq!(holders, 1, "run {index} of a sweep in {parts} parts");
            }
        }
        assert!((0..10).all(|i| Shard::WHOLE.holds(i)));
    }

    #[test]
    fn a_shard_reads_as_i_of_n_and_anything_else_is_refused_with_why() {
        assert_eq!("2/4".parse::<Shard>().unwrap(), Shard { part: 2, parts: 4 });
        assert_eq!(Shard { part: 3, parts: 5 }.to_string(), "3/5");
        for bad in ["0/4", "5/4", "1/0", "2", "a/b", "-1/3"] {
            let err = bad.parse::<Shard>().unwrap_err().to_string();
            assert!(err.contains(bad), "{bad}: {err}");
        }
    }
}
