//! The column layout of a recording ([`Layout`]): which optional columns it has, its header
//! line, the column names, and the parsing of the header line.

/// The column layout of a recording, from its header.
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

    pub(super) fn column_name(&self, index: usize) -> &'static str {
        const NAMES: [&str; 15] = [
            "t", "gx", "gy", "gz", "ax", "ay", "az", "mx", "my", "mz", "qw", "qx", "qy", "qz",
            "moving",
        ];
        if index >= 10 && !self.truth {
            return "moving";
        }
        NAMES.get(index).copied().unwrap_or("?")
    }

    pub(super) fn parse_header(line: &str) -> Result<Self, String> {
        let names: Vec<&str> = line.split(',').map(str::trim).collect();
        for layout in [
            Layout {
                truth: true,
                moving: true,
            },
            Layout {
                truth: true,
                moving: false,
            },
            Layout {
                truth: false,
                moving: true,
            },
            Layout {
                truth: false,
                moving: false,
            },
        ] {
            if layout.header().split(',').eq(names.iter().copied()) {
                return Ok(layout);
            }
        }
        let shown: String = line.chars().take(80).collect();
        Err(format!(
            "expected `t,gx,gy,gz,ax,ay,az,mx,my,mz[,qw,qx,qy,qz][,moving]`, found {shown:?}"
        ))
    }
}
