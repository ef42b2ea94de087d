//! The gyro scale-factor error states ([`EskfConfig::gyro_scale`](super::EskfConfig::gyro_scale),
//! off by default): the model is documented on [`GyroScaleConfig`].

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use triaid_measurement::{so3, Real};

use super::config::EskfConfig;
use super::kernels;
use super::propagate::add_rate_noise;
use super::state::{block_mut, rot, Cov, BIAS, SCALE};
use crate::common::{check_non_negative, check_positive};
use crate::FilterError;

/// Settings of the per-axis gyro scale-factor error states.
///
/// ## Model
/// The gyro reads `w_m = (1 + s) ⊙ w + b + n` (`⊙` per axis): `s` is the scale-factor
/// error of each axis, unitless, as the sensor models of `triaid-sensors` and the datasheets
/// state it (the L3G4200D's "sensitivity drift ±2 %"), `b` the bias, `n` the white noise. So
/// each gyro increment (one that [carries the gyro's
/// bias](triaid_measurement::AngularIncrement::carries_gyro_bias); a bridged increment made
/// from TRIAD frames carries neither) is corrected with the estimates `b̂`, `ŝ` as
///
/// `dθ = (dθ_m - b̂ dt) ⊘ (1 + ŝ)`
///
/// (`⊘` per axis), and the scale error `δs = s - ŝ` is in the error state ([`SCALE`]) next
/// to the bias error `δb`. To first order the increment's error is
/// `δ(dθ) = -(dt ⊘ (1 + ŝ)) ⊙ δb - (dθ ⊘ (1 + ŝ)) ⊙ δs + n dt ⊘ (1 + ŝ)`, so, with the
/// body-frame attitude error (`q_true = q Exp(δθ)`, `δθ' = Exp(dθ)ᵀ δθ + δ(dθ)`, as for the
/// bias), the propagation Jacobian has `-diag(dt / (1 + ŝ))` in the bias column (`-I dt`
/// without the scale states), `-diag(dθ / (1 + ŝ)) ≈ -diag(w) dt` in the scale column, and
/// the increment's noise covariance enters as `D Q D`, `D = diag(1 / (1 + ŝ))`. The scale
/// error follows a random walk ([`GyroScaleConfig::random_walk`]), so the estimate follows a
/// slow change (temperature) and its variance grows while the axis does not turn.
///
/// Why the division rather than `(1 + s) ⊙ (w_m - b)`: the estimate is then the sensor's
/// own error, with its sign (a gyro reading 1 % high has `ŝ = +0.01`), and the bias keeps
/// its meaning, the rate read at rest, so the zero-rate updates do not depend on the scale.
///
/// ## What observes it
/// Only the attitude that a scale error accumulates while an axis turns, as seen by the tilt
/// observations (gravity; the TRIAD frames' tilt where it is fused): an axis that never
/// turns leaves its scale error at the prior (the covariance says so). The low-passed accelerometer's past samples were rotated into the
/// body frame by increments that depend on `ŝ`; their sensitivity `d lp / d δs` is tracked
/// like the bias' and enters the gravity observation's Jacobian, and an injected correction
/// re-expresses the filtered vector. Heading-only gains (the magnetometer, the frames'
/// heading) leave the scale alone, as they leave the bias: a correction of either from a
/// (possibly disturbed) heading would turn into tilt once the body rotates.
///
/// ## Gyro faults
/// While the gyro monitor ([`EskfConfig::gyro_fault`]) reports a fault or bridges one, the
/// scale states are held: a held rate or a clipped axis is still a gyro reading and is
/// corrected with the estimate, but its Jacobian has no scale column (the scale's
/// uncertainty enters as white noise instead, `c_i² P_ss,ii`), and no update of those
/// samples has a gain on the scale; an increment made from TRIAD frames is neither corrected
/// nor tied to the scale. The estimate is learnt again from the first healthy sample.
///
/// ## State layout
/// The three components share the error-state indices of [`FRAME`](super::FRAME), which
/// only TRIAID propagation uses (it uses no gyro): so the state keeps its size, and a
/// configuration without the scale states runs exactly the arithmetic it ran before. Gyro
/// propagation only.
///
/// ## Measured: off by default
/// The default `eskf` variant leaves it off: switched on, it makes the filter worse on the
/// recordings it was meant for, because the low-passed gravity observation (noise 0.01 m/s²
/// scaled down by the low-pass, no term for linear acceleration) carries sustained
/// accelerations that the scale states absorb, and a wrong scale turns the heading
/// wherever the magnetometer is rejected.
/// - 15 public BROAD trials (`triaid eval --filters eskf`, mean total / heading /
///   inclination RMSE, deg): 1.98 / 1.81 / 0.66 off, 4.39 / 4.24 / 0.98 with the defaults
///   (attached magnet 1.78 -> 10.83, stationary magnet 2.01 -> 5.72; on trial 32 the scale
///   reaches +0.10 within 2 s of the motion's start), 1.99 / 1.87 / 0.58 with `initial_std =
///   1e-4` and no random walk (inclination better, heading worse).
/// - Leave-one-kind-out cross-validation (`triaid eval --filters eskf --cross-validate
///   crates/eval/assets/cv-eskf-gyro-scale.toml`: the grid of `cv-eskf.toml` plus five
///   candidates with the block on, its defaults, without `gyro_rate_noise`, `initial_std`
///   1e-3, 3e-4 and 1e-4): 2.098 deg against 2.059 without them (the stationary-magnet fold
///   picks `initial_std = 1e-4`, 2.73 there against 2.44).
/// - Simulated AH100B (`random` scenario, seeds 1-5, 120 s; gyro scale error drawn with
///   σ = 2/3 %): the mean over time of (error / reported std)² per body axis stays between
///   50 and 890 with the block (70-1460 without), the total RMSE 3.80 deg mean (3.53
///   without): the scenario's 1 m/s² translation, not the scale error, makes the covariance
///   dishonest. Without the translation (`accel_std = 0`) the block takes the ratio from
///   13-900 to 3-88 and the per-axis RMSE from 0.3-1.5 to 0.2-0.7 deg: it models the scale
///   error, but the ratio is still not 1.
/// - Cost (`cargo bench --bench filters -- eskf`, a shared 2-core machine, criterion
///   intervals up to ±4 %): `eskf` 492 -> 508 ns per update in f64, 491 -> 657 ns in f32;
///   `eskf-gyro-vector` 428 -> 462 ns (f64), 451 -> 558 ns (f32).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default),
    serde(bound(deserialize = "T: Real + serde::Deserialize<'de>"))
)]
pub struct GyroScaleConfig<T> {
    /// Prior standard deviation of each axis's scale-factor error, unitless. Default
    /// [`GYRO_SCALE_INITIAL_STD`](crate::presets::GYRO_SCALE_INITIAL_STD) (the L3G4200D's
    /// sensitivity drift, ±2 % as 3 σ).
    pub initial_std: T,
    /// Random walk of each axis's scale-factor error, 1/√s. Default
    /// [`GYRO_SCALE_RANDOM_WALK`](crate::presets::GYRO_SCALE_RANDOM_WALK).
    pub random_walk: T,
}

