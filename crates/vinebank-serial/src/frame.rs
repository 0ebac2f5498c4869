//! The frames on the wire and the one place they are encoded and decoded.
//!
//! A frame before framing is `version u8, kind u8, seq u16, body, crc u32`
//! (little-endian; the CRC is CRC-32C, Castagnoli, over everything before
//! it). It is then COBS-encoded and ends with one
//! `0x00`, so a reader that lost its place finds the next frame at the next
//! zero. `docs/serial-protocol.md` has the same layout as a table.

use crate::PROTOCOL_VERSION;

/// CRC-32C (Castagnoli: poly 0x1EDC6F41, init and xor out 0xFFFFFFFF,
/// reflected), as `crc`'s `CRC_32_ISCSI`. Protocol version 1's CRC-16 let
/// about one corrupt frame in 65,536 through, and a noisy link corrupts
/// about a thousand a run; CRC-32C lets one in 4.3 billion through, and
/// catches every error of up to 5 bits in frames this short (Hamming
/// distance 6 far beyond 39 bytes).
const CRC32C: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISCSI);

/// Header bytes before the body: version, kind, sequence number.
pub const HEADER_BYTES: usize = 4;
/// CRC bytes after the body.
pub const CRC_BYTES: usize = 4;
/// The longest frame before framing (header, the longest body, CRC).
pub const MAX_FRAME_BYTES: usize = HEADER_BYTES + BoardMeasurement::BODY_BYTES + CRC_BYTES;
/// The longest frame on the wire: COBS adds one byte per 254 (here one), plus the delimiter.
pub const MAX_WIRE_BYTES: usize = MAX_FRAME_BYTES + 2;

/// Why bytes are not a frame. Every one is counted by the link and the
/// frame dropped: nothing undecodable is ever acted on.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum FrameError {
    /// The bytes between two delimiters are not valid COBS.
    #[error("not valid COBS")]
    Cobs,
    /// Too few bytes for a header and a CRC.
    #[error("frame of {len} bytes is too short")]
    TooShort {
        /// Bytes after COBS decoding.
        len: usize,
    },
    /// More bytes than any frame has before the next delimiter.
    #[error("more than {max} bytes without a delimiter")]
    TooLong {
        /// The most a frame has on the wire.
        max: usize,
    },
    /// The CRC does not match: the frame was corrupted.
    #[error("CRC {found:#010x} where {computed:#010x} was computed")]
    Crc {
        /// CRC in the frame.
        found: u32,
        /// CRC of the bytes received.
        computed: u32,
    },
    /// A frame of another protocol version (intact: its CRC matched).
    #[error("protocol version {found}, this side speaks {ours}")]
    UnknownVersion {
        /// The version in the frame.
        found: u8,
        /// Ours.
        ours: u8,
    },
    /// A kind this direction does not have.
    #[error("unknown frame kind {kind:#04x}")]
    UnknownKind {
        /// The kind byte.
        kind: u8,
    },
    /// The body is not the length its kind has.
    #[error("kind {kind:#04x} has a {expected}-byte body, got {found}")]
    BodyLength {
        /// The kind byte.
        kind: u8,
        /// Its body's length.
        expected: usize,
        /// What came.
        found: usize,
    },
    /// A value that cannot be sent: not finite, or outside the field's range.
    #[error("{what} = {value} cannot be sent (not finite or out of range)")]
    Unsendable {
        /// Which field.
        what: &'static str,
        /// Its value.
        value: f64,
    },
}

/// One frame of either direction: its sequence number (per sender, +1 per
/// frame, wrapping) and its body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame<B> {
    /// Per sender, +1 per frame, wrapping at 2^16.
    pub seq: u16,
    /// What it says.
    pub body: B,
}

/// Host to board.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HostFrame {
    /// Kind 0x01: the host opens the link for arm `arm`; the board answers
    /// with [`BoardFrame::HelloAck`] (or, for another arm, with its own id).
    Hello {
        /// The arm the host means to drive.
        arm: u16,
    },
    /// Kind 0x02: set points for the board's loops (also a heartbeat).
    Command(BoardCommand),
    /// Kind 0x03: nothing new, still here (resets the board's watchdog).
    Heartbeat,
}

