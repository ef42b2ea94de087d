//! Every variant behind one enum, selectable by name.

use core::str::FromStr;

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use triaid_measurement::{ImuSample, Real, TriadConfig, VectorNoise};

use crate::baseline::{
    GyroFilter, GyroFilterConfig, Madgwick, MadgwickConfig, Mahony, MahonyConfig, TriadFilter,
    TriadFilterConfig, TriaidFilter, TriaidFilterConfig,
};
use crate::eskf::{
    Eskf, EskfConfig, FrameComponents, HeadingConfig, Propagation, TriaidFusionConfig,
};
use crate::{AttitudeFilter, FilterError, StepStatus};

/// The names of all variants, in the order of [`Variant::ALL`].
pub const VARIANT_NAMES: &[&str] = &[
    "gyro",
    "triad",
    "triaid",
    "madgwick",
    "mahony",
    "eskf",
    "eskf-gyro-triaid",
    "eskf-gyro-vector",
    "eskf-triaid",
];

/// A filter variant (a filter type with its default configuration).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum Variant {
    /// Gyro dead reckoning, initialised by TRIAD, bias from the initial rest.
    Gyro,
    /// TRIAD per sample.
    Triad,
    /// Integrated TRIAID increments (the paper's Fig. 6).
    Triaid,
    /// Madgwick's gradient-descent AHRS.
    Madgwick,
    /// Mahony's complementary filter.
    Mahony,
    /// ESKF with all sources: gyro propagation, TRIAID frames, gravity, heading, zero rate.
    Eskf,
    /// ESKF with gyro propagation and TRIAID frames only.
    EskfGyroTriaid,
    /// ESKF with gyro propagation and vector observations (the classic AHRS).
    EskfGyroVector,
    /// ESKF propagated by TRIAID increments (no gyro), with vector observations.
    EskfTriaid,
}

impl Variant {
    /// Every variant, in the order of [`VARIANT_NAMES`].
    pub const ALL: [Variant; 9] = [
        Variant::Gyro,
        Variant::Triad,
        Variant::Triaid,
        Variant::Madgwick,
        Variant::Mahony,
        Variant::Eskf,
        Variant::EskfGyroTriaid,
        Variant::EskfGyroVector,
        Variant::EskfTriaid,
    ];

    /// The variant's name (as in [`VARIANT_NAMES`]).
    pub fn name(self) -> &'static str {
        VARIANT_NAMES[Self::ALL.iter().position(|v| *v == self).unwrap_or(0)]
    }

    /// The default ESKF configuration of an ESKF variant; `None` for the baselines.
    pub fn eskf_config<T: Real>(self) -> Option<EskfConfig<T>> {
        let base = EskfConfig::<T>::default();
        // TRIAD frames with the magnetometer noise of `heading` and an accelerometer noise that
        // stands for the real sensor's model mismatch (0.1 m/s², about the 0.01 rad of the
        // gravity observation) rather than its white noise alone.
        let triaid = TriaidFusionConfig {
            triad: TriadConfig {
                accel_noise: VectorNoise::white(T::lit(0.1)),
                ..base.init
            },
            ..TriaidFusionConfig::default()
        };
        match self {
            Variant::Eskf => Some(EskfConfig {
                // The same samples feed TRIAD frames and the vector observations: the
                // accelerometer enters once, as the low-passed gravity observation (the frames'
                // tilt would be its raw direction again), and the magnetometer's information is
                // split between the frames' heading and the heading observation.
                triaid: Some(TriaidFusionConfig {
                    noise_scale: T::lit(2.0),
                    components: FrameComponents::Heading,
                    // 99.9 % for one degree of freedom.
                    gate: Some(T::lit(10.83)),
                    ..triaid
                }),
                heading: base.heading.map(|h| HeadingConfig {
                    mag_noise_std: h.mag_noise_std * T::lit(core::f64::consts::SQRT_2),
                    ..h
                }),
                ..base
            }),
            Variant::EskfGyroTriaid => Some(EskfConfig {
                // Its only tilt reference is the raw accelerometer in the frames: leave out the
                // frames whose accelerometer is more than 1.5 deg (about 5 standard deviations
                // of the direction noise) away from the low-passed one.
                triaid: Some(TriaidFusionConfig {
                    max_accel_deviation: Some(T::lit(1.5f64.to_radians())),
                    ..triaid
                }),
                gravity: None,
                heading: None,
                ..base
            }),
            Variant::EskfGyroVector => Some(base),
            Variant::EskfTriaid => Some(EskfConfig {
                propagation: Propagation::Triaid,
                triaid: Some(triaid),
                zero_rate: None,
                ..base
            }),
            _ => None,
        }
    }

    /// The default configuration of the variant, of the variant's own configuration type.
    pub fn default_config<T: Real>(self) -> VariantConfig<T> {
        match self {
            Variant::Gyro => VariantConfig::Gyro(GyroFilterConfig::default()),
            Variant::Triad => VariantConfig::Triad(TriadFilterConfig::default()),
            Variant::Triaid => {
                let mut c = TriaidFilterConfig::default();
                // BROAD-like magnetometer noise, µT per axis (the TRIAD default is for a
                // cleaner sensor).
                c.triaid.triad.mag_noise = VectorNoise::white(T::lit(0.7));
                VariantConfig::Triaid(c)
            }
            Variant::Madgwick => VariantConfig::Madgwick(MadgwickConfig::default()),
            Variant::Mahony => VariantConfig::Mahony(MahonyConfig::default()),
            // `eskf_config` is `Some` for every ESKF variant (a test checks it).
            v => VariantConfig::Eskf(v.eskf_config().unwrap_or_default()),
        }
    }

    /// Creates the variant with its default configuration.
    pub fn build<T: Real>(self) -> Result<AnyFilter<T>, FilterError> {
        self.default_config().build()
    }
}

