//! The bank drawn into a Rerun recording: the scenery once, then frames.

use crate::book::{EventLevel, PickTiming, StoryLine, ViewBook};
pub use crate::clock::ViewClock;
pub use crate::error::ViewError;
use crate::error::log_err;
use crate::geometry::{self, P3};
use crate::paths;
use crate::scenery;
use crate::series::SeriesBuffer;
pub use crate::style::arm_colour;
use crate::style::{apple_class_id, apple_rgba, rgba};
use crate::tuning::GAP_FRAMES;
use crate::tuning::{BODY_REDRAW_M, FILE_CHUNK_TICK, FILE_SERIES_BATCH_FRAMES, LIVE_SERIES_BATCH_FRAMES};
use rerun::{RecordingStream, RecordingStreamBuilder};
use std::collections::BTreeMap;
use std::path::PathBuf;
use vinebank_config::BankConfig;
use vinebank_coordinator::ArmReach;
use vinebank_msg::{AppleId, AppleStateKind, ArmId, ArmPhase, ArmStatus};

/// Where a recording goes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ViewSink {
    /// An `.rrd` file.
    File(PathBuf),
    /// A viewer started here (the `rerun` command must be on the PATH).
    Spawn,
    /// A running viewer's gRPC address (`rerun+http://127.0.0.1:9876/proxy`).
    Connect(String),
}

/// The rerun crate version this build logs with (the viewer must match it).
pub const RERUN_VERSION: &str = "0.36.3";

/// How long a flush to a live viewer may take.
pub const LIVE_FLUSH_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(10);

/// Counters of what was recorded.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ViewStats {
    /// Frames drawn.
    pub frames: u64,
    /// Arm bodies drawn.
    pub bodies: u64,
    /// Times the apples were redrawn.
    pub apple_updates: u64,
    /// Text events logged.
    pub events: u64,
}

/// One bank being drawn into one recording.
pub struct BankView {
    rec: RecordingStream,
    clock: ViewClock,
    reaches: Vec<ArmReach>,
    series: SeriesBuffer,
    platform_x_m: Option<f64>,
    last_drawn_s: BTreeMap<ArmId, f64>,
    phases: BTreeMap<ArmId, ArmPhase>,
    targeting: BTreeMap<ArmId, Option<[P3; 2]>>,
    tip_drawn: BTreeMap<ArmId, P3>,
    drawn_tip: BTreeMap<ArmId, ([f64; 3], Option<vinebank_msg::AppleId>)>,
    series_batch_frames: u64,
    live: Option<String>,
    wedged: bool,
    series_paths: BTreeMap<ArmId, Vec<String>>,
    count_paths: Vec<String>,
    /// Prepended to every entity path (`runs/<name>/` for a run among others).
    prefix: String,
    /// Each apple's entity as last drawn: state, owner, diameter.
    apples_drawn: BTreeMap<AppleId, (AppleStateKind, Option<ArmId>, u64)>,
    /// Each apple's story so far, as markdown lines.
    stories: BTreeMap<AppleId, String>,
    stats: ViewStats,
}

impl BankView {
    /// Opens a recording of `bank` (its blueprint sent with it) and draws the scenery.
    pub fn open(sink: &ViewSink, bank: &BankConfig, clock: ViewClock) -> Result<Self, ViewError> {
        let builder = RecordingStreamBuilder::new("vinebank");
        let opened = match sink {
            ViewSink::File(path) => builder.batcher_config(file_batching()).save(path),
            ViewSink::Spawn => builder.spawn(),
            ViewSink::Connect(url) => {
                check_viewer_listens(url)?;
                builder.connect_grpc_opts(url.clone())
            }
        };
        let rec = opened.map_err(|e| match sink {
            ViewSink::Spawn => ViewError::NoViewer { reason: e.to_string(), version: RERUN_VERSION },
            ViewSink::File(p) => ViewError::Open { sink: p.display().to_string(), reason: e.to_string() },
            ViewSink::Connect(u) => ViewError::Open { sink: u.clone(), reason: e.to_string() },
        })?;
        let mut v = Self::with_stream(rec, bank, clock)?;
        match sink {
            ViewSink::File(_) => v.series_batch_frames = FILE_SERIES_BATCH_FRAMES,
            ViewSink::Spawn => v.live = Some("the spawned viewer".to_owned()),
            ViewSink::Connect(url) => v.live = Some(format!("the viewer at {url}")),
        }
        Ok(v)
    }

