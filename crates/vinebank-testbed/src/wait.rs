//! Polling with a deadline: how a test or the fault table waits for a
//! process to reach a state (never a fixed sleep).

use std::time::{Duration, Instant};

/// Calls `check` every `every` until it gives a value or `timeout` has
/// passed (then None). `check` runs at least once.
pub fn poll_until<T>(timeout: Duration, every: Duration, mut check: impl FnMut() -> Option<T>) -> Option<T> {
    let deadline = Instant::now() + timeout;
    loop {
        if let Some(v) = check() {
            return Some(v);
        }
        if Instant::now() > deadline {
            return None;
        }
        std::thread::sleep(every);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gives_the_first_value_and_gives_up_after_the_timeout() {
        let mut calls = 0;
        let got = poll_until(Duration::from_secs(5), Duration::from_millis(1), || {
            calls += 1;
            (calls == 3).then_some(calls)
        });
        assert_eq!(got, Some(3));
        let started = Instant::now();
        assert_eq!(poll_until(Duration::from_millis(30), Duration::from_millis(5), || None::<()>), None);
        assert!(started.elapsed() >= Duration::from_millis(30));
    }
}
