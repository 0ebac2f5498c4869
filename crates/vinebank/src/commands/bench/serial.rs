//! `vinebank bench serial` (and `bench net --only serial`): the serial path's timing against
//! the firmware emulator on a pseudo-terminal, beside a bare pty echo
//! measured in the same run (what the pty and the scheduler cost alone).
//!
//! * round trip: a command frame out, the board's measurement back (the
//!   host polls the port every 20 us, so this is the link and the board's
//!   1 kHz loop, not the agent's next period), each sent at a varying
//!   phase against the board's loop;
//! * period jitter of a host loop at the link rate that commands and reads.

use anyhow::{Result, anyhow, ensure};
use clap::Args;
use serialport::SerialPort;
use std::io::{Read, Write};
use std::time::{Duration, Instant};
use vinebank_config::BankConfig;
use vinebank_model::ArmCommand;
use vinebank_node::timing::{Histogram, PeriodStats};
use vinebank_node::{EmulatorOptions, StopFlag, run_emulator};
use vinebank_serial::{HostLink, HostLinkParams};
use vinebank_sim::EmulatorFaults;

/// Polls `port` every 20 us until `done` says the bytes so far are enough or `timeout` passes.
fn poll_until(port: &mut dyn SerialPort, timeout: Duration, buf: &mut [u8], mut done: impl FnMut(&[u8]) -> bool) -> bool {
    let start = Instant::now();
    let cap = buf.len();
    while start.elapsed() < timeout {
        if let Ok(n) = port.bytes_to_read()
            && n > 0
            && let Ok(got) = port.read(&mut buf[..(n as usize).min(cap)])
            && done(&buf[..got])
        {
            return true;
        }
        std::thread::sleep(Duration::from_micros(20));
    }
    false
}

