//! `--harvest-log FILE`: the grower's record of a harvest as CSV, one row
//! per detected apple in FILE and one per tree beside it (`<stem>-trees.csv`).

use anyhow::{Context, Result};
use std::path::{Path, PathBuf};
use vinebank_config::BankConfig;
use vinebank_coordinator::Coordinator;
use vinebank_coordinator::harvest_log::{HarvestRow, harvest_rows, tree_summaries};

/// Where the per-tree summary of `apples_csv` goes: `<stem>-trees.<ext>` beside it.
#[must_use]
pub fn trees_path(apples_csv: &Path) -> PathBuf {
    let stem = apples_csv.file_stem().map_or_else(|| "harvest".into(), |s| s.to_string_lossy().into_owned());
    let ext = apples_csv.extension().map_or_else(|| "csv".into(), |s| s.to_string_lossy().into_owned());
    apples_csv.with_file_name(format!("{stem}-trees.{ext}"))
}

/// The rows of `coordinator`'s book for `bank`'s row.
#[must_use]
pub fn rows_of(coordinator: &Coordinator, bank: &BankConfig) -> Vec<HarvestRow> {
    harvest_rows(coordinator, &bank.orchard.trunks_x_m(), bank.orchard.tree_spacing_m)
}

/// Writes `rows` to `path` and their per-tree summary beside it; returns the summary's path.
pub fn write(path: &Path, rows: &[HarvestRow], bank: &BankConfig) -> Result<PathBuf> {
    let mut w = csv::Writer::from_path(path).with_context(|| format!("cannot write the harvest log {}", path.display()))?;
    for r in rows {
        w.serialize(r).with_context(|| format!("writing {}", path.display()))?;
    }
    w.flush().with_context(|| format!("writing {}", path.display()))?;
    let trees = trees_path(path);
    let mut w = csv::Writer::from_path(&trees).with_context(|| format!("cannot write the per-tree summary {}", trees.display()))?;
    for t in tree_summaries(rows, &bank.orchard.trunks_x_m()) {
        w.serialize(t).with_context(|| format!("writing {}", trees.display()))?;
    }
    w.flush().with_context(|| format!("writing {}", trees.display()))?;
    Ok(trees)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tree_summary_sits_beside_the_apples() {
        assert_eq!(trees_path(Path::new("/tmp/h.csv")), Path::new("/tmp/h-trees.csv"));
        assert_eq!(trees_path(Path::new("log")), Path::new("log-trees.csv"));
    }
}
