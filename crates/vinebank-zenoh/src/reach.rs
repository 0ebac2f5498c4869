//! Reaching the router: a process on a radio link keeps trying.
//!
//! A Zenoh client tries its `connect.endpoints` once when its session
//! opens and, by Zenoh's default for clients, fails the open if none
//! answers. On a lossy link one lost handshake is enough for that, and a
//! process that exits on it never joins the bank (an arm behind a radio
//! link stays out of the harvest). So the bank's processes open their
//! session through [`open_reaching`]: the open is tried again with a
//! doubling back-off until it succeeds or the caller stops waiting; the
//! first failure is said once, naming the endpoints and the reason, and
//! the join is said when it comes. Once a session is open, Zenoh itself
//! re-connects a lost link.

use crate::tuning::{FIRST_RETRY, MAX_RETRY};
use crate::{ZenohError, ZenohTransport};
use std::net::ToSocketAddrs;
use std::time::{Duration, Instant};

/// How long to wait after the `failures`-th failed try (1-based) before the next.
#[must_use]
pub fn retry_delay(failures: u32) -> Duration {
    FIRST_RETRY.saturating_mul(1u32 << failures.saturating_sub(1).min(16)).min(MAX_RETRY)
}

/// Whether Zenoh's open error says that no endpoint could be reached (worth
/// trying again), as opposed to a session that cannot be made at all.
#[must_use]
pub fn is_unreachable(zenoh_reason: &str) -> bool {
    zenoh_reason.contains("Unable to connect")
}

/// Why `endpoint` (`tcp/host:port`, `tls/...`; metadata after `?` or `#`
/// ignored) does not answer, asked of the operating system with one TCP
/// connect: "connection refused", "timed out", "no route to host"; or,
/// when TCP connects, that it is the Zenoh session that failed.
#[must_use]
pub fn probe(endpoint: &str, timeout: Duration) -> String {
    let address = endpoint.split(['?', '#']).next().unwrap_or(endpoint);
    let Some((_, host_port)) = address.split_once('/') else {
        return "not a protocol/address endpoint".into();
    };
    let addrs = match host_port.to_socket_addrs() {
        Ok(a) => a.collect::<Vec<_>>(),
        Err(e) => return format!("cannot resolve {host_port}: {e}"),
    };
    let Some(addr) = addrs.first() else {
        return format!("{host_port} resolves to no address");
    };
    match std::net::TcpStream::connect_timeout(addr, timeout) {
        Ok(_) => {
            "TCP connects, but the Zenoh handshake did not complete (a lossy link, or credentials, TLS or Zenoh version the router refuses)"
                .into()
        }
        Err(e) => e.to_string(),
    }
}