    /// Draws into an existing stream (a memory sink in tests).
    pub fn with_stream(rec: RecordingStream, bank: &BankConfig, clock: ViewClock) -> Result<Self, ViewError> {
        crate::blueprint::send(&rec, bank)?;
        Self::under(rec, bank, clock, "")
    }

    /// Draws one run among several into `rec`, every entity under `prefix`
    /// (`runs/<name>`; the caller sends the blueprint), series sent in
    /// file-sized batches.
    pub fn run_among_others(rec: RecordingStream, bank: &BankConfig, clock: ViewClock, prefix: &str) -> Result<Self, ViewError> {
        let mut v = Self::under(rec, bank, clock, prefix)?;
        v.series_batch_frames = FILE_SERIES_BATCH_FRAMES;
        Ok(v)
    }

    /// Sets the display period the gap rule counts frames of (1/30 s by default).
    pub fn set_display_period_s(&mut self, period_s: f64) {
        if period_s.is_finite() && period_s > 0.0 {
            self.series.gap_s = GAP_FRAMES * period_s;
        }
    }

    /// `path` under this view's prefix.
    fn at(&self, path: &str) -> String {
        format!("{}{}", self.prefix, path.trim_start_matches('/'))
    }

    fn under(rec: RecordingStream, bank: &BankConfig, clock: ViewClock, prefix: &str) -> Result<Self, ViewError> {
        let prefix = match prefix.trim_matches('/') {
            "" => String::new(),
            p => format!("{p}/"),
        };
        let reaches = ArmReach::all_for_bank(bank);
        let v = Self {
            rec,
            clock,
            reaches,
            series: SeriesBuffer::default(),
            platform_x_m: None,
            last_drawn_s: BTreeMap::new(),
            phases: BTreeMap::new(),
            targeting: BTreeMap::new(),
            tip_drawn: BTreeMap::new(),
            drawn_tip: BTreeMap::new(),
            series_batch_frames: LIVE_SERIES_BATCH_FRAMES,
            live: None,
            wedged: false,
            series_paths: BTreeMap::new(),
            count_paths: AppleStateKind::ALL.iter().map(|l| format!("{prefix}{}", paths::apples_in_state(l.name()))).collect(),
            prefix,
            apples_drawn: BTreeMap::new(),
            stories: BTreeMap::new(),
            stats: ViewStats::default(),
        };
        scenery::draw(&v.rec, bank, &v.reaches, |p| v.at(p))?;
        Ok(v)
    }

    /// The stream (to flush or to hand to a viewer).
    #[must_use]
    pub fn stream(&self) -> &RecordingStream {
        &self.rec
    }

    /// What has been recorded so far.
    #[must_use]
    pub fn stats(&self) -> ViewStats {
        self.stats
    }

    /// A time stamp for people: simulated seconds, or UTC time of day.
    fn clock_text(&self, t: f64) -> String {
        match self.clock {
            ViewClock::Sim => format!("{t:.2} s"),
            ViewClock::Wall => {
                let day_s = t.rem_euclid(86_400.0);
                let (h, m) = ((day_s / 3600.0).floor(), ((day_s % 3600.0) / 60.0).floor());
                format!("{h:02}:{m:02}:{:06.3} UTC", day_s % 60.0)
            }
        }
    }