/// Board to host.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BoardFrame {
    /// Kind 0x81: the board's identity, in answer to a hello.
    HelloAck {
        /// The arm this board is wired to (from its EEPROM).
        arm: u16,
        /// The firmware's build number.
        firmware: u16,
        /// The board's watchdog: no valid frame for this long and it holds.
        watchdog_ms: u16,
    },
    /// Kind 0x82: what the board measures, in answer to each command or heartbeat.
    Measurement(BoardMeasurement),
}

/// Set points, in the units on the wire (what a firmware reads).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BoardCommand {
    /// Steering motor angle set points, millidegrees (negative: cable paid out).
    pub steer_motor_mdeg: [i32; 3],
    /// Tip-rope speed set point, micrometres per second (positive grows the arm).
    pub rope_speed_um_s: i32,
    /// Pressure regulator set point, Pa.
    pub pressure_setpoint_pa: u32,
    /// Gripper closed.
    pub gripper_closed: bool,
}

/// Measurements, in the units on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BoardMeasurement {
    /// The board's clock, microseconds since it started (wraps after 71 min).
    pub board_time_us: u32,
    /// The sequence number of the last host frame the board acted on (the
    /// host times its round trips with it).
    pub echo_seq: u16,
    /// Steering motor encoders, millidegrees.
    pub steer_motor_mdeg: [i32; 3],
    /// Length from the rope encoder, micrometres.
    pub length_um: u32,
    /// Measured pressure, Pa.
    pub pressure_pa: u32,
    /// The gripper holds something.
    pub gripper_holding: bool,
    /// [`board_faults`] set.
    ///
    /// [`board_faults`]: crate::board_faults
    pub faults: u16,
}

impl BoardCommand {
    /// Body bytes: 3 x i32, i32, u32, u8.
    pub const BODY_BYTES: usize = 21;
}

impl BoardMeasurement {
    /// Body bytes: u32, u16, 3 x i32, u32, u32, u8, u16.
    pub const BODY_BYTES: usize = 29;
}

/// A body of one direction: how it is written and read.
pub trait Body: Sized {
    /// Appends the body and returns its kind byte.
    fn write(&self, out: &mut Vec<u8>) -> u8;
    /// Reads a body of kind `kind`.
    ///
    /// # Errors
    /// [`FrameError::UnknownKind`] or [`FrameError::BodyLength`].
    fn read(kind: u8, body: &[u8]) -> Result<Self, FrameError>;
}

fn expect_len(kind: u8, body: &[u8], expected: usize) -> Result<(), FrameError> {
    if body.len() == expected { Ok(()) } else { Err(FrameError::BodyLength { kind, expected, found: body.len() }) }
}

/// Little-endian reads from a body whose length was checked.
struct Reader<'a>(&'a [u8]);

impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let (head, rest) = self.0.split_at(N);
        self.0 = rest;
        head.try_into().unwrap_or([0; N])
    }
    fn u8(&mut self) -> u8 {
        self.take::<1>()[0]
    }
    fn u16(&mut self) -> u16 {
        u16::from_le_bytes(self.take())
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    fn i32(&mut self) -> i32 {
        i32::from_le_bytes(self.take())
    }
}

impl Body for HostFrame {
    fn write(&self, out: &mut Vec<u8>) -> u8 {
        match self {
            Self::Hello { arm } => {
                out.extend_from_slice(&arm.to_le_bytes());
                0x01
            }
            Self::Command(c) => {
                for m in c.steer_motor_mdeg {
                    out.extend_from_slice(&m.to_le_bytes());
                }
                out.extend_from_slice(&c.rope_speed_um_s.to_le_bytes());
                out.extend_from_slice(&c.pressure_setpoint_pa.to_le_bytes());
                out.push(u8::from(c.gripper_closed));
                0x02
            }
            Self::Heartbeat => 0x03,
        }
    }

