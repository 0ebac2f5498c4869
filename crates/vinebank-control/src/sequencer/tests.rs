//! The pick sequencer's phases, timeouts and outcomes on a simulated arm.

use super::*;
use nalgebra::Vector3;
use vinebank_model::PayloadLimit;

fn params() -> SequencerParams {
    SequencerParams {
        home_length_m: 0.3,
        release_length_m: 0.3,
        pressure_pa: 55_000.0,
        retract_pressure_pa: 40_000.0,
        loaded: LoadedPressure {
            limit: PayloadLimit { kg_per_psi: 0.14, reference_length_m: 1.2 },
            payload_kg: 0.75,
            margin: 1.2,
            floor_pa: 10_000.0,
            ceiling_pa: 68_947.0,
        },
        aim_tolerance_deg: 3.0,
        steer_while_growing_deg: 3.0,
        grow_before_aimed_m: 0.2,
        max_grasp_attempts: 1,
        regrasp_open_s: 0.2,
        reach_tolerance_m: 0.02,
        detach_pull_m: 0.08,
        length_tolerance_m: 0.01,
        release_open_s: 0.2,
        timeouts: PhaseTimeouts { aim_s: 2.0, extend_s: 5.0, grasp_s: 0.5, detach_s: 2.0, release_s: 6.0, retract_s: 6.0 },
    }
}

fn sensors(length_m: f64, holding: bool) -> ArmSensors {
    ArmSensors {
        tip_position_m: Some(Vector3::new(length_m, 0.0, 0.0)),
        tip_sample_fresh: true,
        steer_motor_deg: [0.0; 3],
        length_m,
        pressure_pa: 55_000.0,
        gripper_holding: holding,
        fault: None,
    }
}

const TARGET: ArmPose = ArmPose { length_m: 1.0, pitch_deg: 20.0, rotation_deg: 90.0 };

/// Drives the sequencer through a scripted arm that does what it is told at once.
fn scripted(grasp_ok: bool) -> (Vec<PickPhase>, Option<PickOutcome>) {
    let (phases, outcome, _, _) = scripted_with(params(), |_| grasp_ok);
    (phases, outcome)
}

/// As `scripted`, with parameters, a grasp that succeeds when `grasp_ok(attempt)`,
/// and the pick's record and duration.
fn scripted_with(
    params: SequencerParams,
    grasp_ok: impl Fn(u32) -> bool,
) -> (Vec<PickPhase>, Option<PickOutcome>, Option<PickRecord>, f64) {
    let mut s = PickSequencer::new(params);
    s.start(0.0, TARGET).unwrap();
    let mut phases = vec![s.phase()];
    let mut now = 0.0;
    let mut holding = false;
    let mut out = s.step(now, &sensors(0.3, false), None);
    let mut attempt = 0;
    let mut was_closed = false;
    for _ in 0..10_000 {
        now += 0.01;
        if out.setpoint.gripper_closed && !was_closed {
            attempt += 1;
        }
        was_closed = out.setpoint.gripper_closed;
        if out.setpoint.gripper_closed && grasp_ok(attempt) {
            holding = true;
        }
        if !out.setpoint.gripper_closed {
            holding = false;
        }
        let sp = out.setpoint.pose;
        let tip = ArmPose { length_m: sp.length_m, ..sp };
        let sens = ArmSensors { tip_position_m: Some(tip.to_cartesian()), ..sensors(sp.length_m, holding) };
        out = s.step(now, &sens, Some(&tip));
        if phases.last() != Some(&out.phase) {
            phases.push(out.phase);
        }
        if out.outcome.is_some() {
            return (phases, out.outcome, out.record, now);
        }
    }
    (phases, None, None, now)
}

#[test]
fn a_good_pick_walks_every_phase_and_reports_picked() {
    let (phases, outcome) = scripted(true);
    use PickPhase::*;
    assert_eq!(phases, vec![Aim, Extend, Grasp, Detach, Release, Retract, Idle]);
    assert_eq!(outcome, Some(PickOutcome::Picked));
}

#[test]
fn a_failed_grasp_retracts_and_reports_a_miss() {
    let (phases, outcome) = scripted(false);
    use PickPhase::*;
    assert_eq!(phases, vec![Aim, Extend, Grasp, Retract, Idle]);
    assert_eq!(outcome, Some(PickOutcome::Missed { reason: MissReason::GraspFailed }));
}

