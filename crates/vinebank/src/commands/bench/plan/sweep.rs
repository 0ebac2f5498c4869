//! A sweep's runs and their execution on several threads.
//!
//! A run is named by its index in the whole sweep, and its seed is a
//! function of that index alone, so the rows do not depend on how many
//! threads ran them, in which order they finished, or how the sweep was
//! split and resumed. Each run is one single-threaded simulation (the
//! simulation's determinism rule); the parallelism is across runs.

use anyhow::Result;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;

/// One run of a sweep.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunSpec {
    /// Its position in the whole sweep.
    pub index: usize,
    /// The planning policy, as asked for.
    pub policy: String,
    /// The scene and noise seed.
    pub seed: u64,
    /// Its scene's position among the sweep's scenes (the same for every policy).
    pub scene: usize,
}

/// Every run of `policies` on `scenes` consecutive seeds from `first_seed`:
/// policy-major, so every policy meets the same scenes (paired comparison).
#[must_use]
pub fn runs(policies: &[String], first_seed: u64, scenes: usize) -> Vec<RunSpec> {
    policies
        .iter()
        .flat_map(|p| (0..scenes).map(move |s| (p, s)))
        .enumerate()
        .map(|(index, (p, scene))| RunSpec { index, policy: p.clone(), seed: first_seed + scene as u64, scene })
        .collect()
}

/// The threads a sweep uses when not told: the machine's cores.
#[must_use]
pub fn default_jobs() -> usize {
    std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
}

/// Runs `run` on each of `specs` with `jobs` threads and hands every result
/// to `done` on the calling thread as it arrives (in the order runs finish).
/// The first error, from a run or from `done`, stops the threads taking new
/// runs and is returned once the runs under way have finished.
///
/// # Errors
/// The first error of `run` or `done`.
pub fn run_parallel<T: Send>(
    specs: &[&RunSpec],
    jobs: usize,
    run: impl Fn(&RunSpec) -> Result<T> + Sync,
    mut done: impl FnMut(T) -> Result<()>,
) -> Result<()> {
    let next = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    let mut first_error = None;
    std::thread::scope(|scope| {
        let (tx, rx) = mpsc::channel::<Result<T>>();
        for _ in 0..jobs.clamp(1, specs.len().max(1)) {
            let tx = tx.clone();
            let (next, stop, run) = (&next, &stop, &run);
            scope.spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    let Some(spec) = specs.get(next.fetch_add(1, Ordering::Relaxed)) else { break };
                    if tx.send(run(spec)).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        for result in rx {
            if let Err(e) = result.and_then(&mut done) {
                stop.store(true, Ordering::Relaxed);
                first_error.get_or_insert(e);
            }
        }
    });
    first_error.map_or(Ok(()), Err)
}

#[cfg(test)]
mod tests {
    use super::*;
    use anyhow::bail;

    #[test]
    fn every_policy_meets_the_same_scenes_and_indices_are_dense() {
        let specs = runs(&["a".into(), "b".into()], 100, 3);
        assert_eq!(specs.len(), 6);
        assert!(specs.iter().enumerate().all(|(i, s)| s.index == i));
        let seeds = |p: &str| specs.iter().filter(|s| s.policy == p).map(|s| s.seed).collect::<Vec<_>>();
        assert_eq!(seeds("a"), [100, 101, 102]);
        assert_eq!(seeds("a"), seeds("b"));
        assert_eq!(specs[4].scene, 1);
    }

    #[test]
    fn every_run_is_done_once_whatever_the_threads() {
        let specs = runs(&["a".into()], 0, 37);
        let refs: Vec<&RunSpec> = specs.iter().collect();
        for jobs in [1, 2, 5, 100] {
            let mut seen = Vec::new();
            run_parallel(
                &refs,
                jobs,
                |s| Ok(s.index),
                |i| {
                    seen.push(i);
                    Ok(())
                },
            )
            .unwrap();
            seen.sort_unstable();
            assert_eq!(seen, (0..37).collect::<Vec<_>>(), "jobs {jobs}");
        }
    }

    #[test]
    fn a_failing_run_stops_the_sweep_and_says_which() {
        let specs = runs(&["a".into()], 0, 200);
        let refs: Vec<&RunSpec> = specs.iter().collect();
        let mut done = 0;
        let err = run_parallel(
            &refs,
            2,
            |s| if s.index == 3 { bail!("run 3 broke") } else { Ok(()) },
            |()| {
                done += 1;
                Ok(())
            },
        )
        .unwrap_err();
        assert_eq!(err.to_string(), "run 3 broke");
        assert!(done <= 199, "the failed run is not counted done ({done})");
    }

    #[test]
    fn no_runs_is_no_work() {
        let mut called = false;
        run_parallel(
            &[],
            4,
            |_| Ok(()),
            |()| {
                called = true;
                Ok(())
            },
        )
        .unwrap();
        assert!(!called);
    }
}