    /// Logs the apples' new story lines: each as a text log entry on its
    /// apple's entity, and the whole story so far as its text document.
    fn stories(&mut self, t: f64, lines: Vec<StoryLine>) -> Result<(), ViewError> {
        let when = self.clock_text(t);
        let mut touched = std::collections::BTreeSet::new();
        for line in lines {
            let path = self.at(&paths::apple(line.apple));
            self.rec.log(path, &rerun::TextLog::new(line.text.clone()).with_level(text_level(line.level))).map_err(log_err)?;
            let story = self.stories.entry(line.apple).or_insert_with(|| format!("# apple {}\n\n", line.apple.0));
            story.push_str(&format!("- **{when}** {}\n", line.text));
            touched.insert(line.apple);
        }
        for apple in touched {
            let doc = rerun::TextDocument::from_markdown(self.stories[&apple].clone());
            self.rec.log(self.at(&paths::apple(apple)), &doc).map_err(log_err)?;
        }
        Ok(())
    }

    /// Plots each reported pick's phases, cycle and bound on its arm: one
    /// row of [`paths::PICK_SERIES`] values per pick (an unknown bound is NaN).
    fn picks(&mut self, picks: Vec<PickTiming>) -> Result<(), ViewError> {
        for p in picks {
            let bound = if p.bound_s > 0.0 { p.bound_s } else { f64::NAN };
            let values: Vec<f64> = p.phases_s.into_iter().chain([p.cycle_s, bound]).collect();
            self.rec.log(self.at(&paths::arm_part(p.arm, paths::PICK_S)), &rerun::Scalars::new(values)).map_err(log_err)?;
        }
        Ok(())
    }

    fn set_time(&self, t: f64) {
        match self.clock {
            ViewClock::Sim => self.rec.set_duration_secs(paths::SIM_TIME, t),
            ViewClock::Wall => self.rec.set_timestamp_secs_since_epoch(paths::WALL_TIME, t),
        }
    }

    /// Draws the bank as the book has it at time `t` (simulated or Unix
    /// seconds, per the clock): moved platform, changed bodies, targets,
    /// phases, apples if any changed, series samples and pending events.
    pub fn frame(&mut self, t: f64, book: &mut ViewBook) -> Result<(), ViewError> {
        if !t.is_finite() {
            return Ok(());
        }
        self.set_time(t);
        let x = book.platform_x_m();
        if self.platform_x_m.is_none_or(|last| (last - x).abs() > 1e-6) {
            self.platform_x_m = Some(x);
            let tf = rerun::Transform3D::from_translation([x as f32, 0.0, 0.0]);
            self.rec.log(self.at(paths::PLATFORM), &tf).map_err(log_err)?;
            self.rec.log(self.at(paths::BANK), &tf).map_err(log_err)?;
        }
        for i in 0..self.reaches.len() {
            let reach = self.reaches[i];
            let id = reach.arm;
            let book: &ViewBook = book;
            let Some(status) = book.arm(id).and_then(|seen| seen.status.as_ref()) else { continue };
            self.arm(t, &reach, status, book)?;
        }
        if book.take_apples_changed() {
            self.apples(book)?;
        }
        let stories = book.take_stories();
        self.stories(t, stories)?;
        let picks = book.take_picks();
        self.picks(picks)?;
        let replan_path = self.at(paths::REPLAN_US);
        let counts = book.apples_by_look();
        for (path, n) in self.count_paths.iter().zip(counts) {
            self.series.push(path, t, n as f64);
        }
        for us in book.take_replan_samples_us() {
            self.series.push_event(&replan_path, t, us);
        }
        for e in book.take_events() {
            self.rec.log(self.at(paths::EVENTS), &rerun::TextLog::new(e.text).with_level(text_level(e.level))).map_err(log_err)?;
            self.stats.events += 1;
        }
        self.stats.frames += 1;
        if self.stats.frames.is_multiple_of(self.series_batch_frames) {
            self.series.send(&self.rec, self.clock)?;
        }
        Ok(())
    }

