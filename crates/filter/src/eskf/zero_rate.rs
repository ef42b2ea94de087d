//! Rest detection and the zero-rate update: the rest detector (gyro and accelerometer quiet
//! for a while, as VQF does it), the raw rates averaged at rest into one update per period,
//! and the motion test that keeps slow rotations from being learnt as bias.

use nalgebra::{Matrix3, Vector3};
use triaid_measurement::{so3, EndpointNoise, ImuSample, IncrementSource, ObservationFrame, Real};

use super::kernels::Jacobian;
use super::state::{block, BIAS};
use super::update::Projection;
use super::{period_elapsed, Eskf};
use crate::common::{
    check_non_negative, check_non_negative_f64, check_positive, check_positive_f64, lowpass_alpha,
};
use crate::presets::{CHI2_999_3DOF, GRAVITY_LEARNING_TAU};
use crate::{FilterError, FusionOutcome, RejectReason};

/// Rest detection (as VQF does it): the gyro rate stays below a threshold and the
/// accelerometer stays close to its low-passed value, for a minimum time.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default),
    serde(bound(deserialize = "T: Real + serde::Deserialize<'de>"))
)]
pub struct RestConfig<T> {
    /// Largest gyro rate at rest (norm of the low-passed rate minus the bias estimate), rad/s.
    /// Default [`REST_GYRO_THRESHOLD`].
    ///
    /// [`REST_GYRO_THRESHOLD`]: crate::presets::REST_GYRO_THRESHOLD
    pub gyro_threshold: T,
    /// Largest deviation of the accelerometer from its low-passed value at rest, m/s².
    /// Default [`REST_ACCEL_THRESHOLD`].
    ///
    /// [`REST_ACCEL_THRESHOLD`]: crate::presets::REST_ACCEL_THRESHOLD
    pub accel_threshold: T,
    /// Time the conditions must hold before rest is declared, s. Default
    /// [`REST_MIN_DURATION`].
    ///
    /// [`REST_MIN_DURATION`]: crate::presets::REST_MIN_DURATION
    pub min_duration: f64,
    /// Time constant of the low-pass filters, s. Default [`REST_TAU`].
    ///
    /// [`REST_TAU`]: crate::presets::REST_TAU
    pub tau: f64,
    /// ESKF only: smallest rate, rad/s, that a zero-rate update may still take for the bias
    /// (model mismatch: bias instability). A zero-rate update is not fused when the low-passed
    /// bias-corrected rate is beyond the chi-square gate (99.9 %, 3 degrees of freedom) of the
    /// bias covariance plus the low-passed gyro noise plus this floor squared: a slow rotation
    /// below `gyro_threshold` (an aircraft rolling into a turn) is then not learnt as bias.
    /// `None` fuses every sample at rest. Default [`REST_RATE_FLOOR`].
    ///
    /// [`REST_RATE_FLOOR`]: crate::presets::REST_RATE_FLOOR
    #[cfg_attr(feature = "serde", serde(with = "crate::switch::value"))]
    pub rate_floor: Option<T>,
    /// ESKF only: time over which the raw rates at rest are averaged into one zero-rate
    /// update, s (the mean over a time `T` measures the bias with variance `nd² / T`, the
    /// information of the samples fused one by one, for a bias constant over `T`). 0 fuses
    /// every sample. Default [`UPDATE_PERIOD`].
    ///
    /// [`UPDATE_PERIOD`]: crate::presets::UPDATE_PERIOD
    pub period: f64,
}

impl<T: Real> RestConfig<T> {
    pub(crate) fn validate(&self) -> Result<(), FilterError> {
        check_positive(self.gyro_threshold, "rest.gyro_threshold")?;
        check_positive(self.accel_threshold, "rest.accel_threshold")?;
        check_non_negative(self.min_duration, "rest.min_duration")?;
        check_non_negative_f64(self.period, "rest.period")?;
        if let Some(x) = self.rate_floor {
            check_non_negative(x, "rest.rate_floor")?;
        }
        check_positive_f64(self.tau, "rest.tau")
    }
}

/// At rest, a single sample's rate may reach this many times
/// [`RestConfig::gyro_threshold`] (the low-passed rate must stay below it).
const REST_SAMPLE_RATE_FACTOR: f64 = 2.0;

/// The running state of rest detection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RestDetector<T: Real> {
    gyro_lp: Option<Vector3<T>>,
    accel_lp: Option<Vector3<T>>,
    /// The low-passed magnetometer (fresh values only), µT, and the time of its last value.
    mag_lp: Option<(Vector3<T>, f64)>,
    since: Option<f64>,
    pub at_rest: bool,
}

impl<T: Real> RestDetector<T> {
    /// The low-passed bias-corrected rate, rad/s, once fed.
    pub fn rate_lp(&self) -> Option<Vector3<T>> {
        self.gyro_lp
    }

    pub fn new() -> Self {
        Self {
            gyro_lp: None,
            accel_lp: None,
            mag_lp: None,
            since: None,
            at_rest: false,
        }
    }

