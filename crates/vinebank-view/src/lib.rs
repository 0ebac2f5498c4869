//! The bank in Rerun: the project's only crate that knows Rerun.
//!
//! One picture, two feeds. A [`ViewBook`] holds what the view knows (apples
//! and their states, every arm's last state, the events their changes
//! make); the simulation fills it from the world ([`SimRecorder`], an
//! observer) and `vinebank record` from the bank's Zenoh traffic
//! ([`TrafficFeed`]). A [`BankView`] draws a book into a recording at a
//! display rate: the scenery once (canopy, path, platform, each arm's base
//! frame and cone with its gravity band), then bodies, targets, apples,
//! per-arm series (buffered and sent as columns), phases and text events.
//! Entity paths are in [`paths`] and are a public interface.

pub mod blueprint;
pub mod book;
mod clock;
mod error;
pub mod geometry;
pub mod paths;
pub mod record;
pub mod recorder;
pub mod runs;
mod scenery;
mod series;
pub mod sim_feed;
mod style;
pub mod traffic_feed;
pub mod tuning;

pub use blueprint::RunTab;
pub use book::{AppleMark, EventLevel, OUTCOME_PREFIX, PickTiming, StoryLine, ViewBook, ViewEvent};
pub use clock::ViewClock;
pub use error::ViewError;
pub use record::{FlushNote, RecordError, RecordOptions, RecordSummary, run_recorder};
pub use recorder::{BankView, RERUN_VERSION, ViewSink, ViewStats};
pub use runs::RunsRecording;
pub use sim_feed::SimRecorder;
pub use traffic_feed::TrafficFeed;
