//! Angular increments and the sources that produce them: the gyroscope and TRIAID.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

use crate::triad::{FrameCovariance, ObservationFrame};
use crate::{so3, EulerZyx, ImuSample, MeasurementError, Real, SampleField, TriadConfig};

/// How the errors of an increment built from two noisy attitude frames decompose.
///
/// With `delta_k` the body-frame error of the frame at sample `k` (covariance `P_k`,
/// independent between samples), the increment's error is
/// `eps_n = delta_n - dA_n delta_{n-1}`, where `dA_n = body_n_from_body_{n-1}`. Hence
/// `Cov(eps_n) = P_n + dA_n P_{n-1} dA_nᵀ` (the paper's eq. 14) and consecutive increments
/// are correlated: `Cov(eps_{n-1}, eps_n) = -P_{n-1} dA_nᵀ`.
///
/// It keeps the end frame `M_n` (with its covariance in its own axes), the start frame's
/// covariance in the start frame's axes (three numbers, see [`FrameCovariance`]) and `dA_n`;
/// the 3x3 covariances are computed on demand by the methods, which keeps the increment
/// small to move around.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EndpointNoise<T: Real> {
    /// `M_n`, the frame at the end of the interval, and `P_f^n`.
    end: ObservationFrame<T>,
    /// `P_f^{n-1}`, the start frame's covariance in the start frame's axes.
    start_frame_covariance: FrameCovariance<T>,
    /// `dA_n = M_n M_{n-1}ᵀ`.
    end_from_start: Matrix3<T>,
}

impl<T: Real> EndpointNoise<T> {
    /// The decomposition for an increment from frame `start` (sample `n-1`) to frame `end`
    /// (sample `n`).
    #[inline]
    pub fn new(start: &ObservationFrame<T>, end: &ObservationFrame<T>) -> Self {
        Self::with_end_from_start(start, end, mul_transpose(&end.matrix, &start.matrix))
    }

    /// As [`new`](Self::new), with `end_from_start = M_n M_{n-1}ᵀ` already computed.
    #[inline(always)]
    fn with_end_from_start(
        start: &ObservationFrame<T>,
        end: &ObservationFrame<T>,
        end_from_start: Matrix3<T>,
    ) -> Self {
        Self {
            end: *end,
            start_frame_covariance: start.frame_covariance,
            end_from_start,
        }
    }

    /// `P_{n-1}`: covariance of the start frame's error, rad², body frame at `n-1`.
    ///
    /// Computed from `P_f^{n-1}` and the start frame recovered as `M_{n-1} = dA_nᵀ M_n`
    /// (equal to the frame itself up to rounding).
    pub fn start_covariance(&self) -> Matrix3<T> {
        let start = self.end_from_start.transpose() * self.end.matrix;
        self.start_frame_covariance.in_body(&start)
    }

    /// `P_n`: covariance of the end frame's error, rad², body frame at `n`.
    #[inline]
    pub fn end_covariance(&self) -> Matrix3<T> {
        self.end.covariance()
    }

    /// `dA_n = M_n M_{n-1}ᵀ = body_n_from_body_{n-1}` (the measured one): it maps coordinates
    /// in the body frame at `n-1` to the body frame at `n`.
    #[inline]
    pub fn end_from_start(&self) -> Matrix3<T> {
        self.end_from_start
    }
}

/// `a bᵀ`, entry by entry (nalgebra's generic product is not inlined here and copies both
/// operands; the sums are taken in the same order, so the values are the same).
#[inline(always)]
fn mul_transpose<T: Real>(a: &Matrix3<T>, b: &Matrix3<T>) -> Matrix3<T> {
    Matrix3::new(
        row_dot(a, b, 0, 0),
        row_dot(a, b, 0, 1),
        row_dot(a, b, 0, 2),
        row_dot(a, b, 1, 0),
        row_dot(a, b, 1, 1),
        row_dot(a, b, 1, 2),
        row_dot(a, b, 2, 0),
        row_dot(a, b, 2, 1),
        row_dot(a, b, 2, 2),
    )
}

