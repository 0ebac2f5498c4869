//! The platform's odometry: taken only inside a two-sided window (not
//! dated ahead of the agent's clock, not older than the one it has), and
//! watched for staleness: with odometry too old the apple's place in the
//! arm's frame is a guess, so a pick that holds no fruit is aborted and no
//! new work is taken until odometry comes again.

use super::Agent;
use crate::tuning::ODOMETRY_AHEAD_S;
use vinebank_control::PickPhase;
use vinebank_msg::PlatformOdometry;

impl Agent {
    /// Odometry heard at `now_s`: taken if finite, not dated more than
    /// [`ODOMETRY_AHEAD_S`] ahead of `now_s` and not older than the one
    /// held; otherwise refused and counted.
    pub(super) fn take_odometry(&mut self, now_s: f64, o: &PlatformOdometry) {
        let finite = o.time_s.is_finite() && o.x_m.is_finite() && o.speed_mps.is_finite();
        let ahead = o.time_s > now_s + ODOMETRY_AHEAD_S;
        let older = self.odometry_heard && o.time_s < self.odometry.time_s;
        if !finite || ahead || older {
            self.counts.refused_odometry += 1;
            return;
        }
        self.odometry = o.clone();
        self.odometry_heard = true;
    }

    /// How old the odometry is at `now_s` once it is past
    /// `odometry_stale_s` (never before the first was heard), s.
    #[must_use]
    pub fn odometry_stale_s(&self, now_s: f64) -> Option<f64> {
        let age = now_s - self.odometry.time_s;
        (self.odometry_heard && age > self.params.odometry_stale_s).then_some(age)
    }

    /// Every period: with stale odometry, a pick that holds no fruit yet
    /// is aborted (it retracts; its report says why).
    pub(super) fn watch_odometry(&mut self, now_s: f64) {
        if self.odometry_stale_s(now_s).is_some()
            && self.current.is_some()
            && matches!(self.sequencer.phase(), PickPhase::Aim | PickPhase::Extend | PickPhase::Grasp)
        {
            self.sequencer.abort(now_s);
        }
    }
}
