//! Faults, safety and mixed versions, as processes over Zenoh on loopback
//! (each test its own router on a free port, multicast scouting off):
//! the emergency stop's latch, a restarted agent under `vinebank up`, a
//! skewed clock, a stale assignment, another wire version, the secure
//! configuration (and the Python ACL checker on it), a hung agent, a
//! partitioned agent (on a network namespace of its own, as root), and the
//! `faults` command.
//!
//! These tests run one at a time (each is a bank on two cores).

use std::os::unix::process::CommandExt;
use std::sync::Mutex;
use std::time::Duration;
use vinebank_msg::{
    AppleId, AppleStateKind, ArmId, ArmPhase, Assignment, Message, StopLatch, Topic, TopicKind, WIRE_VERSION, encode, samples,
};
use vinebank_testbed::tuning::PARTITION_LEASE_MS;
use vinebank_tests::deployment::{Deployment, UpGuard, signal, wait_until};
use vinebank_tests::hosts::{self, Hosts, can_make_hosts};
use vinebank_tests::{python_with_zenoh, vinebank_bin};
use vinebank_transport::Transport;

static ONE_BANK_AT_A_TIME: Mutex<()> = Mutex::new(());

fn lock() -> std::sync::MutexGuard<'static, ()> {
    ONE_BANK_AT_A_TIME.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

#[test]
fn the_stop_latches_an_agent_started_after_it_until_the_release() {
    let _one = lock();
    let mut d = Deployment::new("bank-3-small.toml", "");
    d.start_router();
    d.spawn("coordinator", &["coordinator"]);
    d.spawn("agent 0", &["agent", "--arm", "0"]);
    wait_until(Duration::from_secs(30), "arm 0 knows the stop state", || d.arm_status(0).filter(|s| s.stop.is_some()));
    d.estop(false);
    wait_until(Duration::from_secs(10), "arm 0 halted", || d.arm_status(0).filter(|s| s.phase == ArmPhase::Halted));
    let s = wait_until(Duration::from_secs(10), "the coordinator holds the latch", || {
        d.coordinator_status().filter(|s| s.stop.as_ref().is_some_and(StopLatch::engaged))
    });
    assert!(!s.finished, "a stopped harvest is not finished");
    // Arm 1 starts now: it never heard the stop message, and must still not move.
    d.spawn("agent 1", &["agent", "--arm", "1"]);
    let st = wait_until(Duration::from_secs(30), "arm 1 learns the stop in force", || {
        d.arm_status(1).filter(|s| s.stop.as_ref().is_some_and(StopLatch::engaged))
    });
    assert_eq!(st.phase, ArmPhase::Halted, "{st:?}");
    assert!(st.faults.iter().any(|f| f.contains("emergency stop engaged")), "{st:?}");
    d.estop(true);
    for arm in [0, 1] {
        let st =
            wait_until(Duration::from_secs(10), "released", || d.arm_status(arm).filter(|s| s.stop.as_ref().is_some_and(|l| !l.engaged())));
        assert_ne!(st.phase, ArmPhase::Halted, "arm {arm}: {st:?}");
        assert!(st.faults.is_empty(), "arm {arm}: {st:?}");
    }
    for who in ["agent 0", "agent 1", "coordinator"] {
        assert!(d.terminate(who), "{who}\n{}", d.logs());
    }
}

