//! The axes a recording's sensors are written in ([`SensorAxes`]): per sensor, which of its
//! columns, with which sign, is the body's x, y and z, parsed from text such as
//! `mag=y,x,-z` (a magnetometer chip mounted turned against the accelerometer's), and applied
//! to each sample as it is read.

use std::fmt;
use std::str::FromStr;

use triaid_measurement::{AxisMap, ImuSample, Real};

use super::units::ParseSpecError;

/// Per sensor, its axes as the body frame's (default: every sensor's axes are the body's).
/// The body frame is the one the filters estimate; a recording's truth columns, if any, are
/// taken as given (of the body frame), so a map that turns the gyro and accelerometer turns
/// the frame the estimate is scored in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensorAxes {
    /// The gyro's axes.
    pub gyro: AxisMap,
    /// The accelerometer's axes.
    pub accel: AxisMap,
    /// The magnetometer's axes.
    pub mag: AxisMap,
}

impl SensorAxes {
    /// Whether every sensor's axes are the body's (nothing to turn).
    pub fn is_identity(&self) -> bool {
        self.gyro.is_identity() && self.accel.is_identity() && self.mag.is_identity()
    }

    /// `sample` in body axes.
    pub fn apply<T: Real>(&self, sample: &ImuSample<T>) -> ImuSample<T> {
        ImuSample {
            t: sample.t,
            gyro: sample.gyro.map(|w| self.gyro.apply(&w)),
            accel: self.accel.apply(&sample.accel),
            mag: sample.mag.map(|m| self.mag.apply(&m)),
        }
    }
}

impl fmt::Display for SensorAxes {
    /// The sensors whose axes are not the body's (`mag=y,x,-z`), or all three when none is
    /// turned (`gyro=x,y,z,accel=x,y,z,mag=x,y,z`); either parses back to the same axes.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let all = [
            ("gyro", self.gyro),
            ("accel", self.accel),
            ("mag", self.mag),
        ];
        let only_turned = !self.is_identity();
        let shown = all
            .iter()
            .filter(|(_, m)| !(only_turned && m.is_identity()));
        for (i, (name, map)) in shown.enumerate() {
            let sep = if i == 0 { "" } else { "," };
            write!(f, "{sep}{name}={map}")?;
        }
        Ok(())
    }
}

impl FromStr for SensorAxes {
    type Err = ParseSpecError;

    /// `SENSOR=AXES,...` with SENSOR one of gyro, accel, mag and AXES three signed axis
    /// letters (`y,x,-z` or `yx-z`); the commas inside a sensor's axes are its own.
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let mut axes = SensorAxes::default();
        // Pairs start at a token with `=`; the tokens after it without one are its axes.
        let mut pairs: Vec<(String, String)> = Vec::new();
        for token in text.split(',').map(str::trim).filter(|t| !t.is_empty()) {
            match token.split_once('=') {
                Some((key, value)) => pairs.push((key.trim().to_ascii_lowercase(), value.into())),
                None => match pairs.last_mut() {
                    Some((_, value)) => {
                        value.push(',');
                        value.push_str(token);
                    }
                    None => {
                        return Err(ParseSpecError(format!(
                            "`{token}`: expected SENSOR=AXES (e.g. mag=y,x,-z)"
                        )))
                    }
                },
            }
        }
        for (key, value) in pairs {
            let map = value
                .parse::<AxisMap>()
                .map_err(|e| ParseSpecError(format!("{key}=`{value}`: {e}")))?;
            match key.as_str() {
                "gyro" | "gyr" => axes.gyro = map,
                "accel" | "acc" => axes.accel = map,
                "mag" | "magn" => axes.mag = map,
                _ => {
                    return Err(ParseSpecError(format!(
                        "unknown sensor `{key}` (known: gyro, accel, mag)"
                    )))
                }
            }
        }
        Ok(axes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn text_round_trips_and_each_sensor_is_turned_by_its_own_map() {
        let a: SensorAxes = "mag=y,x,-z, gyro=-y,x,z".parse().unwrap();
        assert_eq!(a.to_string(), "gyro=-y,x,z,mag=y,x,-z");
        assert_eq!(a.to_string().parse::<SensorAxes>().unwrap(), a);
        let body = SensorAxes::default();
        assert_eq!(body.to_string(), "gyro=x,y,z,accel=x,y,z,mag=x,y,z");
        assert_eq!(body.to_string().parse::<SensorAxes>().unwrap(), body);
        assert_eq!("mag=yx-z,gyro=-yxz".parse::<SensorAxes>().unwrap(), a);
        assert!(a.accel.is_identity() && !a.is_identity());
        assert!("".parse::<SensorAxes>().unwrap().is_identity());
        let s = ImuSample::new(
            0.5,
            Vector3::new(1.0, 2.0, 3.0),
            Vector3::new(4.0, 5.0, 6.0),
            Some(Vector3::new(7.0, 8.0, 9.0)),
        );
        let b = a.apply(&s);
        assert_eq!(b.t, 0.5);
        assert_eq!(b.gyro, Some(Vector3::new(-2.0, 1.0, 3.0)));
        assert_eq!(b.accel, s.accel);
        assert_eq!(b.mag, Some(Vector3::new(8.0, 7.0, -9.0)));
    }

    #[test]
    fn bad_texts_name_what_is_wrong() {
        let err = |t: &str| t.parse::<SensorAxes>().unwrap_err().to_string();
        assert!(
            err("y,x,-z").contains("expected SENSOR=AXES"),
            "{}",
            err("y,x,-z")
        );
        assert!(err("compass=y,x,-z").contains("unknown sensor `compass`"));
        assert!(
            err("mag=x,x,z").contains("axis x is named twice"),
            "{}",
            err("mag=x,x,z")
        );
        assert!(err("mag=x,y").contains("mag=`x,y`"), "{}", err("mag=x,y"));
    }
}
