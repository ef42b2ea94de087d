//! The units a recording's columns are written in ([`Units`]: time, gyro, accelerometer,
//! magnetometer), parsed from text such as `gyro=deg/s,accel=g,mag=gauss,time=ms`, and the
//! conversion of each to the units the filters expect (s, rad/s, m/s², µT).

use std::fmt;
use std::str::FromStr;

pub use triaid_measurement::STANDARD_GRAVITY;

/// Unit of the time column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum TimeUnit {
    /// Seconds (the default).
    #[default]
    #[serde(rename = "s")]
    Seconds,
    /// Milliseconds.
    #[serde(rename = "ms")]
    Milliseconds,
    /// Microseconds (`us` or `µs`).
    #[serde(rename = "us", alias = "µs", alias = "μs")]
    Microseconds,
    /// Nanoseconds.
    #[serde(rename = "ns")]
    Nanoseconds,
}

/// Unit of the gyro columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum GyroUnit {
    /// Radians per second (the default).
    #[default]
    #[serde(rename = "rad/s")]
    RadPerSecond,
    /// Degrees per second (`deg/s` or `dps`).
    #[serde(rename = "deg/s", alias = "dps")]
    DegPerSecond,
}

/// Unit of the accelerometer columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum AccelUnit {
    /// Metres per second squared (the default; `m/s^2`, `m/s2` or `m/s²`).
    #[default]
    #[serde(rename = "m/s^2", alias = "m/s2", alias = "m/s²")]
    MetrePerSecondSquared,
    /// Standard gravity, 1 g = 9.80665 m/s² ([`STANDARD_GRAVITY`]).
    #[serde(rename = "g")]
    StandardGravity,
    /// Thousandths of standard gravity (`mg`, milli-g).
    #[serde(rename = "mg")]
    MilliG,
}

/// Unit of the magnetometer columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum MagUnit {
    /// Microtesla (the default; `uT`, `µT` or `μT`). A unitless sensor scale (the AH100B's)
    /// is read as it is, like microtesla.
    #[default]
    #[serde(rename = "uT", alias = "µT", alias = "μT")]
    Microtesla,
    /// Gauss, 1 G = 100 µT.
    #[serde(rename = "gauss", alias = "G")]
    Gauss,
    /// Milligauss, 1 mG = 0.1 µT.
    #[serde(rename = "mG", alias = "mgauss")]
    Milligauss,
    /// Nanotesla, 1 nT = 0.001 µT.
    #[serde(rename = "nT")]
    Nanotesla,
}

impl TimeUnit {
    /// `x` in this unit, in seconds. Sub-units divide (so `3.5` ms gives the `f64` nearest
    /// to 0.0035 s, as `0.0035` written in seconds does).
    #[inline]
    pub fn to_seconds(self, x: f64) -> f64 {
        match self {
            TimeUnit::Seconds => x,
            TimeUnit::Milliseconds => x / 1e3,
            TimeUnit::Microseconds => x / 1e6,
            TimeUnit::Nanoseconds => x / 1e9,
        }
    }

    /// The unit's name as written in [`Units`] text.
    pub fn name(self) -> &'static str {
        match self {
            TimeUnit::Seconds => "s",
            TimeUnit::Milliseconds => "ms",
            TimeUnit::Microseconds => "us",
            TimeUnit::Nanoseconds => "ns",
        }
    }

    fn parse(text: &str) -> Option<Self> {
        Some(match text {
            "s" | "sec" => TimeUnit::Seconds,
            "ms" => TimeUnit::Milliseconds,
            "us" | "µs" | "μs" => TimeUnit::Microseconds,
            "ns" => TimeUnit::Nanoseconds,
            _ => return None,
        })
    }
}

impl GyroUnit {
    /// `x` in this unit, in rad/s.
    #[inline]
    pub fn to_rad_per_second(self, x: f64) -> f64 {
        match self {
            GyroUnit::RadPerSecond => x,
            GyroUnit::DegPerSecond => x.to_radians(),
        }
    }

    /// The unit's name as written in [`Units`] text.
    pub fn name(self) -> &'static str {
        match self {
            GyroUnit::RadPerSecond => "rad/s",
            GyroUnit::DegPerSecond => "deg/s",
        }
    }

    fn parse(text: &str) -> Option<Self> {
        Some(match text {
            "rad/s" => GyroUnit::RadPerSecond,
            "deg/s" | "dps" | "°/s" => GyroUnit::DegPerSecond,
            _ => return None,
        })
    }
}

impl AccelUnit {
    /// `x` in this unit, in m/s².
    #[inline]
    pub fn to_metre_per_second_squared(self, x: f64) -> f64 {
        match self {
            AccelUnit::MetrePerSecondSquared => x,
            AccelUnit::StandardGravity => x * STANDARD_GRAVITY,
            AccelUnit::MilliG => x * (STANDARD_GRAVITY / 1e3),
        }
    }

