//! Every variant behind one enum, selectable by name: the variant list (stated once), the
//! variants' configurations and [`AnyFilter`].

use core::str::FromStr;

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use triaid_measurement::{ImuSample, IncrementSource, Real};

use crate::baseline::{
    GyroFilter, GyroFilterConfig, Madgwick, MadgwickConfig, Mahony, MahonyConfig, TriadFilter,
    TriadFilterConfig, TriaidFilter, TriaidFilterConfig,
};
use crate::eskf::{ConfiguredSource, Eskf, EskfConfig};
use crate::{
    presets, AttitudeFilter, CarriedFieldEstimate, FilterError, HardIronEstimate, StepStatus,
};

/// States the variants once, each with its documentation, name and default configuration:
/// the enum [`Variant`], [`Variant::ALL`], [`VARIANT_NAMES`], [`Variant::name`] and
/// [`Variant::default_config`] follow from the one list below.
macro_rules! variants {
    ($($(#[doc = $doc:literal])* $variant:ident = $name:literal => $config:expr;)*) => {
        /// The names of all variants, in the order of [`Variant::ALL`].
        pub const VARIANT_NAMES: &[&str] = &[$($name),*];

        /// A filter variant (a filter type with its default configuration).
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
        pub enum Variant {
            $(
                $(#[doc = $doc])*
                #[cfg_attr(feature = "serde", serde(rename = $name))]
                $variant,
            )*
        }

        impl Variant {
            /// Every variant, in the order of [`VARIANT_NAMES`].
            pub const ALL: [Variant; VARIANT_NAMES.len()] = [$(Variant::$variant),*];

            /// The variant's name (as in [`VARIANT_NAMES`]).
            pub fn name(self) -> &'static str {
                match self {
                    $(Variant::$variant => $name,)*
                }
            }

            /// The default configuration of the variant, of the variant's own configuration
            /// type (see [`crate::presets`]).
            pub fn default_config<T: Real>(self) -> VariantConfig<T> {
                match self {
                    $(Variant::$variant => $config,)*
                }
            }
        }
    };
}

variants! {
    /// Gyro dead reckoning, initialised by TRIAD, bias from the initial rest.
    Gyro = "gyro" => VariantConfig::Gyro(GyroFilterConfig::default());
    /// TRIAD per sample.
    Triad = "triad" => VariantConfig::Triad(TriadFilterConfig::default());
    /// Integrated TRIAID increments (the paper's Fig. 6).
    Triaid = "triaid" => VariantConfig::Triaid(presets::triaid());
    /// Madgwick's gradient-descent AHRS.
    Madgwick = "madgwick" => VariantConfig::Madgwick(MadgwickConfig::default());
    /// Mahony's complementary filter.
    Mahony = "mahony" => VariantConfig::Mahony(MahonyConfig::default());
    /// ESKF with all sources: gyro propagation, gravity, heading, zero rate, and TRIAID frames
    /// that bridge a faulted gyro.
    Eskf = "eskf" => VariantConfig::Eskf(presets::eskf());
    /// ESKF with gyro propagation and TRIAID frames only.
    EskfGyroTriaid = "eskf-gyro-triaid" => VariantConfig::Eskf(presets::eskf_gyro_triaid());
    /// ESKF with gyro propagation and vector observations (the classic AHRS).
    EskfGyroVector = "eskf-gyro-vector" => VariantConfig::Eskf(presets::eskf_gyro_vector());
    /// ESKF propagated by TRIAID increments (no gyro), with vector observations.
    EskfTriaid = "eskf-triaid" => VariantConfig::Eskf(presets::eskf_triaid());
    /// ESKF without a magnetometer (6-axis): gyro propagation, gravity, zero rate; scored on
    /// inclination.
    Eskf6d = "eskf-6d" => VariantConfig::Eskf(presets::eskf_6d());
}

impl Variant {
    /// The default ESKF configuration of an ESKF variant; `None` for the baselines.
    pub fn eskf_config<T: Real>(self) -> Option<EskfConfig<T>> {
        match self.default_config() {
            VariantConfig::Eskf(c) => Some(c),
            _ => None,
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

/// Any filter of this crate (no allocation: an enum, not a box). The ESKF is propagated by
/// the increment source `S`: by default the one its configuration selects (every named
/// variant); any [`IncrementSource`] through [`Eskf::with_source`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(clippy::large_enum_variant)]
pub enum AnyFilter<T: Real, S = ConfiguredSource<T>> {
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
    /// [`Eskf`] (any of its variants, or with any increment source).
    Eskf(Eskf<T, S>),
}

impl<T: Real> AnyFilter<T> {
    /// The variant of this name (see [`VARIANT_NAMES`]) with its default configuration.
    pub fn from_name(name: &str) -> Result<Self, FilterError> {
        name.parse::<Variant>()?.build()
    }
}

impl<T: Real, S: IncrementSource<T> + Clone> AnyFilter<T, S> {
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

impl<T: Real, S: IncrementSource<T> + Clone> AttitudeFilter<T> for AnyFilter<T, S> {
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

    fn hard_iron(&self) -> Option<HardIronEstimate<T>> {
        self.inner().hard_iron()
    }

    fn carried_field(&self) -> Option<CarriedFieldEstimate<T>> {
        self.inner().carried_field()
    }

    fn lowpass_tau(&self) -> Option<f64> {
        self.inner().lowpass_tau()
    }

    fn gyro_drift_detections(&self) -> Option<u32> {
        self.inner().gyro_drift_detections()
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