#[test]
fn an_arm_with_a_skewed_clock_gets_no_work_and_the_coordinator_says_why() {
    let _one = lock();
    let mut d = Deployment::new("bank-3-small.toml", "");
    d.start_router();
    d.spawn("coordinator", &["coordinator"]);
    d.spawn("agent 0", &["agent", "--arm", "0"]);
    d.spawn_env("agent 1", &["agent", "--arm", "1"], &[(vinebank_node::clock::CLOCK_OFFSET_ENV, "0.5")]);
    // The estimate is the least delayed of an arm's last 16 heartbeats (the
    // coordinator's window). The first ones, sent while every process is
    // starting, can all be delayed tens of ms (one run read 463 ms for the
    // skewed arm from its first few), so it is read as an operator would,
    // once each agent has run long enough to have sent a full window:
    // 16 + 2 heartbeats at bank-3-small's 2 Hz, in 1 kHz control periods.
    const FULL_WINDOW_TICKS: u64 = 18 * 500;
    wait_until(Duration::from_secs(60), "both agents up for a full window of heartbeats", || {
        [0, 1].into_iter().all(|arm| d.arm_status(arm).is_some_and(|s| s.timing.ticks >= FULL_WINDOW_TICKS)).then_some(())
    });
    let s = wait_until(Duration::from_secs(10), "both arms' clocks estimated", || {
        d.coordinator_status().filter(|s| s.arms.iter().filter(|a| a.clock_offset_ms.is_some()).count() == 2)
    });
    let arm = |id: u16| s.arms.iter().find(|a| a.arm == ArmId(id)).cloned().expect("arm");
    let (good, skewed) = (arm(0), arm(1));
    println!("clock offsets: arm 0 {:?} ms, arm 1 {:?} ms", good.clock_offset_ms, skewed.clock_offset_ms);
    let off = skewed.clock_offset_ms.expect("estimated");
    assert!((off - 500.0).abs() < 30.0, "arm 1's 500 ms, less the loopback delay: {off} ms");
    assert!(skewed.excluded.as_deref().is_some_and(|w| w.contains("clock offset") && w.contains("limit")), "{skewed:?}");
    assert!(good.clock_offset_ms.is_some_and(|o| o.abs() < 20.0) && good.excluded.is_none(), "{good:?}");
    assert!(d.terminate("coordinator"));
}

#[test]
fn an_assignment_from_an_older_coordinator_is_never_started() {
    let _one = lock();
    let mut d = Deployment::new("bank-3-small.toml", "");
    d.start_router();
    d.spawn("coordinator", &["coordinator"]);
    d.spawn("agent 0", &["agent", "--arm", "0"]);
    let epoch = wait_until(Duration::from_secs(30), "the coordinator's epoch", || d.coordinator_status().map(|s| s.epoch_us));
    wait_until(Duration::from_secs(30), "arm 0 heard the coordinator", || d.arm_status(0).filter(|s| s.stop.is_some()));
    // A late assignment of the coordinator before this one (a smaller epoch).
    let topic = Topic::arm(TopicKind::ArmAssignment, ArmId(0));
    let stale = Message::Assignment(Assignment { epoch: epoch - 1, ..samples::assignment(0, 999, [0.0, 1.2, 1.6]) });
    wait_until(Duration::from_secs(10), "the agent's subscription", || d.transport().has_subscribers(&topic).ok()?.then_some(()));
    d.transport().publish(&topic, &encode(&stale)).expect("publish");
    let st = wait_until(Duration::from_secs(10), "the refusal", || d.arm_status(0).filter(|s| s.refused_assignments == 1));
    assert_eq!(st.target_apple, None, "{st:?}");
    assert_eq!(st.phase, ArmPhase::Idle, "{st:?}");
    assert!(d.terminate("agent 0"));
}

#[test]
fn a_process_of_another_wire_version_is_named_once_and_not_counted_as_malformed() {
    let _one = lock();
    let mut d = Deployment::new("bank-3-small.toml", "");
    d.start_router();
    d.spawn("agent 0", &["agent", "--arm", "0"]);
    wait_until(Duration::from_secs(30), "the agent answers", || d.arm_status(0));
    let topic = Topic::arm(TopicKind::ArmAssignment, ArmId(0));
    wait_until(Duration::from_secs(10), "the agent's subscription", || d.transport().has_subscribers(&topic).ok()?.then_some(()));
    // What an older release (wire version 3) would send: its version, then a body.
    let older = WIRE_VERSION - 1;
    for _ in 0..3 {
        d.transport().publish(&topic, &[u8::try_from(older).expect("small"), 3, 0, 7]).expect("publish");
    }
    let st = wait_until(Duration::from_secs(10), "the foreign messages counted", || {
        d.arm_status(0).filter(|s| s.foreign_versions.get(&older) == Some(&3))
    });
    assert_eq!(st.malformed_messages, 0, "{st:?}");
    assert_eq!(st.wire_version, WIRE_VERSION);
    assert!(d.terminate("agent 0"));
    let log = d.log("agent 0");
    let said: Vec<&str> = log.lines().filter(|l| l.contains(&format!("wire version {older}"))).collect();
    assert_eq!(said.len(), 1, "said once: {log}");
    assert!(said[0].contains(&format!("speaks wire version {WIRE_VERSION}")), "{}", said[0]);
}