impl<T: Real> GyroScaleConfig<T> {
    pub(crate) fn validate(&self) -> Result<(), FilterError> {
        check_positive(self.initial_std, "gyro_scale.initial_std")?;
        check_non_negative(self.random_walk, "gyro_scale.random_walk")?;
        Ok(())
    }

    /// Sets the prior of the scale error in a fresh covariance `p` (zero there before).
    pub(crate) fn set_prior(&self, p: &mut Cov<T>) {
        let v = self.initial_std * self.initial_std;
        block_mut(p, SCALE, SCALE).copy_from(&Matrix3::from_diagonal_element(v));
    }
}

/// The nominal scale-factor error and what depends on it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ScaleState<T: Real> {
    /// The gyro scale-factor error per axis, unitless: the gyro reads `(1 + s) ⊙ omega +
    /// bias`.
    pub estimate: Vector3<T>,
    /// Sensitivity of the gravity low-pass (`GravityState::accel_lp`) to the scale error,
    /// `d accel_lp / d ds`, m/s².
    pub accel_lp: Matrix3<T>,
    /// The diagonals of minus the last step's Jacobian columns of the bias (s) and of the
    /// scale error (rad), for the low-pass's sensitivities; zero without an increment.
    pub step_columns: (Vector3<T>, Vector3<T>),
    /// Whether the scale states are held at this sample (no update changes them): while the
    /// gyro monitor reports a fault or bridges (see [`GyroStep::learn`]). Always false
    /// without the scale states.
    pub held: bool,
}

impl<T: Real> ScaleState<T> {
    /// Before the first sample (and without the scale states): zero.
    pub fn new() -> Self {
        Self {
            estimate: Vector3::zeros(),
            accel_lp: Matrix3::zeros(),
            step_columns: (Vector3::zeros(), Vector3::zeros()),
            held: false,
        }
    }
}