    /// Feeds the bias-corrected rate (rad/s) and the specific force (m/s²) at time `t` after a
    /// step `dt` (s); returns whether the sensor is at rest.
    pub fn update(
        &mut self,
        cfg: &RestConfig<T>,
        t: f64,
        dt: f64,
        rate: &Vector3<T>,
        accel: &Vector3<T>,
        mag: Option<&Vector3<T>>,
    ) -> bool {
        let a = lowpass_alpha::<T>(dt, cfg.tau);
        let g = match self.gyro_lp {
            Some(g) => g + (rate - g) * a,
            None => *rate,
        };
        let f = match self.accel_lp {
            Some(f) => f + (accel - f) * a,
            None => *accel,
        };
        self.gyro_lp = Some(g);
        self.accel_lp = Some(f);
        if let Some(m) = mag {
            let lp = match self.mag_lp {
                Some((lp, last)) => lp + (m - lp) * lowpass_alpha::<T>(t - last, cfg.tau),
                None => *m,
            };
            self.mag_lp = Some((lp, t));
        }
        let quiet = g.norm() < cfg.gyro_threshold
            && rate.norm() < cfg.gyro_threshold * T::lit(REST_SAMPLE_RATE_FACTOR)
            && (accel - f).norm() < cfg.accel_threshold;
        if quiet {
            let since = *self.since.get_or_insert(t);
            self.at_rest = t - since >= cfg.min_duration;
        } else {
            self.since = None;
            self.at_rest = false;
        }
        self.at_rest
    }
}

/// The ESKF's rest state: the detector and the raw rates gathered at rest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RestState<T: Real> {
    pub detector: RestDetector<T>,
    /// Raw gyro rates summed over the samples at rest since the last zero-rate update,
    /// rad/s, and their duration, s (see [`RestConfig::period`]).
    pub sum: (Vector3<T>, f64),
    /// The TRIAD frame of the low-passed accelerometer and magnetometer at the first
    /// zero-rate update of the current rest, and its time (see [`Eskf::frames_at_rest`]).
    pub reference: Option<(ObservationFrame<T>, f64)>,
    /// Since the reference: the rotation the bias-corrected gyro integrates, rad, and the
    /// same through the rest low-pass (the frames' lag).
    pub claimed: (Vector3<T>, Vector3<T>),
}

impl<T: Real> RestState<T> {
    pub fn new() -> Self {
        Self {
            detector: RestDetector::new(),
            sum: (Vector3::zeros(), 0.0),
            reference: None,
            claimed: (Vector3::zeros(), Vector3::zeros()),
        }
    }
}

impl<T: Real, S: IncrementSource<T> + Clone> Eskf<T, S> {
    /// Rest detection and the zero-rate update of a sample after a step `dt` (s), with gyro
    /// propagation; at rest the gravity magnitude is learned as well.
    pub(super) fn update_rest(&mut self, sample: &ImuSample<T>, dt: f64) {
        let Some(rc) = self.config.zero_rate else {
            return;
        };
        let (Some(x), Some(gyro)) = (self.state.x, sample.gyro) else {
            return;
        };
        let rest = &mut self.state.rest;
        let at_rest = rest.detector.update(
            &rc,
            sample.t,
            dt,
            &(gyro - x.bias),
            &sample.accel,
            sample.mag.as_ref(),
        );
        self.status.at_rest = at_rest;
        if !at_rest {
            rest.sum = (Vector3::zeros(), 0.0);
            rest.reference = None;
            return;
        }
        if rest.reference.is_some() {
            let (sum, lp) = &mut rest.claimed;
            *sum += (gyro - x.bias) * T::lit(dt);
            *lp += (*sum - *lp) * lowpass_alpha::<T>(dt, rc.tau);
        }
        // The raw rates at rest, averaged over `rc.period`: the mean over a time `T`
        // measures the bias with the variance `nd² / T`, the information of the
        // samples one by one (the bias does not change over `T`).
        let (sum, time) = &mut rest.sum;
        *sum += gyro * T::lit(dt);
        *time += dt;
        if period_elapsed(*time, dt, rc.period) {
            let (sum, time) = core::mem::replace(&mut rest.sum, (Vector3::zeros(), 0.0));
            let motion = self.zero_rate_motion(&rc);
            // The gyro's rate says rotation; where the frames say the sensor has not turned
            // since the rest began, the rate is the bias's error instead.
            let relearn = motion.is_some() && self.frames_at_rest(&rc, sample.t, dt);
            self.status.zero_rate = Some(match motion {
                Some(ratio) if !relearn => FusionOutcome::Rejected {
                    reason: RejectReason::InnovationGate,
                    test_ratio: Some(ratio),
                },
                _ => {
                    if relearn {
                        self.widen_bias();
                    }
                    self.observe_zero_rate(&(sum / T::lit(time)), T::lit(time))
                }
            });
        }
        let a = lowpass_alpha::<T>(dt, GRAVITY_LEARNING_TAU);
        let g = &mut self.state.gravity.magnitude;
        *g += (sample.accel.norm() - *g) * a;
    }

