//! The firmware emulator's core: the board's side of the serial protocol
//! ([`vinebank_serial::BoardLink`]) driving the simulated plant, plus the
//! faults a real link has, sans-IO (bytes and `dt` in, bytes out).
//!
//! It also plays the arm's motion-capture tracker ([`BoardEmulator::tip_sample`]),
//! since the plant is the only thing that knows where the tip is, and it
//! hangs the real apple nearest to the tip in front of the arm (from the
//! scene's truth and the platform's odometry): the agent on the other end
//! of the link never sees the truth, as it would not with a real arm.

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use std::collections::{HashMap, HashSet};
use vinebank_config::BankArm;
use vinebank_model::{ArmMount, PayloadLimit};
use vinebank_msg::{AppleId, Message, PlatformOdometry, TrueApple};
use vinebank_plant::{Fruit, FruitState, Plant};
use vinebank_serial::board::hold_command;
use vinebank_serial::{BoardLimits, BoardLink, BoardLinkParams, BoardOrder, PROTOCOL_VERSION};

/// The board's own range for an arm of configuration `c`: the steering
/// motors' and the rope's as the agent's limits have them, the length's
/// from the geometry, and the pressure between the empty arm's buckling
/// pressure at its shortest (the lowest any rule asks) and the operating
/// limit. The agent's limits are tighter; these are the firmware's envelope.
#[must_use]
pub fn board_limits(c: &vinebank_config::ArmConfig) -> BoardLimits {
    let controller = vinebank_control::ArmControllerParams::from_arm_config(c);
    let floor_pa = c.payload_limit().buckling_pa(c.tip.gripper_mass_kg, c.geometry.length_min_m).min(controller.operating_pressure_max_pa);
    BoardLimits::from_units(
        controller.steer_motor_range_deg,
        controller.max_rope_speed_mps,
        [c.geometry.length_min_m, c.geometry.length_max_m],
        [floor_pa, controller.operating_pressure_max_pa],
    )
}

/// The faults the emulator can put on its link and board.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmulatorFaults {
    /// Each byte, either way, is lost with this probability.
    pub drop_byte_probability: f64,
    /// Each byte, either way, has a random bit flipped with this probability.
    pub corrupt_byte_probability: f64,
    /// The board stalls (reads nothing, sends nothing; the plant keeps its
    /// last set points) from this emulator time for this long, s.
    pub stall: Option<(f64, f64)>,
    /// The board restarts at this emulator time, s (it then holds until a hello).
    pub reset_at_s: Option<f64>,
    /// The hardware stop is pressed from this time for this long, s.
    pub estop: Option<(f64, f64)>,
    /// The protocol version the board's frames carry.
    pub protocol_version: u8,
}

impl Default for EmulatorFaults {
    fn default() -> Self {
        Self {
            drop_byte_probability: 0.0,
            corrupt_byte_probability: 0.0,
            stall: None,
            reset_at_s: None,
            estop: None,
            protocol_version: PROTOCOL_VERSION,
        }
    }
}

/// What the emulator did to its link.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct EmulatorCounts {
    /// Bytes it dropped.
    pub bytes_dropped: u64,
    /// Bytes it corrupted.
    pub bytes_corrupted: u64,
    /// Times the board restarted.
    pub resets: u64,
    /// Valid host frames the board took.
    pub frames_in: u64,
    /// Host frames the board dropped as corrupt.
    pub corrupt_frames_in: u64,
}

/// One arm's board and plant, emulated.
#[derive(Debug, Clone)]
pub struct BoardEmulator {
    params: BoardLinkParams,
    limits: BoardLimits,
    board: BoardLink,
    plant: Plant,
    mount: ArmMount,
    payload: PayloadLimit,
    max_pa: f64,
    faults: EmulatorFaults,
    rng: Pcg64Mcg,
    time_s: f64,
    truth: HashMap<AppleId, TrueApple>,
    done: HashSet<AppleId>,
    fruit_apple: Option<AppleId>,
    odometry: Option<PlatformOdometry>,
    counts: EmulatorCounts,
    reset_done: bool,
    pending_tip: Option<[f64; 3]>,
    /// The command a hold keeps, taken when the hold began: motors held
    /// at the angles they had then (a hold that re-read the encoders every
    /// period would let the cables' load back-drive them).
    held: Option<vinebank_model::ArmCommand>,
}

/// The board's firmware build the emulator reports.
pub const EMULATOR_FIRMWARE: u16 = 1;

