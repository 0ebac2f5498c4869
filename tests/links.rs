//! Links: processes on a host of their own (a network namespace the test
//! makes, as root) that reach the bank's router over a lossy, slow link:
//! nftables drops a share of the host's packets each way, a relay delays
//! what it forwards. A harvest over such a link, the emergency stop of
//! eight arms behind it, and an agent that starts while its link is down
//! and lossy and joins when the link lets it.
//!
//! These tests run one at a time (each is a bank on two cores).

use std::sync::Mutex;
use std::time::{Duration, Instant};
use vinebank_msg::{AppleStateKind, ArmId, ArmPhase, Message, Topic, TopicKind, encode};
use vinebank_testbed::LinkDelay;
use vinebank_testbed::tuning::LOSSY_LEASE_MS;
use vinebank_tests::deployment::{Deployment, wait_until};
use vinebank_tests::hosts::{Hosts, can_make_hosts};
use vinebank_transport::Transport;

static ONE_BANK_AT_A_TIME: Mutex<()> = Mutex::new(());

fn lock() -> std::sync::MutexGuard<'static, ()> {
    ONE_BANK_AT_A_TIME.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// What one harvest over the arm host's link gave.
struct LinkHarvest {
    picked: usize,
    apples_per_h: f64,
    states: std::collections::BTreeMap<AppleStateKind, usize>,
}

/// Host a, a network namespace of its own joined to this one (the router's
/// host) through a relay with `delay` each way, `loss_percent` % of host
/// a's packets dropped each way, its link cut too if `cut`; `host_patch`
/// (TOML) is appended to host a's copy of the config. The router is up.
/// Drop the deployment before the relay and the hosts.
struct HostBehindALink {
    _relay: vinebank_testbed::DelayRelay,
    hosts: Hosts,
    /// Host a's config file (its processes connect through the relay).
    config: std::path::PathBuf,
    /// Host a's iceoryx2 prefix.
    prefix: String,
    /// Where host a's processes connect (the relay).
    relay_addr: std::net::SocketAddr,
}

fn host_behind_a_link(d: &mut Deployment, tag: &str, loss_percent: u32, delay: LinkDelay, cut: bool, host_patch: &str) -> HostBehindALink {
    let hosts = Hosts::around_this_host(tag, &["a"]).unwrap_or_else(|e| panic!("making the test hosts: {e}"));
    let port = d.port();
    let text = std::fs::read_to_string(d.config())
        .expect("config")
        .replace("transport.link.tx.lease = 2000", &format!("transport.link.tx.lease = {LOSSY_LEASE_MS}"))
        // Heartbeats estimate a clock's offset from their one-way delay: behind
        // 50 +- 20 ms (and TCP's retransmissions at 10 % loss) the delay alone
        // nears the 50 ms limit, so this link's bank allows 250 ms.
        .replace("max_clock_offset_ms = 50", "max_clock_offset_ms = 250");
    std::fs::write(d.config(), &text).expect("write config");
    let relay_at: std::net::SocketAddr = format!("{}:0", Hosts::router_addr(0)).parse().expect("address");
    let relay = vinebank_testbed::DelayRelay::start(relay_at, ([127, 0, 0, 1], port).into(), delay, 1).expect("relay");
    let config = d.file("host-a.toml");
    let host_text = text.replace(&format!("\"tcp/127.0.0.1:{port}\""), &format!("\"tcp/{}\"", relay.addr()));
    std::fs::write(&config, format!("{host_text}\n{host_patch}\n")).expect("host a config");
    if loss_percent > 0 {
        hosts.lose(0, loss_percent).unwrap_or_else(|e| panic!("packet loss on host a (is nftables installed?): {e}"));
    }
    if cut {
        hosts.cut(0).unwrap_or_else(|e| panic!("cutting host a's link: {e}"));
    }
    d.start_router();
    let prefix = format!("{}a_", d.prefix());
    HostBehindALink { relay_addr: relay.addr(), _relay: relay, hosts, config, prefix }
}