#[test]
fn up_restarts_a_killed_agent_and_the_harvest_ends_with_every_apple_final() {
    let _one = lock();
    // Declared before `up`, so dropped after it: the bank's files go once it has stopped.
    let mut d = Deployment::new("bank-3-small.toml", "");
    let up_log = d.file("up.log");
    let up = std::process::Command::new(vinebank_bin())
        .args(["up", "--scene-report"])
        .arg(d.file("scene.json"))
        .arg("--config")
        .arg(d.config())
        .env(vinebank_tests::deployment::PREFIX_ENV, d.prefix())
        .env(vinebank_node::process::STATE_DIR_ENV, d.file("state"))
        .stderr(std::fs::File::create(&up_log).expect("log"))
        .process_group(0)
        .spawn()
        .expect("start up");
    let mut up = UpGuard(up);
    let addr: std::net::SocketAddr = format!("127.0.0.1:{}", d.port()).parse().expect("address");
    wait_until(Duration::from_secs(20), "up's router listens", || std::net::TcpStream::connect(addr).is_ok().then_some(()));
    d.wait_for_coordinator(Duration::from_secs(60), "a first pick", |s| (s.count(AppleStateKind::Picked) >= 1).then_some(()));
    let victim = wait_until(Duration::from_secs(30), "arm 1's pid", || d.arm_status(1).map(|s| s.pid).filter(|&p| p > 0));
    let pid = nix::unistd::Pid::from_raw(i32::try_from(victim).expect("pid"));
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGKILL).expect("kill arm 1");
    let picked_at_kill = d.coordinator_status().map_or(0, |s| s.count(AppleStateKind::Picked));
    let s = d.wait_for_coordinator(Duration::from_secs(60), "arm 1 back, in its second start", |s| {
        s.arms.iter().find(|a| a.arm == ArmId(1) && a.alive && a.starts == 2).map(|_| s.clone())
    });
    println!("arm 1 restarted; picks {picked_at_kill} at the kill, {} now", s.count(AppleStateKind::Picked));
    // Its heartbeat can come before its status queryable is declared.
    let st = wait_until(Duration::from_secs(20), "the new arm 1 answers", || d.arm_status(1).filter(|s| s.starts == 2));
    assert!(st.pid != victim && st.starts == 2, "{st:?}");
    let s = d.wait_for_coordinator(Duration::from_secs(240), "the harvest to finish", |s| s.finished.then(|| s.clone()));
    for a in &s.apples {
        assert!(a.state.is_final(), "apple {} ends {}", a.apple.0, a.state);
    }
    assert!(s.count(AppleStateKind::Picked) > picked_at_kill, "picking went on: {:?}", s.apples_by_state);
    let log = std::fs::read_to_string(&up_log).unwrap_or_default();
    assert!(log.contains("agent 1 exited") && log.contains("restart 1 of 5"), "{log}");
    signal(&up.0, nix::sys::signal::Signal::SIGINT);
    let status = wait_until(Duration::from_secs(30), "up to exit", || up.0.try_wait().ok().flatten());
    assert!(status.success(), "{}", std::fs::read_to_string(&up_log).unwrap_or_default());
    let report = d.scene_report();
    assert_eq!(report.double_picks, 0, "{report:?}");
}

