//! What the view knows of the bank: every apple's mark, every arm's last
//! state, and the text events their changes make.
//!
//! Pure (no Rerun, no clock): the simulation feed fills it from the world,
//! the traffic feed from the bank's messages; the recorder draws it. Both
//! feeds go through the same transitions, so both make the same outcome
//! events (the traffic feed also hears of failed picks that the simulation
//! feed only sees as the apple going back to waiting).

use crate::tuning::MAX_BUSY_STEP_S;
use crate::tuning::PLACEHOLDER_DIAMETER_M;
use std::collections::BTreeMap;
pub use vinebank_msg::PHASE_NAMES;
use vinebank_msg::{
    AppleId, AppleStateKind, ArmId, ArmPhase, ArmStatus, Assignment, Cancel, CoordinatorStatusReport, Detections, PickReport, PickResult,
};

/// One apple as the view shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct AppleMark {
    /// The apple.
    pub apple: AppleId,
    /// Row-frame position (the vision estimate), m.
    pub world_m: [f64; 3],
    /// Diameter, m.
    pub diameter_m: f64,
    /// State (one colour each).
    pub look: AppleStateKind,
    /// The arm it is assigned to, or that picked or missed it.
    pub arm: Option<ArmId>,
    /// Why, for missed, failed and unreachable apples.
    pub reason: Option<String>,
}

impl AppleMark {
    /// The label drawn on hover: id, state and owner.
    #[must_use]
    pub fn label(&self) -> String {
        match (self.look, self.arm) {
            (AppleStateKind::Assigned, Some(a)) => format!("apple {} assigned to arm {}", self.apple.0, a.0),
            (look, Some(a)) => format!("apple {} {} by arm {}", self.apple.0, look.name(), a.0),
            (look, None) => format!("apple {} {}", self.apple.0, look.name()),
        }
    }
}

/// Severity of a text event (the Rerun text-log level).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventLevel {
    /// Routine: assignments.
    Debug,
    /// Outcomes: picks, arms coming back.
    Info,
    /// Misses, unreachable apples, halts, arms gone.
    Warn,
    /// Faults and apples given up.
    Error,
}

/// A text event: a pick outcome, a fault, an arm appearing or going.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewEvent {
    /// Severity.
    pub level: EventLevel,
    /// What happened, for people.
    pub text: String,
}

/// One line of an apple's story (`orchard/apple/<id>`): what happened to it.
#[derive(Debug, Clone, PartialEq)]
pub struct StoryLine {
    /// The apple.
    pub apple: AppleId,
    /// Severity, as its text event has it.
    pub level: EventLevel,
    /// What happened, for people.
    pub text: String,
    /// Whether this is the apple's outcome (its final state: one per apple).
    pub outcome: bool,
}

/// The text that starts every outcome line of a story.
pub const OUTCOME_PREFIX: &str = "outcome: ";

/// One pick as its arm reported it: the phases partition the cycle.
#[derive(Debug, Clone, PartialEq)]
pub struct PickTiming {
    /// The arm.
    pub arm: ArmId,
    /// The apple.
    pub apple: AppleId,
    /// `Picked`, `Missed` or `Failed`.
    pub result: AppleStateKind,
    /// Whole cycle, s.
    pub cycle_s: f64,
    /// Seconds in each phase, in [`PHASE_NAMES`] order.
    pub phases_s: [f64; 6],
    /// The pick's physical lower bound, s (0 when unknown).
    pub bound_s: f64,
    /// Times the gripper closed.
    pub grasp_attempts: u32,
}

/// What the view knows of one arm.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ArmSeen {
    /// Its last state.
    pub status: Option<ArmStatus>,
    /// Whether it is there (liveliness); None until first heard of.
    pub alive: Option<bool>,
    /// Seconds of its own clock it spent on a pick (not idle, not halted).
    pub busy_s: f64,
    /// Its clock at its first state, s.
    pub first_s: Option<f64>,
}

