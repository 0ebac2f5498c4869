//! One arm's agent as a process: the control loop on its own thread at the
//! arm's control rate, a network loop on the caller's thread.
//!
//! The control thread touches nothing but two channels, the agent core and
//! the driver: a slow or blocked network never delays a control period.
//! Incoming messages are drained at the start of every period, so an
//! emergency stop that reached the process is obeyed in the next period;
//! the control thread also reads the stop itself, every period, from the
//! transport's [`EstopTap`] (straight from Zenoh's callback, or its own
//! iceoryx2 subscriber), so a stop never waits behind the network thread.
//! The status JSON is built on the network thread, not the control thread.
//!
//! [`EstopTap`]: vinebank_transport::EstopTap

use crate::NodeError;
use crate::clock::{StopFlag, wall_now_s};
use crate::driver::{DriverSpec, RunnerDriver};
use crate::process::ProcessInfo;
use crate::serial_driver::{EncoderTip, SerialArmDriver};
use crate::timing::{Histogram, PeriodStats};
use crate::tuning::MAX_CATCH_UP_PERIODS;
use std::sync::mpsc::{Receiver, Sender, channel};
use std::time::{Duration, Instant};
use vinebank_agent::{Agent, AgentParams};
use vinebank_config::BankConfig;
use vinebank_msg::{ArmId, ArmStatusReport, LoopTiming, Message, status_to_json};
use vinebank_pump::{AgentPump, publish_all};
use vinebank_sim::SimArmDriver;
use vinebank_transport::{Peer, StateFrameSink, Transport};

/// How an agent run ended.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentSummary {
    /// The arm.
    pub arm: ArmId,
    /// Picks completed.
    pub picks: u32,
    /// Control-loop timing over the run.
    pub timing: LoopTiming,
    /// Messages that did not decode (counted, dropped).
    pub malformed: u64,
    /// Every period's jitter, us (for benchmarks).
    pub jitter: Histogram,
    /// Whether the control thread got real-time (FIFO) scheduling.
    pub realtime: bool,
}

enum ToControl {
    Message(Message),
}

enum FromControl {
    Publish(Message),
    Status(Box<ArmStatusReport>),
}

/// Runs arm `arm` of `bank` with the simulated driver until `stop` is set.
/// The caller's thread runs the network; the control loop gets its own.
pub fn run_agent<T: Transport>(transport: T, bank: &BankConfig, arm: u16, seed: u64, stop: &StopFlag) -> Result<AgentSummary, NodeError> {
    run_agent_as(transport, bank, arm, seed, stop, &ProcessInfo::default())
}

/// [`run_agent`] as the process `info` names (epoch, start count, notices).
pub fn run_agent_as<T: Transport>(
    transport: T,
    bank: &BankConfig,
    arm: u16,
    seed: u64,
    stop: &StopFlag,
    info: &ProcessInfo,
) -> Result<AgentSummary, NodeError> {
    run_agent_driven(transport, bank, arm, &DriverSpec::Sim, seed, stop, info)
}

/// Runs arm `arm` of `bank` with the driver `spec` names until `stop` is
/// set: the simulated arm at the arm's control rate (`seed` draws its
/// noise), or a real arm's board at its link rate.
pub fn run_agent_driven<T: Transport>(
    transport: T,
    bank: &BankConfig,
    arm: u16,
    spec: &DriverSpec,
    seed: u64,
    stop: &StopFlag,
    info: &ProcessInfo,
) -> Result<AgentSummary, NodeError> {
    let entry = bank.arm(arm).ok_or(NodeError::NoSuchArm(arm))?;
    match spec {
        DriverSpec::Sim => {
            let driver_seed = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15).wrapping_add(u64::from(arm) + 1);
            let driver = SimArmDriver::new(entry, driver_seed);
            run_agent_with(transport, bank, arm, driver, entry.config.control_period_s(), stop, info)
        }
        DriverSpec::Serial(serial) => {
            let tracker_period_s = 1.0 / entry.config.sensing.mocap_rate_hz.max(1.0);
            let encoders = EncoderTip::new(entry.config.encoder_tip_model(&entry.mount), tracker_period_s);
            let driver = SerialArmDriver::open(serial, arm, encoders)?;
            run_agent_with(transport, bank, arm, driver, 1.0 / serial.rate_hz, stop, info)
        }
    }
}