#[test]
fn aim_times_out_into_not_reached() {
    let mut s = PickSequencer::new(params());
    s.start(0.0, TARGET).unwrap();
    let straight = ArmPose::straight(0.3);
    let mut now = 0.0;
    let mut outcome = None;
    while now < 20.0 && outcome.is_none() {
        now += 0.01;
        outcome = s.step(now, &sensors(0.3, false), Some(&straight)).outcome;
    }
    assert_eq!(outcome, Some(PickOutcome::Missed { reason: MissReason::NotReached { phase: PickPhase::Aim } }));
    assert!(now > 2.0, "reported before the aim timeout");
}

#[test]
fn an_arm_fault_ends_the_pick_at_once() {
    let mut s = PickSequencer::new(params());
    s.start(0.0, TARGET).unwrap();
    let fault = ArmFault::Burst { pressure_pa: 2e5, limit_pa: 1.24e5 };
    let out = s.step(0.1, &ArmSensors { fault: Some(fault), ..sensors(0.3, false) }, None);
    assert_eq!(out.outcome, Some(PickOutcome::Fault { reason: PickFault::Arm(fault) }));
    assert_eq!(out.phase, PickPhase::Idle);
}

#[test]
fn busy_and_bad_targets_are_refused() {
    let mut s = PickSequencer::new(params());
    assert_eq!(s.start(0.0, ArmPose { length_m: f64::NAN, ..TARGET }), Err(SequencerError::NotFinite));
    s.start(0.0, TARGET).unwrap();
    assert_eq!(s.start(0.0, TARGET), Err(SequencerError::Busy(PickPhase::Aim)));
}

#[test]
fn abort_retracts_then_reports() {
    let mut s = PickSequencer::new(params());
    s.start(0.0, TARGET).unwrap();
    s.abort(0.5);
    assert_eq!(s.phase(), PickPhase::Retract);
    let out = s.step(0.6, &sensors(0.3, false), Some(&ArmPose::straight(0.3)));
    assert_eq!(out.outcome, Some(PickOutcome::Fault { reason: PickFault::Aborted }));
}

#[test]
fn the_phases_partition_the_pick() {
    let (_, outcome, record, ended_s) = scripted_with(params(), |_| true);
    assert_eq!(outcome, Some(PickOutcome::Picked));
    let r = record.expect("a record with the outcome");
    assert!((r.phases.total_s() - ended_s).abs() < 1e-9, "{:?} sums to {} not {ended_s}", r.phases, r.phases.total_s());
    assert!(r.phases.to_array().iter().all(|d| *d > 0.0), "every phase took time: {:?}", r.phases);
    assert_eq!(r.grasp_attempts, 1);
}

#[test]
fn a_failed_grasp_is_retried_and_the_retry_is_counted() {
    let retry = SequencerParams { max_grasp_attempts: 2, ..params() };
    let (phases, outcome, record, ended_s) = scripted_with(retry, |attempt| attempt >= 2);
    assert_eq!(outcome, Some(PickOutcome::Picked), "{phases:?}");
    let r = record.unwrap();
    assert_eq!(r.grasp_attempts, 2);
    assert!(r.phases.grasp_s > params().timeouts.grasp_s + params().regrasp_open_s - 0.02, "{:?}", r.phases);
    assert!((r.phases.total_s() - ended_s).abs() < 1e-9);
    // Out of attempts: a miss, every attempt counted.
    let (_, outcome, record, _) = scripted_with(retry, |_| false);
    assert_eq!(outcome, Some(PickOutcome::Missed { reason: MissReason::GraspFailed }));
    assert_eq!(record.unwrap().grasp_attempts, 2);
}

#[test]
fn growing_starts_before_the_aim_is_done_but_stays_short_until_aimed() {
    let p = SequencerParams { steer_while_growing_deg: 25.0, ..params() };
    let mut s = PickSequencer::new(p);
    s.start(0.0, TARGET).unwrap();
    // The tip 10 degrees off the target's pitch: growing may start, not past the safe length.
    let off = ArmPose { length_m: 0.3, pitch_deg: TARGET.pitch_deg - 10.0, rotation_deg: TARGET.rotation_deg };
    let out = s.step(0.01, &sensors(0.3, false), Some(&off));
    assert_eq!(out.phase, PickPhase::Extend);
    let out = s.step(0.02, &sensors(0.3, false), Some(&off));
    assert!((out.setpoint.pose.length_m - (p.home_length_m + p.grow_before_aimed_m)).abs() < 1e-12, "{:?}", out.setpoint);
    // Aimed: the whole length.
    let on = ArmPose { length_m: 0.4, ..TARGET };
    let out = s.step(0.03, &sensors(0.4, false), Some(&on));
    assert_eq!(out.setpoint.pose.length_m, TARGET.length_m);
    // With the old rule (aim first) the same tip stays in Aim.
    let mut strict = PickSequencer::new(params());
    strict.start(0.0, TARGET).unwrap();
    assert_eq!(strict.step(0.01, &sensors(0.3, false), Some(&off)).phase, PickPhase::Aim);
}