impl ArmSeen {
    /// The share of the time since its first state that it spent on picks
    /// (None before two states).
    #[must_use]
    pub fn utilisation(&self) -> Option<f64> {
        let (first, last) = (self.first_s?, self.status.as_ref()?.time_s);
        (last > first).then(|| (self.busy_s / (last - first)).clamp(0.0, 1.0))
    }
}

/// The view's book: apples, arms, platform and pending events.
#[derive(Debug, Clone, Default)]
pub struct ViewBook {
    apples: BTreeMap<AppleId, AppleMark>,
    apples_changed: bool,
    arms: BTreeMap<ArmId, ArmSeen>,
    events: Vec<ViewEvent>,
    stories: Vec<StoryLine>,
    picks: Vec<PickTiming>,
    platform_x_m: f64,
    replan_samples_us: Vec<f64>,
    replans_seen: u64,
    odometry_seen: bool,
}

impl ViewBook {
    /// A book for these arms (liveliness unknown until first heard of).
    #[must_use]
    pub fn new(arms: impl IntoIterator<Item = ArmId>) -> Self {
        Self { arms: arms.into_iter().map(|a| (a, ArmSeen::default())).collect(), ..Self::default() }
    }

    /// Every apple, by id.
    pub fn apples(&self) -> impl Iterator<Item = &AppleMark> {
        self.apples.values()
    }

    /// One apple.
    #[must_use]
    pub fn apple(&self, id: AppleId) -> Option<&AppleMark> {
        self.apples.get(&id)
    }

    /// One arm.
    #[must_use]
    pub fn arm(&self, id: ArmId) -> Option<&ArmSeen> {
        self.arms.get(&id)
    }

    /// Every arm, by id.
    pub fn arms(&self) -> impl Iterator<Item = (ArmId, &ArmSeen)> {
        self.arms.iter().map(|(a, s)| (*a, s))
    }

    /// Platform position along the row, m.
    #[must_use]
    pub fn platform_x_m(&self) -> f64 {
        self.platform_x_m
    }

    /// Apples per state, in [`AppleStateKind::ALL`] order.
    #[must_use]
    pub fn apples_by_look(&self) -> [usize; 7] {
        let mut n = [0; 7];
        for m in self.apples.values() {
            n[usize::from(crate::style::apple_class_id(m.look))] += 1;
        }
        n
    }

    /// Whether any apple changed since the last call (and clears the flag).
    pub fn take_apples_changed(&mut self) -> bool {
        std::mem::take(&mut self.apples_changed)
    }

    /// The events since the last call.
    pub fn take_events(&mut self) -> Vec<ViewEvent> {
        std::mem::take(&mut self.events)
    }

    /// The apples' story lines since the last call.
    pub fn take_stories(&mut self) -> Vec<StoryLine> {
        std::mem::take(&mut self.stories)
    }

    /// The picks reported since the last call.
    pub fn take_picks(&mut self) -> Vec<PickTiming> {
        std::mem::take(&mut self.picks)
    }

    /// Forgets everything a drawn frame takes (events, story lines, pick
    /// timings, the apples-changed flag, re-plan samples): for a caller that
    /// drew a copy of the book, so that the next frame does not draw them again.
    pub fn clear_pending(&mut self) {
        self.events.clear();
        self.stories.clear();
        self.picks.clear();
        self.apples_changed = false;
        self.replan_samples_us.clear();
    }

    fn story(&mut self, apple: AppleId, level: EventLevel, text: String, outcome: bool) {
        self.stories.push(StoryLine { apple, level, text, outcome });
    }

    /// The re-plan latencies (us) seen since the last call.
    pub fn take_replan_samples_us(&mut self) -> Vec<f64> {
        std::mem::take(&mut self.replan_samples_us)
    }

    /// Where the platform is.
    pub fn set_platform_x_m(&mut self, x_m: f64) {
        if x_m.is_finite() {
            self.platform_x_m = x_m;
        }
    }