/// Runs arm `arm` of `bank` with `driver`, one control period every
/// `period_s`, until `stop` is set. The caller's thread runs the network;
/// the control loop gets its own.
pub fn run_agent_with<T: Transport, D: RunnerDriver + 'static>(
    mut transport: T,
    bank: &BankConfig,
    arm: u16,
    driver: D,
    period_s: f64,
    stop: &StopFlag,
    info: &ProcessInfo,
) -> Result<AgentSummary, NodeError> {
    let entry = bank.arm(arm).ok_or(NodeError::NoSuchArm(arm))?.clone();
    let mut params = AgentParams::for_bank_arm(bank, &entry);
    params.epoch_us = info.epoch_us;
    params.starts = info.starts;
    let status_period_s = bank.deploy.status_period_s;
    let want_realtime = bank.deploy.realtime_control;
    let id = ArmId(arm);

    let mut pump = AgentPump::open(&mut transport, id)?;

    let (to_control, control_rx) = channel::<ToControl>();
    let (control_tx, from_control) = channel::<FromControl>();
    let waker = transport.waker();
    // Full-rate frames go from the control thread straight to the transport
    // (on iceoryx2: into shared memory), never through the network thread.
    let frames = transport.state_frame_sink(id)?;
    let estops = transport.estop_tap()?;
    let control_stop = stop.clone();
    let control = std::thread::Builder::new()
        .name(format!("arm-{arm}-control"))
        .spawn(move || {
            let realtime = want_realtime && realtime_scheduling();
            let (agent, stats) = control_loop(
                Agent::new(params),
                driver,
                period_s,
                status_period_s,
                &control_rx,
                &control_tx,
                waker.as_deref(),
                frames,
                estops,
                &control_stop,
            );
            (agent, stats, realtime)
        })
        .map_err(NodeError::ControlThreadSpawn)?;

    let mut malformed = 0u64;
    // Any network error ends the loop, but the control thread is always
    // stopped and joined, and its last words always go out.
    let mut net = || -> Result<(), vinebank_transport::TransportError> {
        while !stop.is_set() && !control.is_finished() {
            transport.wait(Duration::from_millis(50))?;
            malformed += pump.intake(&mut transport, &mut |m| {
                let _ = to_control.send(ToControl::Message(m));
            })?;
            for notice in pump.versions().take_notices().into_iter().chain(transport.take_notices()) {
                (info.say)(&format!("agent {}: arm {arm}: {notice}", std::process::id()));
            }
            while let Ok(out) = from_control.try_recv() {
                match out {
                    FromControl::Publish(m) => publish_all(&mut transport, [m])?,
                    FromControl::Status(mut report) => {
                        report.malformed_messages = malformed;
                        report.pid = std::process::id();
                        report.foreign_versions.clone_from(pump.versions().counts());
                        transport.serve_status(Peer::Arm(id), status_to_json(&report))?;
                    }
                }
            }
        }
        Ok(())
    };
    let net_result = net();
    stop.stop();
    let (agent, stats, realtime) = control.join().map_err(|_| NodeError::ControlThreadPanicked)?;
    // Last words (a final report, the last state) go out before the token goes.
    while let Ok(out) = from_control.try_recv() {
        if let FromControl::Publish(m) = out {
            let _ = publish_all(&mut transport, [m]);
        }
    }
    let _ = transport.undeclare_alive(Peer::Arm(id));
    net_result?;
    Ok(AgentSummary { arm: id, picks: agent.picks(), timing: stats.snapshot(), malformed, jitter: stats.jitter().clone(), realtime })
}

