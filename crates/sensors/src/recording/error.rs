//! Errors of the reader and the writer ([`RecordingError`]) and where they were found
//! ([`Location`]: file, line, column).

use std::io;
use std::path::{Path, PathBuf};

/// Where in an input an error was found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    /// The file, if known.
    pub path: Option<PathBuf>,
    /// 1-based line number (the header is line 1); 0 if the error is not tied to a line.
    pub line: u64,
    /// 1-based column (field) number, if the error is tied to one field.
    pub column: Option<usize>,
}

impl std::fmt::Display for Location {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.path {
            Some(p) => write!(f, "{}", p.display())?,
            None => f.write_str("<input>")?,
        }
        write!(f, ": line {}", self.line)?;
        if let Some(c) = self.column {
            write!(f, ", column {c}")?;
        }
        Ok(())
    }
}

/// Why a recording could not be read or written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecordingError {
    /// Reading or writing failed (including a truncated or corrupt gzip stream).
    #[error("{location}: I/O error: {source}")]
    Io {
        /// Where (the line being read when it failed).
        location: Location,
        /// The underlying error.
        #[source]
        source: io::Error,
    },
    /// The input is not a recording: empty, binary, or a first line without a time, gyro or
    /// accelerometer column.
    #[error("{location}: bad header: {reason}")]
    Header {
        /// Where (line 1; line 0 for an empty input).
        location: Location,
        /// What is wrong (names what is missing).
        reason: String,
    },
    /// The header names the columns of a recording, but they do not resolve: a sensor with
    /// some of its axes only, two columns for one field, or an explicitly given column that
    /// is not there.
    #[error("{location}: bad columns: {reason}")]
    Columns {
        /// Where (line 1).
        location: Location,
        /// What is wrong.
        reason: String,
    },
    /// A row has the wrong number of fields.
    #[error("{location}: expected {expected} fields, found {found}")]
    ColumnCount {
        /// Where.
        location: Location,
        /// Fields the header announced.
        expected: usize,
        /// Fields found.
        found: usize,
    },
    /// A field is not a number.
    #[error("{location} ({name}): not a number: {text:?}")]
    Number {
        /// Where.
        location: Location,
        /// Column name.
        name: &'static str,
        /// The field's text (cut to 40 characters).
        text: String,
    },
    /// A field is a number but not an acceptable value.
    #[error("{location} ({name}): {reason}")]
    Value {
        /// Where.
        location: Location,
        /// Column name.
        name: &'static str,
        /// What is wrong.
        reason: &'static str,
    },
}

impl RecordingError {
    /// Where the error was found.
    pub fn location(&self) -> &Location {
        match self {
            RecordingError::Io { location, .. }
            | RecordingError::Header { location, .. }
            | RecordingError::Columns { location, .. }
            | RecordingError::ColumnCount { location, .. }
            | RecordingError::Number { location, .. }
            | RecordingError::Value { location, .. } => location,
        }
    }

    pub(super) fn set_path(&mut self, path: &Path) {
        let loc = match self {
            RecordingError::Io { location, .. }
            | RecordingError::Header { location, .. }
            | RecordingError::Columns { location, .. }
            | RecordingError::ColumnCount { location, .. }
            | RecordingError::Number { location, .. }
            | RecordingError::Value { location, .. } => location,
        };
        loc.path = Some(path.to_path_buf());
    }
}
