//! The Rerun view, read back through Rerun's own decoder: a simulation's
//! recording, a recording made by `vinebank record` of a bank of processes
//! over Zenoh (loopback, own router on a free port), and what a recorder
//! killed with SIGKILL leaves behind.

// Its helpers unwrap what a harvest just wrote: a panic there is the failure.
#![allow(clippy::unwrap_used)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;
use std::time::Duration;
use vinebank_tests::deployment::{Deployment, wait_until};
use vinebank_tests::rrd::{self, Recording};
use vinebank_tests::vinebank_bin;

static ONE_BANK_AT_A_TIME: Mutex<()> = Mutex::new(());

fn lock() -> std::sync::MutexGuard<'static, ()> {
    ONE_BANK_AT_A_TIME.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// The apple states, in the recording's class-id order (docs/reference/entity-paths.md).
const STATES: [&str; 7] = vinebank_msg::AppleStateKind::NAMES;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../config").join(name)
}

/// Every documented entity path with the archetype it must hold (docs/reference/entity-paths.md).
fn check_documented_paths(r: &Recording, arms: &[u16]) {
    for (path, archetype) in [
        ("platform", "Transform3D"),
        ("platform", "Boxes3D"),
        ("bank", "Transform3D"),
        ("orchard/canopy", "Boxes3D"),
        ("orchard/canopy/trunks", "LineStrips3D"),
        ("orchard/path", "LineStrips3D"),
        ("orchard/apples", "Points3D"),
        ("orchard/apples", "AnnotationContext"),
        ("events", "TextLog"),
        ("coordinator/replan_us", "Scalars"),
    ] {
        r.expect(path, archetype);
    }
    for s in STATES {
        r.expect(&format!("coordinator/apples/{s}"), "Scalars");
    }
    for a in arms {
        for (part, archetype) in [
            ("base", "Arrows3D"),
            ("cone", "LineStrips3D"),
            ("cone/gravity_band", "LineStrips3D"),
            ("body", "LineStrips3D"),
            ("target", "LineStrips3D"),
            ("phase", "StateChange"),
        ] {
            r.expect(&format!("bank/arm/{a}/{part}"), archetype);
        }
        for series in [
            "length_m/setpoint",
            "length_m/actual",
            "pitch_deg/setpoint",
            "pitch_deg/actual",
            "rotation_deg/setpoint",
            "rotation_deg/actual",
            "motor_deg/m1",
            "motor_deg/m2",
            "motor_deg/m3",
            "pressure_kpa",
        ] {
            r.expect(&format!("bank/arm/{a}/{series}"), "Scalars");
        }
        // One body per arm: the curve and its collar direction.
        assert_eq!(r.latest_strip_count(&format!("bank/arm/{a}/body")), 2, "arm {a}'s body");
    }
    let bodies: Vec<&String> = r.entities.keys().filter(|p| p.starts_with("bank/arm/") && p.ends_with("/body")).collect();
    assert_eq!(bodies.len(), arms.len(), "one body per arm: {bodies:?}");
    assert!(r.blueprint_chunks > 0, "the blueprint travels with the recording");
}

