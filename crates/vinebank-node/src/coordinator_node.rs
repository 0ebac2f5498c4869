//! The coordinator as a process: the core fed by the transport.
//!
//! One thread: it sleeps in `Transport::wait` until traffic arrives or the
//! next planning tick is due, hands every message to the core, turns
//! liveliness into `arm_alive`, times each re-plan, and answers status
//! queries with the book as JSON, built only when someone asks.
//!
//! A burst of detections does not hold up a tick: the core only queues
//! them, and this runner searches their windows one apple at a time in the
//! time left before the next tick, so heartbeats and plans keep their period
//! (a tick is late by one apple's search at most).

use crate::NodeError;
use crate::clock::{StopFlag, wall_now_s};
use crate::process::ProcessInfo;
use crate::timing::Samples;
use std::time::{Duration, Instant};
use vinebank_config::BankConfig;
use vinebank_coordinator::Coordinator;
use vinebank_coordinator::harvest_log::HarvestRow;
use vinebank_msg::{CoordinatorStatusReport, status_to_json};
use vinebank_pump::CoordinatorPump;
use vinebank_transport::{Peer, Transport};

/// How a coordinator run ended.
#[derive(Debug, Clone, PartialEq)]
pub struct CoordinatorSummary {
    /// The book at the end.
    pub status: CoordinatorStatusReport,
    /// Re-plan latency samples (the last few thousand), us.
    pub replan_us: Vec<f64>,
    /// The harvest log: one row per apple in the book.
    pub harvest: Vec<HarvestRow>,
}

/// Runs the coordinator of `bank` until `stop` is set.
pub fn run_coordinator<T: Transport>(transport: T, bank: &BankConfig, stop: &StopFlag) -> Result<CoordinatorSummary, NodeError> {
    run_coordinator_with(transport, bank, stop, &ProcessInfo::default(), &mut |_| {})
}

/// The harvest log of `core` for `bank`'s row.
fn harvest_rows(core: &Coordinator, bank: &BankConfig) -> Vec<HarvestRow> {
    vinebank_coordinator::harvest_log::harvest_rows(core, &bank.orchard.trunks_x_m(), bank.orchard.tree_spacing_m)
}

/// [`run_coordinator`] as the process `info` names (its epoch goes into
/// every assignment), handing the harvest log to `on_finished` each time
/// the harvest finishes and the book is closed (so that a grower's record
/// exists before the process is stopped, or killed).
pub fn run_coordinator_with<T: Transport>(
    mut transport: T,
    bank: &BankConfig,
    stop: &StopFlag,
    info: &ProcessInfo,
    on_finished: &mut dyn FnMut(&[HarvestRow]),
) -> Result<CoordinatorSummary, NodeError> {
    let mut params = vinebank_coordinator::CoordinatorParams::for_bank(bank);
    params.epoch_us = info.epoch_us;
    params.starts = info.starts;
    let mut core = Coordinator::new(params, vinebank_coordinator::policy::policy_by_name(&bank.coordinator.policy)?);
    let mut pump = CoordinatorPump::open(&mut transport)?;

    let period = Duration::from_secs_f64(bank.coordinator.period_s);
    let mut replan_us = Samples::new(4096);
    let mut next_tick = Instant::now();
    let mut closed = false;
    let status = |core: &Coordinator, replan: &Samples, versions: &vinebank_pump::ForeignVersions, now_s: f64| {
        let mut s = core.status_report(now_s);
        s.foreign_versions.clone_from(versions.counts());
        s.replan_p50_us = replan.quantile(0.5);
        s.replan_max_us = replan.max();
        s.replan_last_us = replan.last();
        s
    };
    while !stop.is_set() {
        let left = if core.pending_detections() > 0 { Duration::ZERO } else { next_tick.saturating_duration_since(Instant::now()) };
        transport.wait(left)?;
        let now_s = wall_now_s();
        pump.intake(&mut transport, &mut core, now_s, &mut |_| {})?;
        for notice in pump.versions().take_notices() {
            (info.say)(&format!("coordinator {}: {notice}", std::process::id()));
        }
        for notice in transport.take_notices() {
            (info.say)(&format!("coordinator {}: {notice}", std::process::id()));
        }
        for refusal in core.take_intake_notices() {
            (info.say)(&format!("coordinator {}: {refusal} (each kind told once; counted in the status)", std::process::id()));
        }
        if Instant::now() >= next_tick {
            next_tick += period;
            if next_tick < Instant::now() {
                next_tick = Instant::now() + period;
            }
            let before = core.stats().replans;
            let t0 = Instant::now();
            core.tick(now_s);
            if core.stats().replans > before {
                replan_us.push(t0.elapsed().as_secs_f64() * 1e6);
            }
        }
        // Every turn, not only on ticks: a status query answered in this
        // turn must never see a finished harvest whose book is still open.
        let finished = core.harvest_finished(now_s);
        if finished && !closed {
            core.close(now_s);
            on_finished(&harvest_rows(&core, bank));
        }
        closed = finished;
        pump.publish_outbox(&mut transport, &mut core)?;
        let versions = pump.versions().clone();
        transport.answer_status_queries(Peer::Coordinator, &mut || status_to_json(&status(&core, &replan_us, &versions, wall_now_s())))?;
        // Spare time before the next tick: windows of queued detections.
        while core.pending_detections() > 0 && Instant::now() < next_tick {
            core.take_in_detections(1);
        }
    }
    let now_s = wall_now_s();
    let _ = transport.undeclare_alive(Peer::Coordinator);
    let harvest = harvest_rows(&core, bank);
    let versions = pump.versions().clone();
    Ok(CoordinatorSummary { status: status(&core, &replan_us, &versions, now_s), replan_us: replan_us.window().to_vec(), harvest })
}
