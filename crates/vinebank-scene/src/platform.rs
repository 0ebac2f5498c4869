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
    /// The drive's largest acceleration and braking, m/s^2: it ramps up
    /// from a stop and brakes so as to stand exactly at the next one.
    pub accel_mps2: f64,
}

/// The platform's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Platform {
    params: PlatformParams,
    x_m: f64,
    speed_mps: f64,
    next_stop_x_m: f64,
    dwell_left_s: f64,
    /// The coordinator's speed cap and how long it still holds, s.
    speed_cap_mps: f64,
    speed_cap_left_s: f64,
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
            speed_cap_mps: params.speed_mps,
            speed_cap_left_s: 0.0,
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
    /// lies ahead, short of the configured next stop or beyond it (the
    /// spacing then runs from there). Obeyed only while dwelling at that stop (within
    /// `match_m`); anything else (driving, another stop, continuous motion)
    /// ignores it. Returns whether it was obeyed.
    pub fn leave_stop_at(&mut self, stop_x_m: f64, stop_next_at_x_m: Option<f64>, match_m: f64) -> bool {
        let dwelling = self.params.mode == PlatformMode::StopAndGo && self.dwell_left_s > 0.0 && !self.finished();
        if dwelling && stop_x_m.is_finite() && (self.x_m - stop_x_m).abs() <= match_m {
            self.dwell_left_s = 0.0;
            if let Some(next) = stop_next_at_x_m.filter(|n| n.is_finite() && *n > self.x_m + match_m) {
                self.next_stop_x_m = next;
            }
            true
        } else {
            false
        }
    }

    /// An order to stand at the stop at `stop_x_m` at least `for_s` more
    /// seconds from now, past the configured dwell if need be (the
    /// coordinator's stay lease, cut to `max_s`). Obeyed only while standing
    /// at that stop (within `match_m`) with its dwell not yet run out: a stay
    /// never stops a platform that drives, nor starts one. Returns whether
    /// it was obeyed.
    pub fn stay_at(&mut self, stop_x_m: f64, for_s: f64, match_m: f64, max_s: f64) -> bool {
        let dwelling = self.params.mode == PlatformMode::StopAndGo && self.dwell_left_s > 0.0 && !self.finished();
        if dwelling && stop_x_m.is_finite() && (self.x_m - stop_x_m).abs() <= match_m && for_s.is_finite() && for_s > 0.0 {
            self.dwell_left_s = self.dwell_left_s.max(for_s.min(max_s));
            true
        } else {
            false
        }
    }

    /// An order to drive no faster than `max_speed_mps` for the next
    /// `for_s` seconds (the coordinator's speed lease, cut to `max_s`), in
    /// either mode; the configured speed stays the highest. Ignored unless
    /// the speed is finite and at least 0 and the lease positive. Returns
    /// whether it was obeyed.
    pub fn cap_speed(&mut self, max_speed_mps: f64, for_s: f64, max_s: f64) -> bool {
        if max_speed_mps.is_finite() && max_speed_mps >= 0.0 && for_s.is_finite() && for_s > 0.0 {
            self.speed_cap_mps = max_speed_mps.min(self.params.speed_mps);
            self.speed_cap_left_s = for_s.min(max_s);
            true
        } else {
            false
        }
    }

    /// The speed the platform drives at now: the configured one, or the
    /// coordinator's cap while its lease holds, m/s.
    #[must_use]
    pub fn driving_speed_mps(&self) -> f64 {
        if self.speed_cap_left_s > 0.0 { self.speed_cap_mps } else { self.params.speed_mps }
    }

    /// Advances by `dt_s`.
    pub fn step(&mut self, dt_s: f64) {
        if !(dt_s.is_finite() && dt_s > 0.0) || self.finished() {
            self.speed_mps = 0.0;
            return;
        }
        let p = self.params;
        let v = self.driving_speed_mps();
        self.speed_cap_left_s = (self.speed_cap_left_s - dt_s).max(0.0);
        // No faster or slower than the drive's acceleration allows from the last step.
        let a = if p.accel_mps2.is_finite() && p.accel_mps2 > 0.0 { p.accel_mps2 } else { f64::INFINITY };
        let ramp = |from: f64, to: f64| if a.is_infinite() { to } else { to.clamp(from - a * dt_s, from + a * dt_s) };
        match p.mode {
            PlatformMode::Continuous => {
                self.speed_mps = ramp(self.speed_mps, v).max(0.0);
                self.x_m += self.speed_mps * dt_s;
            }
            PlatformMode::StopAndGo => {
                if self.dwell_left_s > 0.0 {
                    self.dwell_left_s -= dt_s;
                    self.speed_mps = 0.0;
                } else {
                    // Brake so as to stand at the next stop: no faster than
                    // stops in the distance left (and never crawl the last millimetres).
                    let left_m = (self.next_stop_x_m - self.x_m).max(0.0);
                    let braking = if a.is_infinite() { f64::INFINITY } else { (2.0 * a * left_m).sqrt().max(a * dt_s) };
                    self.speed_mps = ramp(self.speed_mps, v.min(braking)).max(0.0);
                    self.x_m += self.speed_mps * dt_s;
                    if self.x_m >= self.next_stop_x_m - 1e-9 {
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

    /// One step of the drive halted by an emergency stop: it brakes at its
    /// acceleration to a standstill (no further than the stop it was
    /// braking for) and stays there; a stop's dwell does not count down,
    /// and no speed cap runs out, meanwhile.
    pub fn halt(&mut self, dt_s: f64) {
        let a = self.params.accel_mps2;
        if !(dt_s.is_finite() && dt_s > 0.0 && a.is_finite() && a > 0.0) {
            self.speed_mps = 0.0;
            return;
        }
        self.speed_mps = (self.speed_mps - a * dt_s).max(0.0);
        self.x_m += self.speed_mps * dt_s;
        if self.params.mode == PlatformMode::StopAndGo {
            self.x_m = self.x_m.min(self.next_stop_x_m);
        }
        self.x_m = self.x_m.min(self.params.end_x_m);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(mode: PlatformMode) -> PlatformParams {
        PlatformParams { mode, speed_mps: 0.5, stop_spacing_m: 1.0, dwell_s: 2.0, start_x_m: 0.0, end_x_m: 3.0, accel_mps2: f64::INFINITY }
    }

    #[test]
    fn the_drive_ramps_up_at_its_acceleration_and_brakes_to_stand_at_the_stop() {
        let mut p = Platform::new(PlatformParams { accel_mps2: 0.5, dwell_s: 0.0, ..params(PlatformMode::StopAndGo) });
        let (dt, mut t, mut top, mut last) = (0.001, 0.0, 0.0f64, 0.0f64);
        let mut stood_at = None;
        while stood_at.is_none() && t < 10.0 {
            p.step(dt);
            t += dt;
            let v = p.speed_mps();
            assert!((v - last).abs() <= 0.5 * dt + 1e-9 || v == 0.0, "at {t:.3} s: {last} -> {v} m/s in one step");
            top = top.max(v);
            if v == 0.0 && last > 0.0 {
                stood_at = Some((p.x_m(), t));
            }
            last = v;
        }
        let (x, t) = stood_at.expect("it stood at the stop");
        assert!((x - 1.0).abs() < 1e-6, "stood at {x}, the stop is at 1 m");
        assert!((top - 0.5).abs() < 1e-9, "reached its speed");
        // 1 m at 0.5 m/s with 1 s ramps up and down: 3 s (instant: 2 s).
        assert!((t - 3.0).abs() < 0.05, "took {t:.3} s");
        // Continuous: 1 s to reach the speed.
        let mut c = Platform::new(PlatformParams { accel_mps2: 0.5, ..params(PlatformMode::Continuous) });
        for _ in 0..500 {
            c.step(dt);
        }
        assert!((c.speed_mps() - 0.25).abs() < 1e-6, "{}", c.speed_mps());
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

    #[test]
    fn a_stay_holds_the_platform_past_its_dwell_at_that_stop_only() {
        let mut p = Platform::new(params(PlatformMode::StopAndGo));
        assert!(!p.stay_at(1.0, 5.0, 0.005, 30.0), "not at that stop");
        assert!(!p.stay_at(0.0, f64::NAN, 0.005, 30.0), "no NaN lease");
        assert!(!p.stay_at(0.0, -1.0, 0.005, 30.0), "no negative lease");
        assert!(p.stay_at(0.0, 5.0, 0.005, 30.0));
        for _ in 0..450 {
            p.step(0.01);
        }
        assert_eq!(p.x_m(), 0.0, "still standing after 4.5 s, past the 2 s dwell");
        for _ in 0..60 {
            p.step(0.01);
        }
        assert!(p.x_m() > 0.0, "drives on when the lease runs out");
        assert!(!p.stay_at(p.x_m(), 5.0, 0.005, 30.0), "driving: a stay never stops it");
        let mut q = Platform::new(params(PlatformMode::StopAndGo));
        assert!(q.stay_at(0.0, 1e9, 0.005, 30.0));
        assert!((q.stop_left_s() - 30.0).abs() < 1e-9, "a lease is cut to the longest: {}", q.stop_left_s());
        let mut c = Platform::new(params(PlatformMode::Continuous));
        assert!(!c.stay_at(0.0, 5.0, 0.005, 30.0), "continuous: nothing to stay at");
    }

    #[test]
    fn a_speed_cap_holds_for_its_lease_and_never_raises_the_configured_speed() {
        let mut p = Platform::new(params(PlatformMode::Continuous));
        assert!(!p.cap_speed(f64::NAN, 5.0, 30.0));
        assert!(!p.cap_speed(-0.1, 5.0, 30.0));
        assert!(!p.cap_speed(0.1, 0.0, 30.0));
        assert!(p.cap_speed(0.1, 1.0, 30.0));
        for _ in 0..100 {
            p.step(0.01);
        }
        assert!((p.x_m() - 0.1).abs() < 1e-9, "1 s at the cap: {}", p.x_m());
        p.step(0.01);
        assert!((p.speed_mps() - 0.5).abs() < 1e-12, "the lease ran out: the configured speed");
        assert!(p.cap_speed(9.0, 5.0, 30.0));
        p.step(0.01);
        assert!((p.speed_mps() - 0.5).abs() < 1e-12, "a cap above the configured speed does not raise it");
        assert!(p.cap_speed(0.0, 100.0, 30.0));
        let x = p.x_m();
        for _ in 0..2_000 {
            p.step(0.01);
        }
        assert_eq!(p.x_m(), x, "a cap of 0 stands, for the longest lease");
        p.step(10.0);
        p.step(0.1);
        assert!(p.x_m() > x, "then drives on");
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
        // Beyond the configured next stop: there; behind: ignored.
        assert!(p.leave_stop_at(1.4, Some(2.7), 0.005));
        assert!((next_stand(&mut p) - 2.7).abs() < 1e-9, "beyond the configured stop at 2.4");
        assert!(p.leave_stop_at(2.7, Some(1.0), 0.005));
        assert!((next_stand(&mut p) - 3.0).abs() < 1e-9, "the row's end");
    }
}