#[test]
fn the_detach_pull_runs_on_into_the_reel_in_and_home_is_a_length() {
    let mut s = PickSequencer::new(params());
    s.start(0.0, TARGET).unwrap();
    let at = |l: f64| ArmPose { length_m: l, ..TARGET };
    // Aimed and grown: grasp, then hold.
    let mut now = 0.0;
    for (l, holding) in [(0.3, false), (1.0, false), (1.0, true)] {
        now += 0.01;
        s.step(now, &sensors(l, holding), Some(&at(l)));
    }
    assert_eq!(s.phase(), PickPhase::Detach);
    let out = s.step(now + 0.01, &sensors(1.0, true), Some(&at(1.0)));
    assert_eq!(out.setpoint.pose.length_m, params().release_length_m, "the pull aims at the catcher, not at the pull's end");
    assert_eq!(out.setpoint.pose.pitch_deg, TARGET.pitch_deg, "along the approach line");
    // Released, and back at the home length while still bent: done.
    s.abort(now + 0.02);
    let bent = ArmPose { length_m: 0.3, pitch_deg: 30.0, rotation_deg: 90.0 };
    let out = s.step(now + 0.03, &sensors(0.3, false), Some(&bent));
    assert_eq!(out.phase, PickPhase::Idle, "home is a length: the next aim starts from the bend");
}

#[test]
fn a_held_fruit_is_not_chased_when_the_platform_drives_on() {
    let mut s = PickSequencer::new(params());
    s.start(0.0, TARGET).unwrap();
    let moved = ArmPose { rotation_deg: TARGET.rotation_deg + 20.0, ..TARGET };
    s.retarget(moved);
    assert_eq!(s.target(), Some(moved), "on the tree the fruit moves with the row");
    let at = |l: f64| ArmPose { length_m: l, ..moved };
    let mut now = 0.0;
    for (l, holding) in [(0.3, false), (1.0, false), (1.0, true)] {
        now += 0.01;
        s.step(now, &sensors(l, holding), Some(&at(l)));
    }
    assert_eq!(s.phase(), PickPhase::Detach);
    s.retarget(TARGET);
    assert_eq!(s.target(), Some(moved), "held: the way back is the way in");
}

#[test]
fn a_carried_fruit_gets_the_least_pressure_that_holds_it_and_never_more_than_the_ceiling() {
    let l = params().loaded;
    let (near, far) = (l.at_length_pa(0.4), l.at_length_pa(1.2));
    assert!(near < far, "shorter arms carry more per Pa");
    let buckle_far = l.limit.buckling_pa(l.payload_kg, 1.2);
    assert!(far >= buckle_far && far <= l.ceiling_pa, "{far} vs buckling at {buckle_far}");
    let heavy = LoadedPressure { payload_kg: 5.0, ..l };
    assert_eq!(heavy.at_length_pa(1.2), l.ceiling_pa);
    assert_eq!(l.at_length_pa(0.0), l.floor_pa.max(l.at_length_pa(0.0)));
    assert!(l.at_length_pa(0.05) >= l.floor_pa);
}

mod over_the_belts {
    use super::*;
    use vinebank_model::{ArmMount, CatchSurface, Catcher, PickTimeModel, ReleasePlanner, Workspace};

    /// A level arm facing the canopy from (0, 0.45, 1.25), the belt 0.6 m
    /// under it, reaching to 5 cm short of the canopy face at y = 1.05.
    fn planner() -> ReleasePlanner {
        let belt = CatchSurface { z_m: 0.65, x_m: [-2.0, 2.0], y_m: [0.45, 1.0] };
        ReleasePlanner {
            mount: ArmMount::new([0.0, 0.45, 1.25], 90.0, 0.0, 0.0),
            catcher: Catcher::new(&[belt], 0.3),
            workspace: Workspace { min_reach_m: 0.3, max_reach_m: 1.2, max_pitch_deg: 60.0 },
            speeds: speeds(),
            payload_kg: 0.75,
        }
    }

    /// The shipped arm's speed laws (config/arm.toml), as a bank's planner has them.
    fn speeds() -> PickTimeModel {
        vinebank_config::ArmConfig::embedded_default().pick_time_model()
    }