/// A bank from `fixture` with the agents of `arms` (and their gateway) on
/// host a of [`host_behind_a_link`]; the router is up and the agents are
/// started. Drop the deployment before the relay and the hosts.
fn agents_behind_a_link(fixture: &str, tag: &str, arms: &[u16], loss_percent: u32, delay: LinkDelay) -> (Deployment, HostBehindALink) {
    let mut d = Deployment::new(fixture, "");
    let host = host_behind_a_link(&mut d, tag, loss_percent, delay, false, "");
    let a = host.hosts.leaf(0);
    if d.local_is_iceoryx2() {
        d.spawn_on("gateway a", &["gateway"], &["ip", "netns", "exec", &a], &host.config, &host.prefix);
    }
    for arm in arms {
        let id = arm.to_string();
        d.spawn_on(&format!("agent {arm}"), &["agent", "--arm", &id], &["ip", "netns", "exec", &a], &host.config, &host.prefix);
    }
    (d, host)
}

/// A whole harvest of the small bank with its three agents behind the
/// link of [`agents_behind_a_link`].
fn harvest_over_a_link(tag: &str, loss_percent: u32, delay: LinkDelay) -> LinkHarvest {
    let (mut d, host) = agents_behind_a_link("bank-3-small.toml", tag, &[0, 1, 2], loss_percent, delay);
    let started = std::time::Instant::now();
    let log = d.file("harvest.csv").display().to_string();
    d.spawn("coordinator", &["coordinator", "--harvest-log", &log]);
    let report = d.file("scene.json").display().to_string();
    d.spawn("scene", &["scene", "--report", &report]);
    let s = d.wait_for_coordinator(Duration::from_secs(300), "the harvest to finish", |s| s.finished.then(|| s.clone()));
    let elapsed_h = started.elapsed().as_secs_f64() / 3600.0;
    for e in &s.apples {
        assert!(e.state.is_final(), "apple {} ends {} (loss {loss_percent} %)", e.apple.0, e.state);
    }
    assert!(d.terminate("scene"));
    let report = d.scene_report();
    assert_eq!(report.double_picks, 0, "{report:?}");
    for (apple, arms) in &report.picked_by {
        assert_eq!(arms.len(), 1, "apple {apple} picked more than once: {report:?}");
    }
    let picked = report.picked_by.len();
    let states = s.apples_by_state.into_iter().filter(|(_, n)| *n > 0).collect();
    drop(d);
    drop(host);
    #[allow(clippy::cast_precision_loss)]
    LinkHarvest { picked, apples_per_h: picked as f64 / elapsed_h, states }
}

#[test]
fn a_harvest_over_a_lossy_slow_link_completes_with_every_apple_final_and_none_picked_twice() {
    let _one = lock();
    if !can_make_hosts() {
        return;
    }
    let tag = format!("{}", std::process::id() % 10_000);
    let lossy = harvest_over_a_link(&tag, 10, LinkDelay { mean: Duration::from_millis(50), jitter: Duration::from_millis(20) });
    // Throughput is printed, not asserted (a shared 2-core machine): the
    // fault table's `lossy-link` row compares it with a fault-free harvest.
    println!("arm host's link, 10 % loss + 50 +- 20 ms: {} picked, {:.0} apples/h {:?}", lossy.picked, lossy.apples_per_h, lossy.states);
    assert!(lossy.picked >= 1, "nothing picked over the lossy link: {:?}", lossy.states);
}

