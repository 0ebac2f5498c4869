//! The supervisor against real short-lived processes (`/bin/sh`).

use super::*;
use std::process::Command;

fn sh(script: &str) -> std::io::Result<Child> {
    Command::new("/bin/sh").arg("-c").arg(script).spawn()
}

fn spec(name: &str, script: &str, expendable: bool) -> ChildSpec {
    ChildSpec { name: name.into(), args: vec![script.into()], stop_rank: 0, expendable }
}

/// Turns until `done` says so or 20 s pass (restart delays are 0.5 s and up).
fn turn_until(s: &mut Supervisor<'_>, events: &mut Vec<Event>, done: &dyn Fn(&[Event]) -> bool) -> Result<(), SupervisorError> {
    let deadline = Instant::now() + Duration::from_secs(20);
    while !done(events) {
        assert!(Instant::now() < deadline, "no end within 20 s: {events:?}");
        s.turn(&|| false, &mut |e| events.push(e))?;
        s.wait(Duration::from_millis(50));
    }
    Ok(())
}

#[test]
fn the_back_off_doubles_up_to_its_cap() {
    assert_eq!(restart_delay(1), RESTART_BACKOFF);
    assert_eq!(restart_delay(2), RESTART_BACKOFF * 2);
    assert_eq!(restart_delay(3), RESTART_BACKOFF * 4);
    assert_eq!(restart_delay(6), RESTART_BACKOFF_MAX);
    assert_eq!(restart_delay(u32::MAX), RESTART_BACKOFF_MAX);
}

#[test]
fn a_dying_child_is_restarted_then_left_down_at_the_limit() {
    let launch = |_: &str, args: &[String]| sh(&args[0]);
    let mut s = Supervisor::new(RestartPolicy { restart: true, limit: 1 }, &launch).expect("supervisor");
    s.start(spec("arm 1", "exit 3", true)).expect("start");
    let mut events = Vec::new();
    turn_until(&mut s, &mut events, &|e| e.iter().any(|e| matches!(e, Event::LeftDown { .. }))).expect("an arm is expendable");
    assert!(matches!(&events[0], Event::Restarting { restart: 1, limit: 1, .. }), "{events:?}");
    assert!(matches!(&events[1], Event::Restarted { restart: 1, .. }), "{events:?}");
    assert!(matches!(&events[2], Event::LeftDown { restarts: 1, status, .. } if status.code() == Some(3)), "{events:?}");
    assert_eq!(s.restarts(), 1);
    assert_eq!(events[0].to_string(), "arm 1 exited (exit status: 3); restart 1 of 1 in 0.5 s");
}

#[test]
fn a_child_that_is_not_expendable_ends_supervision_at_the_limit() {
    let launch = |_: &str, args: &[String]| sh(&args[0]);
    let mut s = Supervisor::new(RestartPolicy { restart: true, limit: 0 }, &launch).expect("supervisor");
    s.start(spec("coordinator", "exit 1", false)).expect("start");
    let mut events = Vec::new();
    let err = turn_until(&mut s, &mut events, &|_| false).expect_err("the limit is 0");
    assert!(matches!(err, SupervisorError::LimitReached { restarts: 0, .. }), "{err}");
    assert!(err.to_string().starts_with("coordinator exited"), "{err}");
}

#[test]
fn without_restarts_the_first_death_ends_supervision() {
    let launch = |_: &str, args: &[String]| sh(&args[0]);
    let mut s = Supervisor::new(RestartPolicy { restart: false, limit: 5 }, &launch).expect("supervisor");
    s.start(spec("scene", "exit 0", false)).expect("start");
    let err = turn_until(&mut s, &mut Vec::new(), &|_| false).expect_err("no restarts");
    assert!(matches!(err, SupervisorError::Exited { .. }), "{err}");
}

#[test]
fn a_child_that_cannot_start_is_named() {
    let launch = |_: &str, _: &[String]| Command::new("/nonexistent/vinebank").spawn();
    let mut s = Supervisor::new(RestartPolicy { restart: true, limit: 5 }, &launch).expect("supervisor");
    let err = s.start(spec("router", "", false)).expect_err("no such binary");
    assert_eq!(err.to_string(), "starting router");
    assert!(std::error::Error::source(&err).is_some(), "the cause is kept");
}

#[test]
fn stop_all_ends_every_child_and_kills_one_that_ignores_sigterm() {
    let launch = |_: &str, args: &[String]| sh(&args[0]);
    let mut s = Supervisor::new(RestartPolicy { restart: true, limit: 5 }, &launch).expect("supervisor");
    s.start(ChildSpec { stop_rank: 1, ..spec("polite", "exec sleep 30", false) }).expect("start");
    // The shell ignores SIGTERM and loops: only SIGKILL ends it. It says
    // when its trap is set (a SIGTERM before that would end it at once).
    let ready = std::env::temp_dir().join(format!("vinebank-supervisor-test-{}", std::process::id()));
    let _ = std::fs::remove_file(&ready);
    let script = format!("trap '' TERM; : > '{}'; while :; do sleep 0.05; done", ready.display());
    s.start(spec("stubborn", &script, false)).expect("start");
    let waiting = Instant::now();
    while !ready.exists() {
        assert!(waiting.elapsed() < Duration::from_secs(10), "the stubborn child never set its trap");
        std::thread::sleep(Duration::from_millis(5));
    }
    let _ = std::fs::remove_file(&ready);
    let mut events = Vec::new();
    let started = Instant::now();
    s.stop_all(Duration::from_millis(500), &mut |e| events.push(e));
    assert!(started.elapsed() < Duration::from_secs(10), "stopping took {:?}", started.elapsed());
    assert_eq!(events.len(), 1, "only the stubborn child is killed: {events:?}");
    assert!(matches!(&events[0], Event::Killed { name, .. } if name == "stubborn"), "{events:?}");
    assert!(s.children.iter_mut().all(|c| matches!(c.child.try_wait(), Ok(Some(_)))), "every child ended");
}
