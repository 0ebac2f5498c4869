//! The bank as separate processes over Zenoh on loopback: each test starts
//! its own router on a free port (multicast scouting off), its own
//! coordinator, scene and agents, and kills them at the end.
//!
//! These tests run one at a time (each is a whole bank on two cores).

use std::collections::BTreeMap;
use std::os::unix::process::CommandExt;
use std::sync::Mutex;
use std::time::{Duration, Instant};
use vinebank_msg::{AppleStateKind, ArmPhase, CoordinatorStatusReport, Topic, TopicKind, samples};
use vinebank_tests::deployment::{Deployment, UpGuard, signal, wait_until};
use vinebank_tests::hosts::{Hosts, can_make_hosts, sh, skip_unless_ci};
use vinebank_tests::{python_with_zenoh, vinebank_bin};
use vinebank_transport::{PayloadFormat, Transport};

static ONE_BANK_AT_A_TIME: Mutex<()> = Mutex::new(());

fn lock() -> std::sync::MutexGuard<'static, ()> {
    ONE_BANK_AT_A_TIME.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

const ARMS: [u16; 3] = [0, 1, 2];
#[test]
fn three_agent_processes_harvest_a_small_scene_to_the_end() {
    let _one = lock();
    let mut d = Deployment::new("bank-3-small.toml", "");
    d.start_all(&ARMS);
    let s = d.wait_for_coordinator(Duration::from_secs(180), "the harvest to finish", |s| s.finished.then(|| s.clone()));
    assert!(d.terminate("scene"), "the scene stops cleanly on SIGTERM\n{}", d.logs());
    d.check_book(&s);
    let picked = s.count(AppleStateKind::Picked);
    assert!(s.apples.len() >= 8, "vision saw the row: {s:?}");
    assert!(picked >= 4, "only {picked} picked: {s:?}");
    let arms_that_picked = s.arms.iter().filter(|a| a.picks > 0).count();
    assert!(arms_that_picked >= 2, "work was shared: {s:?}");
    for a in ARMS {
        assert!(d.terminate(&format!("agent {a}")), "agent {a} stops cleanly\n{}", d.logs());
        let log = d.log(&format!("agent {a}"));
        assert!(log.contains("stopped") && log.contains("jitter"), "agent {a} reports its loop timing: {log}");
    }
    println!("harvest: {} apples, by state {:?}", s.apples.len(), s.apples_by_state);
}

#[test]
fn a_killed_agent_is_seen_gone_and_its_apple_goes_to_another_arm() {
    let _one = lock();
    let mut d = Deployment::new("bank-3-small.toml", "");
    d.start_all(&ARMS);
    // The arms' reach, to pick a victim whose apple another arm can take
    // over (the top arm alone reaches the top of the canopy).
    let bank = vinebank_config::BankConfig::load(d.config()).expect("the test's bank");
    let reaches: Vec<vinebank_coordinator::ArmReach> = vinebank_coordinator::ArmReach::all_for_bank(&bank);
    let another_arm_holds = |victim: vinebank_msg::ArmId, apple: &vinebank_msg::AppleEntry, x: f64| {
        let world = nalgebra::Vector3::from(apple.world_m);
        vinebank_coordinator::windows_for_all(&reaches, &world).iter().any(|w| w.arm != victim && w.from_x_m <= x && w.to_x_m > x + 0.05)
    };
    // Wait until such an arm is well into a pick (its apple assigned, arm extending or grasping).
    let (victim, apple) = d.wait_for_coordinator(Duration::from_secs(120), "an arm mid-pick on an apple another arm reaches", |s| {
        s.arms
            .iter()
            .filter(|a| a.alive && matches!(a.phase, ArmPhase::Extend | ArmPhase::Grasp) && !a.queue.is_empty())
            .filter(|a| s.apples.iter().any(|e| e.apple == a.queue[0] && another_arm_holds(a.arm, e, s.platform_x_m)))
            .map(|a| (a.arm, a.queue[0]))
            .next()
    });
    let killed_at = vinebank_node::wall_now_s();
    d.kill(&format!("agent {}", victim.0));
    let gone_at = d.wait_for_coordinator(Duration::from_secs(15), "the coordinator to see the agent gone", |s| {
        s.arm_events.iter().rev().find(|e| e.arm == victim && !e.alive && e.time_s >= killed_at).map(|e| e.time_s)
    });
    let detection_ms = (gone_at - killed_at) * 1e3;
    println!("SIGKILL of arm {} seen by the coordinator after {detection_ms:.1} ms", victim.0);
    assert!((0.0..3000.0).contains(&detection_ms), "liveliness took {detection_ms} ms");
    let entry = d.wait_for_coordinator(Duration::from_secs(120), "the killed arm's apple to end", |s| {
        s.apples.iter().find(|a| a.apple == apple && a.state.is_final()).cloned()
    });
    assert_eq!(entry.state, AppleStateKind::Picked, "apple {} of the killed arm: {entry:?}\n{}", apple.0, d.logs());
    assert_ne!(entry.arm, Some(victim), "picked by another arm");
    let s = d.wait_for_coordinator(Duration::from_secs(180), "the harvest to finish", |s| s.finished.then(|| s.clone()));
    assert!(d.terminate("scene"));
    d.check_book(&s);
}