    fn arm(&mut self, t: f64, reach: &ArmReach, s: &ArmStatus, book: &ViewBook) -> Result<(), ViewError> {
        let id = reach.arm;
        let fresh = self.last_drawn_s.get(&id).is_none_or(|last| *last != s.time_s);
        if !fresh {
            return Ok(());
        }
        self.last_drawn_s.insert(id, s.time_s);
        let x = book.platform_x_m();
        let moved = self
            .drawn_tip
            .get(&id)
            .is_none_or(|(tip, apple)| *apple != s.apple || tip.iter().zip(&s.tip_arm_m).any(|(a, b)| (a - b).abs() > BODY_REDRAW_M));
        let shape = if moved { geometry::body_shape(reach, s) } else { None };
        if let Some(shape) = &shape {
            self.drawn_tip.insert(id, (s.tip_arm_m, s.apple));
            self.tip_drawn.insert(id, shape.tip);
            self.rec
                .log(
                    self.at(&paths::arm_part(id, "body")),
                    &rerun::LineStrips3D::update_fields().with_strips([shape.body.clone(), shape.collar_line.to_vec()]),
                )
                .map_err(log_err)?;
            self.stats.bodies += 1;
        }
        // The target line: from the drawn tip to the apple (bank frame), redrawn
        // when either end moved; cleared when the arm has no apple (or no drawable tip).
        let alive = book.arm(id).is_none_or(|seen| seen.alive != Some(false));
        let tip = self.tip_drawn.get(&id).copied().filter(|_| geometry::drawable(s));
        let target = s.apple.filter(|_| alive).and_then(|a| book.apple(a)).zip(tip).map(|(m, tip)| {
            let w = m.world_m;
            [tip, [(w[0] - x) as f32, w[1] as f32, w[2] as f32]]
        });
        match target {
            Some(line) if self.targeting.get(&id) != Some(&Some(line)) => {
                self.rec
                    .log(
                        self.at(&paths::arm_part(id, "target")),
                        &rerun::LineStrips3D::new([line.to_vec()])
                            .with_radii([0.006])
                            .with_colors([rgba(apple_rgba(AppleStateKind::Assigned))]),
                    )
                    .map_err(log_err)?;
                self.targeting.insert(id, Some(line));
            }
            None if self.targeting.get(&id).is_some_and(Option::is_some) => {
                self.rec.log(self.at(&paths::arm_part(id, "target")), &rerun::Clear::flat()).map_err(log_err)?;
                self.targeting.insert(id, None);
            }
            _ => {}
        }
        if self.phases.get(&id) != Some(&s.phase) {
            self.phases.insert(id, s.phase);
            self.rec.log(self.at(&paths::arm_part(id, "phase")), &rerun::StateChange::single(s.phase.name())).map_err(log_err)?;
        }
        let sp = s.setpoint;
        // In the order of `paths::ARM_SERIES`.
        let samples = [
            sp[0],
            s.length_m,
            sp[1],
            s.pitch_deg,
            sp[2],
            s.rotation_deg,
            s.motor_deg[0],
            s.motor_deg[1],
            s.motor_deg[2],
            s.pressure_pa / 1000.0,
        ];
        let prefix = &self.prefix;
        let names = self
            .series_paths
            .entry(id)
            .or_insert_with(|| paths::ARM_SERIES.iter().map(|(part, _)| format!("{prefix}{}", paths::arm_part(id, part))).collect());
        for (path, v) in names.iter().zip(samples) {
            self.series.push(path, t, v);
        }
        if let Some(u) = book.arm(id).and_then(crate::book::ArmSeen::utilisation) {
            let path = format!("{}{}", self.prefix, paths::arm_part(id, "utilisation_pct"));
            // In steps of 0.1 %: a share that creeps every frame would otherwise make every sample new.
            self.series.push(&path, t, (u * 1000.0).round() / 10.0);
        }
        Ok(())
    }