/// Apples per state in the last `orchard/apples` row.
fn final_states(r: &Recording, timeline: &'static str) -> BTreeMap<&'static str, usize> {
    let ids = r.latest_class_ids("orchard/apples", timeline);
    let mut n: BTreeMap<&'static str, usize> = STATES.iter().map(|s| (*s, 0)).collect();
    for id in ids {
        *n.get_mut(STATES[usize::from(id)]).expect("a known class id") += 1;
    }
    n
}

#[test]
fn a_simulations_recording_holds_the_documented_view_and_the_final_apple_states() {
    let dir = tempfile::tempdir().unwrap();
    let (rrd_path, report_path) = (dir.path().join("sim.rrd"), dir.path().join("report.json"));
    let log_path = dir.path().join("harvest.csv");
    let out = Command::new(vinebank_bin())
        .args(["sim", "--quiet", "--config"])
        .arg(fixture("bank-3-small.toml"))
        .arg("--rrd")
        .arg(&rrd_path)
        .arg("--report")
        .arg(&report_path)
        .arg("--harvest-log")
        .arg(&log_path)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&report_path).unwrap()).unwrap();
    let r = rrd::load(&rrd_path);
    assert_eq!(r.tail_error, None, "a finished recording decodes to its end");
    check_documented_paths(&r, &[0, 1, 2]);
    assert!(r.entity("bank/arm/0/body").timelines.contains("sim_time"), "a simulation is on sim_time");
    assert!(!r.entities.values().any(|e| e.timelines.contains("time")), "a simulation has no wall-clock time line");

    let n = final_states(&r, "sim_time");
    let want = |k: &str| usize::try_from(report[k].as_u64().unwrap()).unwrap();
    assert_eq!(n.values().sum::<usize>(), want("apples_detected"), "every detected apple is drawn: {n:?} vs {report}");
    assert_eq!(n["picked"], want("apples_picked"), "{n:?} vs {report}");
    assert_eq!(n["missed"], want("apples_missed"), "{n:?} vs {report}");
    assert_eq!(n["failed"], want("apples_failed"), "{n:?} vs {report}");
    assert_eq!(n["unreachable"], want("apples_unreachable"), "{n:?} vs {report}");
    assert_eq!(n["expired"], want("apples_never_reached"), "{n:?} vs {report}");
    assert!(n["picked"] > 0, "the small row has picks: {report}");
    // Each pick is a text event.
    let picks = r.texts("events").iter().filter(|t| t.contains(" picked apple ")).count();
    assert_eq!(picks, n["picked"], "one 'picked' event per picked apple");
    // Frames at the display rate (30 Hz of simulated time), not the control rate (1 kHz).
    let sim_s = report["sim_duration_s"].as_f64().unwrap();
    let frames = r.distinct_times("sim_time") as f64;
    assert!(frames <= sim_s * 30.0 + 3.0 && frames >= sim_s * 15.0, "{frames} distinct frame times for {sim_s} s");

    check_series_tell_the_truth(&r, "sim_time", DISPLAY_FRAME_NS);
    assert_eq!(check_apple_stories(&r, "sim_time"), n["picked"]);
    let picks = check_pick_phases(&r, "sim_time", &[0, 1, 2]);
    assert!(picks >= n["picked"] + n["missed"], "every pick that ended an apple is plotted: {picks}");
    check_harvest_log(&log_path, &report);
    // The pick-phase timeline follows the recording's whole time range (live too).
    let linked = r.blueprint_entities.iter().filter(|(p, c)| p.ends_with("/TimeAxis") && c.contains("TimeAxis:link")).count();
    assert!(
        linked >= 1,
        "the state timeline's time axis is linked to the global range: {:?}",
        r.blueprint_entities.keys().collect::<Vec<_>>()
    );
}

fn spawn_record(d: &mut Deployment, name: &str, rrd_path: &Path, extra: &[&str]) {
    let mut args = vec!["record", "--rrd", rrd_path.to_str().unwrap()];
    args.extend_from_slice(extra);
    d.spawn(name, &args);
}

