//! The platform driving along the row.

use serde::{Deserialize, Serialize};

/// How the platform moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlatformMode {
    /// Always at the configured speed.
    Continuous,
    /// Drive `stop_spacing_m` at the configured speed, stop `dwell_s`, repeat.
    StopAndGo,
}

/// Platform motion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlatformParams {
    /// Continuous or stop-and-go.
    pub mode: PlatformMode,
    /// Driving speed, m/s.
    pub speed_mps: f64,
    /// Stop-and-go: distance between stops, m.
    pub stop_spacing_m: f64,
    /// Stop-and-go: time at each stop, s.
    pub dwell_s: f64,
    /// Row-frame x where the platform starts, m.
    pub start_x_m: f64,
    /// Row-frame x where the run ends, m.
    pub end_x_m: f64,
}

/// The platform's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Platform {
    params: PlatformParams,
    x_m: f64,
    speed_mps: f64,
    next_stop_x_m: f64,
    dwell_left_s: f64,
}

impl Platform {
    /// At the start, about to drive.
    #[must_use]
    pub fn new(params: PlatformParams) -> Self {
        Self {
            params,
            x_m: params.start_x_m,
            speed_mps: 0.0,
            next_stop_x_m: params.start_x_m + params.stop_spacing_m,
            dwell_left_s: if params.mode == PlatformMode::StopAndGo { params.dwell_s } else { 0.0 },
        }
    }

    /// Row-frame x of the platform origin, m.
    #[must_use]
    pub fn x_m(&self) -> f64 {
        self.x_m
    }

    /// Current speed, m/s.
    #[must_use]
    pub fn speed_mps(&self) -> f64 {
        self.speed_mps
    }

    /// While stopped, seconds until it drives on (0 while driving, infinite at the end).
    #[must_use]
    pub fn stop_left_s(&self) -> f64 {
        if self.finished() { f64::INFINITY } else { self.dwell_left_s.max(0.0) }
    }

    /// Whether the platform has passed the end of the row.
    #[must_use]
    pub fn finished(&self) -> bool {
        self.x_m >= self.params.end_x_m
    }

    /// The parameters.
    #[must_use]
    pub fn params(&self) -> &PlatformParams {
        &self.params
    }

    /// An order to leave the stop at `stop_x_m` now (the coordinator's
    /// platform command), and to stop next at `stop_next_at_x_m` if that
    /// lies ahead and short of the configured next stop (the spacing then
    /// runs from there). Obeyed only while dwelling at that stop (within
    /// `match_m`); anything else (driving, another stop, continuous motion)
    /// ignores it. Returns whether it was obeyed.
    pub fn leave_stop_at(&mut self, stop_x_m: f64, stop_next_at_x_m: Option<f64>, match_m: f64) -> bool {
        let dwelling = self.params.mode == PlatformMode::StopAndGo && self.dwell_left_s > 0.0 && !self.finished();
        if dwelling && stop_x_m.is_finite() && (self.x_m - stop_x_m).abs() <= match_m {
            self.dwell_left_s = 0.0;
            if let Some(next) = stop_next_at_x_m.filter(|n| *n > self.x_m + match_m && *n < self.next_stop_x_m) {
                self.next_stop_x_m = next;
            }
            true
        } else {
            false
        }
    }

    /// Advances by `dt_s`.
    pub fn step(&mut self, dt_s: f64) {
        if !(dt_s.is_finite() && dt_s > 0.0) || self.finished() {
            self.speed_mps = 0.0;
            return;
        }
        let p = self.params;
        match p.mode {
            PlatformMode::Continuous => {
                self.speed_mps = p.speed_mps;
                self.x_m += p.speed_mps * dt_s;
            }
            PlatformMode::StopAndGo => {
                if self.dwell_left_s > 0.0 {
                    self.dwell_left_s -= dt_s;
                    self.speed_mps = 0.0;
                } else {
                    self.speed_mps = p.speed_mps;
                    self.x_m += p.speed_mps * dt_s;
                    if self.x_m >= self.next_stop_x_m {
                        self.x_m = self.next_stop_x_m;
                        self.next_stop_x_m += p.stop_spacing_m;
                        self.dwell_left_s = p.dwell_s;
                        self.speed_mps = 0.0;
                    }
                }
            }
        }
        self.x_m = self.x_m.min(p.end_x_m);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(mode: PlatformMode) -> PlatformParams {
        PlatformParams { mode, speed_mps: 0.5, stop_spacing_m: 1.0, dwell_s: 2.0, start_x_m: 0.0, end_x_m: 3.0 }
    }

    #[test]
    fn continuous_drives_at_speed_to_the_end() {
        let mut p = Platform::new(params(PlatformMode::Continuous));
        for _ in 0..1000 {
            p.step(0.001);
        }
        assert!((p.x_m() - 0.5).abs() < 1e-9);
        for _ in 0..10_000 {
            p.step(0.001);
        }
        assert!(p.finished() && p.x_m() == 3.0);
    }

    #[test]
    fn stop_and_go_dwells_at_each_stop() {
        let mut p = Platform::new(params(PlatformMode::StopAndGo));
        let mut t = 0.0;
        while t < 2.0 - 1e-9 {
            p.step(0.01);
            t += 0.01;
        }
        assert!(p.x_m().abs() < 1e-9, "dwells first");
        for _ in 0..210 {
            p.step(0.01);
        }
        assert!((p.x_m() - 1.0).abs() < 1e-9, "stopped at the first stop: {}", p.x_m());
        assert_eq!(p.speed_mps(), 0.0);
    }

    #[test]
    fn an_order_to_leave_ends_the_dwell_at_that_stop_only() {
        let mut p = Platform::new(params(PlatformMode::StopAndGo));
        assert!(!p.leave_stop_at(1.0, None, 0.005), "not at that stop");
        assert!(p.leave_stop_at(0.0, None, 0.005));
        p.step(0.01);
        assert!(p.speed_mps() > 0.0, "drives on at once");
        assert!(!p.leave_stop_at(p.x_m(), None, 0.005), "driving: nothing to leave");
        let mut c = Platform::new(params(PlatformMode::Continuous));
        assert!(!c.leave_stop_at(0.0, None, 0.005));
    }

    /// Drives until the platform stands still again; its x then.
    fn next_stand(p: &mut Platform) -> f64 {
        p.step(0.01);
        while p.speed_mps() > 0.0 {
            p.step(0.01);
        }
        p.x_m()
    }

    #[test]
    fn an_order_may_stop_the_platform_short_of_the_next_stop_and_the_spacing_runs_on_from_there() {
        let mut p = Platform::new(params(PlatformMode::StopAndGo));
        assert!(p.leave_stop_at(0.0, Some(0.4), 0.005));
        assert!((next_stand(&mut p) - 0.4).abs() < 1e-9, "stopped where told");
        assert!(p.leave_stop_at(0.4, None, 0.005));
        assert!((next_stand(&mut p) - 1.4).abs() < 1e-9, "then the configured spacing");
        // Beyond the configured next stop, or behind: ignored.
        assert!(p.leave_stop_at(1.4, Some(3.0), 0.005));
        assert!((next_stand(&mut p) - 2.4).abs() < 1e-9);
        assert!(p.leave_stop_at(2.4, Some(1.0), 0.005));
        assert!((next_stand(&mut p) - 3.0).abs() < 1e-9, "the row's end");
    }
}
