//! Gyro fault models applied to recordings, so that fault handling can be measured on real
//! data: saturation, a frozen output register, dropped gyro values, a bias step, a scale error.
//!
//! Times are measured from the recording's first row. Each model is exact and written as a
//! short text (`saturate:500`), the same in `triaid eval --inject` and `triaid run --inject`,
//! so that figures from different runs compare.

use core::fmt;
use core::str::FromStr;

use nalgebra::Vector3;
use triaid_measurement::ImuSample;
use triaid_sensors::recording::Record;

use crate::EvalError;

/// A gyro fault model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GyroFault {
    /// `saturate:R`: each gyro axis clipped to `[-R, R]` deg/s (the L3G4200D's full-scale
    /// settings are 250, 500 and 2000 dps).
    Saturate {
        /// Full-scale range, deg/s (> 0).
        range_dps: f64,
    },
    /// `freeze:P:L`: the gyro holds the value of the row before each window for `L` s of every
    /// `P` s, the windows starting at `P/2`, `P/2 + P`, ... (a frozen output register).
    Freeze {
        /// Period of the windows, s (> 0).
        period: f64,
        /// Length of each window, s (0 < L < P).
        length: f64,
    },
    /// `drop:P:L`: the gyro delivers no value (`gyro = None`) for `L` s of every `P` s, in the
    /// windows of `freeze:P:L` (starting at `P/2`, `P/2 + P`, ...).
    Drop {
        /// Period of the windows, s (> 0).
        period: f64,
        /// Length of each window, s (0 < L < P).
        length: f64,
    },
    /// `bias-step:AXIS:DEG_S:T`: from time `T` on, `DEG_S` deg/s added to axis `AXIS`
    /// (`x`, `y` or `z`).
    BiasStep {
        /// Axis, 0 = x, 1 = y, 2 = z.
        axis: usize,
        /// Step, deg/s.
        step_dps: f64,
        /// Time of the step from the first row, s (>= 0).
        at: f64,
    },
    /// `scale:S`: all axes multiplied by `S`.
    Scale {
        /// Factor (finite).
        factor: f64,
    },
}

fn bad(text: &str, why: &str) -> EvalError {
    EvalError::Invalid(format!(
        "fault model `{text}`: {why} (models: saturate:R, freeze:P:L, drop:P:L, \
         bias-step:AXIS:DEG_S:T, scale:S)"
    ))
}

fn number(text: &str, field: &str, what: &str) -> Result<f64, EvalError> {
    field
        .parse::<f64>()
        .ok()
        .filter(|x| x.is_finite())
        .ok_or_else(|| bad(text, &format!("{what} `{field}` is not a finite number")))
}

impl FromStr for GyroFault {
    type Err = EvalError;

    fn from_str(text: &str) -> Result<Self, EvalError> {
        let parts: Vec<&str> = text.trim().split(':').collect();
        let args = &parts[1..];
        let arity = |n: usize| {
            if args.len() == n {
                Ok(())
            } else {
                Err(bad(text, &format!("`{}` takes {n} value(s)", parts[0])))
            }
        };
        match parts[0] {
            "saturate" => {
                arity(1)?;
                let range_dps = number(text, args[0], "range")?;
                if !(range_dps > 0.0) {
                    return Err(bad(text, "the range must be positive"));
                }
                Ok(Self::Saturate { range_dps })
            }
            "freeze" | "drop" => {
                arity(2)?;
                let period = number(text, args[0], "period")?;
                let length = number(text, args[1], "length")?;
                if !(period > 0.0 && length > 0.0 && length < period) {
                    return Err(bad(text, "needs 0 < length < period"));
                }
                Ok(if parts[0] == "freeze" {
                    Self::Freeze { period, length }
                } else {
                    Self::Drop { period, length }
                })
            }
            "bias-step" => {
                arity(3)?;
                let axis = match args[0] {
                    "x" => 0,
                    "y" => 1,
                    "z" => 2,
                    a => return Err(bad(text, &format!("axis `{a}` is not x, y or z"))),
                };
                let step_dps = number(text, args[1], "step")?;
                let at = number(text, args[2], "time")?;
                if !(at >= 0.0) {
                    return Err(bad(text, "the time must not be negative"));
                }
                Ok(Self::BiasStep { axis, step_dps, at })
            }
            "scale" => {
                arity(1)?;
                Ok(Self::Scale {
                    factor: number(text, args[0], "factor")?,
                })
            }
            m => Err(bad(text, &format!("unknown model `{m}`"))),
        }
    }
}