#[test]
fn a_stopped_coordinator_holds_the_agents_and_a_restarted_one_finishes_without_double_picks() {
    let _one = lock();
    let mut d = Deployment::new("bank-3-small.toml", "");
    d.start_all(&ARMS);
    // 1. Restart at once, while an arm is mid-pick: the new coordinator adopts that pick.
    let busy = d.wait_for_coordinator(Duration::from_secs(60), "an arm early in a pick", |s| {
        s.arms.iter().find(|a| !a.queue.is_empty() && matches!(a.phase, ArmPhase::Aim | ArmPhase::Extend)).map(|a| (a.arm, a.queue[0]))
    });
    d.kill("coordinator");
    d.spawn("coordinator", &["coordinator"]);
    // Adopted, and the apple in the new book (vision re-announces it within a period).
    let adopted = d.wait_for_coordinator(Duration::from_secs(20), "the new coordinator to adopt the pick in flight", |s| {
        if s.adopted >= 1 { s.apples.iter().find(|a| a.apple == busy.1).cloned() } else { None }
    });
    println!("restart within the watchdog: arm {} kept apple {} ({adopted:?})", busy.0.0, busy.1.0);
    assert!(adopted.arm == Some(busy.0) || adopted.state != AppleStateKind::Assigned, "the adopted apple went to another arm: {adopted:?}");
    // 2. Stop it for longer than the watchdog: every agent holds retracted.
    d.wait_for_coordinator(Duration::from_secs(60), "a first pick and an arm busy", |s| {
        (s.count(AppleStateKind::Picked) >= 1 && s.arms.iter().any(|a| !a.queue.is_empty())).then_some(())
    });
    let picks_at_stop = scene_picks_so_far(&mut d);
    let stopped_at = Instant::now();
    d.kill("coordinator");
    let watchdog_s = 2.0;
    let mut tripped_after = BTreeMap::new();
    wait_until(Duration::from_secs(30), "every agent to hold retracted", || {
        // One status answer per arm and turn, for both questions (an answer
        // that times out in one query must not hide a trip seen in the next).
        let mut all_idle = true;
        for a in ARMS {
            let st = d.arm_status(a);
            if let Some(st) = &st
                && st.watchdog_tripped
            {
                tripped_after.entry(a).or_insert_with(|| stopped_at.elapsed().as_secs_f64());
            }
            all_idle &= st.is_some_and(|s| s.watchdog_tripped && s.phase == ArmPhase::Idle && s.pose[0] < 0.4);
        }
        all_idle.then_some(())
    });
    for (a, t) in &tripped_after {
        println!("arm {a}: watchdog seen tripped {t:.2} s after the coordinator died");
        assert!(*t < watchdog_s + 1.0, "arm {a} tripped only after {t:.2} s");
    }
    assert_eq!(tripped_after.len(), ARMS.len());
    // 3. A new coordinator: the harvest resumes and ends with no apple picked twice.
    d.spawn("coordinator", &["coordinator"]);
    let s = d.wait_for_coordinator(Duration::from_secs(180), "the restarted coordinator to finish", |s| s.finished.then(|| s.clone()));
    assert!(d.terminate("scene"));
    d.check_book(&s);
    let r = d.scene_report();
    let picks = r.picked_by.len();
    assert!(picks > picks_at_stop, "no pick after the restart: {picks_at_stop} before, {picks} at the end: {r:?}");
    for a in ARMS {
        let st = d.arm_status(a).expect("agent alive");
        assert!(!st.watchdog_tripped, "arm {a} works again: {st:?}");
    }
}

