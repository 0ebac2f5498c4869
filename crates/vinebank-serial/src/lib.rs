//! The serial protocol between an agent's host and an arm's board, sans-IO.
//!
//! A serial link cannot carry a 1 kHz exchange of full frames (and a USB
//! round trip alone is of the order of a millisecond), so the board runs
//! the motor position loops and the pressure regulator; the host sends set
//! points and reads measurements at the link rate (default 200 Hz), and the
//! agent's controllers run at that rate. `docs/serial-protocol.md` is the
//! specification a firmware author implements from.
//!
//! * [`frame`]: the frames, COBS + CRC-32C, and the one encoder and decoder.
//! * [`host`]: the host's side: handshake, set points out, sensors in, its
//!   watchdog (a silent board is a fault), counters and round-trip times.
//! * [`board`]: the board's side, as a firmware implements it (the emulator
//!   runs it): handshake, its watchdog (no valid frame: hold), replies.
//! * [`tuning`]: the design's tuning constants, each with what it trades.
//!
//! Nothing here reads a clock or touches a port: time comes in as `now_s`,
//! bytes come in and go out as slices.

pub mod board;
pub mod frame;
pub mod host;
pub mod tuning;
pub mod units;

pub use board::{BoardLimits, BoardLink, BoardLinkParams, BoardOrder};
pub use frame::{BoardCommand, BoardFrame, BoardMeasurement, Frame, FrameError, FrameReader, HostFrame};
pub use host::{HostLink, HostLinkParams, LinkCounters, LinkState, LinkStatus};

/// The protocol version this build speaks; a frame of another is refused
/// by name ([`FrameError::UnknownVersion`]), never taken as corrupt.
/// Version 2: CRC-32C for version 1's CRC-16, and the board's own limits
/// (the `limited` flag).
pub const PROTOCOL_VERSION: u8 = 2;

/// The board's fault flags ([`BoardMeasurement::faults`]).
pub mod board_faults {
    /// The hardware emergency-stop input is pressed: the board holds.
    pub const ESTOP_INPUT: u16 = 1 << 0;
    /// No valid host frame for the board's watchdog time: the board holds.
    pub const WATCHDOG: u16 = 1 << 1;
    /// The board (re)started and has had no hello since: it holds and
    /// ignores commands until one comes.
    pub const NOT_CONFIGURED: u16 = 1 << 2;
    /// The pressure went above the board's operating limit.
    pub const OVERPRESSURE: u16 = 1 << 3;
    /// The command followed now lay outside the board's own range: the
    /// board follows it clamped (protocol version 2).
    pub const LIMITED: u16 = 1 << 4;

    /// Every flag with its name, for status and logs.
    pub const NAMES: [(u16, &str); 5] = [
        (ESTOP_INPUT, "estop_input"),
        (WATCHDOG, "watchdog"),
        (NOT_CONFIGURED, "not_configured"),
        (OVERPRESSURE, "overpressure"),
        (LIMITED, "limited"),
    ];

    /// The names of the flags set in `flags`.
    #[must_use]
    pub fn names(flags: u16) -> Vec<&'static str> {
        NAMES.iter().filter(|(bit, _)| flags & bit != 0).map(|&(_, n)| n).collect()
    }
}
