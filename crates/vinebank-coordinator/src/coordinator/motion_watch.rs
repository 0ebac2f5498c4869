//! Whether the coordinator may plan the platform's motion: only while its
//! odometry is fresh and the drive follows its orders. Otherwise it stops
//! ordering the drive (the platform keeps its configured motion once the
//! last lease runs out), says why in its status, and takes up again once
//! the odometry is back and the drive did what it was told.

use super::Coordinator;
use crate::tuning::{DRIVE_FOLLOW_S, SPEED_FOLLOW_TOLERANCE_MPS};
use vinebank_msg::coordinator_to_platform::STOP_MATCH_M;

impl Coordinator {
    /// Why the coordinator does not plan the platform's motion now, if it
    /// does not (its policy would).
    #[must_use]
    pub fn motion_off(&self) -> Option<&str> {
        self.motion_off.as_deref()
    }

    /// True while the policy drives the platform and nothing stopped it.
    pub(super) fn plans_motion(&self) -> bool {
        self.policy.drives_platform() && self.motion_off.is_none()
    }

    /// Checks the odometry's age and whether the drive followed the last
    /// orders, at `now_s` (every tick).
    pub(super) fn watch_motion(&mut self, now_s: f64) {
        if !self.policy.drives_platform() {
            return;
        }
        // A drive found not leaving a stop stays suspect until it moves.
        if self.drive_ignored_at_x_m.is_some() && self.platform_speed_mps.abs() > 1e-9 {
            self.drive_ignored_at_x_m = None;
        }
        let why = self.why_motion_off(now_s);
        if let Some(stop_x) = self.leave_ordered_at_x_m.filter(|_| why.as_deref().is_some_and(|w| w.contains("not left"))) {
            self.drive_ignored_at_x_m = Some(stop_x);
        }
        if why.is_some() && self.motion_off.is_none() {
            self.stats.motion_planning_stopped += 1;
            // Standing orders are void: the platform is on its configured motion.
            self.leave_ordered_at_x_m = None;
            self.stop_next_ordered_x_m = None;
            self.planned_speed_mps = self.params.cruise_speed_mps;
            self.dirty = true;
        }
        if why.is_none() && self.motion_off.is_some() {
            self.dirty = true;
        }
        self.motion_off = why;
    }

    fn why_motion_off(&self, now_s: f64) -> Option<String> {
        let heard_s = self.odometry_heard_s?;
        let age_s = now_s - heard_s;
        if age_s > self.params.odometry_lost_s {
            return Some(format!("no odometry for {age_s:.1} s: the platform's motion is not planned"));
        }
        if let Some(stop_x) = self.drive_ignored_at_x_m {
            return Some(format!("the drive did not leave the stop at {stop_x:.2} m when ordered: the platform's motion is not planned"));
        }
        // A leave order the drive has not followed (it is repeated with each heartbeat).
        if let Some(stop_x) = self.leave_ordered_at_x_m
            && self.platform_speed_mps.abs() < 1e-9
            && (self.platform_x_m - stop_x).abs() < STOP_MATCH_M
            && now_s - self.leave_ordered_s > DRIVE_FOLLOW_S
        {
            return Some(format!(
                "the drive has not left the stop at {stop_x:.2} m, ordered {:.1} s ago: the platform's motion is not planned",
                now_s - self.leave_ordered_s
            ));
        }
        // A speed cap it has run over for a while (after the time to brake).
        if let Some(since) = self.speed_over_since_s
            && now_s - since > DRIVE_FOLLOW_S
        {
            return Some(format!(
                "the drive runs at {:.3} m/s over the ordered {:.3} m/s: the platform's motion is not planned",
                self.platform_speed_mps, self.ordered_speed_mps
            ));
        }
        None
    }

    /// Odometry arrived at `now_s` (the coordinator's clock): notes when,
    /// and whether the drive keeps under the last speed ordered.
    pub(super) fn heard_odometry(&mut self, now_s: f64) {
        self.odometry_heard_s = Some(now_s);
        let capped = self.ordered_speed_until_s > now_s;
        if capped && self.platform_speed_mps > self.ordered_speed_mps + SPEED_FOLLOW_TOLERANCE_MPS {
            self.speed_over_since_s.get_or_insert(now_s);
        } else {
            self.speed_over_since_s = None;
        }
    }
}