/// Picks so far, as the arms report them (their status counts).
fn scene_picks_so_far(d: &mut Deployment) -> usize {
    ARMS.iter().filter_map(|&a| d.arm_status(a)).map(|s| s.picks as usize).sum()
}

#[test]
fn bad_messages_are_counted_and_a_detection_out_of_reach_says_why() {
    let _one = lock();
    let mut d = Deployment::new("bank-3-small.toml", "");
    d.start_coordinator_alone();
    let detections = Topic::bank(TopicKind::Detections);
    let state = Topic::arm(TopicKind::ArmState, vinebank_msg::ArmId(1));
    let t = d.transport();
    wait_until(Duration::from_secs(10), "the coordinator's subscriptions", || t.has_subscribers(&detections).ok()?.then_some(()));
    let version = u8::try_from(vinebank_msg::WIRE_VERSION).expect("small");
    t.publish(&state, &[version, 200, 3, 4]).expect("publish garbage");
    t.publish(&detections, &[]).expect("publish empty");
    t.publish_as(&detections, b"{\"not\": \"a list\"}", PayloadFormat::Json).expect("publish bad JSON");
    t.publish_as(
        &detections,
        br#"[{"id": 900, "x": 0.0, "y": 9.0, "z": 1.0}, {"id": 901, "x": 0.0, "y": 1.3, "z": 1.6}]"#,
        PayloadFormat::Json,
    )
    .expect("publish JSON detections");
    let s = d.wait_for_coordinator(Duration::from_secs(10), "the coordinator to take the detections", |s| {
        (s.apples.len() == 2).then(|| s.clone())
    });
    assert!(s.malformed_messages >= 3, "{s:?}");
    let far = s.apples.iter().find(|a| a.apple.0 == 900).expect("apple 900");
    assert_eq!(far.state, AppleStateKind::Unreachable);
    let why = far.reason.clone().unwrap_or_default();
    assert!(why.contains("nearest arm") && !why.is_empty(), "{why}");
    let near = s.apples.iter().find(|a| a.apple.0 == 901).expect("apple 901");
    assert_eq!(near.state, AppleStateKind::Unassigned, "in reach, no arm alive yet: {near:?}");
    // One message past the bank's apples-per-message limit: refused whole, counted and logged with the limit's name.
    let limit = vinebank_config::BankConfig::load(d.config()).expect("the test's bank").coordinator.max_apples_per_message;
    let flood: Vec<String> = (0..=limit).map(|i| format!(r#"{{"id": {}, "x": 0.0, "y": 1.3, "z": 1.6}}"#, 100_000 + i)).collect();
    d.transport().publish_as(&detections, format!("[{}]", flood.join(",")).as_bytes(), PayloadFormat::Json).expect("publish the flood");
    let s = d.wait_for_coordinator(Duration::from_secs(20), "the flood refused", |s| (s.detections_refused == 1).then(|| s.clone()));
    assert_eq!(
        s.apples.len() + s.apples_pending,
        2,
        "nothing of the flood taken: {} in the book, {} pending",
        s.apples.len(),
        s.apples_pending
    );
    assert_eq!(s.apples_refused, 0);
    let log = d.logs();
    assert!(
        log.contains(&format!("refused a detections message of {} apples", limit + 1))
            && log.contains("coordinator.max_apples_per_message"),
        "{log}"
    );
    assert!(d.terminate("coordinator"), "still alive after the bad messages\n{}", d.logs());
}

#[test]
fn a_burst_of_ten_thousand_detections_does_not_delay_the_heartbeats() {
    let _one = lock();
    let mut d = Deployment::new("bank-3-small.toml", "");
    let first = d.start_coordinator_alone();
    let period_s = vinebank_config::BankConfig::load(d.config()).expect("the test's bank").heartbeat_period_s;
    let detections = Topic::bank(TopicKind::Detections);
    let t = d.transport();
    let beats = t.subscribe(vinebank_msg::TopicFilter::all(TopicKind::CoordinatorHeartbeat)).expect("subscribe");
    wait_until(Duration::from_secs(10), "the coordinator's subscriptions", || t.has_subscribers(&detections).ok()?.then_some(()));
    // A canopy's worth of apples at once: a lattice in front of the bank, most in reach.
    let apples: Vec<vinebank_msg::DetectedApple> = (0..10_000u32)
        .map(|i| {
            let p = [-1.5 + 0.03 * f64::from(i % 100), 1.0 + 0.06 * f64::from((i / 100) % 10), 0.8 + 0.12 * f64::from(i / 1000)];
            samples::detected(10_000 + i, p)
        })
        .collect();
    let burst = vinebank_msg::Message::Detections(samples::detections(first.time_s, 0.0, apples));
    // Heartbeats before the burst set the baseline the burst must keep.
    let mut arrivals: Vec<Instant> = Vec::new();
    let mut rx = Vec::new();
    let mut collect = |t: &mut vinebank_zenoh::ZenohTransport, arrivals: &mut Vec<Instant>, n: usize| {
        let deadline = Instant::now() + Duration::from_secs(30);
        while arrivals.len() < n && Instant::now() < deadline {
            let _ = t.wait(Duration::from_millis(50));
            rx.clear();
            t.poll(beats, &mut rx).expect("poll");
            arrivals.extend(rx.iter().map(|_| Instant::now()));
        }
    };
    collect(t, &mut arrivals, 2);
    let before = arrivals.len();
    let sent = Instant::now();
    t.publish(&detections, &vinebank_msg::encode(&burst)).expect("publish the burst");
    // Eight heartbeat periods while the burst is being taken in.
    collect(t, &mut arrivals, before + 8);
    assert!(arrivals.len() >= before + 8, "heartbeats stopped during the burst\n{}", d.logs());
    let gaps_s: Vec<f64> = arrivals.windows(2).map(|w| (w[1] - w[0]).as_secs_f64()).collect();
    let worst = gaps_s.iter().copied().fold(0.0, f64::max);
    assert!(worst <= period_s + 0.05, "a heartbeat came {worst:.3} s after the one before (period {period_s} s): gaps {gaps_s:?}");
    // The burst really was there and is being taken in: every apple is in the book or queued, none lost.
    let s = d.wait_for_coordinator(Duration::from_secs(20), "the burst in the book", |s| {
        (s.apples.len() + s.apples_pending == 10_000 && !s.apples.is_empty()).then(|| s.clone())
    });
    assert!(sent.elapsed() > Duration::from_secs_f64(7.0 * period_s), "the heartbeats were watched over the burst");
    assert_eq!(s.malformed_messages, 0, "{s:?}");
    assert!(d.terminate("coordinator"), "still alive after the burst\n{}", d.logs());
}

#[test]
fn up_starts_the_bank_and_ctrl_c_stops_every_process() {
    let _one = lock();
    let mut d = Deployment::new("bank-3-small.toml", "");
    let up = std::process::Command::new(vinebank_bin())
        .args(["up", "--config"])
        .arg(d.config())
        .env(vinebank_tests::deployment::PREFIX_ENV, d.prefix())
        .stderr(std::fs::File::create(d.file("up.log")).expect("log"))
        .process_group(0)
        .spawn()
        .expect("start up");
    let mut up = UpGuard(up);
    let addr: std::net::SocketAddr = format!("127.0.0.1:{}", d.port()).parse().expect("address");
    wait_until(Duration::from_secs(20), "up's router listens", || std::net::TcpStream::connect(addr).is_ok().then_some(()));
    d.wait_for_coordinator(Duration::from_secs(60), "all three arms alive", |s| {
        (s.arms.iter().filter(|a| a.alive).count() == 3).then_some(())
    });
    signal(&up.0, nix::sys::signal::Signal::SIGINT);
    let status = wait_until(Duration::from_secs(30), "up to exit", || up.0.try_wait().ok().flatten());
    assert!(status.success(), "{}", std::fs::read_to_string(d.file("up.log")).unwrap_or_default());
    let log = std::fs::read_to_string(d.file("up.log")).unwrap_or_default();
    for who in ["router", "gateway", "coordinator", "scene", "arm 0", "arm 1", "arm 2"] {
        assert!(log.lines().any(|l| l.contains(who) && l.contains("stopped")), "{who} did not stop cleanly:\n{log}");
    }
    // Nothing answers any more: the router is gone with the rest.
    assert!(std::net::TcpStream::connect(addr).is_err(), "the router still listens");
}

#[test]
fn agents_and_coordinator_on_separate_hosts_meet_through_a_router() {
    let _one = lock();
    if !can_make_hosts() {
        return;
    }
    let tag = format!("{}", std::process::id() % 10_000);
    let hosts = Hosts::make(&tag, &["a", "c"]).unwrap_or_else(|e| panic!("making the test hosts: {e}"));
    let [r, a, c] = [hosts.router().expect("a router host").to_owned(), hosts.leaf(0), hosts.leaf(1)];
    let mut d = Deployment::new("bank-3-small.toml", "");
    let port = d.port();
    let text = std::fs::read_to_string(d.config()).expect("config");
    let local = format!("\"tcp/127.0.0.1:{port}\"");
    let write = |name: &str, endpoints: &str| {
        let path = d.file(name);
        std::fs::write(&path, text.replace(&local, endpoints)).expect("write host config");
        path
    };
    let router_cfg = write("router.toml", &format!("\"tcp/10.231.1.1:{port}\", \"tcp/10.231.2.1:{port}\""));
    let arm_cfg = write("arm-host.toml", &format!("\"tcp/10.231.1.1:{port}\""));
    let coord_cfg = write("coordinator-host.toml", &format!("\"tcp/10.231.2.1:{port}\""));
    // No route between the arm host and the coordinator host: only the router joins them.
    assert!(sh(&["ip", "-n", &a, "route", "get", "10.231.2.2"]).is_err(), "the arm host must have no route to the coordinator host");

    // Network namespaces share /dev/shm: each host gets an iceoryx2 prefix
    // of its own, so its processes meet over shared memory only with each
    // other and reach the other host through their gateways and the router.
    let base = d.prefix().to_owned();
    let prefix_of = |host: &str| format!("{base}{host}_");
    let run = |d: &mut Deployment, name: &str, args: &[&str], host: &str, cfg: &std::path::Path| {
        let prefix = prefix_of(host);
        d.spawn_on(name, args, &["ip", "netns", "exec", host], cfg, &prefix);
    };
    run(&mut d, "router", &["router"], &r, &router_cfg);
    wait_until(Duration::from_secs(20), "the router listens on both links", || {
        let ok =
            |host: &str, addr: &str| sh(&["ip", "netns", "exec", host, "bash", "-c", &format!("exec 3<>/dev/tcp/{addr}/{port}")]).is_ok();
        (ok(&a, "10.231.1.1") && ok(&c, "10.231.2.1")).then_some(())
    });
    run(&mut d, "gateway c", &["gateway"], &c, &coord_cfg);
    // The arm computer's gateway exports its own arms' keys only.
    run(&mut d, "gateway a", &["gateway", "--arms", "0,1,2"], &a, &arm_cfg);
    run(&mut d, "coordinator", &["coordinator"], &c, &coord_cfg);
    let report = d.file("scene.json").display().to_string();
    run(&mut d, "scene", &["scene", "--report", &report], &c, &coord_cfg);
    for arm in ARMS {
        let id = arm.to_string();
        run(&mut d, &format!("agent {arm}"), &["agent", "--arm", &id], &a, &arm_cfg);
    }
    let status = |host: &str, cfg: &std::path::Path| -> Option<CoordinatorStatusReport> {
        let out = std::process::Command::new("ip")
            .args(["netns", "exec", host])
            .arg(vinebank_bin())
            // The test hosts' links are plain TCP on test addresses.
            .args(["--insecure", "status", "--timeout-ms", "1000", "--config"])
            .arg(cfg)
            .output()
            .ok()?;
        serde_json::from_slice(&out.stdout).ok()
    };
    let deadline = Instant::now() + Duration::from_secs(240);
    let s = loop {
        if let Some(s) = status(&c, &coord_cfg)
            && s.finished
        {
            break s;
        }
        assert!(Instant::now() < deadline, "the multi-host harvest did not finish\n{}", d.logs());
        std::thread::sleep(Duration::from_millis(500));
    };
    // The arm host sees the coordinator too, through the router.
    assert!(status(&a, &arm_cfg).is_some(), "the arm host cannot ask the coordinator");
    assert!(d.terminate("scene"));
    d.check_book(&s);
    assert!(s.count(AppleStateKind::Picked) >= 4, "{s:?}");
    assert!(s.arms.iter().all(|x| x.alive), "{s:?}");
    drop(d);
    drop(hosts);
}

#[test]
fn a_python_client_reads_both_statuses_and_its_json_detection_gets_picked() {
    let _one = lock();
    if !python_with_zenoh() {
        skip_unless_ci("python3 with the eclipse-zenoh package is not installed (.ci/run installs it)");
        return;
    }
    let mut d = Deployment::new("bank-3-small.toml", "");
    d.start_all(&ARMS);
    d.wait_for_coordinator(Duration::from_secs(60), "all three arms alive", |s| {
        (s.arms.iter().filter(|a| a.alive).count() == 3).then_some(())
    });
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/python/bank_client.py");
    let bank = d.bank().to_owned();
    let router = format!("tcp/127.0.0.1:{}", d.port());
    let py = |args: &[&str]| {
        let out = std::process::Command::new("python3")
            .arg(&script)
            .args(["--bank", &bank, "--router", &router])
            .args(args)
            .output()
            .expect("run python3");
        assert!(out.status.success(), "python {args:?}: {}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    let coordinator: serde_json::Value = serde_json::from_str(&py(&["status"])).expect("coordinator status JSON");
    assert!(coordinator["apples_by_state"].is_object() && coordinator["arms"].as_array().is_some_and(|a| a.len() == 3), "{coordinator}");
    let arm: serde_json::Value = serde_json::from_str(&py(&["status", "--arm", "1"])).expect("arm status JSON");
    assert_eq!(arm["arm"], 1, "{arm}");
    assert!(arm["phase"].is_string() && arm["pose"].is_array() && arm["timing"]["ticks"].as_u64() > Some(0), "{arm}");
    py(&["detect", "1000", "0.0", "1.2", "1.55"]);
    let entry = d.wait_for_coordinator(Duration::from_secs(120), "the Python apple to end", |s| {
        s.apples.iter().find(|a| a.apple.0 == 1000 && a.state.is_final()).cloned()
    });
    assert_eq!(entry.state, AppleStateKind::Picked, "{entry:?}\n{}", d.logs());
}

#[test]
fn the_emergency_stop_halts_an_agent_and_releases_it() {
    let _one = lock();
    let mut d = Deployment::new("bank-3-small.toml", "");
    d.start_router();
    d.spawn("agent 1", &["agent", "--arm", "1"]);
    wait_until(Duration::from_secs(20), "the agent answers", || d.arm_status(1));
    // Engage from the test's own session, to time it: published -> in force in the agent's control loop.
    let estop = Topic::bank(TopicKind::Estop);
    wait_until(Duration::from_secs(10), "the agent's estop subscription", || d.transport().has_subscribers(&estop).ok()?.then_some(()));
    let m = vinebank_msg::Message::EmergencyStop(samples::press(0x1234));
    let published_at = vinebank_node::wall_now_s();
    d.transport().publish(&estop, &vinebank_msg::encode(&m)).expect("publish estop");
    let st = wait_until(Duration::from_secs(5), "the arm halted", || d.arm_status(1).filter(|s| s.phase == ArmPhase::Halted));
    assert!(st.faults.iter().any(|f| f.contains("emergency stop")), "{st:?}");
    let since = st.estop_since_s.expect("the agent says since when");
    let latency_ms = (since - published_at) * 1e3;
    println!("emergency stop in force {latency_ms:.2} ms after it was published");
    assert!((0.0..100.0).contains(&latency_ms), "{latency_ms} ms");
    // Garbage on the agent's own keys is counted and dropped; the agent lives on.
    let t = d.transport();
    t.publish(&Topic::arm(TopicKind::ArmAssignment, vinebank_msg::ArmId(1)), &[0xff, 0xff, 0x01]).expect("publish garbage");
    let release = d.estop_command(true).output().expect("estop release");
    assert!(release.status.success(), "{}", String::from_utf8_lossy(&release.stderr));
    let st = wait_until(Duration::from_secs(5), "the arm released", || d.arm_status(1).filter(|s| s.phase != ArmPhase::Halted));
    assert!(st.faults.is_empty() && st.estop_since_s.is_none(), "{st:?}");
    // The command line engages it too.
    let stop = d.estop_command(false).args(["--reason", "cli"]).output().expect("estop");
    assert!(stop.status.success(), "{}", String::from_utf8_lossy(&stop.stderr));
    wait_until(Duration::from_secs(5), "the arm halted by the CLI", || d.arm_status(1).filter(|s| s.phase == ArmPhase::Halted));
    assert!(d.terminate("agent 1"), "{}", d.logs());
    assert!(d.log("agent 1").contains("1 malformed"), "the garbage was counted: {}", d.log("agent 1"));
}
