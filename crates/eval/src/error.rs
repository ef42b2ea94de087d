//! The error type of this crate, [`EvalError`]: one line naming the file (and line and field)
//! at fault.

use std::path::PathBuf;

/// Why an evaluation, a report or an output could not be made. Its `Display` is one line that
/// names the file (and, where known, the line and field) at fault.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EvalError {
    /// Reading or writing a file failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A recording could not be read (the message names the line and field).
    #[error("{}: {message}", path.display())]
    Recording {
        /// The file.
        path: PathBuf,
        /// What is wrong, with line and field.
        message: String,
    },
    /// A filter name is not known.
    #[error("unknown filter `{name}` (known: {})", known.join(", "))]
    UnknownFilter {
        /// The name asked for.
        name: String,
        /// The names that exist.
        known: Vec<String>,
    },
    /// A filter configuration is invalid (unknown key, out-of-range value).
    #[error("{}: {message}", path.display())]
    Config {
        /// The configuration file (or `<built-in>`).
        path: PathBuf,
        /// What is wrong, naming the key.
        message: String,
    },
    /// A filter could not be built.
    #[error("filter `{name}`: {message}")]
    Filter {
        /// The filter's name.
        name: String,
        /// What went wrong.
        message: String,
    },
    /// A path given for evaluation holds no recording.
    #[error(
        "{}: no recordings found (expected .csv or .csv.gz files with a recording header)",
        path.display()
    )]
    NoRecordings {
        /// The path.
        path: PathBuf,
    },
    /// A plot could not be drawn.
    #[error("{}: plotting failed: {message}", path.display())]
    Plot {
        /// The image file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// An argument is out of range or inconsistent.
    #[error("{0}")]
    Invalid(String),
}
