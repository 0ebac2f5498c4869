//! The time series buffer: samples per entity path, a run of equal values
//! kept as its ends, a gap broken by a NaN, sent to Rerun as columns.

use crate::clock::ViewClock;
use crate::error::{ViewError, log_err};
use crate::paths;
use crate::tuning::GAP_FRAMES;
use rerun::{RecordingStream, TimeColumn};
use std::collections::BTreeMap;

/// One series waiting to be sent: samples, and a held repeat of the last value.
#[derive(Debug, Default)]
struct Pending {
    times: Vec<f64>,
    values: Vec<f64>,
    last_value: Option<f64>,
    held: Option<(f64, f64)>,
    /// When the last sample came (held or stored).
    last_t: Option<f64>,
}

/// Time series waiting to be sent as columns, by path. A run of equal
/// values is stored as its first and last sample (the plot is the same
/// line); a line with no sample for more than [`GAP_FRAMES`](crate::tuning::GAP_FRAMES) display frames
/// is broken by a NaN, which the viewer draws as a gap.
#[derive(Debug)]
pub(crate) struct SeriesBuffer {
    series: BTreeMap<String, Pending>,
    /// Longest stretch a line is drawn across, s.
    pub(crate) gap_s: f64,
}

impl Default for SeriesBuffer {
    fn default() -> Self {
        Self { series: BTreeMap::new(), gap_s: GAP_FRAMES / 30.0 }
    }
}

impl SeriesBuffer {
    /// The pending series at `path` for a finite sample (None for a non-finite one).
    fn pending(&mut self, path: &str, t: f64, v: f64) -> Option<&mut Pending> {
        if !(t.is_finite() && v.is_finite()) {
            return None;
        }
        if !self.series.contains_key(path) {
            self.series.insert(path.to_owned(), Pending::default());
        }
        self.series.get_mut(path)
    }

    /// Adds a sample of a line series (held values folded into a run).
    /// The value is kept at f32 precision, 7 significant digits: finer than
    /// any plot shows, and a value so rounded has half its bytes zero, which
    /// the recording's compression takes (a measured series never repeats a
    /// value, the tracker's noise sees to that).
    pub(crate) fn push(&mut self, path: &str, t: f64, v: f64) {
        let v = f64::from(v as f32);
        let gap_s = self.gap_s;
        let Some(p) = self.pending(path, t, v) else { return };
        if let Some(last_t) = p.last_t
            && t - last_t > gap_s
        {
            // Nothing was sampled in between: a gap, not a line across it.
            Self::append(p, 0.5 * (last_t + t), f64::NAN);
            p.last_value = None;
        }
        p.last_t = Some(t);
        if p.last_value == Some(v) {
            p.held = Some((t, v));
            return;
        }
        Self::append(p, t, v);
    }

    /// A sample that is an event of its own (a scatter point): never merged into a run.
    pub(crate) fn push_event(&mut self, path: &str, t: f64, v: f64) {
        let Some(p) = self.pending(path, t, v) else { return };
        Self::append(p, t, v);
        p.last_value = None;
    }

    fn append(p: &mut Pending, t: f64, v: f64) {
        if let Some((ht, hv)) = p.held.take() {
            p.times.push(ht);
            p.values.push(hv);
        }
        p.times.push(t);
        p.values.push(v);
        p.last_value = Some(v);
    }

    pub(crate) fn send(&mut self, rec: &RecordingStream, clock: ViewClock) -> Result<(), ViewError> {
        for (path, p) in &mut self.series {
            // The plot reaches to now: a held value goes out with the batch.
            if let Some((ht, hv)) = p.held.take() {
                p.times.push(ht);
                p.values.push(hv);
            }
            if p.times.is_empty() {
                continue;
            }
            let index = match clock {
                ViewClock::Sim => TimeColumn::new_duration_secs(paths::SIM_TIME, p.times.drain(..)),
                ViewClock::Wall => TimeColumn::new_timestamp_secs_since_epoch(paths::WALL_TIME, p.times.drain(..)),
            };
            let columns = rerun::Scalars::new(p.values.drain(..)).columns_of_unit_batches().map_err(log_err)?;
            rec.send_columns(path.as_str(), [index], columns).map_err(log_err)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_of_equal_values_is_stored_as_its_ends() {
        // One sample per display frame.
        let mut b = SeriesBuffer { gap_s: 3.0, ..SeriesBuffer::default() };
        for (t, v) in [(0.0, 1.0), (1.0, 1.0), (2.0, 1.0), (3.0, 2.0), (4.0, 2.0)] {
            b.push("x", t, v);
        }
        b.push("x", 5.0, f64::NAN);
        let p = &b.series["x"];
        assert_eq!(p.times, [0.0, 2.0, 3.0], "the first and last of the run of ones, then the two");
        assert_eq!(p.values, [1.0, 1.0, 2.0]);
        assert_eq!(p.held, Some((4.0, 2.0)), "the last sample waits for the next change or the send");
    }

    #[test]
    fn a_line_with_no_sample_for_more_than_three_frames_is_broken() {
        let mut b = SeriesBuffer::default();
        let frame = 1.0 / 30.0;
        b.push("x", 0.0, 1.0);
        b.push("x", frame, 2.0);
        b.push("x", 2.0 * frame, 2.0);
        b.push("x", 10.0 * frame, 3.0);
        let p = &b.series["x"];
        assert_eq!(p.times.len(), 5, "{:?} {:?}", p.times, p.values);
        assert_eq!(p.values[..3], [1.0, 2.0, 2.0], "the held 2 goes out before the break");
        assert!(p.values[3].is_nan() && p.times[3] > 2.0 * frame && p.times[3] < 10.0 * frame, "a NaN inside the gap");
        assert_eq!(p.values[4], 3.0);
        // Points are events: never broken.
        b.push_event("e", 0.0, 1.0);
        b.push_event("e", 10.0, 2.0);
        assert_eq!(b.series["e"].values, [1.0, 2.0]);
    }
}
