//! Real arms end to end through the serial path: each arm's board is the
//! firmware emulator on a pseudo-terminal (`vinebank emulator`), each agent
//! drives it with `--driver serial:<pty>` and sees its tip only through the
//! tracker's samples on the bus, never the scene's truth; the rest of the
//! bank (router, coordinator, scene) is as in `deploy.rs`.
//!
//! These tests run one at a time (each is a whole bank on two cores).

use std::sync::Mutex;
use std::time::Duration;
use vinebank_msg::{AppleStateKind, ArmPhase, ArmStatusReport, DriverReport};
use vinebank_tests::deployment::{Deployment, wait_until};

static ONE_BANK_AT_A_TIME: Mutex<()> = Mutex::new(());

fn lock() -> std::sync::MutexGuard<'static, ()> {
    ONE_BANK_AT_A_TIME.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

const ARMS: [u16; 3] = [0, 1, 2];

fn driver(s: &ArmStatusReport) -> &DriverReport {
    s.driver.as_ref().unwrap_or_else(|| panic!("arm {} reports no driver: {s:?}", s.arm.0))
}

/// Router, coordinator and scene, then `arms` on emulated boards (each
/// with its own emulator settings).
fn bank_on_boards(d: &mut Deployment, arms: &[(u16, &[&str])]) {
    d.start_router();
    d.start_bank(&[]);
    for (arm, emulator_args) in arms {
        d.start_serial_arm(*arm, emulator_args, "");
    }
}

#[test]
fn three_arms_on_emulated_boards_harvest_the_small_scene_through_the_serial_path() {
    let _one = lock();
    let mut d = Deployment::new("bank-3-small.toml", "");
    // Arm 2 has no tracker: its agent estimates the tip from the encoders.
    bank_on_boards(&mut d, &[(0, &[][..]), (1, &[][..]), (2, &["--no-tracker"][..])]);
    let s = d.wait_for_coordinator(Duration::from_secs(180), "the harvest to finish", |s| s.finished.then(|| s.clone()));
    let arms: Vec<ArmStatusReport> = ARMS.iter().map(|&a| wait_until(Duration::from_secs(10), "arm status", || d.arm_status(a))).collect();
    assert!(d.terminate("scene"), "the scene stops cleanly\n{}", d.logs());
    d.check_book(&s);
    let picked = s.count(AppleStateKind::Picked);
    assert!(picked >= 4, "only {picked} picked through the serial path: {s:?}");
    for a in &arms {
        let r = driver(a);
        assert_eq!(r.link, "open", "{r:?}");
        let source = if a.arm.0 == 2 { "encoders" } else { "tracker" };
        assert_eq!(r.tip_source, source, "arm {}: {r:?}", a.arm.0);
        assert!(r.frames_in > 1000 && r.corrupt_frames == 0 && r.silences == 0 && r.io_errors == 0, "a clean link: {r:?}");
        // The board answers each command; the agent reads it at its next
        // period, so a round trip as the agent sees it is one link period.
        let p50 = r.round_trip_p50_ms.expect("round trips timed");
        assert!(p50 <= 10.5, "round trip p50 {p50} ms at a 200 Hz link: {r:?}");
        println!(
            "arm {} (tip from {}): {} picks; link {} frames in, round trip p50 {:.2} ms max {:.2} ms; {} tip samples; period jitter p50 {:.0} us p99 {:.0} us",
            a.arm.0,
            r.tip_source,
            a.picks,
            r.frames_in,
            p50,
            r.round_trip_max_ms.unwrap_or(f64::NAN),
            r.tip_samples,
            a.timing.jitter_p50_us,
            a.timing.jitter_p99_us
        );
    }
    println!("serial harvest: {} apples, by state {:?}", s.apples.len(), s.apples_by_state);
}