/// Test hosts are gone when dropped: the same names can be made again at
/// once. (A namespace's deletion is asynchronous in the kernel; a veth pair
/// left to go with it was still there when the next test made its hosts
/// under the same names, and that test failed with "File exists".)
#[test]
fn test_hosts_are_gone_when_dropped_and_their_names_can_be_made_again_at_once() {
    let _one = lock();
    if !can_make_hosts() {
        return;
    }
    let tag = format!("{}", std::process::id() % 10_000 + 3);
    for round in 0..5 {
        let hosts = Hosts::around_this_host(&tag, &["a"]).unwrap_or_else(|e| panic!("round {round}: {e}"));
        hosts.lose(0, 10).unwrap_or_else(|e| panic!("round {round}: packet loss (is nftables installed?): {e}"));
        drop(hosts);
        let out = std::process::Command::new("ip").args(["-o", "link", "show"]).output().expect("ip link");
        let links = String::from_utf8_lossy(&out.stdout);
        assert!(!links.contains(&format!("vb{tag}ra")), "round {round}: the link outlived its hosts: {links}");
    }
}

#[test]
fn the_stop_halts_eight_arms_behind_a_lossy_slow_link() {
    let _one = lock();
    if !can_make_hosts() {
        return;
    }
    // Not the harvest's tag: two tests never share names.
    let tag = format!("{}", std::process::id() % 10_000 + 2);
    let arms: Vec<u16> = (0..8).collect();
    let delay = LinkDelay { mean: Duration::from_millis(50), jitter: Duration::from_millis(20) };
    let (mut d, host) = agents_behind_a_link("bank-8.toml", &tag, &arms, 10, delay);
    d.spawn("coordinator", &["coordinator"]);
    d.wait_for_coordinator(Duration::from_secs(120), "all eight arms heard", |s| {
        (s.arms.iter().filter(|a| a.alive && a.excluded.is_none()).count() == 8).then_some(())
    });
    let stop_topic = Topic::bank(TopicKind::Estop);
    let mut latencies_ms = Vec::new();
    let (mut asked, mut unanswered) = (0u32, 0u32);
    for round in 0..3u64 {
        let issued_s = vinebank_node::wall_now_s();
        let id = vinebank_msg::StopId(0x5700 + round);
        let m = Message::EmergencyStop(vinebank_msg::EmergencyStop { id, reason: format!("round {round}"), issued_s });
        d.transport().publish(&stop_topic, &encode(&m)).expect("publish the stop");
        let mut sent = Instant::now();
        for &arm in &arms {
            // The same command again every second, as an operator would
            // press again (a fresh publisher's first put was seen lost at
            // start-up; the latch takes a repeat as the same stop). The
            // figure still counts from the first press. A failure says what
            // the arm last answered and how many queries went unanswered.
            let deadline = Instant::now() + Duration::from_secs(30);
            let mut last = None;
            let st = loop {
                if sent.elapsed() > Duration::from_secs(1) {
                    let _ = d.transport().publish(&stop_topic, &encode(&m));
                    sent = Instant::now();
                }
                asked += 1;
                match d.arm_status(arm) {
                    Some(s) if s.phase == ArmPhase::Halted && s.stop.as_ref().is_some_and(|l| l.in_force.contains(&id)) => break s,
                    Some(s) => last = Some((s.phase, s.stop, s.faults)),
                    None => unanswered += 1,
                }
                assert!(
                    Instant::now() < deadline,
                    "timed out waiting until arm {arm} halted (round {round}): {asked} status queries so far, {unanswered} unanswered; its last answer: {last:?}"
                );
                std::thread::sleep(Duration::from_millis(50));
            };
            let since = st.estop_since_s.expect("the agent says since when");
            latencies_ms.push((since - issued_s) * 1e3);
        }
        d.estop(true);
        for &arm in &arms {
            wait_until(Duration::from_secs(20), &format!("arm {arm} released"), || {
                d.arm_status(arm).filter(|s| s.stop.as_ref().is_some_and(|l| !l.engaged()))
            });
        }
    }
    latencies_ms.sort_by(f64::total_cmp);
    let p50 = latencies_ms[latencies_ms.len() / 2];
    let max = latencies_ms[latencies_ms.len() - 1];
    println!(
        "stop published -> halted, 8 arms behind 10 % loss + 50 +- 20 ms, {} samples: p50 {p50:.0} ms, max {max:.0} ms; {unanswered} of {asked} status queries unanswered",
        latencies_ms.len()
    );
    // The figure is printed (docs/results/ has it); the test asserts that
    // every arm halted, each after the stop was published.
    assert!(latencies_ms[0] >= 0.0, "an arm halted before the stop was published: {latencies_ms:?}");
    drop(d);
    drop(host);
}

