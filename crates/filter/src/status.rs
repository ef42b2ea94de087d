//! What a filter step did: fused, rejected and why.

use nalgebra::Vector3;
use triaid_measurement::{MeasurementError, Real, SampleField};

/// Why a sample was rejected as a whole (the filter state is then unchanged).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FilterError {
    /// The sample itself is invalid (non-finite, zero vector, time not increasing, ...).
    #[error(transparent)]
    Measurement(#[from] MeasurementError),
    /// A configuration value is out of range.
    #[error("invalid configuration: {field} {reason}")]
    InvalidConfig {
        /// Name of the configuration field.
        field: &'static str,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// The filter needs a sample it cannot initialise without (for example the first sample
    /// of a magnetometer-aided filter has no magnetometer value). The sample is ignored.
    #[error("not initialised: {0}")]
    NotInitialised(&'static str),
    /// The filter cannot propagate with this increment as configured: its noise or its gyro
    /// bias does not match the configured propagation (for example an increment made from
    /// frames, whose noise is shared with its neighbours, in a filter configured for white
    /// increments). The sample is ignored.
    #[error("{increment} at t = {t} s: {reason}")]
    IncompatibleIncrement {
        /// What the increment is.
        increment: SampleField,
        /// End time of the increment, s.
        t: f64,
        /// What does not match.
        reason: &'static str,
    },
    /// No filter variant has this name (see `VARIANT_NAMES`).
    #[error("unknown filter variant")]
    UnknownVariant,
}

/// Which observation or increment a fusion record is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Fusion {
    /// Propagation with gyro increments.
    Gyro,
    /// A TRIAID increment.
    Triaid,
    /// The accelerometer as a gravity (up) direction.
    Gravity,
    /// The magnetometer as a heading correction.
    Heading,
    /// A full TRIAD attitude.
    Attitude,
    /// A zero-rate update at rest.
    ZeroRate,
    /// A magnetometer value offered to the online hard-iron estimate.
    HardIron,
}

/// Why an observation was not fused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum RejectReason {
    /// The innovation test ratio exceeded its gate.
    InnovationGate,
    /// The accelerometer norm is too far from gravity, or the sensor is saturated.
    AccelerationNorm,
    /// External acceleration detected by other means.
    ExternalAcceleration,
    /// The magnetic field norm is too far from its reference.
    FieldNorm,
    /// The magnetic dip is too far from its reference.
    FieldDip,
    /// The observation geometry is degenerate (vectors nearly parallel).
    Degenerate,
    /// No fresh value at this sample.
    Stale,
    /// The gyro's output is frozen (bit-identical samples while the accelerometer changes).
    GyroFrozen,
    /// A gyro axis is at its full-scale range.
    GyroSaturated,
    /// The gyro delivered no value at this sample.
    GyroMissing,
}

/// The outcome of one fusion attempt.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FusionOutcome<T: Real> {
    /// Fused. `innovation` (rad or the observation's unit), its variance per axis, and the
    /// normalised test ratio (squared Mahalanobis distance over its gate).
    Fused {
        /// Innovation vector (unused components zero).
        innovation: Vector3<T>,
        /// Diagonal of the innovation covariance.
        innovation_variance: Vector3<T>,
        /// Squared Mahalanobis distance divided by the gate (<= 1 passes).
        test_ratio: T,
    },
    /// Not fused, with the reason and the test ratio when one was computed.
    Rejected {
        /// Why.
        reason: RejectReason,
        /// Test ratio, where one was computed.
        test_ratio: Option<T>,
    },
}

/// What the gyro monitor found at a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub enum GyroHealth {
    /// No evidence of a fault.
    #[default]
    Healthy,
    /// The output repeats bit for bit while the accelerometer changes.
    Frozen,
    /// These axes (bit 0 = x, 1 = y, 2 = z) are at the full-scale range.
    Saturated(u8),
    /// The sample has no gyro value (a fault of all three axes, bridged like a frozen gyro).
    Missing,
}

impl GyroHealth {
    /// Whether a fault was detected.
    pub fn is_faulted(self) -> bool {
        self != GyroHealth::Healthy
    }

    /// Whether no axis of the gyro's value can be used (frozen or missing): the whole rate is
    /// bridged by TRIAID frames.
    pub fn is_all_axes(self) -> bool {
        matches!(self, GyroHealth::Frozen | GyroHealth::Missing)
    }
}

/// Status of the last step: one optional outcome per kind of fusion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepStatus<T: Real> {
    /// Sample time, s.
    pub t: f64,
    /// Whether the filter is initialised after this step.
    pub initialised: bool,
    /// Whether rest was detected at this step.
    pub at_rest: bool,
    /// Gyro propagation.
    pub gyro: Option<FusionOutcome<T>>,
    /// TRIAID increment.
    pub triaid: Option<FusionOutcome<T>>,
    /// Gravity observation.
    pub gravity: Option<FusionOutcome<T>>,
    /// Heading observation.
    pub heading: Option<FusionOutcome<T>>,
    /// Full attitude observation.
    pub attitude: Option<FusionOutcome<T>>,
    /// Zero-rate update.
    pub zero_rate: Option<FusionOutcome<T>>,
    /// The online hard-iron estimate (ESKF with `hard_iron`): whether a fresh value entered
    /// it (innovation: the residual `|m|² - 2 mᵀ b - c`, field-norm units squared); `None`
    /// when the value brought nothing new (too close to the last one that entered).
    pub hard_iron: Option<FusionOutcome<T>>,
    /// The gyro's health as the ESKF's fault monitor saw it (healthy where not monitored).
    pub gyro_health: GyroHealth,
}

impl<T: Real> Default for StepStatus<T> {
    fn default() -> Self {
        Self {
            t: f64::NAN,
            initialised: false,
            at_rest: false,
            gyro: None,
            triaid: None,
            gravity: None,
            heading: None,
            attitude: None,
            zero_rate: None,
            hard_iron: None,
            gyro_health: GyroHealth::Healthy,
        }
    }
}

impl<T: Real> StepStatus<T> {
    /// Iterates over the outcomes that are present, with their kind.
    pub fn outcomes(&self) -> impl Iterator<Item = (Fusion, FusionOutcome<T>)> + '_ {
        [
            (Fusion::Gyro, self.gyro),
            (Fusion::Triaid, self.triaid),
            (Fusion::Gravity, self.gravity),
            (Fusion::Heading, self.heading),
            (Fusion::Attitude, self.attitude),
            (Fusion::ZeroRate, self.zero_rate),
            (Fusion::HardIron, self.hard_iron),
        ]
        .into_iter()
        .filter_map(|(k, o)| o.map(|o| (k, o)))
    }
}