impl fmt::Display for GyroFault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Saturate { range_dps } => write!(f, "saturate:{range_dps}"),
            Self::Freeze { period, length } => write!(f, "freeze:{period}:{length}"),
            Self::Drop { period, length } => write!(f, "drop:{period}:{length}"),
            Self::BiasStep { axis, step_dps, at } => {
                write!(f, "bias-step:{}:{step_dps}:{at}", ["x", "y", "z"][axis])
            }
            Self::Scale { factor } => write!(f, "scale:{factor}"),
        }
    }
}

impl GyroFault {
    /// Whether time `since_start` (s from the first row) lies in a fault window (always for
    /// saturation and scale, from the step on for a bias step).
    pub fn active(&self, since_start: f64) -> bool {
        match *self {
            Self::Freeze { period, length } | Self::Drop { period, length } => {
                let s = since_start - period / 2.0;
                s >= 0.0 && s.rem_euclid(period) < length
            }
            Self::BiasStep { at, .. } => since_start >= at,
            Self::Saturate { .. } | Self::Scale { .. } => true,
        }
    }

    /// Applies the fault to the gyro values of `records` (in order); returns the number of
    /// rows whose gyro value changed.
    pub fn apply(&self, records: &mut [Record<f64>]) -> usize {
        let mut injector = FaultInjector::new(*self);
        let mut changed = 0;
        for r in records.iter_mut() {
            changed += usize::from(injector.apply(&mut r.sample));
        }
        changed
    }
}

impl GyroFault {
    /// The stretches of `records` (the recording before the fault is applied) in which the
    /// fault acts, as `(start, end)` times on the records' own clock, s: each stretch runs from
    /// the first row of a run of affected rows to the first row after it (to the last row at
    /// the end of the recording), so that a single affected row is a stretch of one sample
    /// period. The affected rows are those in the windows of `freeze:P:L` and `drop:P:L`, the
    /// rows with an axis `saturate:R` clips, and the rows from a bias step on; `scale:S`, which
    /// changes every row alike, has none.
    pub fn spans(&self, records: &[Record<f64>]) -> Vec<(f64, f64)> {
        let mut injector = FaultInjector::new(*self);
        let t0 = records.first().map_or(0.0, |r| r.sample.t);
        let mut spans = Vec::new();
        let mut open: Option<f64> = None;
        for r in records {
            let mut sample = r.sample;
            let changed = injector.apply(&mut sample);
            let affected = match *self {
                Self::Freeze { .. } | Self::Drop { .. } | Self::BiasStep { .. } => {
                    self.active(r.sample.t - t0)
                }
                Self::Saturate { .. } => changed,
                Self::Scale { .. } => false,
            };
            match (affected, open) {
                (true, None) => open = Some(r.sample.t),
                (false, Some(start)) => {
                    spans.push((start, r.sample.t));
                    open = None;
                }
                _ => {}
            }
        }
        if let (Some(start), Some(last)) = (open, records.last()) {
            spans.push((start, last.sample.t));
        }
        spans
    }
}

/// A fault applied to a stream of samples, one at a time (times from the first sample).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultInjector {
    fault: GyroFault,
    t0: Option<f64>,
    held: Option<Vector3<f64>>,
}

impl FaultInjector {
    /// The injector of `fault`, before the first sample.
    pub fn new(fault: GyroFault) -> Self {
        Self {
            fault,
            t0: None,
            held: None,
        }
    }

