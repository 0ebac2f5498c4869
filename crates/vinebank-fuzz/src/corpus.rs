//! Where each target's inputs live, besides the seeds made in code
//! ([`crate::seeds`]):
//!
//! - the regressions, `corpus/regressions/<target>/` in this crate, kept in
//!   git: minimised inputs that once broke a property, each file named
//!   after what it broke and holding the exact bytes. The tests replay
//!   every one.
//! - the coverage corpus, a cache kept out of git: `$VINEBANK_FUZZ_CORPUS/<target>/`
//!   (a relative path is taken from the workspace root), else
//!   `corpus/coverage/<target>/` in this crate (`.gitignore`d). libFuzzer's
//!   campaigns (`crates/vinebank-fuzz-libfuzzer/campaign.sh`) rebuild it; the
//!   tests replay and mutate it when it is there, and do without it when it
//!   is not.

use crate::{Target, fnv64};
use std::ffi::OsString;
use std::io;
use std::path::{Path, PathBuf};

/// The environment variable that names the coverage corpus's folder (one
/// sub-folder per target); a relative path is taken from the workspace root.
pub const CORPUS_ENV: &str = "VINEBANK_FUZZ_CORPUS";

/// This crate's folder, as it was built.
fn crate_dir() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The workspace root: two folders above this crate (`crates/vinebank-fuzz`).
#[must_use]
pub fn workspace_root() -> PathBuf {
    crate_dir().ancestors().nth(2).unwrap_or_else(crate_dir).to_path_buf()
}

/// `corpus/regressions/` in this crate: one folder per target, kept in git.
#[must_use]
pub fn regressions_root() -> PathBuf {
    crate_dir().join("corpus").join("regressions")
}

/// A target's kept regressions: `corpus/regressions/<target>/`.
#[must_use]
pub fn regressions_dir(target: Target) -> PathBuf {
    regressions_root().join(target.name())
}

/// The coverage corpus's folder: `$VINEBANK_FUZZ_CORPUS`, else
/// `corpus/coverage/` in this crate.
#[must_use]
pub fn coverage_root() -> PathBuf {
    coverage_root_from(std::env::var_os(CORPUS_ENV))
}

/// [`coverage_root`] for a value of [`CORPUS_ENV`]: unset or empty gives
/// `corpus/coverage/` in this crate; a relative path is taken from the
/// workspace root, an absolute one as it is.
#[must_use]
pub fn coverage_root_from(var: Option<OsString>) -> PathBuf {
    match var.filter(|v| !v.is_empty()) {
        // `join` keeps an absolute path as it is.
        Some(dir) => workspace_root().join(dir),
        None => crate_dir().join("corpus").join("coverage"),
    }
}

/// A target's folder in the coverage corpus: `<coverage root>/<target>/`.
#[must_use]
pub fn coverage_dir(target: Target) -> PathBuf {
    coverage_root().join(target.name())
}

/// The files of `dir` with their bytes, sorted by path; none when `dir`
/// does not exist. Sub-folders and dot-files (an editor's, a merge's
/// leftovers) are skipped.
///
/// # Errors
/// When `dir` exists but cannot be listed, or one of its files cannot be
/// read (the error names the path).
pub fn read_inputs(dir: &Path) -> io::Result<Vec<(PathBuf, Vec<u8>)>> {
    let named = |path: &Path, e: io::Error| io::Error::new(e.kind(), format!("{}: {e}", path.display()));
    let entries = match std::fs::read_dir(dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(named(dir, e)),
    };
    let mut files = Vec::new();
    for entry in entries {
        let path = entry.map_err(|e| named(dir, e))?.path();
        let hidden = path.file_name().is_some_and(|n| n.as_encoded_bytes().starts_with(b"."));
        if path.is_file() && !hidden {
            files.push(path);
        }
    }
    files.sort();
    files
        .into_iter()
        .map(|path| match std::fs::read(&path) {
            Ok(bytes) => Ok((path, bytes)),
            Err(e) => Err(named(&path, e)),
        })
        .collect()
}

/// The file name of a seed in a corpus folder: `seed-<FNV-1a of its bytes>`.
#[must_use]
pub fn seed_file_name(seed: &[u8]) -> String {
    format!("seed-{:016x}", fnv64(seed))
}

/// Writes those of `target`'s seeds into `dir` (made if missing) that are
/// not there yet, so that a campaign starts from them; returns how many it
/// wrote.
///
/// # Errors
/// When the folder cannot be made or a seed cannot be written.
pub fn write_seeds(target: Target, dir: &Path) -> io::Result<usize> {
    std::fs::create_dir_all(dir).map_err(|e| io::Error::new(e.kind(), format!("{}: {e}", dir.display())))?;
    let mut written = 0;
    for seed in target.seeds() {
        let file = dir.join(seed_file_name(&seed));
        if std::fs::read(&file).is_ok_and(|kept| kept == seed) {
            continue;
        }
        std::fs::write(&file, &seed).map_err(|e| io::Error::new(e.kind(), format!("{}: {e}", file.display())))?;
        written += 1;
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_coverage_corpus_is_in_this_crate_unless_the_variable_names_another() {
        let default = crate_dir().join("corpus").join("coverage");
        assert_eq!(coverage_root_from(None), default);
        assert_eq!(coverage_root_from(Some(OsString::new())), default);
        assert_eq!(coverage_root_from(Some("/var/cache/fuzz".into())), PathBuf::from("/var/cache/fuzz"));
        assert_eq!(coverage_root_from(Some("target/fuzz-corpus".into())), workspace_root().join("target/fuzz-corpus"));
        assert!(workspace_root().join("crates").join("vinebank-fuzz").join("Cargo.toml").is_file(), "{}", workspace_root().display());
    }

    #[test]
    fn seeds_are_written_once_and_read_back() {
        let dir = std::env::temp_dir().join(format!("vinebank-fuzz-seeds-{}", std::process::id()));
        let target = Target::TopicKey;
        let seeds = target.seeds();
        assert_eq!(write_seeds(target, &dir).expect("a temporary folder"), seeds.len());
        assert_eq!(write_seeds(target, &dir).expect("a temporary folder"), 0, "seeds already there are kept");
        let read = read_inputs(&dir).expect("the seeds just written");
        assert_eq!(read.len(), seeds.len());
        assert!(seeds.iter().all(|s| read.iter().any(|(path, bytes)| bytes == s && path.ends_with(seed_file_name(s)))));
        std::fs::remove_dir_all(&dir).expect("the temporary folder");
        assert!(read_inputs(&dir).expect("a missing folder is no error").is_empty());
    }
}