/// Row `i` of `a` dotted with row `j` of `b`.
#[inline(always)]
fn row_dot<T: Real>(a: &Matrix3<T>, b: &Matrix3<T>, i: usize, j: usize) -> T {
    a[(i, 0)] * b[(j, 0)] + a[(i, 1)] * b[(j, 1)] + a[(i, 2)] * b[(j, 2)]
}

/// A body-frame angular increment over `(t - dt, t]`: `q(t) = q(t - dt) * Exp(dtheta)`.
///
/// Besides the rotation and its covariance, an increment says what it is, so that a filter
/// can propagate it without knowing its source: its noise ([`endpoints`](Self::endpoints):
/// white, or made from two noisy frames each shared with a neighbouring increment) and
/// whether it carries the gyro's bias ([`carries_gyro_bias`](Self::carries_gyro_bias)). The
/// gyro's increments are white and carry its bias; TRIAID's share their frames and carry no
/// bias; a custom source states its own.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AngularIncrement<T: Real> {
    /// End time, s.
    pub t: f64,
    /// Duration, s (> 0).
    pub dt: T,
    /// Rotation vector, rad, in the body frame at the start of the interval.
    pub dtheta: Vector3<T>,
    /// Covariance of the error `eps` (`Exp(dtheta_measured) = Exp(dtheta_true) Exp(eps)`),
    /// rad², body frame at the end of the interval.
    pub covariance: Matrix3<T>,
    /// The increment's noise. `None`: white, independent of every other increment
    /// (`covariance` is all there is; a gyro's rate noise). `Some`: the increment is made
    /// from two noisy attitude frames (TRIAID), each shared with the neighbouring increment;
    /// the decomposition of its error, which gives the correlation with the previous one.
    pub endpoints: Option<EndpointNoise<T>>,
    /// Whether `dtheta` carries the gyro's bias (`dtheta = (omega + b) dt + noise`), so that a
    /// filter that estimates the bias `b` subtracts its estimate: `true` for gyro increments,
    /// `false` for TRIAID's and for any source whose increments do not depend on a rate
    /// sensor's bias.
    pub carries_gyro_bias: bool,
}

impl<T: Real> AngularIncrement<T> {
    /// Whether the increment's noise is white (see [`Self::endpoints`]).
    pub fn is_white(&self) -> bool {
        self.endpoints.is_none()
    }

    /// What the increment is, as named in errors: a TRIAID increment (made from frames), a
    /// gyro increment (white, with the gyro's bias), or another angular increment.
    pub fn field(&self) -> SampleField {
        match (&self.endpoints, self.carries_gyro_bias) {
            (Some(_), _) => SampleField::Triaid,
            (None, true) => SampleField::Gyro,
            (None, false) => SampleField::Increment,
        }
    }

    /// Checks that a filter can propagate with the increment: a positive duration and a
    /// finite rotation and covariance. The error names the increment by [`Self::field`].
    pub fn check(&self) -> Result<(), MeasurementError> {
        let finite = crate::all_finite(self.dtheta.iter().chain(self.covariance.iter()));
        if !(self.dt > T::zero()) || !finite {
            return Err(MeasurementError::NonFinite {
                field: self.field(),
                t: self.t,
            });
        }
        Ok(())
    }

    /// `Cov(eps_prev, eps_this)`, rad²: the cross-covariance with the previous increment of
    /// the same source, when the two share a frame; zero for independent increments.
    pub fn cross_covariance_with_previous(&self) -> Matrix3<T> {
        match &self.endpoints {
            Some(e) => -(e.start_covariance() * e.end_from_start().transpose()),
            None => Matrix3::zeros(),
        }
    }

    /// The rotation `Exp(dtheta)` = `start_from_end`.
    pub fn rotation(&self) -> UnitQuaternion<T> {
        so3::exp(&self.dtheta)
    }
}