    /// One re-plan took this long, us; `replans` is the coordinator's count
    /// after it (a sample for a count already seen is ignored; a smaller
    /// count is a restarted coordinator).
    pub fn replanned(&mut self, replans: u64, latency_us: f64) {
        if replans < self.replans_seen {
            self.replans_seen = 0;
        }
        if replans > self.replans_seen && latency_us.is_finite() {
            self.replans_seen = replans;
            self.replan_samples_us.push(latency_us);
        }
    }

    /// Adds a text event (an emergency stop, say; the book's own transitions add theirs).
    pub fn note(&mut self, level: EventLevel, text: String) {
        self.events.push(ViewEvent { level, text });
    }

    /// Sets an apple's mark, adding it if new; a change of state makes its
    /// event. `diameter_m` None (or not a positive number) keeps the known
    /// diameter (8 cm for an apple first heard of without one).
    pub fn set_apple(
        &mut self,
        apple: AppleId,
        world_m: [f64; 3],
        diameter_m: Option<f64>,
        look: AppleStateKind,
        arm: Option<ArmId>,
        reason: Option<&str>,
    ) {
        if !world_m.iter().all(|v| v.is_finite()) {
            return;
        }
        let diameter_m = diameter_m.filter(|d| d.is_finite() && *d > 0.0);
        let before = self.apples.get(&apple).map(|m| (m.look, m.arm, m.diameter_m));
        if let Some((l, a, d)) = before
            && (l, a) == (look, arm)
        {
            if let Some(new_d) = diameter_m
                && new_d != d
                && let Some(m) = self.apples.get_mut(&apple)
            {
                m.diameter_m = new_d;
                self.apples_changed = true;
            }
            return;
        }
        let id = apple.0;
        let why = reason.unwrap_or("no reason given");
        let diameter_m = diameter_m.or(before.map(|b| b.2)).unwrap_or(PLACEHOLDER_DIAMETER_M);
        if before.is_none() {
            let [x, y, z] = world_m;
            let text = format!("detected at ({x:.3}, {y:.3}, {z:.3}) m in the row frame, {:.1} cm across", diameter_m * 100.0);
            self.story(apple, EventLevel::Debug, text, false);
        }
        let outcome = look.is_final();
        let (level, event, story) = match (look, arm) {
            (AppleStateKind::Assigned, Some(a)) => {
                (EventLevel::Debug, format!("apple {id} assigned to arm {}", a.0), format!("assigned to arm {}", a.0))
            }
            (AppleStateKind::Picked, Some(a)) => {
                (EventLevel::Info, format!("arm {} picked apple {id}", a.0), format!("picked by arm {}", a.0))
            }
            (AppleStateKind::Missed, Some(a)) => {
                (EventLevel::Warn, format!("arm {} missed apple {id}: {why}", a.0), format!("missed by arm {}: {why}", a.0))
            }
            (AppleStateKind::Failed, _) => (EventLevel::Error, format!("apple {id} given up: {why}"), format!("given up: {why}")),
            (AppleStateKind::Unreachable, _) => (EventLevel::Warn, format!("apple {id} unreachable: {why}"), format!("unreachable: {why}")),
            (AppleStateKind::Expired, _) => (
                EventLevel::Info,
                format!("apple {id} expired: its reach windows passed with no arm free"),
                "expired: its reach windows passed with no arm free".to_owned(),
            ),
            (AppleStateKind::Unassigned, _) => {
                let text = match before {
                    Some((AppleStateKind::Assigned, Some(a), _)) => format!("back to waiting: arm {} no longer has it", a.0),
                    Some(_) => "back to waiting".to_owned(),
                    None => "waiting for an arm".to_owned(),
                };
                (EventLevel::Debug, String::new(), text)
            }
            (look, None) => (EventLevel::Debug, String::new(), look.name().to_owned()),
        };
        if !event.is_empty() {
            self.note(level, event);
        }
        let story = if outcome { format!("{OUTCOME_PREFIX}{story}") } else { story };
        self.story(apple, level, story, outcome);
        self.apples.insert(apple, AppleMark { apple, world_m, diameter_m, look, arm, reason: reason.map(str::to_owned) });
        self.apples_changed = true;
    }