#[test]
fn record_of_a_bank_of_processes_holds_the_same_view() {
    let _one = lock();
    let mut d = Deployment::new("bank-3-small.toml", "");
    d.start_router();
    let rrd_path = d.file("live.rrd");
    spawn_record(&mut d, "record", &rrd_path, &["--exit-when-done"]);
    // The recorder hears the bank from its first message: a pick finished
    // before it joined would be in the book but not in the recording.
    wait_until(Duration::from_secs(60), "the recorder to join", || d.log("record").contains("recording bank").then_some(()));
    d.start_bank(&[0, 1, 2]);
    let s = d.wait_for_coordinator(Duration::from_secs(240), "the harvest to finish", |s| s.finished.then(|| s.clone()));
    // The recorder stops by itself once the coordinator says the harvest is over.
    let status = d.wait_exit("record", Duration::from_secs(30));
    assert!(status.is_some_and(|s| s.success()), "the recorder exits by itself, cleanly: {status:?}\n{}", d.log("record"));
    assert!(d.log("record").contains("vinebank record:"), "{}", d.log("record"));
    let r = rrd::load(&rrd_path);
    assert_eq!(r.tail_error, None, "{}", d.log("record"));
    check_documented_paths(&r, &[0, 1, 2]);
    assert!(r.entity("bank/arm/0/body").timelines.contains("time"), "a live recording is on wall-clock time");
    let n = final_states(&r, "time");
    // The coordinator's book now (closed: the recorder waited for that).
    let last = d.coordinator_status().unwrap_or(s);
    let mut want: BTreeMap<&str, usize> = STATES.iter().map(|k| (*k, 0)).collect();
    for a in &last.apples {
        *want.get_mut(a.state.name()).unwrap() += 1;
    }
    assert_eq!(n, want, "the recording's last apples vs the coordinator's book\n{}", d.log("record"));
    assert!(n["picked"] > 0);
    check_series_tell_the_truth(&r, "time", DISPLAY_FRAME_NS);
    assert_eq!(check_apple_stories(&r, "time"), n["picked"]);
    check_pick_phases(&r, "time", &[0, 1, 2]);
    // The deployed coordinator wrote its harvest log when the harvest finished (before the recorder saw the closed
    // book), and again at exit; it holds the same book.
    assert!(d.file("harvest.csv").exists(), "written when the harvest finished\n{}", d.log("coordinator"));
    assert!(d.terminate("coordinator"), "{}", d.log("coordinator"));
    let log = std::fs::read_to_string(d.file("harvest.csv")).unwrap_or_else(|e| panic!("{e}\n{}", d.log("coordinator")));
    let header: Vec<&str> = log.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|c| *c == "outcome").unwrap();
    let mut logged: BTreeMap<&str, usize> = STATES.iter().map(|k| (*k, 0)).collect();
    for l in log.lines().skip(1) {
        let outcome = l.split(',').nth(col).unwrap();
        *logged.get_mut(outcome).unwrap_or_else(|| panic!("unknown outcome in {l}")) += 1;
    }
    assert_eq!(logged, want, "the harvest log vs the coordinator's book");
    assert!(d.file("harvest-trees.csv").exists(), "the per-tree summary sits beside it");
    assert!(r.texts("events").iter().any(|t| t.contains(" picked apple ")), "pick outcomes are text events");
}

#[test]
fn a_recorder_killed_with_sigkill_leaves_a_file_that_loads_to_its_last_flush() {
    let _one = lock();
    let mut d = Deployment::new("bank-3-small.toml", "");
    d.start_router();
    d.spawn("scene", &["scene"]);
    d.spawn("coordinator", &["coordinator"]);
    let rrd_path = d.file("killed.rrd");
    spawn_record(&mut d, "record", &rrd_path, &["--flush-s", "0.3"]);
    // "record: flushed N frames up to t=T (D dropped)"
    let flushed = |log: &str| -> Option<(u64, f64)> {
        log.lines()
            .rev()
            .filter_map(|l| l.strip_prefix("record: flushed "))
            .filter_map(|l| {
                let (n, rest) = l.split_once(" frames up to t=")?;
                Some((n.parse().ok()?, rest.split(' ').next()?.parse().ok()?))
            })
            .next()
    };
    let (frames, last_t) =
        wait_until(Duration::from_secs(60), "the recorder to flush 60 frames", || flushed(&d.log("record")).filter(|(n, _)| *n >= 60));
    d.kill("record");
    let r = rrd::load(&rrd_path);
    assert!(r.entities.contains_key("orchard/canopy"), "the scenery reached the file");
    // Everything up to the last flush we saw is there (a tail after it may be cut).
    let newest_s = r.max_time_s("coordinator/apples/unassigned", "time").expect("apple counts in the file");
    assert!(newest_s >= last_t - 1e-3, "the file ends at t={newest_s:.3}, the recorder had flushed {frames} frames up to t={last_t:.3}");
}

