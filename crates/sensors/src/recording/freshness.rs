//! Magnetometer freshness: the rules ([`MagFreshness`]) by which the reader decides which
//! rows carry a fresh magnetometer value, the midpoint test that detects interpolated rows,
//! and the written resolution of a number that sets its tolerance.

use super::row::Row;

/// How the reader decides that a row's magnetometer value is fresh (`sample.mag = Some`).
///
/// A row whose magnetometer cells are blank or `nan` (the usual way a slower magnetometer is
/// logged) is never fresh, under every rule; the rules compare a row with its neighbours only
/// when they have values (a blank row, like the start of the file and a skipped row, leaves
/// no previous value).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub enum MagFreshness {
    /// Every row's value is passed as fresh.
    EveryRow,
    /// Fresh when it differs (in any axis) from the previous row's value; the first row is fresh.
    Changed,
    /// Fresh when changed and not the midpoint of its two neighbours: a row is taken as
    /// interpolated when, on every axis, `|2 m_k - (m_{k-1} + m_{k+1})| <= tol`, with `tol`
    /// 1.5 units of the finest decimal written so far in that column (1.5e-4 µT in the BROAD
    /// files: the midpoint test then allows the rounding of all three values), and the next
    /// row differs from this one. Needs one row of lookahead. The default.
    #[default]
    ChangedNotInterpolated,
}

impl MagFreshness {
    /// Whether `row`'s magnetometer value is fresh under this rule, given the previous row's
    /// value (`None` at the start, after a bad row and after a row without a value), the row
    /// after it (`None` at the end of the input, before a bad row, or when the rule needs no
    /// lookahead) and the finest resolution written so far in each magnetometer column.
    pub(super) fn is_fresh(
        self,
        prev: Option<[f64; 3]>,
        row: &Row,
        next: Option<&Row>,
        res: &[f64; 3],
    ) -> bool {
        let Some(mag) = row.mag else { return false };
        let changed = prev != Some(mag);
        match self {
            MagFreshness::EveryRow => true,
            MagFreshness::Changed => changed,
            MagFreshness::ChangedNotInterpolated => {
                changed
                    && !next
                        .and_then(|n| n.mag)
                        .is_some_and(|n| is_midpoint(prev, mag, n, res))
            }
        }
    }
}

/// Is `mag` the midpoint of `prev` and `next` (to the written precision), with `next`
/// different from `mag`?
fn is_midpoint(prev: Option<[f64; 3]>, mag: [f64; 3], next: [f64; 3], res: &[f64; 3]) -> bool {
    let Some(p) = prev else { return false };
    if next == mag || p == mag {
        return false;
    }
    (0..3).all(|k| {
        let tol = 1.5 * res[k];
        (2.0 * mag[k] - (p[k] + next[k])).abs() <= tol
    })
}

/// One unit of the last decimal written in a number's text (`"15.8218"` -> 1e-4,
/// `"-38"` -> 1, `"1.5e-3"` -> 1e-4); 0 when unknown.
pub(super) fn text_resolution(s: &str) -> f64 {
    let (mantissa, exp) = match s.find(['e', 'E']) {
        Some(i) => (&s[..i], s[i + 1..].parse::<i32>().unwrap_or(0)),
        None => (s, 0),
    };
    let decimals = match mantissa.find('.') {
        Some(i) => (mantissa.len() - i - 1) as i32,
        None => 0,
    };
    // Powers of ten up to 1e-12 from a table (this runs on every magnetometer field).
    const TENTHS: [f64; 13] = [
        1.0, 1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12,
    ];
    match usize::try_from(decimals - exp) {
        Ok(k) if k < TENTHS.len() => TENTHS[k],
        _ => 10f64.powi(exp - decimals),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recording::{ReaderOptions, RecordingReader};

    #[test]
    fn text_resolution_counts_decimals() {
        assert_eq!(text_resolution("15.8218"), 1e-4);
        assert_eq!(text_resolution("-38"), 1.0);
        assert!((text_resolution("1.5e-3") - 1e-4).abs() < 1e-18);
    }

    #[test]
    fn freshness_rules_on_a_broad_like_pattern() {
        // F H H I F I F
        let mags = [
            "0,10,-20",
            "0,10,-20",
            "0,10,-20",
            "1,10.5,-20.25",
            "2,11,-20.5",
            "2.5,11.25,-20",
            "3,11.5,-19.5",
        ];
        let mut s = String::from("t,gx,gy,gz,ax,ay,az,mx,my,mz\n");
        for (i, m) in mags.iter().enumerate() {
            s.push_str(&format!("{},0,0,0,0,0,9.8,{m}\n", i as f64 * 0.01));
        }
        let fresh = |opt: MagFreshness| -> Vec<bool> {
            RecordingReader::<_, f64>::with_options(
                s.as_bytes(),
                None,
                ReaderOptions {
                    mag_freshness: opt,
                    ..Default::default()
                },
            )
            .map(|r| r.unwrap().sample.mag.is_some())
            .collect()
        };
        assert_eq!(fresh(MagFreshness::EveryRow), vec![true; 7]);
        assert_eq!(
            fresh(MagFreshness::Changed),
            vec![true, false, false, true, true, true, true]
        );
        assert_eq!(
            fresh(MagFreshness::ChangedNotInterpolated),
            vec![true, false, false, false, true, false, true]
        );
    }
}
