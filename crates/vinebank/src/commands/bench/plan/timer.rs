//! The wall clock around a run: the latency of the coordinator ticks that
//! re-planned, and a run drawn into the sweep's recording with its summary.

use anyhow::Result;
use std::time::Instant;
use vinebank_sim::{Observer, Report, World};
use vinebank_view::{RunsRecording, SimRecorder, paths};

/// Times every coordinator tick that re-planned (the world reads no clock;
/// a tick with nothing new to plan is not a sample).
#[derive(Default)]
pub struct ReplanTimer {
    /// Each re-planning tick's duration, us.
    pub samples_us: Vec<f64>,
    /// The last tick's duration, until the step's end tells whether it re-planned.
    last_tick_us: Option<f64>,
    replans_seen: u64,
}

impl Observer for ReplanTimer {
    fn on_step(&mut self, world: &World) {
        let replans = world.coordinator.stats().replans;
        if replans < self.replans_seen {
            // A new scene's world.
            self.replans_seen = 0;
        }
        if let Some(us) = self.last_tick_us.take()
            && replans > self.replans_seen
        {
            self.samples_us.push(us);
        }
        self.replans_seen = replans;
    }

    fn around_coordinator_tick(&mut self, tick: &mut dyn FnMut()) {
        let t = Instant::now();
        tick();
        self.last_tick_us = Some(t.elapsed().as_secs_f64() * 1e6);
    }
}

/// Both observers of a recorded run: the tick timer and the recorder.
struct TimedRecorder<'a> {
    timer: &'a mut ReplanTimer,
    recorder: SimRecorder,
}

impl Observer for TimedRecorder<'_> {
    fn on_step(&mut self, world: &World) {
        self.timer.on_step(world);
        self.recorder.on_step(world);
    }

    fn around_coordinator_tick(&mut self, tick: &mut dyn FnMut()) {
        let t = Instant::now();
        self.recorder.around_coordinator_tick(tick);
        self.timer.last_tick_us = Some(t.elapsed().as_secs_f64() * 1e6);
    }
}

/// Runs `world` drawn into `rec` under `runs/<policy>-<seed>/`, with its summary.
pub fn record_run(runs: &RunsRecording, world: &mut World, timer: &mut ReplanTimer, rate_hz: f64) -> Result<Report> {
    let view = runs.view(&paths::run(&world.bank.coordinator.policy, world.seed))?;
    let mut observer = TimedRecorder { timer, recorder: SimRecorder::new(view, world, rate_hz) };
    let report = world.run(&mut observer);
    let mut recorder = observer.recorder;
    recorder.summary(&run_summary(&report))?;
    recorder.finish(world)?;
    Ok(report)
}

/// A run's summary as markdown: what a reader compares first.
fn run_summary(r: &Report) -> String {
    format!(
        "**{}**, seed {}\n\n\
         - picked **{}** apples, {} of the {} pickable ({:.1} %)\n\
         - **{:.0} apples per hour** (bound {:.0})\n\
         - gap to bound {:.1} % (at most {} apples)\n\
         - mean cycle {:.2} s ({:.2}x its physical bound), {:.0} s simulated\n",
        r.policy,
        r.seed,
        r.apples_picked,
        r.apples_picked_pickable,
        r.apples_pickable,
        100.0 * r.picked_share_of_pickable,
        r.apples_per_hour,
        r.upper_bound_apples_per_hour,
        100.0 * r.gap_to_bound,
        r.upper_bound_apples,
        r.mean_cycle_s,
        r.mean_cycle_bound_ratio,
        r.sim_duration_s,
    )
}
