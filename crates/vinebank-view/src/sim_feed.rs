//! The simulation's feed: an observer that fills the book from the world
//! at the display rate and draws a frame.

use crate::book::ViewBook;
use crate::recorder::{BankView, ViewError, ViewStats};
use std::time::Instant;
use vinebank_sim::{Observer, World};

/// Records a simulation: geometry and plots at `display_rate_hz` of
/// simulated time (not at the control rate), re-plans timed as they run.
pub struct SimRecorder {
    view: BankView,
    book: ViewBook,
    period_s: f64,
    next_frame_s: f64,
    last_tick_us: f64,
    error: Option<ViewError>,
    liveliness_heard: bool,
    /// Pick reports of the world already folded in.
    reports_seen: usize,
}

impl SimRecorder {
    /// Draws `world`'s bank into `view` at `display_rate_hz` (clamped to
    /// 0.1..=1000). Call [`Self::finish`] at the end: dropping it instead
    /// loses the series not yet sent.
    #[must_use]
    pub fn new(mut view: BankView, world: &World, display_rate_hz: f64) -> Self {
        let rate = if display_rate_hz.is_finite() { display_rate_hz.clamp(0.1, 1000.0) } else { 30.0 };
        view.set_display_period_s(1.0 / rate);
        let book = ViewBook::new(world.arms.iter().map(|a| a.agent.arm()));
        Self {
            view,
            book,
            period_s: 1.0 / rate,
            next_frame_s: 0.0,
            last_tick_us: 0.0,
            error: None,
            liveliness_heard: false,
            reports_seen: world.pick_reports.len(),
        }
    }

    /// The book as last filled.
    #[must_use]
    pub fn book(&self) -> &ViewBook {
        &self.book
    }

    fn fill(&mut self, world: &World) {
        self.book.set_platform_x_m(world.platform().x_m());
        for arm in &world.arms {
            if let Some(s) = arm.agent.last_status() {
                self.book.arm_status(s);
            }
        }
        // The reports first: the book still has their apples assigned (a pick outlasts a frame).
        for r in world.pick_reports.iter().skip(self.reports_seen) {
            self.book.pick_report(r);
        }
        self.reports_seen = world.pick_reports.len();
        // Until the coordinator has heard of some arm, "not alive" means "not heard yet".
        self.liveliness_heard |= world.coordinator.arms().any(|s| s.link.alive);
        if self.liveliness_heard {
            for slot in world.coordinator.arms() {
                self.book.arm_alive(slot.reach.arm, slot.link.alive);
            }
        }
        for a in world.coordinator.apples() {
            self.book.set_apple(a.id, a.world_m.into(), Some(a.diameter_m), a.state.kind(), a.state.arm(), a.state.reason());
        }
    }

    fn draw(&mut self, world: &World) {
        if self.error.is_some() {
            return;
        }
        self.fill(world);
        if let Err(e) = self.view.frame(world.time_s, &mut self.book) {
            self.error = Some(e);
        }
    }

    /// Sets the run's summary (markdown, static): see [`BankView::summary`].
    pub fn summary(&mut self, markdown: &str) -> Result<(), ViewError> {
        self.view.summary(markdown)
    }

    /// Draws the last frame and flushes: call once the run is over.
    pub fn finish(mut self, world: &World) -> Result<ViewStats, ViewError> {
        self.draw(world);
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        self.view.flush()?;
        Ok(self.view.stats())
    }
}

impl Observer for SimRecorder {
    fn on_step(&mut self, world: &World) {
        self.book.replanned(world.coordinator.stats().replans, self.last_tick_us);
        if world.time_s + 1e-9 < self.next_frame_s {
            return;
        }
        self.next_frame_s += self.period_s;
        if self.next_frame_s <= world.time_s {
            self.next_frame_s = world.time_s + self.period_s;
        }
        self.draw(world);
    }

    fn around_coordinator_tick(&mut self, tick: &mut dyn FnMut()) {
        let t0 = Instant::now();
        tick();
        self.last_tick_us = t0.elapsed().as_secs_f64() * 1e6;
    }
}