impl<T: Real> ScaleState<T> {
    /// The gravity low-pass's sensitivities after a step whose body rotation is
    /// `end_from_start`, the past low-passed vector rotated into the new body frame being
    /// `rotated` (m/s²) and the low-pass keeping `keep` of it: the bias's, `bias` (`d lp / d
    /// db`), and the scale's, `D <- keep (dAᵀ D - [dAᵀ lp_prev]x diag(c))` with the step's
    /// columns `c` (see [`Self::step_columns`]). Out of line: the filter without the scale
    /// states does not carry its code in the per-sample path.
    #[inline(never)]
    pub fn follow_lowpass(
        &mut self,
        bias: &mut Matrix3<T>,
        end_from_start: &Matrix3<T>,
        rotated: &Vector3<T>,
        keep: T,
    ) {
        let (cb, cs) = self.step_columns;
        let skew = so3::skew(rotated);
        *bias = (end_from_start * *bias - Matrix3::from_fn(|i, j| skew[(i, j)] * cb[j])) * keep;
        self.accel_lp =
            (end_from_start * self.accel_lp - Matrix3::from_fn(|i, j| skew[(i, j)] * cs[j])) * keep;
    }
}

/// What the scaled propagation reads of a white gyro increment
/// ([`AngularIncrement`](triaid_measurement::AngularIncrement)): handed over by value, so
/// that the increment itself stays where the step without the scale states reads it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct GyroStep<T: Real> {
    /// Rotation vector, rad (body frame).
    pub dtheta: Vector3<T>,
    /// Duration, s.
    pub dt: T,
    /// Noise covariance of `dtheta`, rad².
    pub covariance: Matrix3<T>,
    /// Whether it carries the gyro's bias (and scale error).
    pub carries_gyro_bias: bool,
    /// Whether the scale error is learnt from it: false while the gyro monitor reports a
    /// fault (a held rate, a clipped axis: the increment's error is then not the scale's).
    pub learn: bool,
}

/// The gyro propagation with the scale states (see [`GyroScaleConfig`]; the [`SCALE`]
/// states are active, so all [`N`](super::N) are): the nominal step `dθ = (dθ_m - b̂ dt) ⊘ (1 + ŝ)`
/// for an increment that carries the gyro's errors (the increment as it is otherwise; `bias`
/// the estimate `b̂`, rad/s), the
/// covariance `F P Fᵀ + Q` with the Jacobian's bias and scale columns, the random walks of
/// the bias and the scale, and the columns for the gravity low-pass's sensitivities.
/// Returns the body-frame rotation of the step (which the caller applies to the nominal
/// attitude) and its matrix transposed, as
/// [`Eskf::apply_increment`](super::Eskf::apply_increment). Out of line, as
/// [`ScaleState::follow_lowpass`], and given the bias by value: the step without the scale
/// states keeps the nominal state in registers.
#[inline(never)]
pub(super) fn propagate<T: Real>(
    config: &EskfConfig<T>,
    bias: Vector3<T>,
    p: &mut Cov<T>,
    scale: &mut ScaleState<T>,
    inc: &GyroStep<T>,
) -> (UnitQuaternion<T>, Matrix3<T>) {
    let dt = inc.dt;
    let (dtheta, bias_column, scale_column, mut noise) = if inc.carries_gyro_bias {
        let inv = scale.estimate.map(|s| T::one() / (T::one() + s));
        let dtheta = (inc.dtheta - bias * dt).component_mul(&inv);
        let mut noise = Matrix3::from_fn(|i, j| inc.covariance[(i, j)] * inv[i] * inv[j]);
        let column = dtheta.component_mul(&inv);
        if inc.learn {
            (dtheta, inv * dt, column, noise)
        } else {
            // A faulted gyro's increment (a held rate, a clipped axis) is corrected with the
            // estimate, but nothing ties its error to the scale's: the scale's uncertainty
            // enters as white noise, `c_i² P_ss,ii`, and the scale is not learnt from it.
            for i in 0..3 {
                let k = SCALE.start + i;
                noise[(i, i)] += column[i] * column[i] * p[(k, k)];
            }
            (dtheta, inv * dt, Vector3::zeros(), noise)
        }
    } else {
        // Bridged (made from TRIAD frames): neither the bias nor the scale is in it.
        (
            inc.dtheta,
            Vector3::zeros(),
            Vector3::zeros(),
            inc.covariance,
        )
    };
    scale.step_columns = (bias_column, scale_column);
    let step = so3::exp(&dtheta);
    let phi = rot(&step).transpose();
    add_rate_noise(config, &mut noise, &dtheta, dt);
    kernels::propagate_gyro_scaled(&mut p.data.0, &phi, &bias_column, &scale_column, &noise);
    let kb = config.bias_random_walk * config.bias_random_walk * dt;
    for i in BIAS.range() {
        p[(i, i)] += kb;
    }
    if let Some(g) = &config.gyro_scale {
        let ks = g.random_walk * g.random_walk * dt;
        for i in SCALE.range() {
            p[(i, i)] += ks;
        }
    }
    (step, phi)
}