    /// New apples from vision (known ones keep their state).
    pub fn detections(&mut self, d: &Detections) {
        for a in &d.apples {
            if self.apples.contains_key(&a.apple) {
                continue;
            }
            let p = a.position_platform_m;
            self.set_apple(a.apple, [p[0] + d.platform_x_m, p[1], p[2]], Some(a.diameter_m), AppleStateKind::Unassigned, None, None);
        }
    }

    /// The coordinator gave an apple to an arm (a final apple stays final).
    pub fn assignment(&mut self, a: &Assignment) {
        if self.apples.get(&a.apple).is_some_and(|m| m.look.is_final()) {
            return;
        }
        self.set_apple(a.apple, a.apple_world_m, None, AppleStateKind::Assigned, Some(a.arm), None);
    }

    /// The coordinator took an apple back from an arm.
    pub fn cancel(&mut self, c: &Cancel) {
        if let Some(m) = self.apples.get(&c.apple).filter(|m| m.look == AppleStateKind::Assigned && m.arm == Some(c.arm)).cloned() {
            self.set_apple(m.apple, m.world_m, None, AppleStateKind::Unassigned, None, None);
        }
    }

    /// An arm reported how a pick ended. As the coordinator does, a report
    /// counts only from the arm the apple is assigned to (a late report of
    /// a cancelled or re-given pick changes nothing).
    pub fn pick_report(&mut self, r: &PickReport) {
        let Some(m) = self.apples.get(&r.apple).filter(|m| m.look == AppleStateKind::Assigned && m.arm == Some(r.arm)).cloned() else {
            return;
        };
        let result = match &r.result {
            PickResult::Picked => AppleStateKind::Picked,
            PickResult::Missed(_) => AppleStateKind::Missed,
            PickResult::Failed(_) => AppleStateKind::Failed,
        };
        let phases: Vec<String> = PHASE_NAMES.iter().zip(r.phases_s).map(|(n, s)| format!("{n} {s:.2}")).collect();
        let bound = if r.bound_s > 0.0 { format!(", physical bound {:.2} s", r.bound_s) } else { String::new() };
        let text = format!(
            "arm {} reports {result} after {:.2} s ({} s), {} grasp attempt{}{bound}",
            r.arm.0,
            r.cycle_s,
            phases.join(", "),
            r.grasp_attempts,
            if r.grasp_attempts == 1 { "" } else { "s" }
        );
        self.story(r.apple, EventLevel::Debug, text, false);
        if r.cycle_s.is_finite() && r.phases_s.iter().all(|s| s.is_finite()) {
            self.picks.push(PickTiming {
                arm: r.arm,
                apple: r.apple,
                result,
                cycle_s: r.cycle_s,
                phases_s: r.phases_s,
                bound_s: r.bound_s,
                grasp_attempts: r.grasp_attempts,
            });
        }
        match &r.result {
            PickResult::Picked => self.set_apple(m.apple, m.world_m, None, AppleStateKind::Picked, Some(r.arm), None),
            PickResult::Missed(why) => self.set_apple(m.apple, m.world_m, None, AppleStateKind::Missed, Some(r.arm), Some(why)),
            PickResult::Failed(why) => {
                // The coordinator decides whether another arm tries it.
                self.note(EventLevel::Error, format!("arm {} failed on apple {}: {why}", r.arm.0, r.apple.0));
                self.set_apple(m.apple, m.world_m, None, AppleStateKind::Unassigned, None, None);
            }
        }
    }

