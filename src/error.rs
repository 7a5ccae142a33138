//! The one error type of the crate.
//!
//! Every variant that concerns an input names the file and the problem, so a
//! user reprocessing an archive can find the bad recording from the message
//! alone.

use std::path::PathBuf;

/// Everything that can go wrong in spinoff.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An I/O error on a named file.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The manifest could not be parsed or is inconsistent.
    #[error("{path}: {reason}")]
    Manifest {
        /// The manifest file.
        path: PathBuf,
        /// What is wrong, naming the key where there is one.
        reason: String,
    },
    /// The `.npy` header is malformed or describes something spinoff cannot read.
    #[error("{path}: not a readable .npy array: {reason}")]
    NpyHeader {
        /// The data file.
        path: PathBuf,
        /// What is wrong with the header.
        reason: String,
    },
    /// The file is shorter (or longer) than its header says.
    #[error("{path}: header says {expected} bytes of data but the file holds {actual}")]
    ShapeMismatch {
        /// The data file.
        path: PathBuf,
        /// Bytes the header implies.
        expected: u64,
        /// Bytes present after the header.
        actual: u64,
    },
    /// The recording cannot be processed as configured (too short, bad rate…).
    #[error("{path}: {reason}")]
    Recording {
        /// The manifest or data file concerned.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A simulator configuration is invalid.
    #[error("{path}: {reason}")]
    Simulation {
        /// The configuration file (or `<built-in>` for presets).
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A requested backend is not available in this build or on this machine.
    #[error("backend `{backend}` is not available: {reason}")]
    BackendUnavailable {
        /// The backend asked for.
        backend: String,
        /// Why it cannot be used.
        reason: String,
    },
    /// The crate was built without the `gpu` feature.
    #[error("spinoff was built without the `gpu` feature; rebuild with `--features gpu`")]
    GpuDisabled,
    /// No GPU adapter was found.
    #[error("no GPU adapter found: {0}")]
    NoAdapter(String),
    /// A GPU operation failed (device lost, out of memory, validation).
    #[error("GPU error: {0}")]
    Gpu(String),

    /// A backend broke the sink's contract (a revolution left unwritten, parts
    /// that do not cover the plans): a bug, reported instead of trusted.
    #[error("backend error: {0}")]
    Backend(String),
    /// Writing results failed.
    #[error("{path}: cannot write results: {reason}")]
    Output {
        /// The output file or directory.
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
    /// Bad command-line usage detected after parsing.
    #[error("{0}")]
    Usage(String),
    /// A channel cannot give an Allan deviation (too short, non-finite samples).
    #[error("{path}: {reason}")]
    Allan {
        /// The data file (or manifest) concerned.
        path: PathBuf,
        /// What is wrong, naming the gyro.
        reason: String,
    },
}

impl Error {
    /// Wraps an I/O error with the path it concerns.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }

    /// A recording-level problem for `path`.
    pub fn recording(path: impl Into<PathBuf>, reason: impl Into<String>) -> Self {
        Error::Recording {
            path: path.into(),
            reason: reason.into(),
        }
    }

    /// The process exit code for this error: 2 for usage, 1 for everything else.
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Usage(_) => 2,
            _ => 1,
        }
    }
}

/// The crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;
