//! The firmware emulator as a process: one arm's board
//! ([`vinebank_sim::BoardEmulator`]) on a pseudo-terminal, its loop at
//! 1 kHz on the wall clock, with the tracker's tip samples on the bus.
//!
//! It makes a pty pair and links the path it was given to the pty's
//! slave side, so an agent opens that path as it would `/dev/ttyACM0`.

use crate::NodeError;
use crate::clock::{StopFlag, wall_now_s};
use crate::tuning::{BOARD_PERIOD_S, MAX_CATCH_UP};
use serialport::SerialPort;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use vinebank_config::BankConfig;
use vinebank_msg::{ArmId, Message, TipSample, encode};
use vinebank_pump::EmulatorPump;
use vinebank_sim::{BoardEmulator, EmulatorCounts, EmulatorFaults};
use vinebank_transport::Transport;

/// How to run an emulated board.
#[derive(Debug, Clone, PartialEq)]
pub struct EmulatorOptions {
    /// Which arm of the bank.
    pub arm: u16,
    /// The path to link to the pty's slave side.
    pub pty_link: PathBuf,
    /// The board's watchdog, ms.
    pub watchdog_ms: u16,
    /// The link's and board's faults.
    pub faults: EmulatorFaults,
    /// Plant noise and fault draws.
    pub seed: u64,
    /// Whether it plays the arm's tracker (tip samples on the bus).
    pub tracker: bool,
}

/// How an emulator run ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmulatorSummary {
    /// What it did to its link.
    pub counts: EmulatorCounts,
    /// Tip samples published.
    pub tip_samples: u64,
    /// Bus messages that did not decode.
    pub malformed: u64,
    /// Whether a fruit was in the gripper when the run ended (on its stem
    /// or detached).
    pub fruit_in_gripper: bool,
}

/// Removes the link when the run ends, however it ends.
struct LinkGuard(PathBuf);

impl Drop for LinkGuard {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// Runs the emulated board until `stop` is set; `ready` hears the pty's
/// own name once the link is in place.
pub fn run_emulator<T: Transport>(
    mut transport: T,
    bank: &BankConfig,
    opts: &EmulatorOptions,
    stop: &StopFlag,
    ready: &mut dyn FnMut(&Path),
) -> Result<EmulatorSummary, NodeError> {
    let arm = bank.arm(opts.arm).ok_or(NodeError::NoSuchArm(opts.arm))?;
    let mut emu = BoardEmulator::new(arm, opts.watchdog_ms, opts.faults, opts.seed);
    let mut pump = EmulatorPump::open(&mut transport)?;
    let pty_err = |what: &'static str| move |source| NodeError::EmulatorPty { what, source };
    let (mut master, slave) = serialport::TTYPort::pair().map_err(pty_err("pty pair"))?;
    master.set_timeout(Duration::from_millis(1)).map_err(pty_err("pty timeout"))?;
    let pty = slave.name().ok_or(NodeError::EmulatorPtyUnnamed)?;
    // The link: replace a stale one, never a file that is not a link.
    if let Ok(meta) = std::fs::symlink_metadata(&opts.pty_link) {
        if !meta.file_type().is_symlink() {
            return Err(NodeError::EmulatorLinkTaken { path: opts.pty_link.clone() });
        }
        let _ = std::fs::remove_file(&opts.pty_link);
    }
    std::os::unix::fs::symlink(&pty, &opts.pty_link).map_err(|source| NodeError::EmulatorLink { path: opts.pty_link.clone(), source })?;
    let _guard = LinkGuard(opts.pty_link.clone());
    ready(Path::new(&pty));

    let topic = vinebank_msg::Topic::arm(vinebank_msg::TopicKind::ArmTip, ArmId(opts.arm));
    let period = Duration::from_secs_f64(BOARD_PERIOD_S);
    let start = Instant::now();
    let mut buf = vec![0u8; 4096];
    let (mut k, mut tip_samples, mut malformed) = (0u64, 0u64, 0u64);
    let mut next_bus = start;
    while !stop.is_set() {
        k += 1;
        let deadline = start + period.mul_f64(k as f64);
        let now = Instant::now();
        let mut steps = 1u32;
        if deadline > now {
            std::thread::sleep(deadline - now);
        } else {
            let due = (now.duration_since(start).as_secs_f64() / BOARD_PERIOD_S).floor() as u64;
            steps = u32::try_from(due.saturating_sub(k) + 1).unwrap_or(MAX_CATCH_UP).clamp(1, MAX_CATCH_UP);
            k = k.max(due);
        }
        if let Ok(n) = master.bytes_to_read()
            && n > 0
        {
            let n = (n as usize).min(buf.len());
            if let Ok(got) = master.read(&mut buf[..n]) {
                emu.receive(&buf[..got]);
            }
        }
        let now_s = wall_now_s();
        for _ in 0..steps {
            let out = emu.step(BOARD_PERIOD_S, now_s);
            if !out.is_empty() {
                let _ = master.write_all(&out);
            }
            if let Some(tip) = emu.tip_sample()
                && opts.tracker
            {
                let m = Message::TipSample(TipSample { arm: ArmId(opts.arm), time_s: now_s, tip_arm_m: tip });
                transport.publish(&topic, &encode(&m))?;
                tip_samples += 1;
            }
        }
        if Instant::now() >= next_bus {
            next_bus = Instant::now() + Duration::from_millis(10);
            malformed += pump.intake(&mut transport, &mut |m| emu.take(&m))?;
        }
    }
    drop(slave);
    let fruit_in_gripper = emu
        .plant()
        .fruit()
        .is_some_and(|f| matches!(f.state, vinebank_plant::FruitState::GraspedOnStem | vinebank_plant::FruitState::Held));
    Ok(EmulatorSummary { counts: emu.counts(), tip_samples, malformed, fruit_in_gripper })
}