/// An agent (a Zenoh client of its own on host a, no gateway) is started
/// while its link is down: it keeps trying, says so once with the endpoint
/// and the reason, and the coordinator's status names its arm as never
/// heard. The link comes back dropping 30 % of the packets each way: the
/// agent joins within 60 s and picks (the only arm, so every pick is its).
#[test]
fn an_agent_started_on_a_down_then_lossy_link_keeps_trying_joins_within_60_s_and_picks() {
    let _one = lock();
    if !can_make_hosts() {
        return;
    }
    let tag = format!("{}", std::process::id() % 10_000 + 1);
    let mut d = Deployment::new("bank-3-small.toml", "");
    let no_delay = LinkDelay { mean: Duration::ZERO, jitter: Duration::ZERO };
    let host = host_behind_a_link(&mut d, &tag, 30, no_delay, true, "[transport]\nlocal = \"zenoh\"\n");
    let a = host.hosts.leaf(0);
    d.spawn("coordinator", &["coordinator"]);
    d.spawn_on("agent 2", &["agent", "--arm", "2"], &["ip", "netns", "exec", &a], &host.config, &host.prefix);

    let said = wait_until(Duration::from_secs(30), "agent 2 says it cannot reach the router", || {
        d.log("agent 2").lines().find(|l| l.contains("cannot reach the router")).map(str::to_owned)
    });
    println!("while the link is down: {said}");
    assert!(said.contains(&host.relay_addr.to_string()), "the line names the endpoint: {said}");
    let s = d.wait_for_coordinator(Duration::from_secs(20), "arm 2 in the status", |s| s.arms.iter().find(|x| x.arm == ArmId(2)).cloned());
    assert!(!s.alive, "arm 2 joined over a cut link: {s:?}");
    assert_eq!(s.excluded.as_deref(), Some(vinebank_coordinator::NEVER_HEARD), "{s:?}");
    assert!(d.wait_exit("agent 2", Duration::ZERO).is_none(), "agent 2 gave up:\n{}", d.log("agent 2"));

    host.hosts.heal(0).unwrap_or_else(|e| panic!("healing host a's link: {e}"));
    let healed = Instant::now();
    d.wait_for_coordinator(Duration::from_secs(60), "arm 2 joined over the 30 % lossy link", |s| {
        s.arms.iter().any(|x| x.arm == ArmId(2) && x.alive && x.starts >= 1).then_some(())
    });
    let joined_s = healed.elapsed().as_secs_f64();
    let log = d.log("agent 2");
    assert_eq!(log.matches("cannot reach the router").count(), 1, "the wait is said once:\n{log}");
    println!(
        "agent 2 joined {joined_s:.1} s after its link came back at 30 % loss; {}",
        log.lines().find(|l| l.contains("reached the router")).unwrap_or("(no reach line)")
    );

    let report = d.file("scene.json").display().to_string();
    d.spawn("scene", &["scene", "--report", &report]);
    let s = d.wait_for_coordinator(Duration::from_secs(240), "arm 2 picks over the lossy link", |s| {
        (s.count(AppleStateKind::Picked) >= 1 || s.finished).then(|| s.clone())
    });
    let picked = s.count(AppleStateKind::Picked);
    println!("over the 30 % lossy link: {:?}", s.apples_by_state);
    assert!(picked >= 1, "arm 2 picked nothing over the lossy link: {:?}", s.apples_by_state);
    assert!(s.apples.iter().filter(|e| e.state == AppleStateKind::Picked).all(|e| e.arm == Some(ArmId(2))), "{s:?}");
    drop(d);
    drop(host);
}