impl BoardEmulator {
    /// The board of bank arm `arm` with a `watchdog_ms` watchdog; `seed`
    /// draws the plant's noise and the link's faults.
    #[must_use]
    pub fn new(arm: &BankArm, watchdog_ms: u16, faults: EmulatorFaults, seed: u64) -> Self {
        let c = &arm.config;
        let plant = Plant::new(
            vinebank_plant::PlantParams::from_arm_config(c, &arm.mount),
            c.length_drive.initial_length_m,
            c.operating_pressure_pa(),
            seed,
        );
        let params = BoardLinkParams { arm: arm.id, firmware: EMULATOR_FIRMWARE, watchdog_ms };
        let limits = board_limits(c);
        let mut board = BoardLink::new(params).with_limits(limits);
        board.speak_version(faults.protocol_version);
        Self {
            params,
            limits,
            board,
            plant,
            mount: arm.mount,
            payload: c.payload_limit(),
            max_pa: vinebank_control::ArmControllerParams::from_arm_config(c).operating_pressure_max_pa,
            faults,
            rng: Pcg64Mcg::seed_from_u64(seed ^ 0x5EED_B0A2),
            time_s: 0.0,
            truth: HashMap::new(),
            done: HashSet::new(),
            fruit_apple: None,
            odometry: None,
            counts: EmulatorCounts::default(),
            reset_done: false,
            pending_tip: None,
            held: None,
        }
    }

    /// Takes a bus message: the scene's truth and the platform's odometry
    /// (everything else is not the board's business).
    pub fn take(&mut self, msg: &Message) {
        match msg {
            Message::AppleTruth(t) => {
                self.truth = t.apples.iter().map(|a| (a.apple, a.clone())).collect();
                self.done.retain(|id| self.truth.contains_key(id));
            }
            Message::PlatformOdometry(o) => self.odometry = Some(o.clone()),
            _ => {}
        }
    }

    fn stalled(&self) -> bool {
        self.faults.stall.is_some_and(|(at, dur)| self.time_s >= at && self.time_s < at + dur)
    }

    /// Passes bytes through the link's faults.
    fn through_link(&mut self, bytes: &[u8]) -> Vec<u8> {
        let (drop, corrupt) = (self.faults.drop_byte_probability, self.faults.corrupt_byte_probability);
        if drop <= 0.0 && corrupt <= 0.0 {
            return bytes.to_vec();
        }
        let mut out = Vec::with_capacity(bytes.len());
        for &b in bytes {
            if drop > 0.0 && self.rng.random_bool(drop.min(1.0)) {
                self.counts.bytes_dropped += 1;
                continue;
            }
            if corrupt > 0.0 && self.rng.random_bool(corrupt.min(1.0)) {
                self.counts.bytes_corrupted += 1;
                out.push(b ^ (1 << self.rng.random_range(0..8)));
            } else {
                out.push(b);
            }
        }
        out
    }

    /// Bytes from the host (through the link's faults; lost while stalled).
    pub fn receive(&mut self, bytes: &[u8]) {
        if self.stalled() {
            return;
        }
        let bytes = self.through_link(bytes);
        self.board.receive(self.time_us(), &bytes);
    }

    fn time_us(&self) -> u64 {
        (self.time_s * 1e6) as u64
    }

    /// Advances board and plant by `dt_s` (the board's loop period) at
    /// platform time `platform_now_s` (the bus clock, for odometry), and
    /// returns the bytes the board sends (through the link's faults).
    pub fn step(&mut self, dt_s: f64, platform_now_s: f64) -> Vec<u8> {
        self.time_s += dt_s;
        if let Some(at) = self.faults.reset_at_s
            && !self.reset_done
            && self.time_s >= at
        {
            self.reset_done = true;
            self.counts.resets += 1;
            let (i, c) = self.board.frame_counts();
            self.counts.frames_in += i;
            self.counts.corrupt_frames_in += c;
            self.board = BoardLink::new(self.params).with_limits(self.limits);
            self.board.speak_version(self.faults.protocol_version);
        }
        let pressed = self.faults.estop.is_some_and(|(at, dur)| self.time_s >= at && self.time_s < at + dur);
        self.board.set_estop_input(pressed);
        self.hang_fruit(platform_now_s);
        let stalled = self.stalled();
        let now_us = self.time_us();
        if !stalled {
            let cmd = match self.board.order(now_us) {
                BoardOrder::Follow(c) => {
                    self.held = None;
                    c
                }
                BoardOrder::Hold => {
                    let s = self.plant.state();
                    let floor = self.payload.buckling_pa(s.payload_kg, s.length_m);
                    let sensors = self.plant.sensors();
                    let last = self.board.last_command();
                    *self.held.get_or_insert_with(|| hold_command(&sensors, last.as_ref(), floor, self.max_pa))
                }
            };
            self.plant.step(dt_s, &cmd);
        } else {
            // The loops stalled with the firmware: the plant goes on under the last set points.
            let last = self.board.last_command().unwrap_or_else(|| vinebank_model::ArmCommand::relaxed(self.plant.state().pressure_pa));
            self.plant.step(dt_s, &last);
        }
        let sensed = self.plant.sensors();
        if sensed.tip_sample_fresh {
            self.pending_tip = sensed.tip_position_m.map(|t| [t.x, t.y, t.z]);
        }
        if stalled {
            return Vec::new();
        }
        let answer = self.board.answer(now_us, &self.plant.sensors());
        self.through_link(&answer)
    }