    /// The unit's name as written in [`Units`] text.
    pub fn name(self) -> &'static str {
        match self {
            AccelUnit::MetrePerSecondSquared => "m/s^2",
            AccelUnit::StandardGravity => "g",
            AccelUnit::MilliG => "mg",
        }
    }

    fn parse(text: &str) -> Option<Self> {
        Some(match text {
            "m/s^2" | "m/s2" | "m/s²" | "mps2" => AccelUnit::MetrePerSecondSquared,
            "g" => AccelUnit::StandardGravity,
            "mg" => AccelUnit::MilliG,
            _ => return None,
        })
    }
}

impl MagUnit {
    /// `x` in this unit, in µT.
    #[inline]
    pub fn to_microtesla(self, x: f64) -> f64 {
        match self {
            MagUnit::Microtesla => x,
            MagUnit::Gauss => x * 100.0,
            MagUnit::Milligauss => x / 10.0,
            MagUnit::Nanotesla => x / 1e3,
        }
    }

    /// The unit's name as written in [`Units`] text.
    pub fn name(self) -> &'static str {
        match self {
            MagUnit::Microtesla => "uT",
            MagUnit::Gauss => "gauss",
            MagUnit::Milligauss => "mG",
            MagUnit::Nanotesla => "nT",
        }
    }

    fn parse(text: &str) -> Option<Self> {
        Some(match text {
            "ut" | "µt" | "μt" => MagUnit::Microtesla,
            "gauss" | "g" => MagUnit::Gauss,
            "mg" | "mgauss" | "milligauss" => MagUnit::Milligauss,
            "nt" => MagUnit::Nanotesla,
            _ => return None,
        })
    }
}

/// The units of a recording's columns; the reader converts every value to s, rad/s, m/s² and
/// µT. The default is those units (the recording format of [`crate::recording`] and of the
/// BROAD files).
///
/// As text (`FromStr`, `Display`; the CLI's `--units`): comma-separated `SENSOR=UNIT` pairs,
/// any subset, e.g. `gyro=deg/s,accel=g,mag=gauss,time=ms`:
///
/// | sensor | units |
/// |---|---|
/// | `time` | `s`, `ms`, `us` (`µs`), `ns` |
/// | `gyro` | `rad/s`, `deg/s` (`dps`) |
/// | `accel` | `m/s^2` (`m/s2`, `m/s²`), `g` (9.80665 m/s²), `mg` (milli-g) |
/// | `mag` | `uT` (`µT`), `gauss` (100 µT), `mG` (0.1 µT), `nT` (0.001 µT) |
///
/// Unit names are matched case-insensitively, except that under `accel` `g`/`mg` are
/// gravity and under `mag` they are gauss/milligauss.
///
/// ```
/// use triaid_sensors::recording::{GyroUnit, MagUnit, Units};
/// let u: Units = "gyro=deg/s, mag=gauss".parse().unwrap();
/// assert_eq!(u.gyro, GyroUnit::DegPerSecond);
/// assert_eq!(u.mag, MagUnit::Gauss);
/// assert_eq!(u.mag.to_microtesla(0.5), 50.0);
/// assert_eq!(u.to_string(), "time=s,gyro=deg/s,accel=m/s^2,mag=gauss");
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Units {
    /// Unit of the time column. `None` (the default): seconds, unless the time column's name
    /// carries its unit (`time_ms`, `timestamp_us`, `t_ns`, ...; see
    /// [`ColumnMap`](super::ColumnMap)).
    pub time: Option<TimeUnit>,
    /// Unit of the gyro columns.
    pub gyro: GyroUnit,
    /// Unit of the accelerometer columns.
    pub accel: AccelUnit,
    /// Unit of the magnetometer columns.
    pub mag: MagUnit,
}

impl Units {
    /// Whether every column is already in s, rad/s, m/s² and µT (nothing to convert).
    pub fn is_si(&self) -> bool {
        matches!(self.time, None | Some(TimeUnit::Seconds))
            && self.gyro == GyroUnit::RadPerSecond
            && self.accel == AccelUnit::MetrePerSecondSquared
            && self.mag == MagUnit::Microtesla
    }
}

impl fmt::Display for Units {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "time={},gyro={},accel={},mag={}",
            self.time.unwrap_or_default().name(),
            self.gyro.name(),
            self.accel.name(),
            self.mag.name()
        )
    }
}

/// Why a [`Units`] or [`ColumnMap`](super::ColumnMap) text could not be parsed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct ParseSpecError(pub(super) String);