    fn apples(&mut self, book: &ViewBook) -> Result<(), ViewError> {
        let marks: Vec<_> = book.apples().collect();
        let positions: Vec<P3> = marks.iter().map(|m| [m.world_m[0] as f32, m.world_m[1] as f32, m.world_m[2] as f32]).collect();
        let points = rerun::Points3D::new(positions)
            .with_radii(marks.iter().map(|m| (m.diameter_m / 2.0) as f32))
            .with_colors(marks.iter().map(|m| rgba(apple_rgba(m.look))))
            .with_class_ids(marks.iter().map(|m| apple_class_id(m.look)))
            .with_labels(marks.iter().map(|m| m.label()))
            .with_show_labels(false);
        self.rec.log(self.at(paths::APPLES), &points).map_err(log_err)?;
        for m in marks {
            let drawn = (m.look, m.arm, m.diameter_m.to_bits());
            if self.apples_drawn.get(&m.apple) == Some(&drawn) {
                continue;
            }
            self.apples_drawn.insert(m.apple, drawn);
            let w = m.world_m;
            let point = rerun::Points3D::new([[w[0] as f32, w[1] as f32, w[2] as f32]])
                .with_radii([(m.diameter_m / 2.0) as f32])
                .with_colors([rgba(apple_rgba(m.look))])
                .with_class_ids([apple_class_id(m.look)])
                .with_labels([m.label()])
                .with_show_labels(false);
            self.rec.log(self.at(&paths::apple(m.apple)), &point).map_err(log_err)?;
        }
        self.stats.apple_updates += 1;
        Ok(())
    }

    /// Logs the run's summary (markdown) at `<prefix>summary`, static.
    pub fn summary(&mut self, markdown: &str) -> Result<(), ViewError> {
        self.rec.log_static(self.at(paths::RUN_SUMMARY), &rerun::TextDocument::from_markdown(markdown)).map_err(log_err)
    }

    /// Sends the buffered series and waits until the sink has everything
    /// (for a file: written, so the file is valid up to here). A viewer
    /// that does not take it within [`LIVE_FLUSH_TIMEOUT`] is an error, not a hang.
    pub fn flush(&mut self) -> Result<(), ViewError> {
        self.series.send(&self.rec, self.clock)?;
        match &self.live {
            None => self.rec.flush_blocking().map_err(log_err),
            Some(who) => {
                let r = self.rec.flush_with_timeout(LIVE_FLUSH_TIMEOUT).map_err(|e| {
                    ViewError::Log(format!(
                        "{who} did not take the recording within {} s (is it running?): {e}",
                        LIVE_FLUSH_TIMEOUT.as_secs()
                    ))
                });
                self.wedged |= r.is_err();
                r
            }
        }
    }
}

impl Drop for BankView {
    fn drop(&mut self) {
        // Dropping a stream waits for its sink; a viewer that stopped
        // answering would hang the process. Leave such a stream alive.
        if self.wedged {
            std::mem::forget(self.rec.clone());
        }
    }
}

/// How the SDK batches rows into chunks for a file: Rerun's default but
/// for its tick ([`FILE_CHUNK_TICK`]).
pub(crate) fn file_batching() -> rerun::log::ChunkBatcherConfig {
    rerun::log::ChunkBatcherConfig { flush_tick: FILE_CHUNK_TICK, ..rerun::log::ChunkBatcherConfig::DEFAULT }
}