    /// The tracker's newest tip sample (arm frame, m), once per sample.
    pub fn tip_sample(&mut self) -> Option<[f64; 3]> {
        self.pending_tip.take()
    }

    fn platform_x_m(&self, now_s: f64) -> f64 {
        self.odometry.as_ref().map_or(0.0, |o| o.x_m + o.speed_mps * (now_s - o.time_s).max(0.0))
    }

    /// Hangs the real apple nearest the tip in front of the arm, as the
    /// tree would present it; one the gripper holds stays until released.
    fn hang_fruit(&mut self, platform_now_s: f64) {
        let x = self.platform_x_m(platform_now_s);
        let tip = self.plant.state().tip_position_m;
        if let Some(f) = self.plant.fruit()
            && f.state != FruitState::OnTree
        {
            if f.state == FruitState::Released {
                if let Some(id) = self.fruit_apple.take() {
                    self.done.insert(id);
                }
                self.plant.remove_fruit();
            }
            return;
        }
        let nearest = self
            .truth
            .values()
            .filter(|a| !self.done.contains(&a.apple))
            .map(|a| (a, self.mount.row_to_arm(&Vector3::from(a.world_m), x)))
            .min_by(|(_, p), (_, q)| (p - tip).norm().total_cmp(&(q - tip).norm()));
        let Some((apple, p)) = nearest else {
            self.plant.remove_fruit();
            self.fruit_apple = None;
            return;
        };
        if self.fruit_apple != Some(apple.apple) {
            self.plant.remove_fruit();
            self.fruit_apple = Some(apple.apple);
            self.plant.place_fruit(Fruit { graspable: apple.graspable, ..Fruit::on_tree(p, apple.mass_kg) });
        } else if let Some(f) = self.plant.fruit_mut() {
            f.position_m = p;
        }
    }

    /// The plant (for tests and status).
    #[must_use]
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// What the emulator did to its link so far.
    #[must_use]
    pub fn counts(&self) -> EmulatorCounts {
        let (i, c) = self.board.frame_counts();
        EmulatorCounts { frames_in: self.counts.frames_in + i, corrupt_frames_in: self.counts.corrupt_frames_in + c, ..self.counts }
    }