/// Opens a session of bank `bank` with `config`, trying again after
/// [`retry_delay`] while no endpoint answers, as long as `keep_trying`
/// (asked with the time waited so far, every 100 ms) says so. `say`
/// hears one line at the first failure (the endpoints, the reason, the
/// back-off) and one when the session opens after failures.
///
/// # Errors
/// [`ZenohError::Unreachable`] when `keep_trying` gives up;
/// [`ZenohError::Open`] at once for an error that no retry mends.
pub fn open_reaching(
    config: &zenoh::Config,
    bank: &str,
    keep_trying: &mut dyn FnMut(Duration) -> bool,
    say: &mut dyn FnMut(String),
) -> Result<ZenohTransport, ZenohError> {
    let started = Instant::now();
    let mut failures = 0u32;
    loop {
        match ZenohTransport::open(config.clone(), bank) {
            Ok(t) => {
                if failures > 0 {
                    say(format!("reached the router after {} tries ({:.1} s)", failures + 1, started.elapsed().as_secs_f64()));
                }
                return Ok(t);
            }
            Err(ZenohError::Open(e)) if is_unreachable(&e.to_string()) => {
                let reason = e.to_string();
                failures += 1;
                let targets = crate::config::endpoints_of(config);
                if failures == 1 {
                    let why: Vec<String> = targets.iter().map(|e| format!("{e}: {}", probe(e, Duration::from_secs(1)))).collect();
                    say(format!(
                        "cannot reach the router ({}); trying again every {:.1} s to {:.0} s until it answers",
                        if why.is_empty() { "no connect endpoint is configured".to_owned() } else { why.join("; ") },
                        FIRST_RETRY.as_secs_f64(),
                        MAX_RETRY.as_secs_f64()
                    ));
                }
                let wake = Instant::now() + retry_delay(failures);
                while Instant::now() < wake {
                    if !keep_trying(started.elapsed()) {
                        let why = targets.first().map_or_else(|| reason.clone(), |e| probe(e, Duration::from_millis(500)));
                        return Err(ZenohError::Unreachable {
                            endpoints: targets.join(", "),
                            reason: why,
                            tries: failures,
                            waited_s: started.elapsed().as_secs_f64(),
                        });
                    }
                    std::thread::sleep(Duration::from_millis(100).min(wake.saturating_duration_since(Instant::now())));
                }
            }
            Err(e) => return Err(e),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{free_port, loopback_config};

    /// A client of a router on `router_port`, with a client's default
    /// connect rule: one try, then fail the open.
    fn client_of(router_port: u16) -> zenoh::Config {
        let mut config = loopback_config(free_port().expect("port"), &[router_port]).expect("config");
        config.insert_json5("mode", "\"client\"").expect("mode");
        config.insert_json5("listen/endpoints", "[]").expect("no listener");
        config
    }

    #[test]
    fn the_back_off_doubles_from_half_a_second_to_four() {
        let d: Vec<u128> = (1..=6).map(|n| retry_delay(n).as_millis()).collect();
        assert_eq!(d, vec![500, 1000, 2000, 4000, 4000, 4000]);
        assert_eq!(retry_delay(u32::MAX), MAX_RETRY);
    }

    #[test]
    fn a_probe_says_why_nothing_answers() {
        let port = free_port().expect("port");
        let why = probe(&format!("tcp/127.0.0.1:{port}"), Duration::from_millis(200));
        assert!(why.to_lowercase().contains("refused"), "{why}");
        let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
        let open = probe(&format!("tcp/{}", listener.local_addr().expect("addr")), Duration::from_millis(200));
        assert!(open.contains("Zenoh handshake"), "{open}");
        assert!(probe("nonsense", Duration::from_millis(10)).contains("not a protocol"));
    }

    /// A client's router comes up after it: the client waits, says so once,
    /// and joins (a peer here, as in Zenoh's own tests, listening on loopback).
    #[test]
    fn a_session_opens_once_its_router_comes_up_and_the_wait_is_said_once() {
        let router_port = free_port().expect("port");
        let config = client_of(router_port);
        let router = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(1200));
            ZenohTransport::open(loopback_config(router_port, &[]).expect("config"), "reach").expect("the late router opens")
        });
        let mut said = Vec::new();
        let t = open_reaching(&config, "reach", &mut |waited| waited < Duration::from_secs(20), &mut |line| said.push(line));
        let _router = router.join().expect("router thread");
        assert!(t.is_ok(), "{:?} {said:?}", t.err());
        assert_eq!(said.len(), 2, "{said:?}");
        assert!(said[0].contains(&format!("tcp/127.0.0.1:{router_port}")) && said[0].to_lowercase().contains("refused"), "{said:?}");
        assert!(said[1].starts_with("reached the router after"), "{said:?}");
    }

    #[test]
    fn a_caller_that_stops_waiting_gets_the_endpoint_and_the_reason() {
        let router_port = free_port().expect("port");
        let config = client_of(router_port);
        let mut said = Vec::new();
        let Err(err) = open_reaching(&config, "reach", &mut |waited| waited < Duration::from_millis(700), &mut |line| said.push(line))
        else {
            panic!("a session opened where nothing listens");
        };
        let text = err.to_string();
        assert!(text.contains(&router_port.to_string()) && text.to_lowercase().contains("refused"), "{text}");
        assert!(matches!(err, ZenohError::Unreachable { tries, .. } if tries >= 2), "{err:?}");
        assert_eq!(said.len(), 1, "said once: {said:?}");
    }
}