/// Fails fast when nothing listens at a viewer's address (Rerun's client
/// would wait for it forever).
fn check_viewer_listens(url: &str) -> Result<(), ViewError> {
    use std::net::{TcpStream, ToSocketAddrs};
    let open_err = |reason: String| ViewError::Open { sink: url.to_owned(), reason };
    let rest = url.split_once("://").map_or(url, |(_, r)| r);
    let authority = rest.split('/').next().unwrap_or(rest);
    let addrs: Vec<_> = authority.to_socket_addrs().map_err(|e| open_err(format!("'{authority}' is not a host:port ({e})")))?.collect();
    let timeout = std::time::Duration::from_secs(2);
    if addrs.iter().any(|a| TcpStream::connect_timeout(a, timeout).is_ok()) {
        Ok(())
    } else {
        Err(open_err(format!("no Rerun viewer listens at {authority} (start one with `rerun`, which listens on 9876)")))
    }
}

fn text_level(level: EventLevel) -> &'static str {
    match level {
        EventLevel::Debug => rerun::TextLogLevel::DEBUG,
        EventLevel::Info => rerun::TextLogLevel::INFO,
        EventLevel::Warn => rerun::TextLogLevel::WARN,
        EventLevel::Error => rerun::TextLogLevel::ERROR,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vinebank_msg::{AppleId, samples};

    fn memory_view() -> (BankView, rerun::sink::MemorySinkStorage, BankConfig) {
        let bank = BankConfig::embedded_default();
        let (rec, storage) = RecordingStreamBuilder::new("vinebank-test").memory().unwrap();
        (BankView::with_stream(rec, &bank, ViewClock::Sim).unwrap(), storage, bank)
    }

    fn paths_logged(storage: &rerun::sink::MemorySinkStorage) -> std::collections::BTreeSet<String> {
        storage
            .take()
            .into_iter()
            .filter_map(|m| match m {
                rerun::external::re_log_types::LogMsg::ArrowMsg(_, a) => {
                    rerun::log::Chunk::from_arrow_msg(&a).ok().map(|c| c.entity_path().to_string())
                }
                _ => None,
            })
            .collect()
    }

    #[test]
    fn bodies_are_redrawn_only_when_the_tip_moves_and_targets_follow_the_book() {
        let (mut view, storage, bank) = memory_view();
        let arm = ArmId(bank.arms[0].id);
        let mut book = ViewBook::new(bank.arms.iter().map(|a| ArmId(a.id)));
        book.detections(&samples::detections(0.0, 0.0, [samples::detected(5, [-0.5, 1.3, 1.4])]));
        let mut s = ArmStatus::synthetic(arm, 0.1, ArmPhase::Idle, None);
        book.arm_status(&s);
        view.frame(0.1, &mut book).unwrap();
        s.time_s = 0.2;
        book.arm_status(&s);
        view.frame(0.2, &mut book).unwrap();
        assert_eq!(view.stats().bodies, 1, "an arm that did not move is not redrawn");
        book.assignment(&samples::assignment(arm.0, 5, [-0.5, 1.3, 1.4]));
        s.time_s = 0.3;
        s.phase = ArmPhase::Extend;
        s.apple = Some(AppleId(5));
        s.tip_arm_m = [0.5, 0.05, 0.0];
        book.arm_status(&s);
        view.frame(0.3, &mut book).unwrap();
        assert_eq!(view.stats().bodies, 2);
        assert_eq!(view.stats().apple_updates, 2, "redrawn for the detection and for the assignment, not in between");
        view.flush().unwrap();
        let logged = paths_logged(&storage);
        for p in [
            "/orchard/apples",
            "/bank/arm/0/body",
            "/bank/arm/0/target",
            "/bank/arm/0/phase",
            "/bank/arm/0/pitch_deg/actual",
            "/platform",
            "/bank",
        ] {
            assert!(logged.contains(p), "{p} missing from {logged:?}");
        }
    }

    #[test]
    fn a_non_finite_time_draws_nothing() {
        let (mut view, _storage, bank) = memory_view();
        let mut book = ViewBook::new(bank.arms.iter().map(|a| ArmId(a.id)));
        view.frame(f64::NAN, &mut book).unwrap();
        assert_eq!(view.stats().frames, 0);
    }
}
