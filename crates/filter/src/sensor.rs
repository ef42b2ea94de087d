//! The sensor the ESKF variants are set for ([`Sensor`]).

use core::str::FromStr;

use triaid_measurement::Real;

use crate::eskf::EskfConfig;
use crate::{presets, FilterError, VariantConfig};

/// The sensor whose gyro errors the ESKF variants are set for.
///
/// The defaults are the BROAD IMU's: a calibrated laboratory IMU whose gyro errs by about
/// 1e-3 of the rate ([`presets::GYRO_RATE_ERROR`]) and whose bias is learnt at rest. The
/// AH100B's L3G4200D keeps its sensitivity spread, 2/3 % per axis, seven times that, and
/// its gyro-zero calibration leaves 0.1 deg/s of bias, a fifth of the default prior. A filter
/// told the wrong one trusts the gyro's rate too much (on a fast AH100B) or its bias prior
/// too little. [`Sensor::apply`] sets the two figures that differ in kind: the bias prior
/// ([`EskfConfig::initial_bias_std`]) and the rate-proportional noise
/// ([`EskfConfig::gyro_rate_noise`]), with the relative rate error the gyro drift test allows
/// for ([`DriftTestConfig::rate_error`]); the gyro's delay where the sensor's bandwidth
/// is specified ([`EskfConfig::gyro_delay`]); and the magnetometer's delay behind the gyro
/// where it was measured ([`EskfConfig::mag_delay`]); everything else (noise densities, the
/// magnetometer's noise relative to the field, the gates) stays at the defaults.
///
/// Measured on the simulated AH100B (`triaid simulate --scenario random`, seeds 211-219,
/// none used to choose anything): `eskf` 6.20 -> 4.22 deg total RMSE, heading 5.27 -> 2.73
/// (`vqf-rs` 3.99 / 2.39); the demo's flight 1.32 -> 1.31 (root README, "Told its sensor").
/// The drift test with BROAD's 1e-3 on 42 such runs (seeds 201-324) took the scale
/// error's heading drift in turns for a bias change twice (their mean 4.052 -> 4.069 deg);
/// with the AH100B's 2/3 % it finds nothing there.
///
/// [`DriftTestConfig::rate_error`]: crate::eskf::DriftTestConfig::rate_error
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Sensor {
    /// The IMU of the BROAD recordings: the defaults.
    #[default]
    #[cfg_attr(feature = "serde", serde(rename = "broad"))]
    Broad,
    /// The RION AH100B (L3G4200D gyro, after the module's gyro-zero calibration):
    /// [`presets::AH100B_GYRO_BIAS_STD`], [`presets::AH100B_GYRO_RATE_NOISE`],
    /// [`presets::AH100B_GYRO_RATE_ERROR`], [`presets::AH100B_GYRO_DELAY`].
    #[cfg_attr(feature = "serde", serde(rename = "ah100b"))]
    Ah100b,
}

impl Sensor {
    /// Every sensor, in the order of [`Sensor::NAMES`].
    pub const ALL: [Sensor; 2] = [Sensor::Broad, Sensor::Ah100b];
    /// Their names.
    pub const NAMES: [&'static str; 2] = ["broad", "ah100b"];

    /// The sensor's name (as in [`Sensor::NAMES`]).
    pub fn name(self) -> &'static str {
        match self {
            Sensor::Broad => Self::NAMES[0],
            Sensor::Ah100b => Self::NAMES[1],
        }
    }

    /// The sensor's name unless it is the defaults' ([`Sensor::Broad`]): what a report
    /// names, as nothing needs saying for the defaults.
    pub fn unless_default(self) -> Option<&'static str> {
        (self != Sensor::Broad).then(|| self.name())
    }

    /// The sensor's gyro figures (see [`GyroFigures`]).
    pub fn gyro(self) -> GyroFigures {
        match self {
            Sensor::Broad => GyroFigures {
                bias_std: presets::INITIAL_BIAS_STD,
                rate_noise: presets::GYRO_RATE_NOISE,
                rate_error: presets::GYRO_RATE_ERROR,
                delay: presets::GYRO_DELAY,
            },
            Sensor::Ah100b => GyroFigures {
                bias_std: presets::AH100B_GYRO_BIAS_STD,
                rate_noise: presets::AH100B_GYRO_RATE_NOISE,
                rate_error: presets::AH100B_GYRO_RATE_ERROR,
                delay: presets::AH100B_GYRO_DELAY,
            },
        }
    }

    /// The delay of the sensor's magnetometer behind its gyro, s ([`EskfConfig::mag_delay`]):
    /// [`presets::MAG_DELAY`], [`presets::AH100B_MAG_DELAY`].
    pub fn mag_delay(self) -> f64 {
        match self {
            Sensor::Broad => presets::MAG_DELAY,
            Sensor::Ah100b => presets::AH100B_MAG_DELAY,
        }
    }

    /// Sets an ESKF configuration's gyro figures and magnetometer delay to the sensor's (see
    /// [`Sensor`]); applying
    /// [`Sensor::Broad`] restores the defaults'.
    pub fn apply<T: Real>(self, config: &mut EskfConfig<T>) {
        let g = self.gyro();
        config.initial_bias_std = T::lit(g.bias_std);
        config.gyro_rate_noise = T::lit(g.rate_noise);
        config.gyro_delay = g.delay;
        config.mag_delay = self.mag_delay();
        if let Some(d) = config.gyro_fault.as_mut().and_then(|f| f.drift.as_mut()) {
            d.rate_error = T::lit(g.rate_error);
        }
    }
}

