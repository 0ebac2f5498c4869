//! What an agent is told about its arm and its duties, as a bank's config
//! gives it, and the limits every command is checked against.

use crate::limits::SafetyLimits;
use vinebank_control::{ArmControllerParams, SequencerParams};
use vinebank_model::{ArmMount, PickTimeModel, ReleasePlanner};
use vinebank_msg::ArmId;

/// Everything an agent needs to know about its arm and its duties.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentParams {
    /// This arm.
    pub arm: ArmId,
    /// Where it sits on the platform.
    pub mount: ArmMount,
    /// Its controllers.
    pub controller: ArmControllerParams,
    /// Its pick sequence.
    pub sequencer: SequencerParams,
    /// Its actuators' figures, for each pick's physical bound.
    pub pick_time: PickTimeModel,
    /// The bank's catching belts as this arm sees them (`None`: each fruit
    /// is reeled back to the catcher under the collar).
    pub catch: Option<ReleasePlanner>,
    /// Period of `ArmStatus` messages, s (default 50 Hz).
    pub state_period_s: f64,
    /// Period of heartbeats, s.
    pub heartbeat_period_s: f64,
    /// With no coordinator heartbeat for this long (once one was heard) the
    /// agent aborts a pick that holds no apple yet, lets one that holds an
    /// apple finish, and takes no new work until heartbeats return, s.
    pub coordinator_watchdog_s: f64,
    /// Odometry older than this is stale: a pick that holds no fruit is
    /// aborted and no work taken until odometry comes again, s (infinite:
    /// never stale).
    pub odometry_stale_s: f64,
    /// What every command is checked against before it reaches the arm.
    pub limits: SafetyLimits,
    /// This process's epoch: its start time, us since the Unix epoch (0 in
    /// the simulation). Sent in every heartbeat.
    pub epoch_us: u64,
    /// How many times this agent's process has started (1 the first time).
    pub starts: u32,
    /// Who may release the bank's emergency stops.
    pub operators: vinebank_msg::OperatorKeys,
}

impl AgentParams {
    /// The parameters of one arm of a bank, as both the simulation and the
    /// agent process use them.
    #[must_use]
    pub fn for_bank_arm(bank: &vinebank_config::BankConfig, arm: &vinebank_config::BankArm) -> Self {
        let c = &arm.config;
        Self {
            arm: ArmId(arm.id),
            mount: arm.mount,
            controller: vinebank_control::ArmControllerParams::working_arm(c, &arm.mount),
            sequencer: vinebank_control::SequencerParams::from_arm_config(c),
            pick_time: c.pick_time_model(),
            catch: bank.release_planner(arm),
            state_period_s: 1.0 / bank.state_rate_hz,
            heartbeat_period_s: bank.heartbeat_period_s,
            coordinator_watchdog_s: bank.deploy.coordinator_watchdog_s,
            odometry_stale_s: (crate::tuning::ODOMETRY_STALE_PERIODS / bank.odometry_rate_hz).max(crate::tuning::ODOMETRY_STALE_MIN_S),
            limits: safety_limits(c),
            epoch_us: 0,
            starts: 1,
            operators: bank.operators.clone(),
        }
    }
}

/// The limits of an arm of this configuration.
#[must_use]
pub fn safety_limits(c: &vinebank_config::ArmConfig) -> SafetyLimits {
    let controller = vinebank_control::ArmControllerParams::from_arm_config(c);
    let loaded = vinebank_control::SequencerParams::from_arm_config(c).loaded;
    SafetyLimits {
        operating_limit_pa: controller.operating_pressure_max_pa,
        buckling: c.payload_limit(),
        empty_payload_kg: c.tip.gripper_mass_kg,
        holding_payload_kg: loaded.payload_kg,
        steer_motor_range_deg: controller.steer_motor_range_deg,
        rope_speed_max_mps: controller.max_rope_speed_mps,
        length_range_m: [c.geometry.length_min_m, c.geometry.length_max_m],
    }
}