#[test]
fn a_stalled_a_reset_and_a_noisy_board_are_each_detected_and_the_harvest_keeps_its_guarantees() {
    let _one = lock();
    let mut d = Deployment::new("bank-3-small.toml", "");
    // Arm 0's board stalls 2 s mid-harvest, arm 1's restarts, arm 2's link
    // loses and corrupts one byte in 500 each way.
    let stall: &[&str] = &["--stall-at", "12", "--stall-for", "2"];
    let reset: &[&str] = &["--reset-at", "12"];
    let noisy: &[&str] = &["--drop-bytes", "0.002", "--corrupt-bytes", "0.002"];
    bank_on_boards(&mut d, &[(0, stall), (1, reset), (2, noisy)]);
    // Each fault is reported in the arm's status once it has happened.
    let stalled = wait_until(Duration::from_secs(60), "arm 0's stall seen", || d.arm_status(0).filter(|s| driver(s).silences >= 1));
    let reset_seen = wait_until(Duration::from_secs(60), "arm 1's reset seen", || d.arm_status(1).filter(|s| driver(s).board_resets >= 1));
    let s = d.wait_for_coordinator(Duration::from_secs(240), "the harvest to finish", |s| s.finished.then(|| s.clone()));
    let noisy_arm = wait_until(Duration::from_secs(10), "arm 2's status", || d.arm_status(2));
    let after_stall = wait_until(Duration::from_secs(10), "arm 0's status", || d.arm_status(0));
    assert!(d.terminate("scene"), "the scene stops cleanly\n{}", d.logs());
    d.check_book(&s);

    assert_eq!(driver(&stalled).silences, 1, "one stall, one silence: {:?}", driver(&stalled));
    assert_eq!(driver(&after_stall).link, "open", "the stalled board is driven again: {:?}", driver(&after_stall));
    assert_ne!(after_stall.phase, ArmPhase::Halted, "{after_stall:?}");
    assert_eq!(driver(&reset_seen).board_resets, 1, "{:?}", driver(&reset_seen));
    let n = driver(&noisy_arm);
    assert!(n.corrupt_frames > 0, "corrupt frames are counted: {n:?}");
    assert!(n.frames_in > 1000, "most frames still get through: {n:?}");
    assert_eq!(noisy_arm.limit_faults, 0, "no command the agent acted on needed correcting: {noisy_arm:?}");
    println!(
        "faulted serial harvest: {:?}; noisy link: {} frames in, {} corrupt, {} missed",
        s.apples_by_state, n.frames_in, n.corrupt_frames, n.missed_frames
    );
}

#[test]
fn a_board_of_another_protocol_version_is_refused_by_name_and_the_arm_does_not_move() {
    let _one = lock();
    let mut d = Deployment::new("bank-3-small.toml", "");
    d.start_router();
    d.start_serial_arm(0, &["--protocol-version", "9"], "");
    let deadline = std::time::Instant::now() + Duration::from_secs(30);
    let s = loop {
        let last = d.arm_status(0);
        if let Some(s) = last.clone().filter(|s| driver(s).link.starts_with("refused")) {
            break s;
        }
        assert!(std::time::Instant::now() < deadline, "arm 0 did not refuse its board; last status {last:?}\n{}", d.logs());
        std::thread::sleep(Duration::from_millis(200));
    };
    let r = driver(&s);
    assert!(r.link.contains("protocol version 9") && r.link.contains("this host 2"), "names both versions: {r:?}");
    assert!(s.faults.iter().any(|f| f.contains("protocol version 9")), "and says so in its faults: {:?}", s.faults);
    assert_eq!(s.phase, ArmPhase::Halted, "{s:?}");
    assert_eq!(r.frames_in, 0, "no frame of the other version was taken: {r:?}");
}

#[test]
fn calibration_of_an_emulated_arm_recovers_its_parameters_within_the_stated_tolerances() {
    let _one = lock();
    let mut d = Deployment::new("bank-3-small.toml", "");
    // The emulated arm is not the nominal one: its cable gain, sag
    // stiffness and eversion law differ from config/arm.toml's.
    let nominal = vinebank_config::EMBEDDED_ARM_TOML;
    let real = nominal
        .replace("cable_gain_deg_per_deg = 0.104", "cable_gain_deg_per_deg = 0.12")
        .replace("bending_stiffness_nm_per_rad_per_psi = 4.5", "bending_stiffness_nm_per_rad_per_psi = 3.6")
        .replace("extension_speed_per_psi_mps = 0.038571", "extension_speed_per_psi_mps = 0.045")
        .replace("eversion_threshold_psi = 1.0", "eversion_threshold_psi = 1.4");
    assert_ne!(real, nominal, "the fixture's values moved: update the test");
    let real_file = d.file("real-arm.toml");
    std::fs::write(&real_file, &real).expect("write");
    let pty = d.file("arm-0.tty");
    let (pty_s, real_s) = (pty.display().to_string(), real_file.display().to_string());
    d.spawn("emulator 0", &["emulator", "--arm", "0", "--pty", &pty_s, "--arm-config", &real_s]);
    wait_until(Duration::from_secs(20), "the emulator's pty", || std::fs::symlink_metadata(&pty).is_ok().then_some(()));
    let out = d.file("arm-0-calibrated.toml");
    let out_s = out.display().to_string();
    let driver = format!("serial:{pty_s}");
    d.spawn("calibrate", &["calibrate", "--arm", "0", "--driver", &driver, "--out", &out_s]);
    let status = d.wait_exit("calibrate", Duration::from_secs(180));
    assert!(status.is_some_and(|s| s.success()), "calibrate: {status:?}\n{}", d.logs());
    let fit = vinebank_config::ArmConfig::load(&out).expect("the calibrated config loads");
    let (k, stiffness) = (fit.kinematics.model_k_deg_per_deg, fit.gravity.bending_stiffness_nm_per_rad_per_psi);
    let (per_psi, threshold) = (fit.length_drive.extension_speed_per_psi_mps, fit.length_drive.eversion_threshold_psi);
    // The stated tolerances (docs/guide/real-arms.md): k 1 %, stiffness 5 %, speed per psi 2 %, threshold 0.1 psi.
    assert!((k / 0.12 - 1.0).abs() < 0.01, "k {k}\n{}", d.log("calibrate"));
    assert!((stiffness / 3.6 - 1.0).abs() < 0.05, "stiffness {stiffness}");
    assert!((per_psi / 0.045 - 1.0).abs() < 0.02, "per psi {per_psi}");
    assert!((threshold - 1.4).abs() < 0.1, "threshold {threshold}");
    assert_eq!(fit.kinematics.cable_gain_deg_per_deg, 0.104, "the simulated arm's own truth is not touched");
    let last = d.log("calibrate").lines().rfind(|l| l.contains("commands corrected by the limits")).map(str::to_owned);
    assert!(last.as_deref().is_some_and(|l| l.contains("(0 commands corrected")), "the sweeps stay inside the arm's limits: {last:?}");
    println!("calibrated: k {k:.4} (0.12), stiffness {stiffness:.3} (3.6), {per_psi:.4} m/s/psi (0.045) above {threshold:.2} psi (1.4)");
}