/// The figures of a sensor's gyro that the ESKF is set with ([`Sensor::gyro`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GyroFigures {
    /// The bias prior, rad/s ([`EskfConfig::initial_bias_std`]).
    pub bias_std: f64,
    /// The rate-proportional noise density, 1/√Hz ([`EskfConfig::gyro_rate_noise`]).
    pub rate_noise: f64,
    /// The relative rate error the gyro drift test allows for, unitless
    /// ([`DriftTestConfig::rate_error`](crate::eskf::DriftTestConfig::rate_error)): the
    /// sensitivity error of an uncalibrated chip, or what a recording's IMU shows.
    pub rate_error: f64,
    /// The delay of its output behind the motion, s ([`EskfConfig::gyro_delay`]): its
    /// low-pass's group delay where its bandwidth is specified, else 0.
    pub delay: f64,
}

impl<T: Real> VariantConfig<T> {
    /// This configuration set for `sensor` ([`Sensor::apply`] on an ESKF variant; the
    /// baselines are unchanged).
    pub fn for_sensor(self, sensor: Sensor) -> Self {
        self.with_eskf(|c| sensor.apply(c))
    }

    /// This configuration for recordings played backwards ([`EskfConfig::play_backwards`] on
    /// an ESKF variant: its sensor delays negated; the baselines are unchanged).
    pub fn played_backwards(self) -> Self {
        self.with_eskf(EskfConfig::play_backwards)
    }

    /// This configuration with `change` applied where it is an ESKF variant's.
    fn with_eskf(self, change: impl FnOnce(&mut EskfConfig<T>)) -> Self {
        match self {
            VariantConfig::Eskf(mut c) => {
                change(&mut c);
                VariantConfig::Eskf(c)
            }
            other => other,
        }
    }
}

impl core::fmt::Display for Sensor {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Sensor {
    type Err = FilterError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|v| v.name() == s)
            .ok_or(FilterError::InvalidConfig {
                field: "sensor",
                reason: "unknown sensor (broad, ah100b)",
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_broad_sensor_is_the_defaults_and_restores_them() {
        let defaults = presets::eskf::<f64>();
        let mut c = defaults;
        Sensor::Broad.apply(&mut c);
        assert_eq!(c, defaults);
        Sensor::Ah100b.apply(&mut c);
        assert_ne!(c, defaults);
        Sensor::Broad.apply(&mut c);
        assert_eq!(c, defaults);
    }

    #[test]
    fn the_ah100b_figures_follow_from_its_datasheet() {
        let mut c = presets::eskf::<f64>();
        Sensor::Ah100b.apply(&mut c);
        assert_eq!(c.initial_bias_std, 0.1f64.to_radians());
        // The rate error per sample at 100 Hz, as white noise per unit time.
        let per_sample = presets::AH100B_GYRO_RATE_ERROR * presets::AH100B_SAMPLE_PERIOD.sqrt();
        assert!((c.gyro_rate_noise - per_sample).abs() < 1e-15 * per_sample);
        // The group delay of a one-pole low-pass at its 40 Hz bandwidth.
        let delay = 1.0 / (2.0 * core::f64::consts::PI * 40.0);
        assert!((c.gyro_delay - delay).abs() < 1e-15);
        // The module specifies no magnetometer timing.
        assert_eq!(c.mag_delay, 0.0);
        // The drift test allows for the L3G4200D's sensitivity spread.
        let drift = c.gyro_fault.unwrap().drift.unwrap();
        assert_eq!(drift.rate_error, presets::AH100B_GYRO_RATE_ERROR);
    }

    #[test]
    fn sensors_are_named_both_ways() {
        for s in Sensor::ALL {
            assert_eq!(s.name().parse::<Sensor>().unwrap(), s);
            assert_eq!(s.to_string(), s.name());
        }
        assert_eq!(Sensor::Broad.unless_default(), None);
        assert_eq!(Sensor::Ah100b.unless_default(), Some("ah100b"));
        assert!("mpu6050".parse::<Sensor>().is_err());
    }

    #[test]
    fn played_backwards_a_sensors_lags_are_leads() {
        for s in Sensor::ALL {
            for v in crate::Variant::ALL {
                let d = v.default_config::<f64>().for_sensor(s);
                let b = d.played_backwards();
                let (VariantConfig::Eskf(c), VariantConfig::Eskf(r)) = (&d, &b) else {
                    assert_eq!(b, d, "{v}: a baseline has no delays");
                    continue;
                };
                assert_eq!((r.gyro_delay, r.mag_delay), (-c.gyro_delay, -c.mag_delay));
                assert!(r.validate().is_ok(), "{v} {s}");
                // Nothing else depends on the direction of time; twice is forwards again.
                let mut back = *r;
                back.play_backwards();
                assert_eq!(&back, c, "{v} {s}");
                // A delay of 0 stays +0.
                assert!(!r.mag_delay.is_sign_negative() || c.mag_delay > 0.0);
            }
        }
    }

    #[test]
    fn only_the_eskf_variants_change() {
        for v in crate::Variant::ALL {
            let d = v.default_config::<f64>();
            let a = d.for_sensor(Sensor::Ah100b);
            assert_eq!(a == d, v.eskf_config::<f64>().is_none(), "{v}");
        }
    }
}