/// Anything that turns samples into angular increments. Gyro and TRIAID sources are
/// interchangeable wherever an `IncrementSource` is accepted.
pub trait IncrementSource<T: Real> {
    /// Consumes one sample. Returns the increment ending at this sample when there is one
    /// (`Ok(None)` for the first sample, or a sample the source cannot use, such as one
    /// without a fresh magnetometer value for TRIAID). On `Err`, the source's state is
    /// unchanged and the sample is ignored.
    fn push(
        &mut self,
        sample: &ImuSample<T>,
    ) -> Result<Option<AngularIncrement<T>>, MeasurementError>;

    /// Forgets all history: the next sample starts afresh.
    fn reset(&mut self);
}

fn check_step(
    t: f64,
    previous: Option<f64>,
    max_dt: Option<f64>,
) -> Result<Option<f64>, MeasurementError> {
    let Some(p) = previous else { return Ok(None) };
    let dt = t - p;
    if !(dt > 0.0) {
        return Err(MeasurementError::NonIncreasingTime { t, previous: p });
    }
    if let Some(max_dt) = max_dt {
        if dt > max_dt {
            return Err(MeasurementError::TimeJump { t, dt, max_dt });
        }
    }
    Ok(Some(dt))
}

fn validate_max_dt(max_dt: Option<f64>) -> Result<(), MeasurementError> {
    match max_dt {
        Some(m) if !(m.is_finite() && m > 0.0) => Err(MeasurementError::InvalidConfig {
            field: "max_dt",
            reason: "must be finite and positive",
        }),
        _ => Ok(()),
    }
}

/// How the gyro rate is integrated over one interval.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum GyroIntegration {
    /// `dtheta = omega_k dt`, the rate of the sample that ends the interval (as most AHRS
    /// filters do).
    Rectangular,
    /// `dtheta = (omega_{k-1} + omega_k) / 2 dt`.
    Trapezoidal,
    /// The rectangular rule with the two-sample coning term (the default):
    /// `dtheta_k = omega_k dt_k + (omega_{k-1} dt_{k-1}) x (omega_k dt_k) / 12`.
    ///
    /// The rotation vector of a sequence of small rotations is not their sum when the axis
    /// turns: a body whose rotation axis cones at `W` rad/s with half-angle `a` drifts by
    /// `W sin²(a) (1 - sin(W dt) / (W dt)) / 2` rad/s about the cone's axis when each
    /// interval's increment is taken as `omega dt` (the classic coning error of strapdown
    /// integration, e.g. Savage, "Strapdown inertial navigation integration algorithm
    /// design part 1", J. Guidance, Control, and Dynamics 21(1), 1998), although each
    /// increment is right. The cross product of consecutive increments takes the leading
    /// `(W dt)²` part of it out. The term is second order in the increments and nothing for
    /// a rate about a fixed axis; it matters at low sample rates in fast rotation (BROAD at a
    /// sixth of its rate, 48 Hz: `eskf-6d` inclination 0.83 -> 0.74 deg; at its own 286 Hz
    /// 0.6427 -> 0.6415).
    #[default]
    Coning,
}

/// Configuration of [`GyroIncrements`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields, default))]
pub struct GyroConfig<T> {
    /// Integration rule. Default [`GyroIntegration::Coning`].
    pub integration: GyroIntegration,
    /// Angle random walk: white rate noise density, rad/s/√Hz (the increment's variance per
    /// axis is `density² dt`). Default 0.03 deg/s/√Hz (L3G4200D datasheet).
    pub noise_density: T,
    /// Longest accepted step, s; `None` for no limit (`false` in a file). Default 1 s.
    #[cfg_attr(feature = "serde", serde(with = "crate::switch::value"))]
    pub max_dt: Option<f64>,
}

impl<T: Real> Default for GyroConfig<T> {
    fn default() -> Self {
        Self {
            integration: GyroIntegration::Coning,
            noise_density: T::lit(0.03f64.to_radians()),
            max_dt: Some(1.0),
        }
    }
}