/// Watches for `secs` that something that must not happen does not: the
/// only way to see a message the router dropped (the positive controls
/// beside each use show the same path carries what is allowed).
fn never_within(secs: f64, what: &str, mut happened: impl FnMut() -> bool) {
    let until = std::time::Instant::now() + Duration::from_secs_f64(secs);
    while std::time::Instant::now() < until {
        assert!(!happened(), "{what}");
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
fn a_secure_bank_over_tls_on_keys_it_made_refuses_strangers_and_lets_each_credential_do_only_its_part() {
    let _one = lock();
    // Agents speak Zenoh themselves here, each with its own credential.
    let mut d = Deployment::new("bank-3-small.toml", "[transport]\nlocal = \"zenoh\"\n");
    d.use_tls();
    // The bank's own authority, router certificate and credentials, made
    // from config/secure's templates as an operator makes them.
    let keys = d.file("keys");
    let arg = |p: &std::path::Path| p.display().to_string();
    let out = vinebank_tests::vinebank(&["keys", "--out", &arg(&keys), "--config", &arg(d.config()), "--host", "127.0.0.1"]);
    assert!(out.status.success(), "vinebank keys: {}", String::from_utf8_lossy(&out.stderr));
    let file = |name: &str| keys.join(name);
    d.spawn("router", &["router", "--zenoh-file", &arg(&file("router.json5"))]);
    let addr: std::net::SocketAddr = format!("127.0.0.1:{}", d.port()).parse().expect("address");
    wait_until(Duration::from_secs(20), "the router listens", || std::net::TcpStream::connect(addr).is_ok().then_some(()));
    d.spawn("coordinator", &["coordinator", "--zenoh-file", &arg(&file("coordinator.json5"))]);
    d.spawn("agent 1", &["agent", "--arm", "1", "--zenoh-file", &arg(&file("agent-1.json5"))]);
    d.use_client_overlay(&file("operator.json5"));
    d.wait_for_coordinator(Duration::from_secs(30), "arm 1 alive and heard", |s| {
        s.arms.iter().any(|a| a.arm == ArmId(1) && a.alive && a.starts == 1).then_some(())
    });
    wait_until(Duration::from_secs(10), "arm 1 answers the operator", || d.arm_status(1));

    // Strangers cannot even open a session: no credentials, a wrong
    // password, a client that does not trust the bank's authority (the
    // public roots only), plain TCP with a good credential.
    let ca = serde_json::to_string(&arg(&file("ca.pem"))).expect("path");
    let anonymous = d.file("anonymous.json5");
    std::fs::write(&anonymous, format!("{{ transport: {{ link: {{ tls: {{ root_ca_certificate: {ca} }} }} }} }}")).expect("write");
    assert!(d.open_client(Some(&anonymous)).is_err(), "a client without credentials was let in");
    let trusting = |user: &str, password: &str| {
        format!(
            "{{ transport: {{ link: {{ tls: {{ root_ca_certificate: {ca} }} }}, auth: {{ usrpwd: {{ user: {user:?}, password: {password:?} }} }} }} }}"
        )
    };
    let wrong = d.file("wrong.json5");
    std::fs::write(&wrong, trusting("vision", "guess")).expect("write");
    assert!(d.open_client(Some(&wrong)).is_err(), "a wrong password was let in");
    let dictionary = std::fs::read_to_string(file("credentials.txt")).expect("credentials");
    let vision_password = dictionary.lines().find_map(|l| l.strip_prefix("vision:")).expect("vision's line");
    let right = d.file("right.json5");
    std::fs::write(&right, trusting("vision", vision_password)).expect("write");
    let untrusting = d.file("untrusting.json5");
    std::fs::write(
        &untrusting,
        format!("{{ transport: {{ auth: {{ usrpwd: {{ user: \"vision\", password: {vision_password:?} }} }} }} }}"),
    )
    .expect("write");
    assert!(d.open_client(Some(&untrusting)).is_err(), "a client that does not trust the bank's authority was let in");
    assert!(d.open_client_over("tcp", Some(&right)).is_err(), "plain TCP was let in");
    drop(d.open_client(Some(&right)).expect("the positive control: vision's password over TLS, trusting the bank's authority"));

    // Vision may publish detections...
    let mut vision = d.open_client(Some(&file("vision.json5"))).expect("vision logs in");
    let detections = Topic::bank(TopicKind::Detections);
    wait_until(Duration::from_secs(10), "the coordinator's detections subscription", || {
        vision.has_subscribers(&detections).ok()?.then_some(())
    });
    let json = br#"[{"id": 4242, "x": 0.0, "y": 1.2, "z": 1.55}]"#;
    vision.publish_as(&detections, json, vinebank_transport::PayloadFormat::Json).expect("publish detections");
    d.wait_for_coordinator(Duration::from_secs(10), "vision's apple in the book", |s| {
        s.apples.iter().any(|a| a.apple == AppleId(4242)).then_some(())
    });
    // ...but not assign: its assignment never reaches the agent; the coordinator's credential's does.
    let assignment = Topic::arm(TopicKind::ArmAssignment, ArmId(1));
    // (The sample's epoch, 1, is older than any coordinator's: refused and counted if it arrives.)
    let stale = |apple: u32| encode(&Message::Assignment(samples::assignment(1, apple, [0.0, 1.2, 1.6])));
    // (Each put more than once: a put right after a session's start can be
    // lost to Zenoh's start-up race, and absence must not be that.)
    const VISION_PUTS: u64 = 10;
    for k in 0..VISION_PUTS {
        vision.publish(&assignment, &stale(100 + u32::try_from(k).unwrap_or(0))).expect("vision's put returns (the router drops it)");
        std::thread::sleep(Duration::from_millis(50));
    }
    let mut as_coordinator = d.open_client(Some(&file("coordinator.json5"))).expect("coordinator logs in");
    wait_until(Duration::from_secs(10), "agent 1's assignment subscription", || {
        as_coordinator.has_subscribers(&assignment).ok()?.then_some(())
    });
    let (mut sent, mut polls) = (0u64, 0u64);
    wait_until(Duration::from_secs(10), "the coordinator credential's assignment arrives", || {
        if d.arm_status(1).is_some_and(|s| s.refused_assignments >= 1) {
            return Some(());
        }
        // Again every half second or so, until one arrives.
        if polls % 10 == 0 {
            sent += 1;
            as_coordinator.publish(&assignment, &stale(200)).expect("publish");
        }
        polls += 1;
        None
    });
    assert!(sent < VISION_PUTS, "{sent} puts before one arrived");
    never_within(1.0, "vision's assignments reached the agent", || d.arm_status(1).is_some_and(|s| s.refused_assignments > sent));

    // An agent may publish only its own arm's keys.
    let mut as_agent_1 = d.open_client(Some(&file("agent-1.json5"))).expect("agent-1 logs in");
    let beat =
        |arm: u16| encode(&Message::Heartbeat(vinebank_msg::Heartbeat { starts: 99, stop: None, ..samples::arm_heartbeat(arm, 0.0, 1) }));
    for _ in 0..5 {
        as_agent_1.publish(&Topic::arm(TopicKind::ArmHeartbeat, ArmId(2)), &beat(2)).expect("put returns");
        std::thread::sleep(Duration::from_millis(50));
    }
    never_within(1.0, "agent-1's credential spoke for arm 2", || {
        d.coordinator_status().is_some_and(|s| s.arms.iter().any(|a| a.arm == ArmId(2) && a.starts == 99))
    });

    // Anyone may engage the stop; only the operator may release it.
    let engage =
        Message::EmergencyStop(vinebank_msg::EmergencyStop { id: vinebank_msg::StopId(10), reason: "vision".into(), issued_s: 10.0 });
    wait_until(Duration::from_secs(10), "the stop's subscribers", || vision.has_subscribers(&engage.topic()).ok()?.then_some(()));
    vision.publish(&engage.topic(), &encode(&engage)).expect("engage");
    wait_until(Duration::from_secs(10), "arm 1 halted by vision's stop", || d.arm_status(1).filter(|s| s.phase == ArmPhase::Halted));
    // Vision's credential may not even put on the release key, and a
    // release it forges (signed by no operator) lifts nothing either way.
    let mallory = vinebank_msg::OperatorSecret::from_seed([1; 32]);
    let forged = vinebank_msg::StopRelease::sign(d.bank(), vec![vinebank_msg::StopId(10)], 1, 11.0, "test-operator", &mallory);
    let release = Message::StopRelease(forged);
    for _ in 0..3 {
        vision.publish(&release.topic(), &encode(&release)).expect("put returns");
        vision.publish(&Topic::bank(TopicKind::Estop), &encode(&release)).expect("put returns");
        std::thread::sleep(Duration::from_millis(50));
    }
    never_within(1.0, "vision released the stop", || d.arm_status(1).is_some_and(|s| s.stop.as_ref().is_some_and(|l| !l.engaged())));
    let out = d.estop_command(true).args(["--zenoh-file", &arg(&file("operator.json5"))]).output().expect("run estop");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    wait_until(Duration::from_secs(10), "the operator's release", || {
        d.arm_status(1).filter(|s| s.stop.as_ref().is_some_and(|l| !l.engaged()))
    });
    assert!(d.terminate("agent 1"), "{}", d.logs());
    assert!(d.terminate("coordinator"), "{}", d.logs());
}

/// Runs `deploy/check_acl.py` on `dir`; returns whether it exited 0, the
/// "passed/total" of its summary line and its whole output.
fn check_acl(dir: &std::path::Path) -> (bool, Option<(usize, usize)>, String) {
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/check_acl.py");
    let out = std::process::Command::new("python3").arg(script).arg("--dir").arg(dir).output().expect("run python3");
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    let summary = text.lines().find_map(|l| {
        let (passed, total) = l.strip_suffix(" checks passed")?.split_once('/')?;
        Some((passed.trim().parse().ok()?, total.trim().parse().ok()?))
    });
    (out.status.success(), summary, text)
}

#[test]
fn the_acl_checker_passes_on_the_example_config_and_catches_an_open_one() {
    let _one = lock();
    if !python_with_zenoh() {
        hosts::skip_unless_ci("python3 with the eclipse-zenoh package is not installed (.ci/run installs it)");
        return;
    }
    let secure = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/secure");
    let (ok, summary, text) = check_acl(&secure);
    let (passed, total) = summary.unwrap_or_else(|| panic!("no summary line:\n{text}"));
    assert!(ok && passed == total, "{text}");
    // Authentication, every kind's policy and the egress table: far more than a handful.
    assert!(total >= 40, "only {total} checks ran:\n{text}");

    // The same files with the router's default turned to "allow": the denials must fail.
    let open = tempfile::tempdir().expect("temp dir");
    for entry in std::fs::read_dir(&secure).expect("config/secure") {
        let path = entry.expect("entry").path();
        let text = std::fs::read_to_string(&path).expect("read");
        let text = if path.ends_with("router.json5") {
            assert!(text.contains("default_permission: \"deny\""), "router.json5 changed shape");
            text.replace("default_permission: \"deny\"", "default_permission: \"allow\"")
        } else {
            text
        };
        std::fs::write(open.path().join(path.file_name().expect("name")), text).expect("write");
    }
    let (ok, summary, text) = check_acl(open.path());
    let (passed, total) = summary.unwrap_or_else(|| panic!("no summary line:\n{text}"));
    assert!(!ok && passed < total, "an open router passed the checker:\n{text}");
    assert!(text.contains("FAIL "), "{text}");
}

#[test]
fn a_hung_agent_is_seen_silent_its_apple_waits_for_its_watchdog_and_nothing_is_picked_twice() {
    let _one = lock();
    let mut d = Deployment::new("bank-3-small.toml", "");
    d.start_all(&[0, 1, 2]);
    let (victim, apple) = d.wait_for_coordinator(Duration::from_secs(120), "an arm early in a pick", |s| {
        s.arms
            .iter()
            .find(|a| a.alive && matches!(a.phase, ArmPhase::Aim | ArmPhase::Extend) && !a.queue.is_empty())
            .map(|a| (a.arm, a.queue[0]))
    });
    let name = format!("agent {}", victim.0);
    let pid = nix::unistd::Pid::from_raw(i32::try_from(d.pid(&name).expect("pid")).expect("pid"));
    // A hung process: alive (its iceoryx2 node, its sockets), silent.
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGSTOP).expect("SIGSTOP");
    let stopped = std::time::Instant::now();
    d.wait_for_coordinator(Duration::from_secs(10), "the hung arm seen silent", |s| {
        s.arms.iter().find(|a| a.arm == victim && a.excluded.as_deref().is_some_and(|w| w.contains("silent"))).map(|_| ())
    });
    let detected_s = stopped.elapsed().as_secs_f64();
    println!("SIGSTOP of arm {} seen as silence after {detected_s:.2} s", victim.0);
    assert!(detected_s < 3.0, "{detected_s} s");
    // Held for 5 s (the fault's length, not a synchronisation), then resumed.
    std::thread::sleep(Duration::from_secs(5).saturating_sub(stopped.elapsed()));
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGCONT).expect("SIGCONT");
    d.wait_for_coordinator(Duration::from_secs(20), "the resumed arm heard again", |s| {
        s.arms.iter().find(|a| a.arm == victim && a.alive && a.excluded.is_none()).map(|_| ())
    });
    let s = d.wait_for_coordinator(Duration::from_secs(240), "the harvest to finish", |s| s.finished.then(|| s.clone()));
    for a in &s.apples {
        assert!(a.state.is_final(), "apple {} ends {}", a.apple.0, a.state);
    }
    let e = s.apples.iter().find(|a| a.apple == apple).expect("the hung arm's apple");
    println!("the hung arm's apple {} ended {} (arm {:?})", apple.0, e.state, e.arm);
    assert!(d.terminate("scene"));
    let report = d.scene_report();
    assert_eq!(report.double_picks, 0, "{report:?}");
    for (a, arms) in &report.picked_by {
        assert_eq!(arms.len(), 1, "apple {a} picked more than once: {report:?}");
    }
}

