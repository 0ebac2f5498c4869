//! The closed loop of one arm: plant, controllers and pick sequencer.

use vinebank_config::ArmConfig;
use vinebank_control::{ArmController, ArmSetpoint, PickOutcome, PickPhase, PickSequencer};
use vinebank_model::{ArmCommand, ArmMount, ArmPose};
use vinebank_plant::{Plant, PlantState};

/// One arm in closed loop, stepped at the control period.
#[derive(Debug, Clone)]
pub struct ArmRig {
    /// The simulated arm.
    pub plant: Plant,
    /// Its controllers.
    pub controller: ArmController,
    /// Its pick sequencer.
    pub sequencer: PickSequencer,
    dt_s: f64,
    command: ArmCommand,
}

impl ArmRig {
    /// A rig from a configuration: level mount, arm at its initial length and
    /// the operating pressure, controllers as configured.
    #[must_use]
    pub fn new(config: &ArmConfig, seed: u64) -> Self {
        Self::with_start(config, seed, config.length_drive.initial_length_m, config.operating_pressure_pa())
    }

    /// A rig starting at a given length and pressure.
    #[must_use]
    pub fn with_start(config: &ArmConfig, seed: u64, length_m: f64, pressure_pa: f64) -> Self {
        let plant = Plant::new(vinebank_plant::PlantParams::from_arm_config(config, &ArmMount::default()), length_m, pressure_pa, seed);
        Self {
            plant,
            controller: ArmController::new(vinebank_control::ArmControllerParams::from_arm_config(config)),
            sequencer: PickSequencer::new(vinebank_control::SequencerParams::from_arm_config(config)),
            dt_s: config.control_period_s(),
            command: ArmCommand::relaxed(pressure_pa),
        }
    }

    /// The control period, s.
    #[must_use]
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// The last command sent to the plant.
    #[must_use]
    pub fn command(&self) -> &ArmCommand {
        &self.command
    }

    /// One control period towards a fixed set point (no sequencer).
    pub fn step_to(&mut self, setpoint: &ArmSetpoint) -> &PlantState {
        let sensors = self.plant.sensors();
        self.command = self.controller.update(setpoint, &sensors, self.dt_s);
        self.plant.step(self.dt_s, &self.command)
    }

    /// One control period with the pick sequencer choosing the set point.
    /// Returns the phase and, on the step a pick ends, its outcome.
    pub fn step_pick(&mut self) -> (PickPhase, Option<PickOutcome>) {
        let sensors = self.plant.sensors();
        let now = self.plant.state().time_s;
        let tip = self.controller.measured_tip();
        let out = self.sequencer.step(now, &sensors, tip.as_ref());
        self.command = self.controller.update(&out.setpoint, &sensors, self.dt_s);
        self.plant.step(self.dt_s, &self.command);
        (out.phase, out.outcome)
    }

    /// Starts a pick of an arm-frame target.
    pub fn start_pick(&mut self, target: ArmPose) -> Result<(), vinebank_control::sequencer::SequencerError> {
        let now = self.plant.state().time_s;
        self.sequencer.start(now, target)
    }
}