    fn target_at(platform: [f64; 3]) -> ArmPose {
        ArmPose::from_cartesian(&planner().mount.to_arm(&Vector3::from(platform)))
    }

    struct Run {
        phases: Vec<PickPhase>,
        outcome: Option<PickOutcome>,
        /// The tip (arm frame) when the gripper opened on the fruit.
        opened_at: Option<Vector3<f64>>,
        sequencer: PickSequencer,
    }

    /// A pick of `target` on a scripted arm whose tip is where it is told at once.
    fn pick(target: ArmPose) -> Run {
        let mut s = PickSequencer::new(params()).with_catcher(planner());
        s.start(0.0, target).unwrap();
        let mut phases = vec![s.phase()];
        let (mut now, mut holding, mut opened_at) = (0.0, false, None);
        let mut out = s.step(now, &sensors(0.3, false), None);
        for _ in 0..10_000 {
            now += 0.01;
            let sp = out.setpoint.pose;
            if out.setpoint.gripper_closed && out.phase == PickPhase::Grasp {
                holding = true;
            }
            if !out.setpoint.gripper_closed && holding {
                holding = false;
                opened_at = Some(sp.to_cartesian());
            }
            let sens = ArmSensors { tip_position_m: Some(sp.to_cartesian()), ..sensors(sp.length_m, holding) };
            out = s.step(now, &sens, Some(&sp));
            if phases.last() != Some(&out.phase) {
                phases.push(out.phase);
            }
            if out.outcome.is_some() {
                return Run { phases, outcome: out.outcome, opened_at, sequencer: s };
            }
        }
        Run { phases, outcome: None, opened_at, sequencer: s }
    }

    #[test]
    fn the_fruit_is_let_go_over_the_belt_within_the_drop_and_the_arm_is_free_there() {
        use PickPhase::*;
        let planner = planner();
        for platform in [[0.0, 1.3, 0.75], [0.2, 1.5, 1.25], [-0.3, 1.4, 1.9]] {
            let run = pick(target_at(platform));
            assert_eq!(run.outcome, Some(PickOutcome::Picked), "{platform:?}");
            assert_eq!(run.phases, vec![Aim, Extend, Grasp, Detach, Release, Retract], "reported on leaving Release: {platform:?}");
            let at = run.opened_at.expect("the gripper opened");
            assert!(planner.may_release_at(&at), "{platform:?}: let go at {at:?}, over no padding within 0.3 m");
            assert!(at.norm() > 0.5, "{platform:?}: let go {:.2} m out, not reeled to the collar", at.norm());
            assert!(run.sequencer.can_start(), "free for the next pick from where it is");
        }
    }

    #[test]
    fn a_fruit_held_high_is_lowered_before_it_is_let_go() {
        let run = pick(target_at([0.0, 1.4, 1.9]));
        let plan = run.sequencer.release_plan().expect("a release over the belt");
        assert_ne!(plan.on_line, plan.release, "lowered: {plan:?}");
        let at = planner().mount.to_platform(&run.opened_at.expect("opened"));
        assert!(at.z <= 0.65 + 0.3 && at.z > 0.65, "fell at most 0.3 m: {at:?}");
    }

    #[test]
    fn the_next_pick_starts_where_the_last_let_go_and_going_home_reports_nothing() {
        let mut run = pick(target_at([0.0, 1.3, 0.75]));
        let s = &mut run.sequencer;
        // Left alone, it goes home without a second report.
        let mut now = 100.0;
        let mut length = 0.7;
        let mut outcomes = 0;
        for _ in 0..2000 {
            now += 0.01;
            let out = s.step(now, &sensors(length, false), None);
            length = out.setpoint.pose.length_m;
            outcomes += usize::from(out.outcome.is_some());
        }
        assert_eq!((s.phase(), outcomes), (PickPhase::Idle, 0));
        // Mid-way home, a next pick is taken at once.
        let mut again = pick(target_at([0.0, 1.3, 0.75]));
        again.sequencer.start(50.0, TARGET).expect("taken while going home");
        assert_eq!(again.sequencer.phase(), PickPhase::Aim);
        assert_eq!(again.sequencer.start(50.1, TARGET), Err(SequencerError::Busy(PickPhase::Aim)));
    }

    #[test]
    fn a_miss_over_the_belts_still_reports_only_once_home() {
        let mut s = PickSequencer::new(params()).with_catcher(planner());
        s.start(0.0, target_at([0.0, 1.3, 0.75])).unwrap();
        s.abort(0.1);
        assert!(!s.can_start(), "an aborted pick is not free until home");
    }
}