/// The configuration of a variant, of the variant's own configuration type (see
/// [`Variant::default_config`]); edit it, then [`build`](Self::build) the filter.
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(clippy::large_enum_variant)]
pub enum VariantConfig<T: Real> {
    /// `gyro`.
    Gyro(GyroFilterConfig<T>),
    /// `triad`.
    Triad(TriadFilterConfig<T>),
    /// `triaid`.
    Triaid(TriaidFilterConfig<T>),
    /// `madgwick`.
    Madgwick(MadgwickConfig<T>),
    /// `mahony`.
    Mahony(MahonyConfig<T>),
    /// The `eskf*` variants.
    Eskf(EskfConfig<T>),
}

impl<T: Real> VariantConfig<T> {
    /// Builds the filter; fails on an invalid configuration.
    pub fn build(self) -> Result<AnyFilter<T>, FilterError> {
        Ok(match self {
            Self::Gyro(c) => AnyFilter::Gyro(GyroFilter::new(c)?),
            Self::Triad(c) => AnyFilter::Triad(TriadFilter::new(c)?),
            Self::Triaid(c) => AnyFilter::Triaid(TriaidFilter::new(c)?),
            Self::Madgwick(c) => AnyFilter::Madgwick(Madgwick::new(c)?),
            Self::Mahony(c) => AnyFilter::Mahony(Mahony::new(c)?),
            Self::Eskf(c) => AnyFilter::Eskf(Eskf::new(c)?),
        })
    }
}

impl core::fmt::Display for Variant {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Variant {
    type Err = FilterError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        VARIANT_NAMES
            .iter()
            .position(|n| *n == s)
            .map(|i| Self::ALL[i])
            .ok_or(FilterError::UnknownVariant)
    }
}

/// Any filter of this crate (no allocation: an enum, not a box).
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(clippy::large_enum_variant)]
pub enum AnyFilter<T: Real> {
    /// [`GyroFilter`].
    Gyro(GyroFilter<T>),
    /// [`TriadFilter`].
    Triad(TriadFilter<T>),
    /// [`TriaidFilter`].
    Triaid(TriaidFilter<T>),
    /// [`Madgwick`].
    Madgwick(Madgwick<T>),
    /// [`Mahony`].
    Mahony(Mahony<T>),
    /// [`Eskf`] (any of its variants).
    Eskf(Eskf<T>),
}

impl<T: Real> AnyFilter<T> {
    /// The variant of this name (see [`VARIANT_NAMES`]) with its default configuration.
    pub fn from_name(name: &str) -> Result<Self, FilterError> {
        name.parse::<Variant>()?.build()
    }

    fn inner(&self) -> &dyn AttitudeFilter<T> {
        match self {
            AnyFilter::Gyro(f) => f,
            AnyFilter::Triad(f) => f,
            AnyFilter::Triaid(f) => f,
            AnyFilter::Madgwick(f) => f,
            AnyFilter::Mahony(f) => f,
            AnyFilter::Eskf(f) => f,
        }
    }

    fn inner_mut(&mut self) -> &mut dyn AttitudeFilter<T> {
        match self {
            AnyFilter::Gyro(f) => f,
            AnyFilter::Triad(f) => f,
            AnyFilter::Triaid(f) => f,
            AnyFilter::Madgwick(f) => f,
            AnyFilter::Mahony(f) => f,
            AnyFilter::Eskf(f) => f,
        }
    }
}

impl<T: Real> FromStr for AnyFilter<T> {
    type Err = FilterError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::from_name(s)
    }
}

impl<T: Real> AttitudeFilter<T> for AnyFilter<T> {
    fn update(&mut self, sample: &ImuSample<T>) -> Result<&StepStatus<T>, FilterError> {
        self.inner_mut().update(sample)
    }

    fn nav_from_body(&self) -> Option<UnitQuaternion<T>> {
        self.inner().nav_from_body()
    }

    fn attitude_covariance(&self) -> Option<Matrix3<T>> {
        self.inner().attitude_covariance()
    }

    fn gyro_bias(&self) -> Option<Vector3<T>> {
        self.inner().gyro_bias()
    }

    fn status(&self) -> &StepStatus<T> {
        self.inner().status()
    }

    fn uses_magnetometer(&self) -> bool {
        self.inner().uses_magnetometer()
    }

    fn reset(&mut self) {
        self.inner_mut().reset()
    }
}