    /// The coordinator's whole book (from its status, which may be a little
    /// older than the traffic already folded in). It brings apples the
    /// traffic never showed, final states (which never change again), and
    /// assignments the traffic missed; it never takes an apple back from an
    /// arm or out of a final state (the traffic's cancels and reports do).
    pub fn coordinator_book(&mut self, s: &CoordinatorStatusReport) {
        for e in &s.apples {
            let look = e.state;
            let applies = match self.apples.get(&e.apple).map(|m| (m.look, m.arm)) {
                None => true,
                Some((known, _)) if known.is_final() => false,
                // Picked or missed by the arm it is assigned to: that arm's
                // own report (on its way, it made this state) brings the
                // outcome with the pick's phases; a status that overtook
                // it must not end the story first.
                Some((AppleStateKind::Assigned, arm))
                    if matches!(look, AppleStateKind::Picked | AppleStateKind::Missed) && e.arm == arm =>
                {
                    false
                }
                Some((AppleStateKind::Assigned, _)) => look.is_final() || look == AppleStateKind::Assigned,
                Some(_) => true,
            };
            if applies {
                self.set_apple(e.apple, e.world_m, e.diameter_m, look, e.arm, e.reason.as_deref());
            }
        }
        self.replanned(s.replans, s.replan_last_us);
        if !self.odometry_seen {
            self.set_platform_x_m(s.platform_x_m);
        }
    }

    /// Where the platform is, from odometry (preferred over the coordinator's estimate).
    pub fn odometry(&mut self, x_m: f64) {
        self.odometry_seen = true;
        self.set_platform_x_m(x_m);
    }

    /// An arm's state: faults and halts appearing and clearing make events.
    pub fn arm_status(&mut self, s: &ArmStatus) {
        let seen = self.arms.entry(s.arm).or_default();
        let (old_fault, old_phase) = seen.status.as_ref().map_or((None, None), |o| (o.fault.clone(), Some(o.phase)));
        if let Some(o) = &seen.status {
            let step_s = s.time_s - o.time_s;
            if step_s > 0.0 && step_s <= MAX_BUSY_STEP_S && !matches!(o.phase, ArmPhase::Idle | ArmPhase::Halted) {
                seen.busy_s += step_s;
            }
        }
        if s.time_s.is_finite() && seen.first_s.is_none() {
            seen.first_s = Some(s.time_s);
        }
        seen.status = Some(s.clone());
        let arm = s.arm.0;
        if s.fault != old_fault {
            match &s.fault {
                Some(f) => self.note(EventLevel::Error, format!("arm {arm} fault: {f}")),
                None => self.note(EventLevel::Info, format!("arm {arm} fault cleared")),
            }
        }
        if s.phase == ArmPhase::Halted && old_phase != Some(ArmPhase::Halted) && s.fault.is_none() {
            self.note(EventLevel::Warn, format!("arm {arm} halted (emergency stop)"));
        } else if old_phase == Some(ArmPhase::Halted) && s.phase != ArmPhase::Halted {
            self.note(EventLevel::Info, format!("arm {arm} running again"));
        }
    }