    /// Applies the fault to the gyro of the next sample; returns whether it changed.
    pub fn apply(&mut self, sample: &mut ImuSample<f64>) -> bool {
        let t0 = *self.t0.get_or_insert(sample.t);
        let since = sample.t - t0;
        let before = sample.gyro;
        // A sample that already has no gyro value keeps none (except where a frozen register
        // repeats its last value).
        match self.fault {
            GyroFault::Saturate { range_dps } => {
                let lim = range_dps.to_radians();
                sample.gyro = sample.gyro.map(|g| g.map(|w| w.clamp(-lim, lim)));
            }
            GyroFault::Freeze { .. } => {
                if self.fault.active(since) {
                    if let Some(h) = self.held {
                        sample.gyro = Some(h);
                    }
                } else if let Some(g) = sample.gyro {
                    self.held = Some(g);
                }
            }
            GyroFault::Drop { .. } => {
                if self.fault.active(since) {
                    sample.gyro = None;
                }
            }
            GyroFault::BiasStep { axis, step_dps, .. } => {
                if let (true, Some(g)) = (self.fault.active(since), sample.gyro.as_mut()) {
                    g[axis] += step_dps.to_radians();
                }
            }
            GyroFault::Scale { factor } => {
                if let Some(g) = sample.gyro.as_mut() {
                    *g *= factor;
                }
            }
        }
        sample.gyro != before
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn records(n: usize, dt: f64, rate: impl Fn(usize) -> Vector3<f64>) -> Vec<Record<f64>> {
        (0..n)
            .map(|i| Record {
                sample: ImuSample {
                    t: 100.0 + i as f64 * dt,
                    gyro: Some(rate(i)),
                    accel: Vector3::new(0.0, 0.0, 9.81),
                    mag: None,
                },
                truth: None,
                moving: None,
                line: i as u64 + 2,
            })
            .collect()
    }

    #[test]
    fn models_parse_and_print_back() {
        for text in [
            "saturate:500",
            "freeze:10:1",
            "drop:20:2.5",
            "bias-step:y:2.5:30",
            "scale:1.01",
        ] {
            let m: GyroFault = text.parse().unwrap();
            assert_eq!(m.to_string(), text);
        }
        for text in [
            "saturate:-1",
            "saturate",
            "freeze:1:2",
            "freeze:10:nan",
            "drop:10",
            "drop:10:10",
            "drop:0:0",
            "bias-step:w:1:0",
            "bias-step:x:1:-1",
            "drift:1",
        ] {
            let e = text.parse::<GyroFault>().unwrap_err().to_string();
            assert!(e.contains(text), "{e}");
        }
    }

    #[test]
    fn saturation_clips_each_axis() {
        let mut r = records(3, 0.01, |i| Vector3::new(10.0, -10.0, 0.1 * i as f64));
        let n = GyroFault::Saturate { range_dps: 250.0 }.apply(&mut r);
        let lim = 250f64.to_radians();
        assert_eq!(n, 3);
        for x in &r {
            let g = x.sample.gyro.unwrap();
            assert_eq!(g.x, lim);
            assert_eq!(g.y, -lim);
            assert!(g.z.abs() <= lim);
        }
    }

    /// At 128 Hz (times exact in binary), `freeze:10:1` over 30 s holds the value of the row
    /// before t = 5 s, 15 s and 25 s for 128 rows each.
    #[test]
    fn freeze_holds_the_last_value_in_each_window() {
        let mut r = records(30 * 128, 1.0 / 128.0, |i| Vector3::new(i as f64, 0.0, 0.0));
        let n = GyroFault::Freeze {
            period: 10.0,
            length: 1.0,
        }
        .apply(&mut r);
        assert_eq!(n, 3 * 128);
        for (i, x) in r.iter().enumerate() {
            let expected = match i {
                640..=767 => 639.0,
                1920..=2047 => 1919.0,
                3200..=3327 => 3199.0,
                _ => i as f64,
            };
            assert_eq!(x.sample.gyro.unwrap().x, expected, "row {i}");
        }
    }

    /// At 128 Hz (times exact in binary), `drop:10:1` over 30 s removes the gyro value of
    /// exactly the rows `freeze:10:1` holds (from t = 5 s, 15 s, 25 s, 128 rows each) and
    /// leaves every other row as it was; the times count from the first row (t = 100 s).
    #[test]
    fn drop_removes_the_gyro_in_the_freeze_windows() {
        let clean = records(30 * 128, 1.0 / 128.0, |i| Vector3::new(i as f64, 0.5, -1.0));
        let mut r = clean.clone();
        let fault = GyroFault::Drop {
            period: 10.0,
            length: 1.0,
        };
        let n = fault.apply(&mut r);
        assert_eq!(n, 3 * 128);
        for (i, (x, c)) in r.iter().zip(&clean).enumerate() {
            let dropped = matches!(i, 640..=767 | 1920..=2047 | 3200..=3327);
            let expected = ImuSample {
                gyro: (!dropped).then_some(c.sample.gyro.unwrap()),
                ..c.sample
            };
            assert_eq!(x.sample, expected, "row {i}");
        }
        // The same windows as the freeze.
        let mut f = clean.clone();
        GyroFault::Freeze {
            period: 10.0,
            length: 1.0,
        }
        .apply(&mut f);
        for ((x, y), c) in r.iter().zip(&f).zip(&clean) {
            assert_eq!(x.sample.gyro.is_none(), y.sample.gyro != c.sample.gyro);
        }
        // `drop:20:2` on the same rows: from 10 s and 30 s (the latter past the end).
        let mut r = clean.clone();
        let n = "drop:20:2".parse::<GyroFault>().unwrap().apply(&mut r);
        assert_eq!(n, 2 * 128);
        let missing: Vec<usize> = (0..r.len())
            .filter(|&i| r[i].sample.gyro.is_none())
            .collect();
        assert_eq!(missing, (1280..1536).collect::<Vec<_>>());
    }

    /// The stretches a plot shades: the `freeze` and `drop` windows (from the first row in
    /// each to the first row after it), the rows `saturate` clips (a lone clipped row is one
    /// sample period), a bias step to the end, nothing for a scale error.
    #[test]
    fn spans_are_the_rows_each_fault_acts_on() {
        let dt = 1.0 / 128.0;
        let r = records(30 * 128, dt, |i| Vector3::new(i as f64, 0.0, 0.0));
        let windows = vec![(105.0, 106.0), (115.0, 116.0), (125.0, 126.0)];
        for text in ["freeze:10:1", "drop:10:1"] {
            let fault: GyroFault = text.parse().unwrap();
            assert_eq!(fault.spans(&r), windows, "{text}");
        }
        // 25 s of 5 s windows: from 102.5 s; the last one is cut by the end of the records.
        let last = r.last().unwrap().sample.t;
        let cut = "freeze:5:4.5".parse::<GyroFault>().unwrap().spans(&r);
        assert_eq!(cut.len(), 6);
        assert_eq!(cut[5], (127.5, last));
        // Saturation: rows 10..=19 and row 40 exceed 1 rad/s on one axis.
        let r = records(100, dt, |i| {
            let big = (10..20).contains(&i) || i == 40;
            Vector3::new(0.0, if big { -2.0 } else { 0.5 }, 0.0)
        });
        let fault = GyroFault::Saturate {
            range_dps: 1f64.to_degrees(),
        };
        let t = |i: usize| 100.0 + i as f64 * dt;
        assert_eq!(fault.spans(&r), vec![(t(10), t(20)), (t(40), t(41))]);
        let step = "bias-step:x:1:0.5".parse::<GyroFault>().unwrap();
        assert_eq!(step.spans(&r), vec![(t(64), t(99))]);
        assert!("scale:1.01"
            .parse::<GyroFault>()
            .unwrap()
            .spans(&r)
            .is_empty());
        assert!(fault.spans(&[]).is_empty());
    }

    #[test]
    fn bias_step_and_scale() {
        let mut r = records(1000, 0.01, |_| Vector3::new(0.1, 0.2, 0.3));
        GyroFault::BiasStep {
            axis: 2,
            step_dps: 1.0,
            at: 5.0,
        }
        .apply(&mut r);
        assert_eq!(r[499].sample.gyro.unwrap().z, 0.3);
        assert!((r[500].sample.gyro.unwrap().z - 0.3 - 1f64.to_radians()).abs() < 1e-15);
        GyroFault::Scale { factor: 2.0 }.apply(&mut r);
        assert_eq!(r[0].sample.gyro, Some(Vector3::new(0.2, 0.4, 0.6)));
    }
}
