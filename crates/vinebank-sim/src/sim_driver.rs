//! The simulated arm: the plant behind the driver trait, with the scene's
//! ground truth, so a grasp succeeds only at the real apple. One driver for
//! the one-process simulation and `vinebank agent --driver sim`.

use nalgebra::Vector3;
use vinebank_agent::{Agent, ArmDriver};
use vinebank_config::BankArm;
use vinebank_model::{ArmCommand, ArmMount, ArmSensors};
use vinebank_msg::{AppleId, AppleTruth, Message, TrueApple};
use vinebank_plant::{Fruit, FruitState, Plant};

/// Hands one arrival to a simulated arm: the scene's ground truth to the
/// driver (the agent never sees it), everything else to the agent core at
/// `now_s`. The one-process world and `vinebank agent --driver sim` both
/// deliver through here.
pub fn deliver_to_arm(agent: &mut Agent, driver: &mut SimArmDriver, now_s: f64, msg: &Message) {
    match msg {
        Message::AppleTruth(t) => driver.set_truth(t),
        other => agent.handle(now_s, other),
    }
}

/// A simulated arm and the apples it could meet.
#[derive(Debug, Clone)]
pub struct SimArmDriver {
    plant: Plant,
    command: ArmCommand,
    mount: ArmMount,
    /// The scene's latest truth, sorted by apple (a stable sort: of two
    /// entries for one apple the later one counts, as a map filled in order
    /// would keep it). Taken in a few times a second, looked up every step.
    truth: Vec<TrueApple>,
    fruit_apple: Option<AppleId>,
}

impl SimArmDriver {
    /// The simulated arm of a bank entry; `seed` draws its sensor noise.
    #[must_use]
    pub fn new(arm: &BankArm, seed: u64) -> Self {
        let c = &arm.config;
        let plant = Plant::new(
            vinebank_plant::PlantParams::from_arm_config(c, &arm.mount),
            c.length_drive.initial_length_m,
            c.operating_pressure_pa(),
            seed,
        );
        Self { plant, command: ArmCommand::relaxed(c.operating_pressure_pa()), mount: arm.mount, truth: Vec::new(), fruit_apple: None }
    }

    /// Takes the scene's latest word on where the apples are.
    pub fn set_truth(&mut self, truth: &AppleTruth) {
        self.truth.clone_from(&truth.apples);
        self.truth.sort_by_key(|a| a.apple); // the scene sends them sorted: one pass
    }

    /// The truth on `apple`: the last entry for it.
    #[cfg(test)]
    fn truth_of(&self, apple: AppleId) -> Option<&TrueApple> {
        truth_in(&self.truth, apple)
    }

    /// Hangs the apple the agent is after in front of the arm (where it
    /// really is), or takes it away when the agent moves on.
    pub fn sync_fruit(&mut self, current: Option<AppleId>, platform_x_m: f64) {
        if current != self.fruit_apple {
            self.plant.remove_fruit();
            self.fruit_apple = current;
        }
        let Some(apple) = current.and_then(|id| truth_in(&self.truth, id)) else { return };
        let p = self.in_arm(apple.world_m, platform_x_m);
        match self.plant.fruit_mut() {
            // Still hanging: it moves in the arm frame while the platform drives.
            Some(f) if f.state == FruitState::OnTree => f.position_m = p,
            Some(_) => {}
            // Not placed yet (the assignment came before the scene's word on
            // this apple): hang it now.
            None => self.plant.place_fruit(Fruit { graspable: apple.graspable, ..Fruit::on_tree(p, apple.mass_kg) }),
        }
    }

    fn in_arm(&self, world_m: [f64; 3], platform_x_m: f64) -> Vector3<f64> {
        self.mount.row_to_arm(&Vector3::from(world_m), platform_x_m)
    }

    /// Advances the plant by one period under the last command.
    pub fn advance(&mut self, dt_s: f64) {
        let cmd = self.command;
        self.plant.step(dt_s, &cmd);
    }

    /// The plant (for tests, status and the simulation's checks).
    #[must_use]
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The apple hung in front of the arm, if any.
    #[must_use]
    pub fn fruit_apple(&self) -> Option<AppleId> {
        self.fruit_apple
    }
}

/// The last entry for `apple` in `truth` (sorted by apple, stably).
fn truth_in(truth: &[TrueApple], apple: AppleId) -> Option<&TrueApple> {
    let after = truth.partition_point(|a| a.apple <= apple);
    after.checked_sub(1).map(|i| &truth[i]).filter(|a| a.apple == apple)
}

impl ArmDriver for SimArmDriver {
    fn sensors(&mut self) -> ArmSensors {
        self.plant.sensors()
    }
    fn command(&mut self, cmd: &ArmCommand) {
        self.command = *cmd;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vinebank_config::BankConfig;

    #[test]
    fn an_apple_the_scene_names_late_is_still_hung() {
        let bank = BankConfig::embedded_default();
        let mut d = SimArmDriver::new(&bank.arms[0], 1);
        d.sync_fruit(Some(AppleId(4)), 0.0);
        assert!(d.plant().fruit().is_none(), "no word from the scene yet");
        d.set_truth(&AppleTruth {
            time_s: 0.0,
            apples: vec![TrueApple { apple: AppleId(4), world_m: [-0.5, 1.2, 1.4], mass_kg: 0.2, graspable: true }],
        });
        d.sync_fruit(Some(AppleId(4)), 0.0);
        let f = d.plant().fruit().expect("hung once the truth came");
        assert_eq!(f.state, FruitState::OnTree);
        d.sync_fruit(None, 0.0);
        assert!(d.plant().fruit().is_none(), "taken away when the agent moves on");
    }

    #[test]
    fn the_truth_is_found_in_any_order_and_the_later_of_two_words_counts() {
        let bank = BankConfig::embedded_default();
        let mut d = SimArmDriver::new(&bank.arms[0], 1);
        let apple = |id: u32, mass_kg: f64| TrueApple { apple: AppleId(id), world_m: [-0.5, 1.2, 1.4], mass_kg, graspable: true };
        d.set_truth(&AppleTruth { time_s: 0.0, apples: vec![apple(9, 0.1), apple(2, 0.2), apple(9, 0.3), apple(5, 0.4)] });
        assert_eq!(d.truth_of(AppleId(9)).map(|a| a.mass_kg), Some(0.3), "the later word");
        assert_eq!(d.truth_of(AppleId(2)).map(|a| a.mass_kg), Some(0.2));
        assert_eq!(d.truth_of(AppleId(5)).map(|a| a.mass_kg), Some(0.4));
        for missing in [0, 3, 6, 10] {
            assert!(d.truth_of(AppleId(missing)).is_none(), "apple {missing}");
        }
        d.set_truth(&AppleTruth { time_s: 1.0, apples: vec![apple(2, 0.25)] });
        assert!(d.truth_of(AppleId(9)).is_none(), "the latest truth replaces the last");
        assert_eq!(d.truth_of(AppleId(2)).map(|a| a.mass_kg), Some(0.25));
    }
}