/// Angular increments from the gyroscope: `dtheta = omega dt` (with the coning term of
/// [`GyroIntegration::Coning`], the default).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GyroIncrements<T: Real> {
    config: GyroConfig<T>,
    /// The last sample's time and rate.
    previous: Option<(f64, Vector3<T>)>,
    /// The last increment's step, s (for the coning term).
    previous_dt: Option<T>,
}

impl<T: Real> GyroIncrements<T> {
    /// Creates the source; fails on a negative or non-finite noise density or `max_dt`.
    pub fn new(config: GyroConfig<T>) -> Result<Self, MeasurementError> {
        if !(config.noise_density.is_finite() && config.noise_density >= T::zero()) {
            return Err(MeasurementError::InvalidConfig {
                field: "noise_density",
                reason: "must be finite and non-negative",
            });
        }
        validate_max_dt(config.max_dt)?;
        Ok(Self {
            config,
            previous: None,
            previous_dt: None,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &GyroConfig<T> {
        &self.config
    }
}

impl<T: Real> IncrementSource<T> for GyroIncrements<T> {
    fn push(
        &mut self,
        sample: &ImuSample<T>,
    ) -> Result<Option<AngularIncrement<T>>, MeasurementError> {
        let gyro = sample.check_gyro()?;
        let step = check_step(sample.t, self.previous.map(|p| p.0), self.config.max_dt)?;
        let prev_rate = self.previous.map(|p| p.1);
        self.previous = Some((sample.t, gyro));
        let (Some(dt), Some(prev_rate)) = (step, prev_rate) else {
            self.previous_dt = None;
            return Ok(None);
        };
        let dt = T::lit(dt);
        let rate = match self.config.integration {
            GyroIntegration::Rectangular | GyroIntegration::Coning => gyro,
            GyroIntegration::Trapezoidal => (prev_rate + gyro) * T::lit(0.5),
        };
        // The coning term needs the previous increment, so not at the first step.
        let coning = match (self.config.integration, self.previous_dt) {
            (GyroIntegration::Coning, Some(pdt)) => {
                (prev_rate * pdt).cross(&(gyro * dt)) / T::lit(12.0)
            }
            _ => Vector3::zeros(),
        };
        self.previous_dt = Some(dt);
        let n2 = self.config.noise_density * self.config.noise_density;
        Ok(Some(AngularIncrement {
            t: sample.t,
            dt,
            dtheta: rate * dt + coning,
            covariance: Matrix3::from_diagonal_element(n2 * dt),
            endpoints: None,
            carries_gyro_bias: true,
        }))
    }

    fn reset(&mut self) {
        self.previous = None;
        self.previous_dt = None;
    }
}

/// How TRIAID turns the frame change `dA` into a rotation vector.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum TriaidExtraction {
    /// The exact logarithm of `dAᵀ` (the default).
    #[default]
    Exact,
    /// The paper's eqs. 9-10: the ZYX Euler angles (roll, pitch, yaw) of `dAᵀ` taken as the
    /// increment, which is only right to first order; its error grows with the increment.
    PaperSmallAngle,
}

/// Configuration of [`Triaid`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields, default))]
#[cfg_attr(
    feature = "serde",
    serde(bound(deserialize = "T: crate::Real + serde::Deserialize<'de>"))
)]
pub struct TriaidConfig<T> {
    /// TRIAD frame construction: anchor, minimum angle, noise models.
    pub triad: TriadConfig<T>,
    /// Increment extraction. Default exact.
    pub extraction: TriaidExtraction,
    /// Longest accepted span between two frames, s; `None` for no limit (`false` in a
    /// file). Default 1 s.
    #[cfg_attr(feature = "serde", serde(with = "crate::switch::value"))]
    pub max_dt: Option<f64>,
}

impl<T: Real> Default for TriaidConfig<T> {
    fn default() -> Self {
        Self {
            triad: TriadConfig::default(),
            extraction: TriaidExtraction::Exact,
            max_dt: Some(1.0),
        }
    }
}

