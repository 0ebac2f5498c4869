//! A sweep's CSV file: one row per finished run, written (and flushed) as
//! each run ends, so an interrupted sweep loses at most the runs under way
//! and `--resume` continues it.

use super::rows::RunRow;
use super::sweep::RunSpec;
use anyhow::{Context as _, Result, bail, ensure};
use std::collections::BTreeSet;
use std::fs::{File, OpenOptions};
use std::path::{Path, PathBuf};

/// The open CSV of a sweep, appended to as runs finish.
pub struct SweepLog {
    path: PathBuf,
    writer: csv::Writer<File>,
}

impl SweepLog {
    /// Starts `path` for a new sweep. An existing file is not overwritten:
    /// it may hold hours of runs (`--resume` continues it).
    ///
    /// # Errors
    /// The file exists, or cannot be created.
    pub fn create(path: &Path) -> Result<Self> {
        let file = OpenOptions::new().write(true).create_new(true).open(path).with_context(|| {
            if path.exists() {
                format!("{} already exists: pass --resume to continue that sweep, or remove the file", path.display())
            } else {
                format!("cannot create {}", path.display())
            }
        })?;
        Ok(Self { path: path.to_owned(), writer: csv::Writer::from_writer(file) })
    }

    /// Opens `path` to continue the sweep `specs` of the bank `bank` with
    /// `arms` arms: returns the rows already there and appends after them.
    /// A last line cut off by an interruption is dropped (its run is run
    /// again); any other row that is not one of this sweep's runs is an error,
    /// as it means the file belongs to another sweep.
    ///
    /// # Errors
    /// The file cannot be read, or holds a row that is not one of `specs`.
    pub fn resume(path: &Path, specs: &[RunSpec], bank: &str, arms: usize) -> Result<(Self, Vec<RunRow>)> {
        let mut text = std::fs::read_to_string(path).with_context(|| format!("cannot read {} to resume it", path.display()))?;
        if !text.is_empty() && !text.ends_with('\n') {
            let keep = text.rfind('\n').map_or(0, |i| i + 1);
            say!("{}: its last line was cut off (an interrupted write); that run is run again", path.display());
            text.truncate(keep);
            std::fs::write(path, &text).with_context(|| format!("cannot rewrite {}", path.display()))?;
        }
        let rows = parse(path, &text, specs, bank, arms)?;
        let file = OpenOptions::new().append(true).open(path).with_context(|| format!("cannot append to {}", path.display()))?;
        let writer = csv::WriterBuilder::new().has_headers(text.is_empty()).from_writer(file);
        Ok((Self { path: path.to_owned(), writer }, rows))
    }

    /// Appends one finished run and flushes it to the file.
    ///
    /// # Errors
    /// The file cannot be written.
    pub fn append(&mut self, row: &RunRow) -> Result<()> {
        self.writer.serialize(row).with_context(|| format!("cannot write to {}", self.path.display()))?;
        self.writer.flush().with_context(|| format!("cannot write to {}", self.path.display()))?;
        Ok(())
    }
}

/// Every row of the sweep CSV `path` with its line number, as written
/// (a part's file for `--merge`).
///
/// # Errors
/// The file cannot be read, or a line is not a row of `bench plan --csv`.
pub fn read(path: &Path) -> Result<Vec<(usize, RunRow)>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    rows_of(path, &text)
}

fn rows_of(path: &Path, text: &str) -> Result<Vec<(usize, RunRow)>> {
    csv::Reader::from_reader(text.as_bytes())
        .deserialize::<RunRow>()
        .enumerate()
        .map(|(n, row)| {
            let line = n + 2;
            Ok((line, row.with_context(|| format!("{} line {line}: not a row of `bench plan --csv`", path.display()))?))
        })
        .collect()
}

/// The rows of `text` (the file `path`), each checked to be one of `specs`.
fn parse(path: &Path, text: &str, specs: &[RunSpec], bank: &str, arms: usize) -> Result<Vec<RunRow>> {
    let mut rows: Vec<RunRow> = Vec::new();
    let mut seen = BTreeSet::new();
    for (line, row) in rows_of(path, text)? {
        let Some(spec) = specs.get(row.index) else {
            bail!(
                "{} line {line}: run {} is past this sweep's {} runs: the file is another sweep's",
                path.display(),
                row.index,
                specs.len()
            );
        };
        ensure!(
            row.policy == spec.policy && row.seed == spec.seed && row.bank == bank && row.arms == arms,
            "{} line {line}: run {} is {} seed {} on {} ({} arms), where this sweep's is {} seed {} on {bank} ({arms} arms): \
             the file is another sweep's",
            path.display(),
            row.index,
            row.policy,
            row.seed,
            row.bank,
            row.arms,
            spec.policy,
            spec.seed
        );
        ensure!(seen.insert(row.index), "{} line {line}: run {} is there twice", path.display(), row.index);
        rows.push(row);
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::super::sweep::runs;
    use super::*;

    /// Writes `text` as the whole file `path` (a cut-off or foreign file).
    fn write_raw(path: &Path, text: &str) {
        std::fs::write(path, text).unwrap();
    }

    fn row(spec: &RunSpec) -> RunRow {
        RunRow::example(spec.index, "b", 3, &spec.policy, spec.seed)
    }

    #[test]
    fn a_resumed_sweep_reads_back_what_was_written_and_appends_after_it() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sweep.csv");
        let specs = runs(&["greedy".into(), "lookahead".into()], 100, 2);
        let mut log = SweepLog::create(&path).unwrap();
        log.append(&row(&specs[2])).unwrap();
        log.append(&row(&specs[0])).unwrap();
        drop(log);
        let (mut log, rows) = SweepLog::resume(&path, &specs, "b", 3).unwrap();
        assert_eq!(rows, [row(&specs[2]), row(&specs[0])]);
        log.append(&row(&specs[1])).unwrap();
        drop(log);
        let (_, rows) = SweepLog::resume(&path, &specs, "b", 3).unwrap();
        assert_eq!(rows.iter().map(|r| r.index).collect::<Vec<_>>(), [2, 0, 1], "one header, rows appended");
    }

    #[test]
    fn an_existing_file_is_not_overwritten_by_a_new_sweep() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sweep.csv");
        write_raw(&path, "hours of runs\n");
        let err = SweepLog::create(&path).err().unwrap().to_string();
        assert!(err.contains("--resume"), "{err}");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "hours of runs\n");
    }

    #[test]
    fn a_cut_off_last_line_is_run_again_and_other_sweeps_rows_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sweep.csv");
        let specs = runs(&["greedy".into()], 100, 3);
        let mut log = SweepLog::create(&path).unwrap();
        log.append(&row(&specs[0])).unwrap();
        log.append(&row(&specs[1])).unwrap();
        drop(log);
        let full = std::fs::read_to_string(&path).unwrap();
        write_raw(&path, &full[..full.len() - 7]);
        let (_, rows) = SweepLog::resume(&path, &specs, "b", 3).unwrap();
        assert_eq!(rows, [row(&specs[0])], "the cut-off run is not taken as done");

        let other = runs(&["greedy".into()], 200, 3);
        let err = SweepLog::resume(&path, &other, "b", 3).err().unwrap().to_string();
        assert!(err.contains("line 2") && err.contains("another sweep"), "{err}");
        let err = SweepLog::resume(&path, &specs, "b", 4).err().unwrap().to_string();
        assert!(err.contains("another sweep"), "{err}");
    }
}