impl FromStr for Units {
    type Err = ParseSpecError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let mut units = Units::default();
        for pair in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let Some((key, value)) = pair.split_once('=') else {
                return Err(ParseSpecError(format!(
                    "`{pair}`: expected SENSOR=UNIT (e.g. gyro=deg/s)"
                )));
            };
            let (key, value) = (key.trim().to_ascii_lowercase(), value.trim());
            let lower = value.to_lowercase();
            let bad = |known: &str| {
                ParseSpecError(format!("{key}: unknown unit `{value}` (known: {known})"))
            };
            match key.as_str() {
                "time" | "t" => {
                    units.time = Some(TimeUnit::parse(&lower).ok_or_else(|| bad("s, ms, us, ns"))?)
                }
                "gyro" | "gyr" => {
                    units.gyro = GyroUnit::parse(&lower).ok_or_else(|| bad("rad/s, deg/s"))?
                }
                "accel" | "acc" => {
                    units.accel =
                        AccelUnit::parse(&lower).ok_or_else(|| bad("m/s^2, g, mg (milli-g)"))?
                }
                "mag" | "magn" => {
                    units.mag = MagUnit::parse(&lower).ok_or_else(|| bad("uT, gauss, mG, nT"))?
                }
                _ => {
                    return Err(ParseSpecError(format!(
                        "unknown sensor `{key}` (known: time, gyro, accel, mag)"
                    )))
                }
            }
        }
        Ok(units)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_round_trips_and_rejects_unknowns() {
        let u: Units = "time=ms,gyro=deg/s,accel=g,mag=gauss".parse().unwrap();
        assert_eq!(u.to_string(), "time=ms,gyro=deg/s,accel=g,mag=gauss");
        assert_eq!(u.to_string().parse::<Units>().unwrap(), u);
        assert_eq!("".parse::<Units>().unwrap(), Units::default());
        assert!(Units::default().is_si());
        // `mg` is milli-g under accel, milligauss under mag; case does not matter.
        let u: Units = "accel=mg,mag=MG,time=US".parse().unwrap();
        assert_eq!(u.accel, AccelUnit::MilliG);
        assert_eq!(u.mag, MagUnit::Milligauss);
        assert_eq!(u.time, Some(TimeUnit::Microseconds));
        assert_eq!("mag=µT".parse::<Units>().unwrap().mag, MagUnit::Microtesla);
        for (bad, says) in [
            ("gyro=rpm", "gyro: unknown unit `rpm`"),
            ("speed=1", "unknown sensor `speed`"),
            ("gyro", "expected SENSOR=UNIT"),
        ] {
            let e = bad.parse::<Units>().unwrap_err().to_string();
            assert!(e.contains(says), "{e}");
        }
    }

    #[test]
    fn conversions_are_the_defined_factors() {
        assert_eq!(TimeUnit::Milliseconds.to_seconds(3.5), 0.0035);
        assert_eq!(TimeUnit::Nanoseconds.to_seconds(1.5e9), 1.5);
        assert_eq!(
            GyroUnit::DegPerSecond.to_rad_per_second(180.0),
            std::f64::consts::PI
        );
        assert_eq!(
            AccelUnit::StandardGravity.to_metre_per_second_squared(1.0),
            9.80665
        );
        assert_eq!(
            AccelUnit::MilliG.to_metre_per_second_squared(1000.0),
            9.80665
        );
        assert_eq!(MagUnit::Gauss.to_microtesla(0.5), 50.0);
        assert_eq!(MagUnit::Milligauss.to_microtesla(500.0), 50.0);
        assert_eq!(MagUnit::Nanotesla.to_microtesla(50_000.0), 50.0);
    }

    #[test]
    fn serde_uses_the_unit_names() {
        use serde::de::value::{Error, MapDeserializer, StrDeserializer};
        use serde::Deserialize;
        let de = |s: &'static str| StrDeserializer::<Error>::new(s);
        assert_eq!(
            GyroUnit::deserialize(de("deg/s")).unwrap(),
            GyroUnit::DegPerSecond
        );
        assert_eq!(MagUnit::deserialize(de("µT")).unwrap(), MagUnit::Microtesla);
        assert_eq!(
            TimeUnit::deserialize(de("ms")).unwrap(),
            TimeUnit::Milliseconds
        );
        let map =
            MapDeserializer::<_, Error>::new([("gyro", "deg/s"), ("mag", "gauss")].into_iter());
        let u = Units::deserialize(map).unwrap();
        assert_eq!(u, "gyro=deg/s,mag=gauss".parse().unwrap());
        let map = MapDeserializer::<_, Error>::new([("speed", "1")].into_iter());
        assert!(Units::deserialize(map).is_err(), "unknown keys are refused");
    }
}