/// TRIAID (Zhu et al. 2018, eq. 8): angular increments from the rotation between the TRIAD
/// observation frames of consecutive samples, `dA_n = M_obs^n (M_obs^{n-1})ᵀ =
/// body_n_from_body_{n-1}`, so `dtheta = Log(dA_nᵀ)`. No reference vectors are needed and
/// the increments do not drift.
///
/// A frame is built at every sample with a fresh magnetometer value (`mag: Some`); samples
/// without one are skipped (`Ok(None)`) and the next increment spans the gap. Each increment
/// carries its eq. 14 covariance and, in [`AngularIncrement::endpoints`], what its error
/// shares with the previous increment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Triaid<T: Real> {
    config: TriaidConfig<T>,
    /// `sin²` of the minimum angle, precomputed.
    min_sin2: T,
    previous: Option<(f64, ObservationFrame<T>)>,
}

impl<T: Real> Triaid<T> {
    /// Creates the source; fails if the configuration is invalid.
    pub fn new(config: TriaidConfig<T>) -> Result<Self, MeasurementError> {
        config.triad.validate()?;
        validate_max_dt(config.max_dt)?;
        Ok(Self {
            min_sin2: config.triad.min_sin2(),
            config,
            previous: None,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &TriaidConfig<T> {
        &self.config
    }

    /// The increment from frame `start` to frame `end`, ending at `t` after `dt`.
    #[inline(always)]
    fn increment(
        &self,
        t: f64,
        dt: T,
        start: &ObservationFrame<T>,
        end: &ObservationFrame<T>,
    ) -> AngularIncrement<T> {
        let end_from_start = mul_transpose(&end.matrix, &start.matrix);
        let start_from_end = end_from_start.transpose();
        let dtheta = match self.config.extraction {
            TriaidExtraction::Exact => so3::log_matrix(&start_from_end),
            TriaidExtraction::PaperSmallAngle => {
                let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
                    start_from_end,
                ));
                let e = EulerZyx::from_rotation(&q);
                Vector3::new(e.roll, e.pitch, e.yaw)
            }
        };
        // P_n + dA P_{n-1} dAᵀ, with dA P_{n-1} dAᵀ = M_n P_f^{n-1} M_nᵀ (see FrameCovariance).
        let covariance = end
            .frame_covariance
            .plus(&start.frame_covariance)
            .in_body(&end.matrix);
        AngularIncrement {
            t,
            dt,
            dtheta,
            covariance,
            endpoints: Some(EndpointNoise::with_end_from_start(
                start,
                end,
                end_from_start,
            )),
            carries_gyro_bias: false,
        }
    }

    /// The last accepted frame and its time, if any.
    pub fn last_frame(&self) -> Option<(f64, &ObservationFrame<T>)> {
        self.previous.as_ref().map(|(t, f)| (*t, f))
    }
}

impl<T: Real> IncrementSource<T> for Triaid<T> {
    fn push(
        &mut self,
        sample: &ImuSample<T>,
    ) -> Result<Option<AngularIncrement<T>>, MeasurementError> {
        sample.check_time()?;
        let Some(mag) = sample.mag else {
            // Validate the accelerometer anyway so bad input is never silently accepted.
            sample.check_accel()?;
            return Ok(None);
        };
        let frame = ObservationFrame::from_vectors_with(
            &sample.accel,
            &mag,
            &self.config.triad,
            self.min_sin2,
            sample.t,
        )?;
        let step = check_step(
            sample.t,
            self.previous.as_ref().map(|p| p.0),
            self.config.max_dt,
        )?;
        // Take the previous frame out and store the new one before the increment's arithmetic:
        // in the bench this is about 10 % faster than reading the previous frame in place and
        // replacing it last (the next step reads the frame back from memory).
        let start = match (step, &self.previous) {
            (Some(dt), Some((_, start))) => Some((dt, *start)),
            _ => None,
        };
        self.previous = Some((sample.t, frame));
        Ok(start.map(|(dt, start)| self.increment(sample.t, T::lit(dt), &start, &frame)))
    }

    fn reset(&mut self) {
        self.previous = None;
    }
}
