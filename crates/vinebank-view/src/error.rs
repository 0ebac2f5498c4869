//! What can go wrong while recording: the crate's one error type.

/// What can go wrong while recording.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// The recording could not be opened (file, viewer, address).
    #[error("cannot open the recording ({sink}): {reason}")]
    Open {
        /// Where it was to go.
        sink: String,
        /// Rerun's error.
        reason: String,
    },
    /// A viewer to spawn was not found.
    #[error(
        "no Rerun viewer to start ({reason}); install one with `pip install rerun-sdk=={version}` (it puts `rerun` on the PATH), or write a file with --rrd"
    )]
    NoViewer {
        /// Rerun's error.
        reason: String,
        /// The SDK version the viewer must match.
        version: &'static str,
    },
    /// Logging failed (serialisation, a closed sink).
    #[error("cannot log to the recording: {0}")]
    Log(String),
}

pub(crate) fn log_err(e: impl std::fmt::Display) -> ViewError {
    ViewError::Log(e.to_string())
}