    fn read(kind: u8, body: &[u8]) -> Result<Self, FrameError> {
        let mut r = Reader(body);
        match kind {
            0x01 => {
                expect_len(kind, body, 2)?;
                Ok(Self::Hello { arm: r.u16() })
            }
            0x02 => {
                expect_len(kind, body, BoardCommand::BODY_BYTES)?;
                let steer_motor_mdeg = [r.i32(), r.i32(), r.i32()];
                let rope_speed_um_s = r.i32();
                let pressure_setpoint_pa = r.u32();
                let gripper_closed = r.u8() != 0;
                Ok(Self::Command(BoardCommand { steer_motor_mdeg, rope_speed_um_s, pressure_setpoint_pa, gripper_closed }))
            }
            0x03 => {
                expect_len(kind, body, 0)?;
                Ok(Self::Heartbeat)
            }
            _ => Err(FrameError::UnknownKind { kind }),
        }
    }
}

impl Body for BoardFrame {
    fn write(&self, out: &mut Vec<u8>) -> u8 {
        match self {
            Self::HelloAck { arm, firmware, watchdog_ms } => {
                out.extend_from_slice(&arm.to_le_bytes());
                out.extend_from_slice(&firmware.to_le_bytes());
                out.extend_from_slice(&watchdog_ms.to_le_bytes());
                0x81
            }
            Self::Measurement(m) => {
                out.extend_from_slice(&m.board_time_us.to_le_bytes());
                out.extend_from_slice(&m.echo_seq.to_le_bytes());
                for a in m.steer_motor_mdeg {
                    out.extend_from_slice(&a.to_le_bytes());
                }
                out.extend_from_slice(&m.length_um.to_le_bytes());
                out.extend_from_slice(&m.pressure_pa.to_le_bytes());
                out.push(u8::from(m.gripper_holding));
                out.extend_from_slice(&m.faults.to_le_bytes());
                0x82
            }
        }
    }

    fn read(kind: u8, body: &[u8]) -> Result<Self, FrameError> {
        let mut r = Reader(body);
        match kind {
            0x81 => {
                expect_len(kind, body, 6)?;
                Ok(Self::HelloAck { arm: r.u16(), firmware: r.u16(), watchdog_ms: r.u16() })
            }
            0x82 => {
                expect_len(kind, body, BoardMeasurement::BODY_BYTES)?;
                Ok(Self::Measurement(BoardMeasurement {
                    board_time_us: r.u32(),
                    echo_seq: r.u16(),
                    steer_motor_mdeg: [r.i32(), r.i32(), r.i32()],
                    length_um: r.u32(),
                    pressure_pa: r.u32(),
                    gripper_holding: r.u8() != 0,
                    faults: r.u16(),
                }))
            }
            _ => Err(FrameError::UnknownKind { kind }),
        }
    }
}

/// Encodes one frame for the wire in protocol `version` (the emulator's
/// wrong-version switch sends another; everyone else sends
/// [`PROTOCOL_VERSION`]): COBS bytes and the closing `0x00`.
#[must_use]
pub fn encode_as<B: Body>(frame: &Frame<B>, version: u8) -> Vec<u8> {
    let mut raw = Vec::with_capacity(MAX_FRAME_BYTES);
    raw.extend_from_slice(&[version, 0, 0, 0]);
    raw[1] = frame.body.write(&mut raw);
    raw[2..4].copy_from_slice(&frame.seq.to_le_bytes());
    let crc = CRC32C.checksum(&raw);
    raw.extend_from_slice(&crc.to_le_bytes());
    let mut wire = cobs::encode_vec(&raw);
    wire.push(0);
    wire
}

/// Encodes one frame for the wire in this protocol's version.
#[must_use]
pub fn encode<B: Body>(frame: &Frame<B>) -> Vec<u8> {
    encode_as(frame, PROTOCOL_VERSION)
}