/// A viewer (here: a sink that takes nothing until told) that stalls the
/// writer must not stall the listener: frames are dropped and counted, and
/// every message is still folded in.
#[test]
fn a_stalled_sink_drops_frames_and_loses_no_traffic() {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};
    use vinebank_msg::{ArmId, ArmPhase, ArmStatus, Message, encode};
    use vinebank_transport::Transport;
    use vinebank_zenoh::{ZenohTransport, free_port, loopback_config};

    let bank = vinebank_config::BankConfig::embedded_default();
    let name = format!("stall-{}", std::process::id());
    let (pr, pp) = (free_port().unwrap(), free_port().unwrap());
    let mut recorder_side = ZenohTransport::open(loopback_config(pr, &[]).unwrap(), &name).unwrap();
    let mut publisher = ZenohTransport::open(loopback_config(pp, &[pr]).unwrap(), &name).unwrap();
    let recorder_zid = recorder_side.zid();

    let stalled = Arc::new(AtomicBool::new(false));
    let gate = Arc::clone(&stalled);
    let (rec, _storage) = rerun::RecordingStreamBuilder::new("stall-test").memory().unwrap();
    rec.set_sink(Box::new(rerun::sink::CallbackSink::new(move |_msgs| {
        // The stalled viewer: while stalled, it takes nothing.
        while gate.load(Ordering::Acquire) {
            std::thread::sleep(Duration::from_millis(5));
        }
    })));
    let view = vinebank_view::BankView::with_stream(rec, &bank, vinebank_view::ViewClock::Wall).unwrap();
    view.stream().flush_blocking().unwrap();
    stalled.store(true, Ordering::Release);
    let stop = vinebank_node::StopFlag::new();
    let opts = vinebank_view::RecordOptions { frame_period_s: 0.005, flush_period_s: 0.05, queue_frames: 4, ..Default::default() };
    let (stop2, bank2) = (stop.clone(), bank.clone());
    let recorder =
        std::thread::spawn(move || vinebank_view::run_recorder(&mut recorder_side, &bank2, view, &opts, &stop2, Box::new(|_| {})));

    let topic = Message::ArmStatus(ArmStatus::synthetic(ArmId(0), 0.0, ArmPhase::Idle, None)).topic();
    wait_until(Duration::from_secs(10), "the recorder to subscribe", || publisher.has_subscribers(&topic).unwrap().then_some(()));
    let sent = 400u32;
    for i in 0..sent {
        let m = Message::ArmStatus(ArmStatus::synthetic(ArmId(0), f64::from(i) * 0.01, ArmPhase::Idle, None));
        publisher.publish(&m.topic(), &encode(&m)).unwrap();
        std::thread::sleep(Duration::from_millis(2));
    }
    assert!(publisher.barrier(&recorder_zid, Duration::from_secs(5)).unwrap(), "every message reached the recorder's session");
    stop.stop();
    stalled.store(false, Ordering::Release);
    let s = recorder.join().unwrap().unwrap();
    assert_eq!(s.messages, u64::from(sent), "no message lost while the sink was stalled: {s:?}");
    assert!(s.frames_dropped > 10, "a stalled sink drops frames instead of blocking the listener: {s:?}");
}

/// A display frame of the recordings (30 Hz), ns.
const DISPLAY_FRAME_NS: i64 = 1_000_000_000 / 30;

/// Where `series` draws a line across a stretch with no samples: two
/// consecutive samples more than three display frames apart whose values
/// differ, with no break (a NaN) between them. Returns (from s, value, to s, value).
fn unsampled_ramps(series: &[(i64, f64)], frame_ns: i64) -> Vec<(f64, f64, f64, f64)> {
    series
        .windows(2)
        .filter(|w| {
            let ((t0, v0), (t1, v1)) = (w[0], w[1]);
            t1 - t0 > 3 * frame_ns && v0.is_finite() && v1.is_finite() && v0 != v1
        })
        .map(|w| (w[0].0 as f64 * 1e-9, w[0].1, w[1].0 as f64 * 1e-9, w[1].1))
        .collect()
}

#[test]
fn the_gap_rule_finds_a_ramp_and_accepts_runs_and_breaks() {
    let f = DISPLAY_FRAME_NS;
    assert_eq!(unsampled_ramps(&[(0, 1.0), (f, 1.0), (10 * f, 1.0), (11 * f, 2.0)], f).len(), 0, "a held run, then a step");
    assert_eq!(unsampled_ramps(&[(0, 1.0), (10 * f, 2.0)], f).len(), 1, "a line across ten unsampled frames");
    assert_eq!(unsampled_ramps(&[(0, 1.0), (5 * f, f64::NAN), (10 * f, 2.0)], f).len(), 0, "a break");
}