/// The bare pty: a thread echoes every byte back as soon as it reads it.
fn bare_echo(rounds: usize) -> Result<Histogram> {
    let (mut master, mut slave) = serialport::TTYPort::pair().map_err(|e| anyhow!("pty pair: {e}"))?;
    slave.set_timeout(Duration::from_millis(1))?;
    let stop = StopFlag::new();
    let echo_stop = stop.clone();
    let echo = std::thread::spawn(move || {
        let mut buf = [0u8; 256];
        while !echo_stop.is_set() {
            if let Ok(n) = master.read(&mut buf)
                && n > 0
            {
                let _ = master.write_all(&buf[..n]);
            }
        }
    });
    let frame = [0x55u8; 29];
    let mut h = Histogram::default();
    let mut buf = [0u8; 256];
    for _ in 0..rounds {
        let t0 = Instant::now();
        slave.write_all(&frame)?;
        let mut got = 0;
        if poll_until(&mut slave, Duration::from_millis(50), &mut buf, |b| {
            got += b.len();
            got >= frame.len()
        }) {
            h.push(t0.elapsed().as_secs_f64() * 1e6);
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    stop.stop();
    let _ = echo.join();
    Ok(h)
}

/// Command-to-measurement round trips and the host loop's jitter against
/// the emulator (its own thread, the in-process bus) at `rate_hz` for `seconds`.
fn against_emulator(rate_hz: f64, seconds: f64) -> Result<(Histogram, Histogram, u64)> {
    let bank = BankConfig::embedded_default();
    let arm = bank.arms[0].id;
    let dir = tempfile::tempdir()?;
    let pty = dir.path().join("arm.tty");
    let stop = StopFlag::new();
    let emu = {
        let (b, s) = (bank.clone(), stop.clone());
        let opts =
            EmulatorOptions { arm, pty_link: pty.clone(), watchdog_ms: 100, faults: EmulatorFaults::default(), seed: 1, tracker: false };
        std::thread::spawn(move || {
            // The emulator's bus (it hears no scene here): in process, on its own thread.
            let bus = vinebank_transport::InProcBus::new();
            run_emulator(bus.endpoint(), &b, &opts, &s, &mut |_| {}).map(|_| ())
        })
    };
    let wait = Instant::now();
    while std::fs::symlink_metadata(&pty).is_err() {
        if wait.elapsed() > Duration::from_secs(10) {
            stop.stop();
            return Err(anyhow!("the emulator made no pty"));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let mut port = serialport::new(pty.display().to_string(), 921_600).timeout(Duration::from_millis(1)).open()?;
    let mut link = HostLink::new(HostLinkParams::for_arm(arm));
    let period = Duration::from_secs_f64(1.0 / rate_hz);
    let mut stats = PeriodStats::new(1.0 / rate_hz);
    let mut trips = Histogram::default();
    let mut buf = [0u8; 512];
    let start = Instant::now();
    let clock = |at: Instant| at.duration_since(start).as_secs_f64();
    let cmd = ArmCommand::relaxed(bank.arms[0].config.operating_pressure_pa());
    let mut k = 0u32;
    let mut phase = 0x2545_F491_4F6C_DD1Du64;
    while start.elapsed().as_secs_f64() < seconds {
        k += 1;
        if let Some(left) = (start + period * k).checked_duration_since(Instant::now()) {
            std::thread::sleep(left);
        }
        let tick = Instant::now();
        stats.tick(tick);
        // A varying phase against the board's 1 kHz loop (both loops sleep
        // to fixed schedules: in lockstep every trip would see one phase).
        phase = phase.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        std::thread::sleep(Duration::from_micros((phase >> 33) % 1000));
        let before = link.counters().frames_in;
        link.command(clock(Instant::now()), &cmd);
        port.write_all(&link.take_output())?;
        let t0 = Instant::now();
        // Wait for this command's answer (within half a period).
        if poll_until(port.as_mut(), period / 2, &mut buf, |b| {
            link.receive(clock(Instant::now()), b);
            link.counters().frames_in > before
        }) && k > 5
        {
            trips.push(t0.elapsed().as_secs_f64() * 1e6);
        }
    }
    stop.stop();
    emu.join().map_err(|_| anyhow!("emulator thread panicked"))??;
    let missed = link.counters().missed_frames + link.counters().corrupt_frames;
    Ok((trips, stats.jitter().clone(), missed))
}

/// Prints the serial table.
pub fn serial_timing(seconds: f64) -> Result<()> {
    println!("serial path against the firmware emulator on a pty (host polls every 20 us; 200 Hz link):");
    println!("{:>34} {:>8} {:>10} {:>10} {:>10}", "", "samples", "p50 us", "p99 us", "max us");
    let bare = bare_echo(2000)?;
    println!(
        "{:>34} {:>8} {:>10.0} {:>10.0} {:>10.0}  <- baseline: a bare pty echo of a 29-byte frame",
        "pty echo",
        bare.count(),
        bare.quantile(0.5),
        bare.quantile(0.99),
        bare.max()
    );
    let (trips, jitter, lost) = against_emulator(200.0, seconds)?;
    println!(
        "{:>34} {:>8} {:>10.0} {:>10.0} {:>10.0}  ({:.1}x the echo at p50; {lost} frames lost or corrupt)",
        "command -> measurement",
        trips.count(),
        trips.quantile(0.5),
        trips.quantile(0.99),
        trips.max(),
        trips.quantile(0.5) / bare.quantile(0.5).max(1.0)
    );
    println!(
        "{:>34} {:>8} {:>10.0} {:>10.0} {:>10.0}  (|period - 5 ms|)",
        "host loop period jitter",
        jitter.count(),
        jitter.quantile(0.5),
        jitter.quantile(0.99),
        jitter.max()
    );
    Ok(())
}

/// `vinebank bench serial ...`
#[derive(Debug, Args)]
pub struct SerialBenchArgs {
    /// Seconds of the host loop against the emulator.
    #[arg(long, default_value_t = 10.0)]
    pub seconds: f64,
}

/// Runs `vinebank bench serial`.
pub fn run(args: &SerialBenchArgs) -> Result<()> {
    ensure!(args.seconds.is_finite() && args.seconds > 0.0, "--seconds {} must be a positive number", args.seconds);
    serial_timing(args.seconds)
}
