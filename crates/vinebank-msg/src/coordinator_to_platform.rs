//! Coordinator -> platform.

use serde::{Deserialize, Serialize};

/// An order to the platform's drive, on `vinebank/<bank>/platform/command`.
///
/// The contract for a drive:
/// * A stop order names the stop it is about (`stop_x_m`, row frame,
///   within [`STOP_MATCH_M`]); a drive not standing at that stop in
///   stop-and-go ignores it, so a late, repeated, relayed or replayed order
///   is harmless.
/// * **Leave** ends the dwell now instead of when the configured dwell runs
///   out, and may name where to stop next, anywhere ahead: short of the
///   configured next stop (a reach window that falls between two stops is
///   otherwise only ever driven through) or beyond it (where every column
///   of the bank meets fresh fruit); the stops after it keep the configured
///   spacing from there.
/// * **Stay** keeps the drive standing at least `for_s` more seconds,
///   counted on the drive's own clock from when the order arrives, even past
///   the configured dwell: a lease, which the coordinator renews while its
///   arms have work at this stop. A coordinator that falls silent therefore
///   never holds the platform longer than one lease. A stay never starts or
///   stops a driving platform.
/// * **Speed** caps the driving speed at `max_speed_mps` for `for_s`
///   seconds from the order's arrival (the drive's clock), after which the
///   configured speed applies again. It is a maximum: the drive may go
///   slower (its acceleration limit, the terrain), never faster; 0 stands.
/// * The drive reports what really happened in its odometry (position,
///   speed, time left at the stop); the coordinator plans from that, never
///   from what it ordered. `time_s` is for the record; no order is timed by it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlatformCommand {
    /// Coordinator time, s (for the record; the drive orders nothing by it).
    pub time_s: f64,
    /// What to do.
    pub order: PlatformOrder,
}

/// What a [`PlatformCommand`] asks of the drive.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum PlatformOrder {
    /// Leave the stop at `stop_x_m` now.
    Leave {
        /// The stop: the platform's x there, m.
        stop_x_m: f64,
        /// Where to stop next (row frame, m), anywhere ahead; `None`, or a
        /// place not ahead, keeps the configured one.
        stop_next_at_x_m: Option<f64>,
    },
    /// Stand at the stop at `stop_x_m` at least `for_s` more seconds from
    /// the order's arrival (the drive's clock), past the configured dwell if
    /// need be. At most [`MAX_LEASE_S`]; anything not finite and positive is ignored.
    Stay {
        /// The stop: the platform's x there, m.
        stop_x_m: f64,
        /// The lease, s.
        for_s: f64,
    },
    /// Drive no faster than `max_speed_mps` for `for_s` seconds from the
    /// order's arrival (at most [`MAX_LEASE_S`]). A speed that is not finite
    /// and at least 0, or a lease that is not positive, is ignored.
    Speed {
        /// The cap, m/s (the configured speed stays the highest).
        max_speed_mps: f64,
        /// The lease, s.
        for_s: f64,
    },
}

/// How close the platform must stand to an order's stop to obey it, m.
pub const STOP_MATCH_M: f64 = 0.005;

/// The longest one stay or speed order lasts, s: a lease longer than this
/// is cut to it (the coordinator renews short leases; a long one would
/// leave the platform to the orders of a coordinator that died).
pub const MAX_LEASE_S: f64 = 30.0;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Message;
    use crate::codec::{decode, encode};

    #[test]
    fn every_order_survives_the_codec() {
        for order in [
            PlatformOrder::Leave { stop_x_m: 2.0, stop_next_at_x_m: None },
            PlatformOrder::Stay { stop_x_m: 2.0, for_s: 5.0 },
            PlatformOrder::Speed { max_speed_mps: 0.05, for_s: 5.0 },
        ] {
            let m = Message::PlatformCommand(PlatformCommand { time_s: 1.0, order });
            assert_eq!(decode(&encode(&m)).expect("decodes"), m);
        }
    }
}