/// Series lines that draw no line across an unsampled stretch, set points
/// and counts drawn as steps and never averaged (a jump averaged over a
/// pixel with its neighbours turns into a slope when zoomed out).
fn check_series_tell_the_truth(r: &Recording, timeline: &'static str, frame_ns: i64) {
    use rerun::components::{AggregationPolicy, InterpolationMode};
    let lines: Vec<String> = r.scalar_paths(timeline).into_iter().filter(|p| r.entity(p).archetypes.contains("SeriesLines")).collect();
    assert!(lines.len() > 10, "{lines:?}");
    let mut bad = Vec::new();
    for p in &lines {
        let ramps = unsampled_ramps(&r.scalar_series(p, timeline), frame_ns);
        if !ramps.is_empty() {
            bad.push(format!("{p}: {} lines across unsampled stretches, first {:?}", ramps.len(), &ramps[..ramps.len().min(3)]));
        }
        if p.ends_with("/setpoint") || p.starts_with("coordinator/apples/") {
            let modes: Vec<InterpolationMode> = r.static_values(p, "SeriesLines:interpolation_mode");
            let policies: Vec<AggregationPolicy> = r.static_values(p, "SeriesLines:aggregation_policy");
            if modes != [InterpolationMode::StepAfter] || policies != [AggregationPolicy::Off] {
                bad.push(format!("{p}: drawn {modes:?} with aggregation {policies:?}, not as steps"));
            }
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// Every apple has its own entity whose story ends in the state the
/// batch shows, with exactly one outcome.
fn check_apple_stories(r: &Recording, timeline: &'static str) -> usize {
    let batch = r.latest_class_ids("orchard/apples", timeline);
    let apples: Vec<&String> = r.entities.keys().filter(|p| p.starts_with("orchard/apple/")).collect();
    assert_eq!(apples.len(), batch.len(), "one entity per apple drawn");
    let mut final_states: BTreeMap<&'static str, usize> = BTreeMap::new();
    for p in apples {
        let ids = r.latest_class_ids(p, timeline);
        assert_eq!(ids.len(), 1, "{p} is one point");
        let state = STATES[usize::from(ids[0])];
        *final_states.entry(state).or_default() += 1;
        let lines = r.texts(p);
        let outcomes: Vec<&String> = lines.iter().filter(|t| t.starts_with(vinebank_view::OUTCOME_PREFIX)).collect();
        assert_eq!(outcomes.len(), 1, "{p}: one outcome in {lines:#?}");
        assert!(
            outcomes[0][vinebank_view::OUTCOME_PREFIX.len()..].starts_with(if state == "failed" { "given up" } else { state }),
            "{p}: {outcomes:?} vs {state}"
        );
        assert_eq!(lines.last(), Some(outcomes[0]), "{p}: the outcome ends the story: {lines:#?}");
        assert!(lines[0].starts_with("detected at "), "{p}: the story starts at the detection: {lines:#?}");
        if state == "picked" {
            assert!(lines.iter().any(|t| t.starts_with("assigned to arm ")), "{p}: {lines:#?}");
            assert!(
                lines.iter().any(|t| t.contains(" reports picked after ") && t.contains("extend ")),
                "{p}: the pick's phases: {lines:#?}"
            );
        }
        let docs = r.documents(p);
        let last = docs.last().unwrap_or_else(|| panic!("{p} has no story document"));
        assert!(last.contains(outcomes[0].as_str()), "{p}: the document holds the whole story: {last}");
    }
    final_states.get("picked").copied().unwrap_or(0)
}

/// Each arm's per-pick phases sum to that pick's cycle, which its
/// physical bound never exceeds; returns the picks seen.
fn check_pick_phases(r: &Recording, timeline: &'static str, arms: &[u16]) -> usize {
    let mut picks = 0;
    for a in arms {
        for (t, row) in r.scalar_rows(&format!("bank/arm/{a}/pick_s"), timeline) {
            // aim, extend, grasp, detach, release, retract, cycle, bound (docs/reference/entity-paths.md).
            assert_eq!(row.len(), 8, "arm {a} at {t} ns: {row:?}");
            let sum: f64 = row[..6].iter().sum();
            assert!((sum - row[6]).abs() < 1e-6, "arm {a} pick at {t} ns: phases sum to {sum}, cycle {}", row[6]);
            assert!(row[7].is_nan() || row[7] <= row[6] + 1e-9, "arm {a} at {t} ns: bound {} above the cycle {}", row[7], row[6]);
            picks += 1;
        }
    }
    picks
}

/// The harvest log and its per-tree summary agree with the report.
fn check_harvest_log(path: &Path, report: &serde_json::Value) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    for col in ["apple", "tree", "x_m", "y_m", "z_m", "outcome", "arm", "attempts", "detected_s", "finished_s", "reason"] {
        assert!(header.contains(&col), "{col} missing from {header:?}");
    }
    let outcome_col = header.iter().position(|c| *c == "outcome").unwrap();
    let attempts_col = header.iter().position(|c| *c == "attempts").unwrap();
    let mut n: BTreeMap<String, usize> = BTreeMap::new();
    let mut rows = 0;
    for l in lines {
        // No field before `reason` (the last) is quoted.
        let f: Vec<&str> = l.split(',').collect();
        *n.entry(f[outcome_col].to_owned()).or_default() += 1;
        if f[outcome_col] == "picked" {
            assert!(f[attempts_col].parse::<u32>().unwrap() >= 1, "{l}");
        }
        rows += 1;
    }
    let want = |k: &str| usize::try_from(report[k].as_u64().unwrap()).unwrap();
    assert_eq!(rows, want("apples_detected"), "one row per detected apple");
    assert_eq!(n.get("picked").copied().unwrap_or(0), want("apples_picked"), "{n:?}");
    assert_eq!(n.get("missed").copied().unwrap_or(0), want("apples_missed"), "{n:?}");
    assert_eq!(n.get("unreachable").copied().unwrap_or(0), want("apples_unreachable"), "{n:?}");
    assert_eq!(n.get("expired").copied().unwrap_or(0), want("apples_never_reached"), "{n:?}");
    let trees = std::fs::read_to_string(path.with_file_name(format!("{}-trees.csv", path.file_stem().unwrap().to_string_lossy()))).unwrap();
    let mut t = trees.lines();
    let th: Vec<&str> = t.next().unwrap().split(',').collect();
    let picked_col = th.iter().position(|c| *c == "picked").unwrap();
    let picked: usize = t.map(|l| l.split(',').nth(picked_col).unwrap().parse::<usize>().unwrap()).sum();
    assert!(
        picked <= want("apples_picked") && picked + 5 >= want("apples_picked"),
        "trees hold the picks ({picked} of {})",
        want("apples_picked")
    );
}

/// `bench plan --rrd`: every run of every policy in one recording, each
/// under its own root with its summary, which agrees with what was drawn.
#[test]
fn plan_bench_records_the_runs_side_by_side_with_their_summaries() {
    let dir = tempfile::tempdir().unwrap();
    let rrd_path = dir.path().join("runs.rrd");
    let out = Command::new(vinebank_bin())
        .args(["bench", "plan", "--scenes", "2", "--rrd-scenes", "1", "--rrd-rate-hz", "5", "--config"])
        .arg(fixture("bank-3-small.toml"))
        .arg("--rrd")
        .arg(&rrd_path)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let r = rrd::load(&rrd_path);
    assert_eq!(r.tail_error, None);
    let roots: std::collections::BTreeSet<&str> =
        r.entities.keys().filter_map(|p| p.strip_prefix("runs/")).filter_map(|p| p.split('/').next()).collect();
    assert_eq!(roots.into_iter().collect::<Vec<_>>(), ["greedy-100", "hungarian-100", "lookahead-100"], "one scene per policy recorded");
    for policy in ["greedy", "hungarian", "lookahead"] {
        let root = format!("runs/{policy}-100");
        r.expect(&format!("{root}/orchard/apples"), "Points3D");
        r.expect(&format!("{root}/bank/arm/0/body"), "LineStrips3D");
        r.expect(&format!("{root}/coordinator/apples/picked"), "Scalars");
        r.expect(&format!("{root}/bank/arm/0/utilisation_pct"), "Scalars");
        let picked = r.latest_class_ids(&format!("{root}/orchard/apples"), "sim_time").iter().filter(|c| **c == 2).count();
        let docs = r.documents(&format!("{root}/summary"));
        assert_eq!(docs.len(), 1, "{root}: one summary");
        assert!(docs[0].contains(&format!("**{policy}**, seed 100")), "{}", docs[0]);
        assert!(
            docs[0].contains(&format!("picked **{picked}** apples, ")),
            "{root}: the summary counts what was drawn ({picked}): {}",
            docs[0]
        );
        for key in ["apples per hour", "gap to bound"] {
            assert!(docs[0].contains(key), "{}", docs[0]);
        }
    }
    // Three 3D views, each following its own platform.
    let eyes =
        r.blueprint_entities.iter().filter(|(p, c)| p.ends_with("/EyeControls3D") && c.contains("EyeControls3D:tracking_entity")).count();
    assert_eq!(eyes, 3, "{:?}", r.blueprint_entities.keys().collect::<Vec<_>>());
}