    /// Emulator time since start, s.
    #[must_use]
    pub fn time_s(&self) -> f64 {
        self.time_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vinebank_config::BankConfig;
    use vinebank_model::ArmCommand;
    use vinebank_serial::{HostLink, HostLinkParams, LinkState};

    /// Host and emulator on one clock: the host commands every 5 ms, the
    /// board's loop runs every 1 ms.
    fn run(host: &mut HostLink, emu: &mut BoardEmulator, seconds: f64, cmd: &ArmCommand) -> usize {
        let mut tips = 0;
        let mut t = 0.0;
        let n = (seconds / 0.001).round() as usize;
        let start = emu.time_s();
        for i in 0..n {
            t = start + (i + 1) as f64 * 0.001;
            if i % 5 == 0 {
                host.command(t, cmd);
                let out = host.take_output();
                emu.receive(&out);
            }
            let back = emu.step(0.001, t);
            host.receive(t, &back);
            tips += usize::from(emu.tip_sample().is_some());
        }
        let _ = t;
        tips
    }

    fn emulator(faults: EmulatorFaults) -> (HostLink, BoardEmulator) {
        let bank = BankConfig::embedded_default();
        let arm = &bank.arms[0];
        (HostLink::new(HostLinkParams::for_arm(arm.id)), BoardEmulator::new(arm, 100, faults, 7))
    }

    #[test]
    fn the_plant_follows_the_hosts_set_points_through_the_link() {
        let (mut host, mut emu) = emulator(EmulatorFaults::default());
        let l0 = emu.plant().state().length_m;
        let grow = ArmCommand { rope_speed_mps: 0.05, ..ArmCommand::relaxed(emu.plant().state().pressure_pa) };
        let tips = run(&mut host, &mut emu, 1.0, &grow);
        assert!(matches!(host.state(), LinkState::Open { .. }));
        assert!((110..=121).contains(&tips), "the tracker's 120 Hz: {tips} samples in 1 s");
        assert!(emu.plant().state().length_m > l0 + 0.02, "grew: {} -> {}", l0, emu.plant().state().length_m);
        let s = host.sensors(emu.time_s());
        assert!((s.length_m - emu.plant().state().length_m).abs() < 0.002, "the host reads the plant's length");
    }

    #[test]
    fn a_stalled_board_is_seen_by_the_host_and_the_link_recovers() {
        let faults = EmulatorFaults { stall: Some((0.5, 0.3)), ..EmulatorFaults::default() };
        let (mut host, mut emu) = emulator(faults);
        let cmd = ArmCommand::relaxed(emu.plant().state().pressure_pa);
        let _ = run(&mut host, &mut emu, 0.7, &cmd);
        assert!(matches!(host.fault(emu.time_s()), Some(vinebank_model::ArmFault::BoardSilent { .. })));
        let _ = run(&mut host, &mut emu, 0.3, &cmd);
        let _ = run(&mut host, &mut emu, 0.02, &cmd);
        assert_eq!(host.fault(emu.time_s()), None, "heard again after the stall");
        assert_eq!(host.counters().silences, 1);
    }

    #[test]
    fn a_reset_board_holds_and_is_opened_again() {
        let faults = EmulatorFaults { reset_at_s: Some(0.3), ..EmulatorFaults::default() };
        let (mut host, mut emu) = emulator(faults);
        let cmd = ArmCommand::relaxed(emu.plant().state().pressure_pa);
        let _ = run(&mut host, &mut emu, 0.6, &cmd);
        assert_eq!(host.counters().board_resets, 1);
        assert!(matches!(host.state(), LinkState::Open { .. }), "{:?}", host.state());
        assert_eq!(emu.counts().resets, 1);
    }

    #[test]
    fn corrupted_and_dropped_bytes_are_counted_and_never_acted_on() {
        let faults = EmulatorFaults { drop_byte_probability: 0.01, corrupt_byte_probability: 0.01, ..EmulatorFaults::default() };
        let (mut host, mut emu) = emulator(faults);
        let cmd = ArmCommand { rope_speed_mps: 0.02, ..ArmCommand::relaxed(emu.plant().state().pressure_pa) };
        let _ = run(&mut host, &mut emu, 3.0, &cmd);
        let (c, e) = (host.counters(), emu.counts());
        assert!(e.bytes_corrupted > 0 && e.bytes_dropped > 0);
        assert!(c.corrupt_frames > 0 && e.corrupt_frames_in > 0, "{c:?} {e:?}");
        // A round trip is 31 + 39 bytes, each kept intact with p = 0.98:
        // about a quarter of the 600 exchanges come through whole.
        let expected = 600.0 * 0.98f64.powi(70);
        assert!(c.frames_in as f64 > 0.6 * expected, "{c:?}, about {expected:.0} expected");
        // The board answers every host frame it took intact; each answer
        // arrives whole, arrives corrupt, or is seen missing by the next one's number.
        let answers = e.frames_in;
        assert!(
            c.frames_in + c.missed_frames + c.corrupt_frames >= answers * 9 / 10,
            "the rest are seen missing or corrupt: {c:?}, {answers} answers"
        );
    }

    #[test]
    fn a_board_of_another_version_is_refused_by_name() {
        let faults = EmulatorFaults { protocol_version: 9, ..EmulatorFaults::default() };
        let (mut host, mut emu) = emulator(faults);
        let _ = run(&mut host, &mut emu, 0.1, &ArmCommand::relaxed(1.0));
        assert_eq!(host.state(), LinkState::Refused(vinebank_model::BoardRefusal::Version { board: 9, host: PROTOCOL_VERSION }));
    }

    #[test]
    fn the_hardware_stop_holds_the_arm() {
        let faults = EmulatorFaults { estop: Some((0.2, 10.0)), ..EmulatorFaults::default() };
        let (mut host, mut emu) = emulator(faults);
        let grow = ArmCommand { rope_speed_mps: 0.05, ..ArmCommand::relaxed(emu.plant().state().pressure_pa) };
        let _ = run(&mut host, &mut emu, 0.5, &grow);
        let l = emu.plant().state().length_m;
        let _ = run(&mut host, &mut emu, 0.5, &grow);
        assert!((emu.plant().state().length_m - l).abs() < 0.002, "held: {l} -> {}", emu.plant().state().length_m);
        assert!(
            matches!(host.fault(emu.time_s()), Some(vinebank_model::ArmFault::BoardFault { flags }) if flags & vinebank_serial::board_faults::ESTOP_INPUT != 0)
        );
    }
}