/// Decodes the bytes between two delimiters (without the `0x00`).
///
/// # Errors
/// A [`FrameError`]: the frame is dropped and counted.
pub fn decode<B: Body>(cobs_bytes: &[u8]) -> Result<Frame<B>, FrameError> {
    let raw = cobs::decode_vec(cobs_bytes).map_err(|_| FrameError::Cobs)?;
    if raw.len() < HEADER_BYTES + CRC_BYTES {
        return Err(FrameError::TooShort { len: raw.len() });
    }
    let (covered, crc) = raw.split_at(raw.len() - CRC_BYTES);
    let found = u32::from_le_bytes([crc[0], crc[1], crc[2], crc[3]]);
    let computed = CRC32C.checksum(covered);
    if found != computed {
        return Err(FrameError::Crc { found, computed });
    }
    if covered[0] != PROTOCOL_VERSION {
        return Err(FrameError::UnknownVersion { found: covered[0], ours: PROTOCOL_VERSION });
    }
    let seq = u16::from_le_bytes([covered[2], covered[3]]);
    let body = B::read(covered[1], &covered[HEADER_BYTES..])?;
    Ok(Frame { seq, body })
}

/// Splits a byte stream into frames at each `0x00`, whatever pieces the
/// bytes arrive in; a run longer than any frame is dropped whole (the
/// reader then waits for the next delimiter).
#[derive(Debug, Clone, Default)]
pub struct FrameReader {
    pending: Vec<u8>,
    overflowed: bool,
}