#[test]
fn the_faults_command_runs_its_scenarios_and_reports_no_apple_lost_or_picked_twice() {
    let _one = lock();
    // One trial of each fault after one fault-free harvest (the long runs
    // are `vinebank faults --trials N` by hand: docs/guide/fault-table.md). The network
    // scenarios need root: under CI they must run.
    // (The lossy link, a whole harvest, has a test of its own in tests/links.rs.)
    let network = can_make_hosts();
    let mut expected = vec!["kill-agent", "restart-coordinator", "stop-agent", "stop-coordinator", "router-failover"];
    if network {
        expected.extend(["partition-agent", "one-way-loss", "frozen-router", "estop-lossy-link"]);
    }
    let scenarios: Vec<&str> = expected.iter().flat_map(|s| ["--scenario", s]).collect();
    let state = tempfile::tempdir().expect("state dir");
    let out = std::process::Command::new(vinebank_bin())
        .args(["faults", "--trials", "1", "--spread-s", "3", "--presses", "3", "--json"])
        .args(&scenarios)
        .env(vinebank_node::process::STATE_DIR_ENV, state.path())
        .output()
        .expect("run faults");
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "faults failed: {log}");
    let rows: Vec<serde_json::Value> = serde_json::from_slice(&out.stdout).expect("a JSON list");
    let names: Vec<&str> = rows.iter().filter_map(|r| r["scenario"].as_str()).collect();
    assert_eq!(names, expected, "{log}");
    for r in rows.iter().filter(|r| r["scenario"] != "estop-lossy-link") {
        for key in ["detect_p50_ms", "detect_max_ms", "recover_p50_ms", "recover_max_ms", "throughput_ratio"] {
            assert!(r[key].as_f64().is_some_and(|v| v.is_finite() && v >= 0.0), "{key} in {r}");
        }
        assert_eq!(r["trials"], 1, "{r}");
        assert_eq!(r["apples_lost"], 0, "{r}\n{log}");
        assert_eq!(r["double_picks"], 0, "{r}\n{log}");
        assert!(r["throughput_ratio"].as_f64().is_some_and(|t| t > 0.1), "the harvest went on: {r}\n{log}");
    }
    // A hung agent is seen within three heartbeat periods and a bit.
    assert!(rows[2]["detect_max_ms"].as_f64().is_some_and(|d| d < 3000.0), "{}", rows[2]);
    // With its first router killed, the bank is whole again through the
    // second within a few Zenoh reconnection attempts.
    assert!(rows[4]["recover_max_ms"].as_f64().is_some_and(|d| d < 10_000.0), "{}", rows[4]);
    if network {
        // A cut-off agent, a muted one, and one that only a frozen router
        // joined to the bank are each seen within its 600 ms lease and a bit.
        for r in &rows[5..8] {
            assert!(r["detect_max_ms"].as_f64().is_some_and(|d| d < 1500.0), "{r}");
        }
        // Three presses behind the lossy link, each held at every arm and confirmed, then released.
        let e = &rows[8];
        assert_eq!(e["trials"], 3, "{e}\n{log}");
        for key in ["detect_p50_ms", "detect_max_ms", "recover_p50_ms", "recover_max_ms"] {
            assert!(e[key].as_f64().is_some_and(|v| v.is_finite() && v > 0.0 && v < 10_000.0), "{key} in {e}");
        }
    }
}

