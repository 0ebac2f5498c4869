//! A TCP relay that delays what it forwards: this machine's kernel has no
//! `netem`, so the fault tests put a link's delay and jitter here, between
//! a host's processes and their router. Each direction of each connection
//! keeps its byte order (a chunk is released no earlier than the one read
//! before it), as a real link's TCP stream would.

use std::io::{Read, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The delay of one direction: `mean` plus a uniform jitter of up to
/// `jitter` either way.
#[derive(Debug, Clone, Copy)]
pub struct LinkDelay {
    /// Mean one-way delay.
    pub mean: Duration,
    /// Largest departure from the mean, either way.
    pub jitter: Duration,
}

/// A running relay: accepts on `listen`, forwards to `upstream`; stops and
/// closes every connection on drop.
pub struct DelayRelay {
    addr: SocketAddr,
    stop: Arc<AtomicBool>,
    streams: Arc<Mutex<Vec<TcpStream>>>,
}

impl DelayRelay {
    /// Starts relaying from `listen` to `upstream` with `delay` each way;
    /// `seed` makes the jitter repeatable.
    ///
    /// # Errors
    /// If `listen` cannot be bound.
    pub fn start(listen: SocketAddr, upstream: SocketAddr, delay: LinkDelay, seed: u64) -> std::io::Result<Self> {
        let listener = TcpListener::bind(listen)?;
        let addr = listener.local_addr()?;
        let stop = Arc::new(AtomicBool::new(false));
        let streams = Arc::new(Mutex::new(Vec::new()));
        let (stop2, streams2) = (stop.clone(), streams.clone());
        std::thread::spawn(move || {
            let mut n = 0u64;
            for down in listener.incoming() {
                if stop2.load(Ordering::Relaxed) {
                    break;
                }
                let Ok(down) = down else { continue };
                let Ok(up) = TcpStream::connect(upstream) else { continue };
                let _ = (down.set_nodelay(true), up.set_nodelay(true));
                let (Ok(d2), Ok(u2)) = (down.try_clone(), up.try_clone()) else { continue };
                if let Ok(mut all) = streams2.lock()
                    && let (Ok(a), Ok(b)) = (down.try_clone(), up.try_clone())
                {
                    all.extend([a, b]);
                }
                n += 1;
                pipe(down, u2, delay, seed ^ (n << 1));
                pipe(up, d2, delay, seed ^ ((n << 1) | 1));
            }
        });
        Ok(Self { addr, stop, streams })
    }

    /// Where it listens.
    #[must_use]
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }
}

impl Drop for DelayRelay {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        let _ = TcpStream::connect(self.addr); // wakes the accepting thread
        if let Ok(all) = self.streams.lock() {
            for s in all.iter() {
                let _ = s.shutdown(Shutdown::Both);
            }
        }
    }
}

/// Forwards `from` to `to`, each chunk released at its read time plus a
/// delay, never before the chunk read before it.
fn pipe(mut from: TcpStream, mut to: TcpStream, delay: LinkDelay, seed: u64) {
    let (tx, rx) = mpsc::channel::<(Instant, Vec<u8>)>();
    std::thread::spawn(move || {
        let mut rng = seed | 1;
        let mut last = Instant::now();
        let mut buf = vec![0u8; 64 * 1024];
        loop {
            let n = match from.read(&mut buf) {
                Ok(0) | Err(_) => break,
                Ok(n) => n,
            };
            // xorshift64: a uniform draw in [-1, 1).
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            #[allow(clippy::cast_precision_loss)]
            let u = (rng >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
            let d = delay.mean.as_secs_f64() + u * delay.jitter.as_secs_f64();
            let release = (Instant::now() + Duration::from_secs_f64(d.max(0.0))).max(last);
            last = release;
            if tx.send((release, buf[..n].to_vec())).is_err() {
                break;
            }
        }
        let _ = from.shutdown(Shutdown::Read);
    });
    std::thread::spawn(move || {
        for (release, bytes) in rx {
            let now = Instant::now();
            if release > now {
                std::thread::sleep(release - now); // the link's delay itself
            }
            if to.write_all(&bytes).is_err() {
                break;
            }
        }
        let _ = to.shutdown(Shutdown::Write);
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bytes_arrive_in_order_and_no_sooner_than_the_delay_allows() {
        let echo = TcpListener::bind("127.0.0.1:0").expect("bind");
        let echo_addr = echo.local_addr().expect("addr");
        std::thread::spawn(move || {
            if let Ok((mut s, _)) = echo.accept() {
                let mut buf = [0u8; 4096];
                while let Ok(n) = s.read(&mut buf) {
                    if n == 0 || s.write_all(&buf[..n]).is_err() {
                        break;
                    }
                }
            }
        });
        let delay = LinkDelay { mean: Duration::from_millis(30), jitter: Duration::from_millis(10) };
        let relay = DelayRelay::start("127.0.0.1:0".parse().expect("addr"), echo_addr, delay, 7).expect("relay");
        let mut c = TcpStream::connect(relay.addr()).expect("connect");
        let mut got = Vec::new();
        let t0 = Instant::now();
        for i in 0..50u8 {
            c.write_all(&[i]).expect("write");
        }
        while got.len() < 50 {
            let mut buf = [0u8; 64];
            let n = c.read(&mut buf).expect("read");
            assert!(n > 0, "closed early");
            got.extend_from_slice(&buf[..n]);
        }
        let rtt = t0.elapsed();
        assert_eq!(got, (0..50u8).collect::<Vec<_>>(), "in order, none lost or doubled");
        assert!(rtt >= Duration::from_millis(40), "two ways of at least 20 ms each: {rtt:?}");
    }
}
