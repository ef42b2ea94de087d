//! The column layout the writer writes ([`Layout`]): which optional columns it has, and its
//! header line. (The reader finds columns by name: see [`Columns`](super::Columns).)

/// The optional columns of a recording: those the writer writes, and those the reader found
/// ([`RecordingReader::layout`](super::RecordingReader::layout)).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// The file has the four truth columns `qw,qx,qy,qz`.
    pub truth: bool,
    /// The file has the `moving` column.
    pub moving: bool,
}

impl Layout {
    /// Number of fields per row.
    pub fn columns(&self) -> usize {
        10 + if self.truth { 4 } else { 0 } + usize::from(self.moving)
    }

    /// The header line (without newline).
    pub fn header(&self) -> String {
        let mut h = String::from("t,gx,gy,gz,ax,ay,az,mx,my,mz");
        if self.truth {
            h.push_str(",qw,qx,qy,qz");
        }
        if self.moving {
            h.push_str(",moving");
        }
        h
    }
}