#[test]
fn a_partitioned_agent_is_seen_gone_within_1_s_holds_and_nothing_is_picked_twice_after_the_heal() {
    let _one = lock();
    if !can_make_hosts() {
        return;
    }
    let tag = format!("{}", std::process::id() % 10_000);
    // Arm 1 on a host of its own (its agent and its gateway); the rest of
    // the bank and the router on this one. The router listens on loopback
    // and on arm 1's link.
    let hosts = Hosts::around_this_host(&tag, &["b"]).unwrap_or_else(|e| panic!("making the test hosts: {e}"));
    let (b, router_b) = (hosts.leaf(0), Hosts::router_addr(0));
    let mut d = Deployment::new("bank-3-small.toml", "");
    let port = d.port();
    let text = std::fs::read_to_string(d.config())
        .expect("config")
        .replace("transport.link.tx.lease = 2000", &format!("transport.link.tx.lease = {PARTITION_LEASE_MS}"));
    assert!(text.contains(&format!("lease = {PARTITION_LEASE_MS}")), "the fixture sets the lease");
    let local = format!("\"tcp/127.0.0.1:{port}\"");
    std::fs::write(d.config(), &text).expect("write config");
    let router_cfg = d.file("router.toml");
    std::fs::write(&router_cfg, text.replace(&local, &format!("{local}, \"tcp/{router_b}:{port}\""))).expect("router config");
    let b_cfg = d.file("host-b.toml");
    std::fs::write(&b_cfg, text.replace(&local, &format!("\"tcp/{router_b}:{port}\""))).expect("host b config");
    let watchdog_s = vinebank_config::BankConfig::load(d.config()).expect("bank config").deploy.coordinator_watchdog_s;

    d.spawn_with("router", &["router"], &[], &router_cfg);
    wait_until(Duration::from_secs(20), "the router listens on loopback and on host b's link", || {
        let on_b = hosts::sh(&["ip", "netns", "exec", &b, "bash", "-c", &format!("exec 3<>/dev/tcp/{router_b}/{port}")]).is_ok();
        (on_b && std::net::TcpStream::connect(("127.0.0.1", port)).is_ok()).then_some(())
    });
    let b_prefix = format!("{}b_", d.prefix());
    if d.local_is_iceoryx2() {
        d.spawn("gateway", &["gateway"]);
        d.spawn_on("gateway b", &["gateway"], &["ip", "netns", "exec", &b], &b_cfg, &b_prefix);
    }
    let victim = ArmId(1);
    d.spawn_on("agent 1", &["agent", "--arm", "1"], &["ip", "netns", "exec", &b], &b_cfg, &b_prefix);
    d.start_bank(&[0, 2]);

    let apple = d.wait_for_coordinator(Duration::from_secs(120), "arm 1 early in a pick", |s| {
        s.arms
            .iter()
            .find(|a| a.arm == victim && a.alive && matches!(a.phase, ArmPhase::Aim | ArmPhase::Extend) && !a.queue.is_empty())
            .map(|a| a.queue[0])
    });
    hosts.cut(0).expect("cut host b's link");
    let cut = std::time::Instant::now();
    let cut_off = |s: &vinebank_msg::CoordinatorStatusReport| {
        s.arms.iter().find(|a| a.arm == victim && (!a.alive || a.excluded.is_some())).map(|a| (a.alive, a.excluded.clone()))
    };
    let (alive, why) = d.wait_for_coordinator(Duration::from_secs(10), "the cut-off arm seen", cut_off);
    let detected = cut.elapsed();
    println!("arm 1 cut off: seen after {:.0} ms (alive {alive}, excluded {why:?})", detected.as_secs_f64() * 1e3);
    assert!(detected <= Duration::from_secs(1), "a partitioned agent seen after {detected:?}, not within 1 s");

    // While it is cut off (5 s: the fault's length), its apple stays its own
    // until its watchdog has certainly tripped.
    let mut given_away = None;
    while cut.elapsed() < Duration::from_secs(5) {
        if let Some(s) = d.coordinator_status()
            && given_away.is_none()
            && s.arms.iter().any(|a| a.arm != victim && a.queue.contains(&apple))
        {
            given_away = Some(cut.elapsed());
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    if let Some(t) = given_away {
        println!("its apple {} went to another arm {:.2} s after the cut", apple.0, t.as_secs_f64());
        assert!(
            t.as_secs_f64() >= watchdog_s,
            "apple {} given away {t:?} after the cut, before arm 1's watchdog ({watchdog_s} s)",
            apple.0
        );
    }
    hosts.heal(0).expect("heal host b's link");
    let healed = std::time::Instant::now();
    d.wait_for_coordinator(Duration::from_secs(30), "arm 1 back after the heal", |s| {
        s.arms.iter().find(|a| a.arm == victim && a.alive && a.excluded.is_none()).map(|_| ())
    });
    println!("arm 1 back {:.2} s after the heal", healed.elapsed().as_secs_f64());
    // The agent saw the silence on its side too, and held.
    let st = wait_until(Duration::from_secs(10), "arm 1's status after the heal", || d.arm_status(1));
    assert!(st.watchdog_trips >= 1, "arm 1's watchdog never tripped while cut off: {st:?}");

    let s = d.wait_for_coordinator(Duration::from_secs(240), "the harvest to finish", |s| s.finished.then(|| s.clone()));
    for a in &s.apples {
        assert!(a.state.is_final(), "apple {} ends {}", a.apple.0, a.state);
    }
    let e = s.apples.iter().find(|a| a.apple == apple).expect("the cut-off arm's apple");
    println!("the cut-off arm's apple {} ended {} (arm {:?}, {:?})", apple.0, e.state, e.arm, e.reason);
    assert!(d.terminate("scene"));
    let report = d.scene_report();
    assert_eq!(report.double_picks, 0, "{report:?}");
    for (a, arms) in &report.picked_by {
        assert_eq!(arms.len(), 1, "apple {a} picked more than once: {report:?}");
    }
    assert!(s.count(AppleStateKind::Picked) >= 4, "{:?}", s.apples_by_state);
    drop(d);
    drop(hosts);
}
