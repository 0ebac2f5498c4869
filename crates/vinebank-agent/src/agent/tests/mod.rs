//! The agent's unit tests, by the job they pin, and the fixture they
//! share: an agent on a simulated plant, stepped at 1 kHz.

use super::*;
use vinebank_config::ArmConfig;
use vinebank_model::{ArmFault, ArmMount};
use vinebank_msg::{ArmPhase, Assignment, Cancel, Heartbeat, LoopTiming, PickReport, PickResult, StopId, StopLatch, samples};
use vinebank_plant::{Fruit, Plant};

mod halt;
mod odometry;
mod pick;
mod watchdog;

pub(super) struct PlantDriver(Plant, ArmCommand);

impl ArmDriver for PlantDriver {
    fn sensors(&mut self) -> vinebank_model::ArmSensors {
        self.0.sensors()
    }
    fn command(&mut self, cmd: &ArmCommand) {
        self.1 = *cmd;
    }
}

pub(super) const ARM: ArmId = ArmId(3);

pub(super) fn setup() -> (Agent, PlantDriver) {
    let c = ArmConfig::embedded_default();
    let mount = ArmMount::new([0.0, 0.45, 1.5], 90.0, 0.0, 0.0);
    let agent = Agent::new(AgentParams {
        arm: ARM,
        mount,
        controller: vinebank_control::ArmControllerParams::from_arm_config(&c),
        sequencer: vinebank_control::SequencerParams::from_arm_config(&c),
        pick_time: c.pick_time_model(),
        catch: None,
        state_period_s: 0.02,
        heartbeat_period_s: 0.5,
        coordinator_watchdog_s: 2.0,
        // (The tests send odometry when it matters; the odometry tests set a limit.)
        odometry_stale_s: f64::INFINITY,
        limits: safety_limits(&c),
        epoch_us: 0,
        starts: 1,
        operators: samples::operator_keys(),
    });
    let plant = Plant::new(vinebank_plant::PlantParams::from_arm_config(&c, &mount), 0.3, c.operating_pressure_pa(), 9);
    (agent, PlantDriver(plant, ArmCommand::relaxed(c.operating_pressure_pa())))
}

/// As [`setup`], with a catching belt 0.6 m under the collar reaching to
/// 5 cm short of a canopy face 0.6 m out.
pub(super) fn setup_with_belt() -> (Agent, PlantDriver) {
    let (agent, d) = setup();
    let c = ArmConfig::embedded_default();
    let mut params = agent.params().clone();
    let belt = vinebank_model::CatchSurface { z_m: 0.9, x_m: [-2.0, 2.0], y_m: [0.45, 1.0] };
    params.catch = Some(vinebank_model::ReleasePlanner {
        mount: params.mount,
        catcher: vinebank_model::Catcher::new(&[belt], 0.3),
        workspace: c.workspace(),
        speeds: c.pick_time_model(),
        payload_kg: c.tip.gripper_mass_kg + c.tip.fruit_mass_max_kg,
    });
    (Agent::new(params), d)
}

/// Steps agent and plant for `seconds` from `t`, collecting messages.
pub(super) fn run(agent: &mut Agent, d: &mut PlantDriver, t: &mut f64, seconds: f64) -> Vec<Message> {
    let mut out = Vec::new();
    let n = (seconds / 0.001).round() as usize;
    for _ in 0..n {
        *t += 0.001;
        agent.step(*t, 0.001, d);
        let cmd = d.1;
        d.0.step(0.001, &cmd);
        out.extend(agent.drain_outbox());
    }
    out
}

/// As [`run`], with the coordinator's heartbeat every 0.5 s (a live
/// coordinator: the watchdog stays quiet).
pub(super) fn run_heard(agent: &mut Agent, d: &mut PlantDriver, t: &mut f64, seconds: f64) -> Vec<Message> {
    let mut out = Vec::new();
    let mut left = seconds;
    while left > 0.0 {
        agent.handle(*t, &coordinator_heartbeat(*t));
        out.extend(run(agent, d, t, left.min(0.5)));
        left -= 0.5;
    }
    out
}

pub(super) fn reports(msgs: &[Message]) -> Vec<PickReport> {
    msgs.iter().filter_map(|m| if let Message::PickReport(r) = m { Some(r.clone()) } else { None }).collect()
}

pub(super) const APPLE_WORLD: [f64; 3] = [0.1, 1.35, 1.75];

pub(super) fn assignment(apple: u32) -> Message {
    assignment_from(apple, 1, StopLatch::NEVER)
}

pub(super) fn assignment_from(apple: u32, epoch: u64, stop: StopLatch) -> Message {
    Message::Assignment(Assignment { arm: ARM, apple: AppleId(apple), apple_world_m: APPLE_WORLD, epoch, seq: u64::from(apple), stop })
}

/// Press `id` of the emergency stop.
pub(super) fn press(id: u64) -> Message {
    Message::EmergencyStop(samples::press(id))
}

/// The test operator's signed release of the stops `lifts`.
pub(super) fn release(lifts: &[u64], nonce: u64) -> Message {
    Message::StopRelease(samples::release(lifts, nonce))
}

/// The coordinator's heartbeat at `t`, carrying no latch: the agent then
/// knows where the coordinator's numbering stands (it takes work only
/// then) and nothing of the stop.
pub(super) fn numbered(agent: &mut Agent, t: f64) {
    agent.handle(t, &Message::Heartbeat(Heartbeat { stop: None, ..heartbeat_of_epoch(t, 1) }));
}

pub(super) fn coordinator_heartbeat(t: f64) -> Message {
    Message::Heartbeat(heartbeat_of_epoch(t, 1))
}

pub(super) fn heartbeat_of_epoch(t: f64, epoch: u64) -> Heartbeat {
    samples::coordinator_heartbeat(t, epoch)
}

/// Runs with the board's fault `fault` laid over the plant's sensors.
pub(super) fn run_board_fault(agent: &mut Agent, d: &mut PlantDriver, t: &mut f64, seconds: f64, fault: ArmFault) -> Vec<Message> {
    struct Faulty<'a>(&'a mut PlantDriver, ArmFault);
    impl ArmDriver for Faulty<'_> {
        fn sensors(&mut self) -> vinebank_model::ArmSensors {
            vinebank_model::ArmSensors { fault: Some(self.1), ..self.0.sensors() }
        }
        fn command(&mut self, cmd: &ArmCommand) {
            self.0.command(cmd);
        }
    }
    let mut out = Vec::new();
    let n = (seconds / 0.001).round() as usize;
    for i in 0..n {
        *t += 0.001;
        if i % 500 == 0 {
            agent.handle(*t, &coordinator_heartbeat(*t));
        }
        agent.step(*t, 0.001, &mut Faulty(d, fault));
        let cmd = d.1;
        d.0.step(0.001, &cmd);
        out.extend(agent.drain_outbox());
    }
    out
}