#[test]
fn an_agent_killed_holding_its_fruit_under_a_stop_and_restarted_never_moves_the_arm() {
    use std::time::Instant;
    use vinebank_msg::{ArmId, Message, Topic, TopicFilter, TopicKind, encode, samples};
    use vinebank_pump::{Incoming, decode_received};
    use vinebank_transport::Transport;
    let _one = lock();
    let mut d = Deployment::new("bank-3-small.toml", "");
    d.start_router();
    d.start_bank(&[]);
    d.start_serial_arm(0, &[], "");
    let tips = d.transport().subscribe(TopicFilter::arm(TopicKind::ArmTip, ArmId(0))).expect("subscribe to the tracker");
    let estop = Topic::bank(TopicKind::Estop);
    wait_until(Duration::from_secs(20), "the stop's subscribers", || d.transport().has_subscribers(&estop).ok()?.then_some(()));
    // Out in the canopy with its fruit in the gripper, pulling it off (not
    // reeling it in: that phase ends by letting it go, which a press a few
    // milliseconds late could follow).
    wait_until(Duration::from_secs(120), "arm 0 detaching a fruit", || d.arm_status(0).filter(|s| s.phase == ArmPhase::Detach));
    let press = Message::EmergencyStop(samples::press(0x0de1));
    d.transport().publish(&estop, &encode(&press)).expect("press");
    let halted = wait_until(Duration::from_secs(5), "arm 0 halted", || d.arm_status(0).filter(|s| s.phase == ArmPhase::Halted));
    // The tracker's samples, as the tip really is (arm frame, m).
    let mut got = Vec::new();
    let mut drain = |d: &mut Deployment, into: &mut Vec<[f64; 3]>| {
        d.transport().poll(tips, &mut got).expect("poll");
        for r in got.drain(..) {
            if let Ok(Incoming::Message(Message::TipSample(t))) = decode_received(&r) {
                into.push(t.tip_arm_m);
            }
        }
    };
    // The body settles from the stop itself (the reel-in halted mid-way:
    // about 0.1 m of sway dying out over 1.5 s): wait until the last half
    // second of samples lies within a millimetre, then kill.
    let mut before = Vec::new();
    let settle = Instant::now();
    let span_mm = |s: &[[f64; 3]]| {
        let last = s[s.len() - 1];
        s.iter().map(|p| (0..3).map(|i| (p[i] - last[i]).powi(2)).sum::<f64>().sqrt() * 1e3).fold(0.0, f64::max)
    };
    loop {
        drain(&mut d, &mut before);
        if before.len() > 60 && span_mm(&before[before.len() - 60..]) < 1.0 {
            break;
        }
        assert!(settle.elapsed() < Duration::from_secs(10), "the stopped arm never settled");
        std::thread::sleep(Duration::from_millis(20));
    }
    let held_at = *before.last().expect("tip samples while stopped");
    d.kill("agent 0");
    let mut after = Vec::new();
    let gone = Instant::now();
    while gone.elapsed() < Duration::from_millis(500) {
        drain(&mut d, &mut after);
        std::thread::sleep(Duration::from_millis(20));
    }
    let pty = d.file("arm-0.tty").display().to_string();
    d.spawn("agent 0 again", &["agent", "--arm", "0", "--driver", &format!("serial:{pty}")]);
    let st = wait_until(Duration::from_secs(30), "the restarted agent learns the stop", || {
        d.arm_status(0).filter(|s| s.pid != halted.pid && s.stop.as_ref().is_some_and(vinebank_msg::StopLatch::engaged))
    });
    assert_eq!(st.phase, ArmPhase::Halted, "{st:?}");
    let learnt = Instant::now();
    while learnt.elapsed() < Duration::from_secs(3) {
        drain(&mut d, &mut after);
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(after.len() > 100, "the tracker kept sampling: {} samples", after.len());
    let moved_mm = after.iter().map(|p| (0..3).map(|i| (p[i] - held_at[i]).powi(2)).sum::<f64>().sqrt() * 1e3).fold(0.0, f64::max);
    println!("restart under a stop: the tip moved at most {moved_mm:.2} mm over {} samples", after.len());
    assert!(moved_mm < 5.0, "the tip moved {moved_mm:.2} mm across the kill and restart\n{}", d.log_tails(30));
    assert!(d.terminate("emulator 0"), "{}", d.logs());
    let log = d.log("emulator 0");
    assert!(log.contains("fruit in the gripper: yes"), "the fruit was let go: {log}");
}

#[test]
fn a_press_during_calibration_holds_the_arm_and_ends_the_sweeps() {
    use std::time::Instant;
    use vinebank_msg::{ArmId, Message, Topic, TopicFilter, TopicKind, encode, samples};
    use vinebank_pump::{Incoming, decode_received};
    use vinebank_transport::Transport;
    let _one = lock();
    let mut d = Deployment::new("bank-3-small.toml", "");
    d.start_router();
    let pty = d.file("arm-0.tty");
    let pty_s = pty.display().to_string();
    d.spawn("emulator 0", &["emulator", "--arm", "0", "--pty", &pty_s]);
    wait_until(Duration::from_secs(20), "the emulator's pty", || std::fs::symlink_metadata(&pty).is_ok().then_some(()));
    let out = d.file("arm-0-calibrated.toml").display().to_string();
    d.spawn("calibrate", &["calibrate", "--arm", "0", "--driver", &format!("serial:{pty_s}"), "--out", &out]);
    let estop = Topic::bank(TopicKind::Estop);
    wait_until(Duration::from_secs(20), "calibrate listens for the stop", || d.transport().has_subscribers(&estop).ok()?.then_some(()));
    wait_until(Duration::from_secs(120), "the sweeps under way", || {
        let done = |l: &str| l.split_once(": ").and_then(|(_, r)| r.split_once(" % (")).and_then(|(p, _)| p.parse::<f64>().ok());
        d.log("calibrate").lines().filter_map(done).any(|p| p >= 10.0).then_some(())
    });
    let tips = d.transport().subscribe(TopicFilter::arm(TopicKind::ArmTip, ArmId(0))).expect("subscribe to the tracker");
    d.transport().publish(&estop, &encode(&Message::EmergencyStop(samples::press(0xca1)))).expect("press");
    let status = d.wait_exit("calibrate", Duration::from_secs(20));
    assert!(status.is_some_and(|s| !s.success()), "calibrate went on after the press: {status:?}\n{}", d.logs());
    assert!(d.log("calibrate").contains("emergency stop pressed"), "{}", d.log("calibrate"));
    assert!(!std::path::Path::new(&out).exists(), "no calibration written from abandoned sweeps");
    // The arm is held (the board keeps the hold after the host went): it
    // settles and stays, where the sweeps would have moved it on.
    let (mut got, mut samples_m) = (Vec::new(), Vec::<[f64; 3]>::new());
    let since = Instant::now();
    let settled = loop {
        d.transport().poll(tips, &mut got).expect("poll");
        for r in got.drain(..) {
            if let Ok(Incoming::Message(Message::TipSample(t))) = decode_received(&r) {
                samples_m.push(t.tip_arm_m);
            }
        }
        let n = samples_m.len();
        if n > 120 {
            let last = samples_m[n - 1];
            let span =
                samples_m[n - 120..].iter().map(|p| (0..3).map(|i| (p[i] - last[i]).powi(2)).sum::<f64>().sqrt()).fold(0.0, f64::max);
            if span < 0.002 {
                break since.elapsed();
            }
        }
        assert!(since.elapsed() < Duration::from_secs(10), "the arm kept moving after the press");
        std::thread::sleep(Duration::from_millis(20));
    };
    println!("calibration stopped: the arm settled {:.1} s after the press", settled.as_secs_f64());
}
