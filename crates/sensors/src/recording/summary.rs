//! What the reader skipped and ignored: the reasons a row can be bad ([`BadRowReason`]) and
//! the counts of one read ([`ReadSummary`]).

use std::fmt;

/// Why a data row was skipped (or, in strict mode, why reading stopped).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[non_exhaustive]
pub enum BadRowReason {
    /// The row has more or fewer fields than the header.
    FieldCount,
    /// A field is not a number.
    NotANumber,
    /// The time is blank or `nan`.
    TimeMissing,
    /// One or two gyro fields are blank or `nan` while the others have values (all three
    /// blank or `nan` is a sample without a gyro value, counted in
    /// [`ReadSummary::gyro_missing`]).
    GyroPartlyMissing,
    /// An accelerometer field is blank or `nan`.
    AccelMissing,
    /// A value is infinite.
    NonFinite,
    /// The time is not after the previous row's.
    TimeNotIncreasing,
    /// The truth quaternion is `nan` in some fields but not all, infinite, or of zero length.
    Truth,
    /// The movement flag is not 0, 1, `true` or `false`.
    Moving,
}

impl BadRowReason {
    /// A short, stable name (`field-count`, `not-a-number`, `time-missing`,
    /// `gyro-partly-missing`, `accel-missing`, `non-finite`, `time-not-increasing`, `truth`, `moving`), as reports
    /// print it.
    pub fn name(self) -> &'static str {
        match self {
            BadRowReason::FieldCount => "field-count",
            BadRowReason::NotANumber => "not-a-number",
            BadRowReason::TimeMissing => "time-missing",
            BadRowReason::GyroPartlyMissing => "gyro-partly-missing",
            BadRowReason::AccelMissing => "accel-missing",
            BadRowReason::NonFinite => "non-finite",
            BadRowReason::TimeNotIncreasing => "time-not-increasing",
            BadRowReason::Truth => "truth",
            BadRowReason::Moving => "moving",
        }
    }
}

impl fmt::Display for BadRowReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The skipped rows of one reason.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SkippedRows {
    /// Why.
    pub reason: BadRowReason,
    /// How many rows.
    pub count: u64,
    /// Line of the first one (1-based; the header is line 1).
    pub first_line: u64,
}

/// What one read did besides yielding records: the rows it skipped, by reason, and the
/// columns it ignored. See [`RecordingReader::summary`](super::RecordingReader::summary).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ReadSummary {
    /// Records yielded.
    pub records: u64,
    /// Records without a gyro value (all three gyro cells blank or `nan`), yielded with
    /// `gyro = None`.
    pub gyro_missing: u64,
    /// Line of the first of them (1-based), if any.
    pub gyro_missing_from: Option<u64>,
    /// Rows skipped, by reason (sorted by reason; only reasons that occurred).
    pub skipped: Vec<SkippedRows>,
    /// Header names of the columns that hold no field, in header order.
    pub ignored_columns: Vec<String>,
    /// The declared units and sensor axes when they are not the defaults (`read as
    /// time=s,gyro=deg/s,accel=g,mag=gauss`, `axes mag=y,x,-z`), from
    /// the header on; then values that look like undeclared units (an accelerometer norm near
    /// 1, a field of 0.5 "µT", rows seconds apart), one sentence each, when the input ends.
    pub notes: Vec<String>,
}

impl ReadSummary {
    /// Rows skipped, all reasons.
    pub fn skipped_rows(&self) -> u64 {
        self.skipped.iter().map(|s| s.count).sum()
    }

    /// The count for `reason` (0 if none).
    pub fn skipped_for(&self, reason: BadRowReason) -> u64 {
        self.skipped
            .iter()
            .find(|s| s.reason == reason)
            .map_or(0, |s| s.count)
    }

    /// Every note on the read as one line: skipped rows, records without a gyro value, ignored
    /// columns, the [`Self::notes`]; `None` when there is nothing to say.
    pub fn line(&self) -> Option<String> {
        let parts: Vec<String> = self
            .skipped_line()
            .into_iter()
            .chain(self.gyro_missing_line())
            .chain(self.ignored_line())
            .chain(self.notes.iter().cloned())
            .collect();
        (!parts.is_empty()).then(|| parts.join("; "))
    }

    /// One line on the records without a gyro value, e.g. `3 rows without a gyro value (from
    /// line 12)`; `None` when there were none.
    pub fn gyro_missing_line(&self) -> Option<String> {
        let n = self.gyro_missing;
        (n > 0).then(|| {
            let from = self.gyro_missing_from.unwrap_or(0);
            let s = if n == 1 { "" } else { "s" };
            format!("{n} row{s} without a gyro value (from line {from})")
        })
    }

    /// Counts a record without a gyro value at `line`.
    pub(super) fn gyro_missing_at(&mut self, line: u64) {
        self.gyro_missing += 1;
        self.gyro_missing_from.get_or_insert(line);
    }

    pub(super) fn skip(&mut self, reason: BadRowReason, line: u64) {
        match self.skipped.binary_search_by(|s| s.reason.cmp(&reason)) {
            Ok(i) => self.skipped[i].count += 1,
            Err(i) => self.skipped.insert(
                i,
                SkippedRows {
                    reason,
                    count: 1,
                    first_line: line,
                },
            ),
        }
    }

    /// One line on the skipped rows, e.g. `skipped 2 of 1002 rows (gyro-partly-missing 1 from line 7,
    /// not-a-number 1 from line 9)`; `None` when none was skipped.
    pub fn skipped_line(&self) -> Option<String> {
        let n = self.skipped_rows();
        if n == 0 {
            return None;
        }
        let parts: Vec<String> = self
            .skipped
            .iter()
            .map(|s| format!("{} {} from line {}", s.reason, s.count, s.first_line))
            .collect();
        Some(format!(
            "skipped {n} of {} rows ({})",
            n + self.records,
            parts.join(", ")
        ))
    }

    /// One line on the ignored columns, e.g. ``ignored columns `temp`, `pressure` ``; `None`
    /// when none was ignored.
    pub fn ignored_line(&self) -> Option<String> {
        if self.ignored_columns.is_empty() {
            return None;
        }
        let names: Vec<String> = self
            .ignored_columns
            .iter()
            .map(|c| format!("`{c}`"))
            .collect();
        Some(format!(
            "ignored {} column{} {}",
            names.len(),
            if names.len() == 1 { "" } else { "s" },
            names.join(", ")
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_by_reason_with_the_first_line() {
        let mut s = ReadSummary {
            records: 10,
            ..Default::default()
        };
        assert_eq!(s.skipped_line(), None);
        s.skip(BadRowReason::NotANumber, 9);
        s.skip(BadRowReason::GyroPartlyMissing, 7);
        s.skip(BadRowReason::NotANumber, 12);
        assert_eq!(s.skipped_rows(), 3);
        assert_eq!(s.skipped_for(BadRowReason::NotANumber), 2);
        assert_eq!(s.skipped_for(BadRowReason::Moving), 0);
        assert_eq!(
            s.skipped_line().unwrap(),
            "skipped 3 of 13 rows (not-a-number 2 from line 9, gyro-partly-missing 1 from line 7)"
        );
        assert_eq!(s.gyro_missing_line(), None);
        s.gyro_missing_at(15);
        s.gyro_missing_at(16);
        assert_eq!(
            s.gyro_missing_line().unwrap(),
            "2 rows without a gyro value (from line 15)"
        );
        s.ignored_columns = vec!["temp".into()];
        assert_eq!(s.ignored_line().unwrap(), "ignored 1 column `temp`");
    }
}