    /// An arm appeared or went away. The first word on an arm only sets
    /// its state; changes after it make events.
    pub fn arm_alive(&mut self, arm: ArmId, alive: bool) {
        let seen = self.arms.entry(arm).or_default();
        let before = seen.alive.replace(alive);
        if before.is_some_and(|b| b != alive) {
            if alive {
                self.note(EventLevel::Info, format!("arm {} is back", arm.0));
            } else {
                self.note(EventLevel::Warn, format!("arm {} gone (liveliness lost)", arm.0));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vinebank_msg::DetectedApple;
    use vinebank_msg::samples::{self, assignment as assign};

    fn detections() -> Detections {
        Detections {
            time_s: 1.0,
            platform_x_m: 2.0,
            apples: vec![
                DetectedApple { apple: AppleId(1), position_platform_m: [0.5, 1.2, 1.5], diameter_m: 0.07 },
                DetectedApple { apple: AppleId(2), position_platform_m: [-0.5, 1.3, 2.0], diameter_m: 0.09 },
            ],
        }
    }

    #[test]
    fn detections_put_apples_in_the_row_frame_and_keep_known_ones() {
        let mut b = ViewBook::new([ArmId(0)]);
        b.detections(&detections());
        let a = b.apple(AppleId(1)).unwrap();
        assert_eq!(a.world_m, [2.5, 1.2, 1.5]);
        assert_eq!(a.look, AppleStateKind::Unassigned);
        assert!(b.take_apples_changed());
        b.assignment(&assign(0, 1, [2.5, 1.2, 1.5]));
        b.detections(&detections());
        assert_eq!(b.apple(AppleId(1)).unwrap().look, AppleStateKind::Assigned, "a re-announcement must not reset a state");
        assert_eq!(b.apples_by_look()[..2], [1, 1]);
    }

    #[test]
    fn outcomes_make_events_and_change_colour() {
        let mut b = ViewBook::new([ArmId(0), ArmId(1)]);
        b.detections(&detections());
        b.take_apples_changed();
        b.assignment(&assign(0, 1, [2.5, 1.2, 1.5]));
        let report = |apple, result| PickReport { time_s: 5.0, cycle_s: 4.0, ..samples::pick_report(0, apple, result) };
        b.pick_report(&report(1, PickResult::Picked));
        b.assignment(&assign(0, 2, [1.5, 1.3, 2.0]));
        b.pick_report(&report(2, PickResult::Missed("grasp failed".into())));
        let a = b.apple(AppleId(1)).unwrap();
        assert_eq!((a.look, a.arm), (AppleStateKind::Picked, Some(ArmId(0))));
        assert_eq!(a.label(), "apple 1 picked by arm 0");
        assert!(b.take_apples_changed());
        let ev = b.take_events();
        assert!(ev.iter().any(|e| e.level == EventLevel::Info && e.text == "arm 0 picked apple 1"), "{ev:?}");
        assert!(ev.iter().any(|e| e.level == EventLevel::Warn && e.text.contains("missed apple 2: grasp failed")), "{ev:?}");
        assert!(b.take_events().is_empty(), "events are taken once");
        // The same state again changes nothing.
        b.pick_report(&report(1, PickResult::Picked));
        assert!(!b.take_apples_changed());
        assert!(b.take_events().is_empty());
    }

    #[test]
    fn reports_count_only_from_the_assigned_arm_and_a_stale_status_never_reverts() {
        let mut b = ViewBook::new([ArmId(0), ArmId(1)]);
        b.detections(&detections());
        b.assignment(&assign(1, 1, [2.5, 1.2, 1.5]));
        let late = PickReport { cycle_s: 1.0, ..samples::pick_report(0, 1, PickResult::Failed("cancelled".into())) };
        b.take_events();
        b.pick_report(&late);
        assert_eq!(b.apple(AppleId(1)).unwrap().arm, Some(ArmId(1)), "arm 0's late report does not touch arm 1's apple");
        assert!(b.take_events().is_empty());
        b.pick_report(&PickReport { arm: ArmId(1), result: PickResult::Picked, ..late });
        // A status taken before the pick (apple 1 still assigned, apple 2 unassigned but known assigned here) changes nothing.
        b.assignment(&assign(0, 2, [1.5, 1.3, 2.0]));
        let mut s = vinebank_coordinator::Coordinator::new(
            vinebank_coordinator::CoordinatorParams::for_bank(&vinebank_config::BankConfig::embedded_default()),
            Box::new(vinebank_coordinator::GreedySoonest),
        )
        .status_report(0.0);
        let entry = |apple, state, arm| vinebank_msg::AppleEntry {
            apple: AppleId(apple),
            state,
            arm,
            reason: None,
            world_m: [1.0, 1.0, 1.0],
            diameter_m: Some(0.085),
        };
        s.apples = vec![
            entry(1, AppleStateKind::Assigned, Some(ArmId(1))),
            entry(2, AppleStateKind::Unassigned, None),
            entry(7, AppleStateKind::Unreachable, None),
        ];
        b.coordinator_book(&s);
        assert_eq!(b.apple(AppleId(1)).unwrap().look, AppleStateKind::Picked, "final stays final");
        assert_eq!(b.apple(AppleId(2)).unwrap().look, AppleStateKind::Assigned, "the status does not take an apple back");
        assert_eq!(b.apple(AppleId(2)).unwrap().diameter_m, 0.09, "a known diameter stays");
        assert_eq!(b.apple(AppleId(7)).unwrap().look, AppleStateKind::Unreachable, "an apple the traffic never showed comes in");
        // A status that overtook arm 0's report of apple 2 leaves the outcome to the report (it brings the phases).
        s.apples = vec![entry(2, AppleStateKind::Picked, Some(ArmId(0)))];
        b.take_stories();
        b.coordinator_book(&s);
        assert_eq!(b.apple(AppleId(2)).unwrap().look, AppleStateKind::Assigned, "the report is on its way");
        b.pick_report(&PickReport { arm: ArmId(0), apple: AppleId(2), result: PickResult::Picked, ..late });
        assert_eq!(b.apple(AppleId(2)).unwrap().look, AppleStateKind::Picked);
        let stories: Vec<String> = b.take_stories().into_iter().map(|l| l.text).collect();
        assert!(stories.iter().any(|t| t.contains("reports picked after")), "{stories:?}");
    }

    #[test]
    fn a_failed_pick_returns_the_apple_and_a_cancel_only_frees_its_own_arm() {
        let mut b = ViewBook::new([ArmId(0), ArmId(1)]);
        b.detections(&detections());
        b.assignment(&assign(1, 2, [1.5, 1.3, 2.0]));
        b.cancel(&Cancel { arm: ArmId(0), apple: AppleId(2), epoch: 1 });
        assert_eq!(b.apple(AppleId(2)).unwrap().look, AppleStateKind::Assigned);
        b.cancel(&Cancel { arm: ArmId(1), apple: AppleId(2), epoch: 1 });
        assert_eq!(b.apple(AppleId(2)).unwrap().look, AppleStateKind::Unassigned);
        b.assignment(&assign(1, 2, [1.5, 1.3, 2.0]));
        b.pick_report(&PickReport { cycle_s: 1.0, ..samples::pick_report(1, 2, PickResult::Failed("burst".into())) });
        assert_eq!(b.apple(AppleId(2)).unwrap().look, AppleStateKind::Unassigned);
        assert!(b.take_events().iter().any(|e| e.level == EventLevel::Error && e.text.contains("burst")));
    }

    #[test]
    fn faults_halts_and_liveliness_make_events_on_change_only() {
        let mut b = ViewBook::new([ArmId(3)]);
        let mut s = ArmStatus::synthetic(ArmId(3), 0.0, ArmPhase::Idle, None);
        b.arm_status(&s);
        assert!(b.take_events().is_empty());
        s.fault = Some("pressure burst".into());
        s.phase = ArmPhase::Halted;
        b.arm_status(&s);
        b.arm_status(&s);
        let ev = b.take_events();
        assert_eq!(ev.len(), 1, "{ev:?}");
        assert_eq!(ev[0].level, EventLevel::Error);
        b.arm_alive(ArmId(3), true);
        assert!(b.take_events().is_empty(), "the first word sets the state quietly");
        b.arm_alive(ArmId(3), false);
        b.arm_alive(ArmId(3), false);
        b.arm_alive(ArmId(3), true);
        let ev = b.take_events();
        assert_eq!(ev.iter().map(|e| e.level).collect::<Vec<_>>(), [EventLevel::Warn, EventLevel::Info]);
    }

    #[test]
    fn non_finite_positions_never_enter_the_book() {
        let mut b = ViewBook::default();
        b.set_apple(AppleId(9), [f64::NAN, 0.0, 0.0], Some(0.08), AppleStateKind::Unassigned, None, None);
        assert!(b.apple(AppleId(9)).is_none());
        b.set_apple(AppleId(9), [1.0, 1.0, 1.0], Some(f64::NAN), AppleStateKind::Unassigned, None, None);
        assert_eq!(b.apple(AppleId(9)).unwrap().diameter_m, 0.08);
        b.set_platform_x_m(f64::INFINITY);
        assert_eq!(b.platform_x_m(), 0.0);
    }

    #[test]
    fn an_apples_story_runs_from_detection_to_one_outcome_with_the_picks_phases() {
        let mut b = ViewBook::new([ArmId(0)]);
        b.detections(&detections());
        b.assignment(&assign(0, 1, [2.5, 1.2, 1.5]));
        b.pick_report(&PickReport {
            time_s: 9.0,
            cycle_s: 7.0,
            phases_s: [0.5, 3.0, 0.5, 0.5, 2.0, 0.5],
            grasp_attempts: 2,
            bound_s: 4.5,
            ..samples::pick_report(0, 1, PickResult::Picked)
        });
        // The coordinator's book says the same again: no second outcome.
        b.set_apple(AppleId(1), [2.5, 1.2, 1.5], None, AppleStateKind::Picked, Some(ArmId(0)), None);
        let story: Vec<StoryLine> = b.take_stories().into_iter().filter(|l| l.apple == AppleId(1)).collect();
        let texts: Vec<&str> = story.iter().map(|l| l.text.as_str()).collect();
        assert!(texts[0].starts_with("detected at (2.500, 1.200, 1.500) m"), "{texts:?}");
        assert_eq!(texts[1], "waiting for an arm");
        assert_eq!(texts[2], "assigned to arm 0");
        assert!(
            texts[3].contains("reports picked after 7.00 s (aim 0.50, extend 3.00") && texts[3].contains("2 grasp attempts"),
            "{texts:?}"
        );
        assert_eq!(texts[4], "outcome: picked by arm 0");
        assert_eq!(story.iter().filter(|l| l.outcome).count(), 1, "{texts:?}");
        let picks = b.take_picks();
        assert_eq!(picks.len(), 1);
        assert_eq!((picks[0].result, picks[0].cycle_s, picks[0].grasp_attempts), (AppleStateKind::Picked, 7.0, 2));
        assert!(b.take_stories().is_empty() && b.take_picks().is_empty(), "taken once");
    }

    #[test]
    fn utilisation_counts_the_time_on_picks_and_not_a_silence() {
        let mut b = ViewBook::new([ArmId(0)]);
        let mut s = ArmStatus::synthetic(ArmId(0), 0.0, ArmPhase::Idle, None);
        b.arm_status(&s);
        assert_eq!(b.arm(ArmId(0)).unwrap().utilisation(), None, "one state is no time");
        for (t, phase) in [(1.0, ArmPhase::Extend), (2.0, ArmPhase::Release), (3.0, ArmPhase::Idle), (4.0, ArmPhase::Idle)] {
            s.time_s = t;
            s.phase = phase;
            b.arm_status(&s);
        }
        // Idle 0-1, busy 1-3 (extend, release), idle 3-4.
        assert!((b.arm(ArmId(0)).unwrap().utilisation().unwrap() - 0.5).abs() < 1e-9);
        s.time_s = 5.0;
        s.phase = ArmPhase::Extend;
        b.arm_status(&s);
        s.time_s = 15.0;
        b.arm_status(&s);
        assert!((b.arm(ArmId(0)).unwrap().utilisation().unwrap() - 2.0 / 15.0).abs() < 1e-9, "a 10 s silence is not work");
    }

    #[test]
    fn replan_samples_are_taken_once_per_count() {
        let mut b = ViewBook::default();
        b.replanned(1, 12.0);
        b.replanned(1, 12.0);
        b.replanned(2, 30.0);
        assert_eq!(b.take_replan_samples_us(), [12.0, 30.0]);
        assert!(b.take_replan_samples_us().is_empty());
    }
}