impl FrameReader {
    /// Feeds bytes; hands each complete frame (or why it is not one) to `out`.
    pub fn push<B: Body>(&mut self, bytes: &[u8], out: &mut dyn FnMut(Result<Frame<B>, FrameError>)) {
        for &b in bytes {
            if b == 0 {
                if self.overflowed {
                    out(Err(FrameError::TooLong { max: MAX_WIRE_BYTES }));
                } else if !self.pending.is_empty() {
                    out(decode(&self.pending));
                }
                self.pending.clear();
                self.overflowed = false;
            } else if self.pending.len() < MAX_WIRE_BYTES {
                self.pending.push(b);
            } else {
                self.overflowed = true;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn measurement() -> BoardMeasurement {
        BoardMeasurement {
            board_time_us: 123_456,
            echo_seq: 7,
            steer_motor_mdeg: [1000, 0, -250],
            length_um: 612_000,
            pressure_pa: 10_342,
            gripper_holding: true,
            faults: crate::board_faults::WATCHDOG,
        }
    }

    fn frames<B: Body>(wire: &[u8]) -> Vec<Result<Frame<B>, FrameError>> {
        let mut v = Vec::new();
        FrameReader::default().push(wire, &mut |f| v.push(f));
        v
    }

    #[test]
    fn every_frame_comes_back_as_it_went() {
        let host = [
            HostFrame::Hello { arm: 3 },
            HostFrame::Heartbeat,
            HostFrame::Command(BoardCommand {
                steer_motor_mdeg: [i32::MAX, -1, 0],
                rope_speed_um_s: -20_000,
                pressure_setpoint_pa: 13_789,
                gripper_closed: true,
            }),
        ];
        for (i, body) in host.into_iter().enumerate() {
            let f = Frame { seq: u16::MAX - i as u16, body };
            assert_eq!(decode::<HostFrame>(&encode(&f)[..encode(&f).len() - 1]), Ok(f));
        }
        let board = [BoardFrame::HelloAck { arm: 3, firmware: 12, watchdog_ms: 100 }, BoardFrame::Measurement(measurement())];
        for body in board {
            let f = Frame { seq: 9, body };
            let wire = encode(&f);
            assert_eq!(wire.len(), wire.iter().position(|&b| b == 0).unwrap() + 1, "one delimiter, at the end");
            assert_eq!(frames::<BoardFrame>(&wire), vec![Ok(f)]);
        }
    }

    #[test]
    fn the_frame_sizes_are_the_documented_ones() {
        let m = encode(&Frame { seq: 1, body: BoardFrame::Measurement(measurement()) });
        assert_eq!(m.len(), MAX_WIRE_BYTES, "the measurement is the longest frame: 39 bytes on the wire");
        assert_eq!(MAX_WIRE_BYTES, 39);
        let c = encode(&Frame {
            seq: 1,
            body: HostFrame::Command(BoardCommand {
                steer_motor_mdeg: [1; 3],
                rope_speed_um_s: 1,
                pressure_setpoint_pa: 1,
                gripper_closed: false,
            }),
        });
        assert_eq!(c.len(), 31);
        assert_eq!(encode(&Frame { seq: 1, body: HostFrame::Hello { arm: 1 } }).len(), 12);
        assert_eq!(encode(&Frame { seq: 1, body: HostFrame::Heartbeat }).len(), 10);
        assert_eq!(encode(&Frame { seq: 1, body: BoardFrame::HelloAck { arm: 1, firmware: 1, watchdog_ms: 100 } }).len(), 16);
    }

    #[test]
    fn the_crc_is_crc_32c_with_its_published_check_value() {
        assert_eq!(CRC32C.checksum(b"123456789"), 0xE306_9283);
    }

    #[test]
    fn a_flipped_bit_is_caught_by_the_crc() {
        let wire = encode(&Frame { seq: 1, body: BoardFrame::Measurement(measurement()) });
        // Flip one bit of every byte in turn (not the delimiter).
        for i in 0..wire.len() - 1 {
            for bit in 0..8 {
                let mut w = wire.clone();
                w[i] ^= 1 << bit;
                for f in frames::<BoardFrame>(&w) {
                    assert!(f.is_err(), "byte {i} bit {bit}: a corrupted frame was accepted: {f:?}");
                }
            }
        }
    }

    #[test]
    fn another_version_is_named_not_called_corrupt() {
        let wire = encode_as(&Frame { seq: 1, body: HostFrame::Heartbeat }, 9);
        assert_eq!(frames::<HostFrame>(&wire), vec![Err(FrameError::UnknownVersion { found: 9, ours: 2 })]);
    }

    #[test]
    fn a_reader_finds_its_place_again_after_garbage() {
        let good = encode(&Frame { seq: 5, body: HostFrame::Heartbeat });
        let mut wire = vec![0x55; 200];
        wire.push(0);
        wire.extend_from_slice(&good);
        let got = frames::<HostFrame>(&wire);
        assert_eq!(got.len(), 2, "{got:?}");
        assert_eq!(got[0], Err(FrameError::TooLong { max: MAX_WIRE_BYTES }));
        assert_eq!(got[1], Ok(Frame { seq: 5, body: HostFrame::Heartbeat }));
    }

    #[test]
    fn a_board_frame_is_not_read_as_a_host_frame() {
        let wire = encode(&Frame { seq: 1, body: BoardFrame::Measurement(measurement()) });
        assert_eq!(frames::<HostFrame>(&wire), vec![Err(FrameError::UnknownKind { kind: 0x82 })]);
    }

    proptest! {
        /// Random bytes, in random pieces, never panic the reader, and
        /// whatever it accepts re-encodes to bytes that were on the wire.
        #[test]
        fn random_bytes_never_panic_and_never_pass_unchecked(bytes in proptest::collection::vec(any::<u8>(), 0..600), cut in 0usize..600) {
            let mut r = FrameReader::default();
            let cut = cut.min(bytes.len());
            let mut accepted = Vec::new();
            for part in [&bytes[..cut], &bytes[cut..]] {
                r.push::<BoardFrame>(part, &mut |f| if let Ok(f) = f { accepted.push(f) });
            }
            for f in accepted {
                let wire = encode(&f);
                let inner = &wire[..wire.len() - 1];
                prop_assert!(bytes.windows(inner.len()).any(|w| w == inner), "accepted a frame that was not on the wire");
            }
        }

        /// One corrupted byte inside a frame (never a new delimiter) is never accepted.
        #[test]
        fn a_corrupted_byte_is_never_accepted(at in 0usize..36, with in 1u8..=255) {
            let wire = encode(&Frame { seq: 3, body: BoardFrame::Measurement(measurement()) });
            let at = at % (wire.len() - 1);
            let mut w = wire.clone();
            w[at] = w[at].wrapping_add(with).max(1);
            prop_assume!(w != wire);
            for f in frames::<BoardFrame>(&w) {
                prop_assert!(f.is_err(), "{f:?}");
            }
        }
    }
}
