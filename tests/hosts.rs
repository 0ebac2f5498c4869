//! The fault tests' side of [`vinebank_testbed`]: a missing prerequisite
//! skips on a developer's machine and fails under CI.

pub use vinebank_testbed::{Hosts, sh};

/// A missing prerequisite: a skip on a developer's machine, a failure under
/// CI (where `.ci/run` installs everything), so a green CI run never hides a
/// test that did not run.
///
/// # Panics
/// When `CI` is set.
pub fn skip_unless_ci(why: &str) {
    assert!(std::env::var_os("CI").is_none(), "prerequisite missing under CI: {why}");
    println!("skipped: {why}");
}

/// Whether network namespaces can be made here; says why not through
/// [`skip_unless_ci`] when they cannot.
#[must_use]
pub fn can_make_hosts() -> bool {
    match vinebank_testbed::hosts::missing_prerequisite() {
        Some(why) => {
            skip_unless_ci(why);
            false
        }
        None => true,
    }
}