/// Asks for FIFO real-time scheduling of the calling thread (it needs root
/// or CAP_SYS_NICE; without, the loop runs at normal priority).
fn realtime_scheduling() -> bool {
    use thread_priority::{
        RealtimeThreadSchedulePolicy, ThreadPriority, ThreadPriorityValue, ThreadSchedulePolicy, set_thread_priority_and_policy,
        thread_native_id,
    };
    let Ok(priority) = ThreadPriorityValue::try_from(50u8) else { return false };
    set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::Crossplatform(priority),
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    )
    .is_ok()
}

#[allow(clippy::too_many_arguments)]
fn control_loop<D: RunnerDriver>(
    mut agent: Agent,
    mut driver: D,
    period_s: f64,
    status_period_s: f64,
    inbox: &Receiver<ToControl>,
    outbox: &Sender<FromControl>,
    wake: Option<&(dyn Fn() + Send + Sync)>,
    mut frames: Option<Box<dyn StateFrameSink>>,
    mut estops: Option<Box<dyn vinebank_transport::EstopTap>>,
    stop: &StopFlag,
) -> (Agent, PeriodStats) {
    let mut stop_payloads: Vec<Vec<u8>> = Vec::new();
    let period = Duration::from_secs_f64(period_s);
    driver.start();
    let mut stats = PeriodStats::new(period_s);
    let start = Instant::now();
    let wall_start_s = wall_now_s();
    let mut k: u64 = 0;
    let mut next_status_s = 0.0;
    while !stop.is_set() {
        k += 1;
        let deadline = start + period.mul_f64(k as f64);
        let now = Instant::now();
        // Periods the simulated arm must advance this tick: one, or more after a stall.
        let mut periods = 1u64;
        if deadline > now {
            std::thread::sleep(deadline - now);
        } else if now - deadline > period {
            // More than a period late: skip ahead instead of bursting, and
            // let the simulated arm catch up with the wall clock.
            stats.overrun();
            let due = (now.duration_since(start).as_secs_f64() / period_s).floor() as u64;
            periods = (due.saturating_sub(k) + 1).clamp(1, MAX_CATCH_UP_PERIODS);
            k = due;
        }
        let tick = Instant::now();
        stats.tick(tick);
        let now_s = wall_start_s + tick.duration_since(start).as_secs_f64();

        // The stop first, straight from the transport; a broken tap leaves
        // the network thread's copy of every stop, one hop later.
        if let Some(tap) = estops.as_mut() {
            stop_payloads.clear();
            if tap.poll(&mut stop_payloads).is_err() {
                estops = None;
            }
            for bytes in &stop_payloads {
                // An engage only (a release on the engage key is refused):
                // the tap takes the stop's own checks, not a shortcut past them.
                match vinebank_pump::decode_tapped_stop(bytes) {
                    Ok(m @ Message::EmergencyStop(_)) => agent.handle(now_s, &m),
                    Ok(_) | Err(_) => agent.stop_refused(vinebank_msg::StopIgnored::OffItsKey),
                }
            }
        }
        while let Ok(ToControl::Message(m)) = inbox.try_recv() {
            if !driver.take(&m) {
                agent.handle(now_s, &m);
            }
        }
        if !driver.replays_missed_periods() {
            periods = 1;
        }
        for i in (0..periods).rev() {
            let t = now_s - i as f64 * period_s;
            driver.before_step(&agent, t);
            agent.step(t, period_s, &mut driver);
            driver.after_step(period_s);
        }
        if let Some(sink) = frames.as_mut()
            && let Some(frame) = agent.state_frame(now_s)
            && sink.send(&frame).is_err()
        {
            frames = None; // the frame stream is best effort: never stall the loop on it
        }

        let mut sent = false;
        for m in agent.drain_outbox() {
            sent = true;
            let _ = outbox.send(FromControl::Publish(m));
        }
        if now_s >= next_status_s {
            next_status_s = now_s + status_period_s;
            sent = true;
            let mut report = agent.status_report(now_s, stats.snapshot());
            report.driver = driver.report(now_s);
            let _ = outbox.send(FromControl::Status(Box::new(report)));
        }
        if sent && let Some(w) = wake {
            w();
        }
    }
    (agent, stats)
}
