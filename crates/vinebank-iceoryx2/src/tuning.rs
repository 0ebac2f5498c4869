//! The tuning of `vinebank-iceoryx2`: choices of the design, not of a deployment, each
//! documented with what it trades against what (ARCHITECTURE, invariant
//! 7). What a deployer sets lives in the config instead.

use std::time::Duration;

// `transport::bus`

/// How long a publisher of must-not-lose traffic waits for a full reader
/// before it gives that reader up (counted in [`crate::BusCounters::undelivered`]).
pub const BACKPRESSURE_LIMIT: Duration = Duration::from_secs(2);

/// How long a reader that held a publisher up for [`BACKPRESSURE_LIMIT`]
/// is waited for, per sample, while it is remembered as hung.
pub const HUNG_READER_PATIENCE: Duration = Duration::from_millis(5);

/// How long a hung reader is remembered after it last held a publisher up.
pub const HUNG_READER_MEMORY: Duration = Duration::from_secs(10);

/// How long a reader keeps joining a message whose fragments stopped
/// coming (its publisher died or a forger sent a first fragment only):
/// a 16 MiB message is 4,096 samples, sent in well under a second. The
/// default of the bank's `[transport] fragment_max_age_ms`.
pub const FRAGMENT_MAX_AGE: Duration = Duration::from_secs(5);

/// Publishers a reader keeps a sequence number or a message being joined
/// for: four times the endpoints a bank's host may have (restarted
/// processes are new publishers); the longest unheard goes first. The
/// default of the bank's `[transport] publishers_tracked`.
pub const PUBLISHERS_TRACKED: usize = 128;

/// Bytes a reader holds for messages being joined, together, in largest
/// messages: past it the oldest unfinished one is abandoned, so a flood of
/// forged first fragments costs a reader at most twice the largest
/// message, however many publishers it names.
pub const JOINING_MAX_MESSAGES: usize = 2;

/// The furthest a publisher's sequence number may jump ahead in one
/// sample: a reader of the latest-value bus that slept an hour behind a
/// 1 kHz publisher sees 3.6 million; a forged `u64::MAX` is refused
/// instead of making every reader drop that publisher's later samples.
pub const SEQ_JUMP_LIMIT: u64 = 1 << 32;

// `transport::liveness`

/// How often a watcher looks at the processes of the peers it saw alive:
/// the bound on how late a SIGKILLed peer is reported gone (plus one
/// runner turn). Cheap: one `/proc` read per peer.
pub const LIVENESS_CHECK: Duration = Duration::from_millis(20);

/// How often a watcher lists every node (new peers, and the resources of
/// dead processes to remove). A declaration or withdrawal wakes watchers
/// for a listing at once; this catches the rest. A listing of a bank's
/// nodes costs milliseconds.
pub const FULL_LIST_PERIOD: Duration = Duration::from_millis(500);

// `transport::status`

/// How long a server waits for a service that is being created or removed
/// by another process (or was left half made by a SIGKILLed one) before it
/// gives up: iceoryx2's own open-or-create waits only its creation timeout.
pub const SERVICE_SETTLE_LIMIT: Duration = Duration::from_secs(5);

/// How long a status service must have hung in creation before a server
/// takes what is left of it for half made and removes it: a static config
/// whose dynamic config is gone, or one never finalised. Its creator or
/// its remover stopped half way, and no dead node is left to clean up
/// (CI once saw a restarted agent wait out [`SERVICE_SETTLE_LIMIT`] on
/// one and exit). A creator takes microseconds; each try of iceoryx2's
/// open already waits its creation timeout (1 s), so this is two tries.
pub const HALF_MADE_AFTER: Duration = Duration::from_secs(2);

/// How often a status server makes sure askers can still find its
/// publisher (one service open, well under a millisecond in a release
/// build): the bound on how long a server whose service was removed from
/// under it stays unanswerable.
pub const STATUS_SERVICE_CHECK: Duration = Duration::from_secs(1);

/// The longest a status query waits for its answer without draining its own bus readers.
pub const STATUS_WAIT_SLICE: Duration = Duration::from_millis(10);

// `frame`

/// Frames a reader holds before the oldest goes.
pub const FRAME_READER_BUFFER: usize = 16;

/// Readers per arm: the coordinator, a recorder and outside tools.
pub const FRAME_MAX_READERS: usize = 16;

/// Nodes per arm's frame service (at least iceoryx2's default, so that an
/// opener that does not say gets in). An opener must ask for at most one
/// publisher: one agent per arm.
pub const FRAME_MAX_NODES: usize = 24;
