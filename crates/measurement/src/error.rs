//! The error type of this crate, [`MeasurementError`] (non-finite, out-of-range, zero or parallel vectors,
//! time going backwards or jumping, a missing gyroscope or magnetometer, an invalid configuration), and
//! [`SampleField`], the part of a sample it refers to.

/// Which part of an [`ImuSample`](crate::ImuSample), or which increment made from it, an
/// error refers to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum SampleField {
    /// The timestamp `t`.
    Time,
    /// The gyroscope rate (or a gyro increment).
    Gyro,
    /// The accelerometer specific force.
    Accel,
    /// The magnetometer field.
    Mag,
    /// A TRIAID increment (made from two TRIAD frames).
    Triaid,
    /// An angular increment of another source.
    Increment,
}

impl core::fmt::Display for SampleField {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            SampleField::Time => "time",
            SampleField::Gyro => "gyroscope",
            SampleField::Accel => "accelerometer",
            SampleField::Mag => "magnetometer",
            SampleField::Triaid => "TRIAID increment",
            SampleField::Increment => "angular increment",
        })
    }
}

/// Why a measurement could not be formed. A function that returns this error has left its
/// state (if any) unchanged.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MeasurementError {
    /// A component is NaN or infinite.
    #[error("{field} at t = {t} s is not finite")]
    NonFinite {
        /// The offending field.
        field: SampleField,
        /// Sample time, s (may itself be non-finite).
        t: f64,
    },
    /// A finite value beyond what a sensor delivers or the arithmetic carries: a gyro rate
    /// above [`MAX_GYRO_RATE`](crate::MAX_GYRO_RATE), a vector whose length overflows.
    #[error("{field} at t = {t} s is out of range: {reason}")]
    OutOfRange {
        /// The offending field.
        field: SampleField,
        /// Sample time, s.
        t: f64,
        /// What the limit is.
        reason: &'static str,
    },
    /// A vector whose direction is needed has zero (or subnormal) length.
    #[error("{field} at t = {t} s has zero length")]
    ZeroVector {
        /// The offending field.
        field: SampleField,
        /// Sample time, s.
        t: f64,
    },
    /// Accelerometer and magnetometer are closer to parallel than the configured minimum angle,
    /// so the TRIAD frame is ill-defined.
    #[error("accelerometer and magnetometer at t = {t} s are {angle_deg:.3} deg apart, below the minimum {min_angle_deg:.3} deg")]
    NearlyParallel {
        /// Sample time, s.
        t: f64,
        /// Angle between the two vectors (the smaller of it and its supplement), deg.
        angle_deg: f64,
        /// Configured minimum, deg.
        min_angle_deg: f64,
    },
    /// The timestamp is not later than the previous accepted one.
    #[error("time did not increase: t = {t} s after {previous} s")]
    NonIncreasingTime {
        /// Sample time, s.
        t: f64,
        /// Previous accepted sample time, s.
        previous: f64,
    },
    /// The step from the previous accepted sample is longer than the configured maximum.
    #[error("time jumped by {dt} s at t = {t} s (maximum {max_dt} s)")]
    TimeJump {
        /// Sample time, s.
        t: f64,
        /// Step, s.
        dt: f64,
        /// Configured maximum step, s.
        max_dt: f64,
    },
    /// The operation needs a magnetometer value and the sample has none.
    #[error("sample at t = {t} s has no magnetometer value")]
    MissingMagnetometer {
        /// Sample time, s.
        t: f64,
    },
    /// The operation needs a gyro value and the sample has none (the gyro delivered no value
    /// at this sample).
    #[error("sample at t = {t} s has no gyroscope value")]
    MissingGyro {
        /// Sample time, s.
        t: f64,
    },
    /// A configuration value is out of range.
    #[error("invalid configuration: {field} {reason}")]
    InvalidConfig {
        /// Name of the configuration field.
        field: &'static str,
        /// What is wrong with it.
        reason: &'static str,
    },
}
