//! The simulated arm (`--driver sim`): the plant behind the driver trait,
//! with the scene's ground truth, so a grasp succeeds only at the real apple.

use nalgebra::Vector3;
use std::collections::HashMap;
use vinebank_agent::ArmDriver;
use vinebank_config::BankArm;
use vinebank_model::{ArmCommand, ArmMount, ArmSensors};
use vinebank_msg::{AppleId, AppleTruth, TrueApple};
use vinebank_plant::{Fruit, FruitState, Plant};

/// A simulated arm and the apples it could meet.
#[derive(Debug, Clone)]
pub struct SimArmDriver {
    plant: Plant,
    command: ArmCommand,
    mount: ArmMount,
    truth: HashMap<AppleId, TrueApple>,
    fruit_apple: Option<AppleId>,
}

impl SimArmDriver {
    /// The simulated arm of a bank entry; `seed` draws its sensor noise.
    #[must_use]
    pub fn new(arm: &BankArm, seed: u64) -> Self {
        let c = &arm.config;
        let plant = Plant::new(c.plant_params(&arm.mount), c.length_drive.initial_length_m, c.operating_pressure_pa(), seed);
        Self { plant, command: ArmCommand::relaxed(c.operating_pressure_pa()), mount: arm.mount, truth: HashMap::new(), fruit_apple: None }
    }

    /// Takes the scene's latest word on where the apples are.
    pub fn set_truth(&mut self, truth: &AppleTruth) {
        self.truth = truth.apples.iter().map(|a| (a.apple, a.clone())).collect();
    }

    /// Hangs the apple the agent is after in front of the arm (where it
    /// really is), or takes it away when the agent moves on.
    pub fn sync_fruit(&mut self, current: Option<AppleId>, platform_x_m: f64) {
        if current != self.fruit_apple {
            self.plant.remove_fruit();
            if let Some(apple) = current.and_then(|id| self.truth.get(&id)) {
                let p = self.in_arm(apple.world_m, platform_x_m);
                self.plant.place_fruit(Fruit { graspable: apple.graspable, ..Fruit::on_tree(p, apple.mass_kg) });
            }
            self.fruit_apple = current;
        } else if let Some(apple) = current.and_then(|id| self.truth.get(&id)) {
            let p = self.in_arm(apple.world_m, platform_x_m);
            if let Some(f) = self.plant.fruit_mut()
                && f.state == FruitState::OnTree
            {
                f.position_m = p;
            }
        }
    }

    fn in_arm(&self, world_m: [f64; 3], platform_x_m: f64) -> Vector3<f64> {
        self.mount.to_arm(&(Vector3::from(world_m) - Vector3::new(platform_x_m, 0.0, 0.0)))
    }

    /// Advances the plant by one period under the last command.
    pub fn advance(&mut self, dt_s: f64) {
        let cmd = self.command;
        self.plant.step(dt_s, &cmd);
    }

    /// The plant (for tests and status).
    #[must_use]
    pub fn plant(&self) -> &Plant {
        &self.plant
    }
}

impl ArmDriver for SimArmDriver {
    fn sensors(&mut self) -> ArmSensors {
        self.plant.sensors()
    }
    fn command(&mut self, cmd: &ArmCommand) {
        self.command = *cmd;
    }
}