    /// The motion test of the zero-rate update (see [`RestConfig::rate_floor`]): the test
    /// ratio when the low-passed bias-corrected rate shows a rotation.
    fn zero_rate_motion(&self, rc: &RestConfig<T>) -> Option<T> {
        let floor = rc.rate_floor?;
        let y = self.state.rest.detector.rate_lp()?;
        let nd = self.config.gyro.noise_density;
        // White rate noise of density nd through a first-order low-pass of time constant tau.
        let lp_var = nd * nd / T::lit(2.0 * rc.tau);
        let mut s: Matrix3<T> = block(&self.state.p, BIAS, BIAS).into_owned();
        for i in 0..3 {
            s[(i, i)] += lp_var + floor * floor;
        }
        let d2 = (y.transpose() * s.try_inverse()? * y)[(0, 0)];
        let ratio = d2 / T::lit(CHI2_999_3DOF);
        (ratio > T::one()).then_some(ratio)
    }

    /// Whether the TRIAD frames of the low-passed accelerometer and magnetometer say that the
    /// sensor has not turned since the first zero-rate update of this rest (at time `t`, s):
    /// their rotation since then is within the chi-square gate (99.9 %, 3 degrees of freedom)
    /// of its eq. 14 covariance, the sensors' noise through the low-pass (`dt` the sample
    /// period, s), and the rotation the bias-corrected gyro integrates over that time (through
    /// the same low-pass) is not. False without
    /// frames, and until the two frames are two low-pass time constants apart (independent).
    ///
    /// This is TRIAID's measure of rest, independent of the gyro: a bias that changed (a step,
    /// temperature) shows as a rate the bias covariance cannot explain, which the motion test
    /// alone takes for a slow rotation, so the bias is never learnt again.
    fn frames_at_rest(&mut self, rc: &RestConfig<T>, t: f64, dt: f64) -> bool {
        let (Some(c), Some(accel), Some((mag, _))) = (
            self.config.triaid.as_ref(),
            self.state.rest.detector.accel_lp,
            self.state.rest.detector.mag_lp,
        ) else {
            return false;
        };
        let Ok(frame) = ObservationFrame::from_vectors_with(
            &accel,
            &mag,
            &c.triad,
            self.coef.frame_min_sin2,
            t,
        ) else {
            return false;
        };
        let Some((start, t0)) = self.state.rest.reference else {
            self.state.rest.reference = Some((frame, t));
            self.state.rest.claimed = (Vector3::zeros(), Vector3::zeros());
            return false;
        };
        if t - t0 < 2.0 * rc.tau {
            return false;
        }
        let e = EndpointNoise::new(&start, &frame);
        let da = e.end_from_start();
        // White noise through the low-pass keeps alpha / (2 - alpha) of its variance per
        // sample, about dt / (2 tau) for samples `dt` apart. (A magnetometer slower than the
        // accelerometer keeps more: its noise is then underrated, and rest is found less
        // often, never more.)
        let kept = T::lit(dt / (2.0 * rc.tau));
        let cov = (e.end_covariance() + da * e.start_covariance() * da.transpose()) * kept;
        let turned = so3::log_matrix(&da.transpose());
        // The rotation the bias-corrected gyro claims, lagged as the frames are: at the onset
        // of a motion both are still small.
        let claimed = self.state.rest.claimed.1;
        cov.try_inverse().is_some_and(|inv| {
            let d2 = |v: Vector3<T>| (v.transpose() * inv * v)[(0, 0)];
            let gate = T::lit(CHI2_999_3DOF);
            d2(turned) <= gate && d2(turned - claimed) > gate
        })
    }

    /// Widens the bias covariance to the low-passed bias-corrected rate at rest, squared per
    /// axis (the bias error it shows), where it is narrower: the zero-rate updates then take
    /// the bias to its new value at once instead of over the bias walk's time scale. Adding
    /// to the bias block only keeps the covariance positive semi-definite.
    fn widen_bias(&mut self) {
        let Some(y) = self.state.rest.detector.rate_lp() else {
            return;
        };
        for i in 0..3 {
            let (k, v) = (BIAS.start + i, y[i] * y[i]);
            if self.state.p[(k, k)] < v {
                self.state.p[(k, k)] = v;
            }
        }
    }

    /// Zero-rate update: at rest the gyro measures its bias. `rate` rad/s (raw), `dt` s.
    pub fn correct_zero_rate(&mut self, rate: &Vector3<T>, dt: T) -> FusionOutcome<T> {
        let outcome = self.observe_zero_rate(rate, dt);
        self.inject();
        outcome
    }

    /// [`Self::correct_zero_rate`] without the injection.
    fn observe_zero_rate(&mut self, rate: &Vector3<T>, dt: T) -> FusionOutcome<T> {
        let Some(x) = self.state.x else {
            return FusionOutcome::Rejected {
                reason: RejectReason::Stale,
                test_ratio: None,
            };
        };
        let y = rate - x.bias;
        let h = Jacobian {
            att: None,
            bias: Some(Matrix3::identity()),
            anchor: None,
            scale: None,
        };
        let nd = self.config.gyro.noise_density;
        let r = Matrix3::from_diagonal_element(nd * nd / dt);
        self.fuse(&y, &h, &r, None, Projection::Optimal, T::one())
    }
}
