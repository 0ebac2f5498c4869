//! `bench plan --merge FILES`: a sweep's rows joined from the CSVs of its
//! parts (`--shard I/N` on several machines), checked to be one sweep's,
//! each run once.

use super::grid::Cell;
use super::rows::RunRow;
use super::sweep_log;
use anyhow::{Result, bail, ensure};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// A sweep joined from its parts' files.
#[derive(Debug)]
pub struct Merged {
    /// Every row, in the order of the runs' indices.
    pub rows: Vec<RunRow>,
    /// Whether the rows are the grid's (each bank a cell of it).
    pub grid: bool,
    /// Indices below the largest one that no file holds (a part not
    /// merged, or one that did not finish).
    pub missing: Vec<usize>,
}

/// Joins the rows of `files`.
///
/// # Errors
/// A file cannot be read or holds something that is not a sweep row; a run
/// is in two files (the parts overlap); the rows are of several sweeps (the
/// grid's mixed with another's, or several banks outside the grid); there
/// are no rows at all.
pub fn merge(files: &[PathBuf]) -> Result<Merged> {
    let mut by_index: BTreeMap<usize, (RunRow, &Path, usize)> = BTreeMap::new();
    for file in files {
        for (line, row) in sweep_log::read(file)? {
            if let Some((_, other, other_line)) = by_index.get(&row.index) {
                bail!(
                    "run {} is in {} line {other_line} and in {} line {line}: the parts overlap (or one file was given twice)",
                    row.index,
                    other.display(),
                    file.display()
                );
            }
            by_index.insert(row.index, (row, file, line));
        }
    }
    ensure!(!by_index.is_empty(), "no rows in {}", files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>().join(", "));
    let rows: Vec<RunRow> = by_index.into_values().map(|(row, _, _)| row).collect();
    let grid_rows = rows.iter().filter(|r| Cell::from_name(&r.bank).is_some()).count();
    let banks: BTreeSet<(&str, usize)> = rows.iter().map(|r| (r.bank.as_str(), r.arms)).collect();
    let grid = grid_rows == rows.len();
    if !grid {
        ensure!(
            grid_rows == 0 && banks.len() == 1,
            "the rows are of several sweeps: banks (arms) {}",
            banks.iter().map(|(b, a)| format!("{b} ({a})")).collect::<Vec<_>>().join(", ")
        );
    }
    let present: BTreeSet<usize> = rows.iter().map(|r| r.index).collect();
    let last = rows.last().map_or(0, |r| r.index);
    let missing = (0..last).filter(|i| !present.contains(i)).collect();
    Ok(Merged { rows, grid, missing })
}

#[cfg(test)]
mod tests {
    use super::super::rows::RunRow;
    use super::*;

    /// Writes `rows` as the sweep CSV `name` in `dir`.
    fn write_csv(dir: &tempfile::TempDir, name: &str, rows: &[RunRow]) -> PathBuf {
        let path = dir.path().join(name);
        let mut w = csv::Writer::from_path(&path).unwrap();
        for r in rows {
            w.serialize(r).unwrap();
        }
        w.flush().unwrap();
        path
    }

    fn row(index: usize, bank: &str) -> RunRow {
        RunRow::example(index, bank, 4, "greedy", 100 + index as u64)
    }

    #[test]
    fn the_parts_of_a_sweep_join_in_index_order_and_a_missing_part_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let a = write_csv(&dir, "a.csv", &[row(0, "b4"), row(2, "b4"), row(4, "b4")]);
        let b = write_csv(&dir, "b.csv", &[row(3, "b4"), row(1, "b4")]);
        let m = merge(&[b.clone(), a.clone()]).unwrap();
        assert_eq!(m.rows.iter().map(|r| r.index).collect::<Vec<_>>(), [0, 1, 2, 3, 4]);
        assert!(!m.grid && m.missing.is_empty());
        let m = merge(&[a]).unwrap();
        assert_eq!(m.missing, [1, 3], "the other part's runs");
    }

    #[test]
    fn overlapping_parts_and_rows_of_several_sweeps_are_refused_with_where() {
        let dir = tempfile::tempdir().unwrap();
        let a = write_csv(&dir, "a.csv", &[row(0, "b4"), row(1, "b4")]);
        let again = write_csv(&dir, "again.csv", &[row(1, "b4")]);
        let err = merge(&[a.clone(), again]).unwrap_err().to_string();
        assert!(err.contains("run 1") && err.contains("a.csv line 3") && err.contains("again.csv line 2"), "{err}");
        let other = write_csv(&dir, "other.csv", &[row(2, "bank-8")]);
        let err = merge(&[a.clone(), other]).unwrap_err().to_string();
        assert!(err.contains("several sweeps") && err.contains("bank-8"), "{err}");
        let cell = write_csv(&dir, "cell.csv", &[row(2, "grid-4-24-continuous")]);
        let err = merge(&[a, cell.clone()]).unwrap_err().to_string();
        assert!(err.contains("several sweeps"), "{err}");
        let m = merge(&[cell, write_csv(&dir, "cell2.csv", &[row(3, "grid-8-48-stop-and-go")])]).unwrap();
        assert!(m.grid, "rows of two cells are one grid's");
        let empty = write_csv(&dir, "empty.csv", &[]);
        assert!(merge(&[empty]).unwrap_err().to_string().contains("no rows"));
    }
}
