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
    /// Where in `truth` the entry for `fruit_apple` is: found again when
    /// either changes (a few times a second), read every step.
    fruit_truth: Option<usize>,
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
        Self {
            plant,
            command: ArmCommand::relaxed(c.operating_pressure_pa()),
            mount: arm.mount,
            truth: Vec::new(),
            fruit_apple: None,
            fruit_truth: None,
        }
    }

    /// Takes the scene's latest word on where the apples are.
    pub fn set_truth(&mut self, truth: &AppleTruth) {
        self.truth.clone_from(&truth.apples);
        self.truth.sort_by_key(|a| a.apple); // the scene sends them sorted: one pass
        self.fruit_truth = self.fruit_apple.and_then(|id| truth_index(&self.truth, id));
    }

    /// The truth on `apple`: the last entry for it.
    #[cfg(test)]
    fn truth_of(&self, apple: AppleId) -> Option<&TrueApple> {
        truth_index(&self.truth, apple).map(|i| &self.truth[i])
    }

    /// Hangs the apple the agent is after in front of the arm (where it
    /// really is), or takes it away when the agent moves on.
    pub fn sync_fruit(&mut self, current: Option<AppleId>, platform_x_m: f64) {
        if current != self.fruit_apple {
            self.plant.remove_fruit();
            self.fruit_apple = current;
            self.fruit_truth = current.and_then(|id| truth_index(&self.truth, id));
        }
        let Some(apple) = self.fruit_truth.map(|i| &self.truth[i]) else { return };
        // Where it hangs in the arm frame, worked out only while it is on
        // the tree (a grasped or held fruit goes where the gripper goes).
        let mount = &self.mount;
        let hanging_at = || mount.row_to_arm(&Vector3::from(apple.world_m), platform_x_m);
        match self.plant.fruit_mut() {
            // Still hanging: it moves in the arm frame while the platform drives.
            Some(f) if f.state == FruitState::OnTree => f.position_m = hanging_at(),
            Some(_) => {}
            // Not placed yet (the assignment came before the scene's word on
            // this apple): hang it now.
            None => self.plant.place_fruit(Fruit { graspable: apple.graspable, ..Fruit::on_tree(hanging_at(), apple.mass_kg) }),
        }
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

/// Where the last entry for `apple` is in `truth` (sorted by apple, stably).
fn truth_index(truth: &[TrueApple], apple: AppleId) -> Option<usize> {
    let after = truth.partition_point(|a| a.apple <= apple);
    after.checked_sub(1).filter(|&i| truth[i].apple == apple)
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

    #[test]
    fn the_hung_apple_follows_each_new_truth_wherever_its_entry_lands() {
        let bank = BankConfig::embedded_default();
        let mut d = SimArmDriver::new(&bank.arms[0], 1);
        let apple = |id: u32, y: f64| TrueApple { apple: AppleId(id), world_m: [-0.5, y, 1.4], mass_kg: 0.2, graspable: true };
        let hung = |d: &SimArmDriver| d.plant().fruit().map(|f| f.position_m);
        d.set_truth(&AppleTruth { time_s: 0.0, apples: vec![apple(4, 1.2)] });
        d.sync_fruit(Some(AppleId(4)), 0.0);
        let first = hung(&d).expect("hung");
        // The apple's entry moves from first to third, and the apple 5 cm.
        d.set_truth(&AppleTruth { time_s: 1.0, apples: vec![apple(1, 1.0), apple(2, 1.0), apple(4, 1.25)] });
        d.sync_fruit(Some(AppleId(4)), 0.0);
        let moved = hung(&d).expect("still hung");
        let expected = bank.arms[0].mount.row_to_arm(&nalgebra::Vector3::new(-0.5, 1.25, 1.4), 0.0);
        assert_eq!(moved, expected, "where the new truth puts it, not {first}");
        // A truth without it leaves it where it was; another apple is hung afresh.
        d.set_truth(&AppleTruth { time_s: 2.0, apples: vec![apple(2, 1.1)] });
        d.sync_fruit(Some(AppleId(4)), 0.0);
        assert_eq!(hung(&d), Some(moved));
        d.sync_fruit(Some(AppleId(2)), 0.0);
        assert_eq!(hung(&d), Some(bank.arms[0].mount.row_to_arm(&nalgebra::Vector3::new(-0.5, 1.1, 1.4), 0.0)));
    }
}
