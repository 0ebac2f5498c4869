//! Several runs in one recording (`vinebank bench plan --rrd`): each run
//! under `runs/<policy>-<seed>/`, on the same time line from 0, with a
//! blueprint that puts them side by side.

use crate::blueprint::{self, RunTab};
use crate::recorder::{BankView, ViewClock, ViewError};
use rerun::{RecordingStream, RecordingStreamBuilder};
use std::path::Path;
use vinebank_config::BankConfig;

/// One `.rrd` file holding several runs of one bank.
pub struct RunsRecording {
    rec: RecordingStream,
    bank: BankConfig,
}

impl RunsRecording {
    /// Creates `path` for `runs` of `bank` and sends their blueprint.
    pub fn create(path: &Path, bank: &BankConfig, runs: &[RunTab]) -> Result<Self, ViewError> {
        let rec = RecordingStreamBuilder::new("vinebank-runs")
            .batcher_config(crate::recorder::file_batching())
            .save(path)
            .map_err(|e| ViewError::Open { sink: path.display().to_string(), reason: e.to_string() })?;
        blueprint::send_runs(&rec, bank, runs)?;
        Ok(Self { rec, bank: bank.clone() })
    }

    /// A view drawing one run under `root` (`runs/<policy>-<seed>`).
    pub fn view(&self, root: &str) -> Result<BankView, ViewError> {
        BankView::run_among_others(self.rec.clone(), &self.bank, ViewClock::Sim, root)
    }

    /// Waits until the file holds everything logged.
    pub fn finish(self) -> Result<(), ViewError> {
        self.rec.flush_blocking().map_err(|e| ViewError::Log(e.to_string()))
    }
}
