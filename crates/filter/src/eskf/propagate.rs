//! Propagation: the increment source (any [`IncrementSource`]; by default the built-in one
//! the configuration selects, [`ConfiguredSource`]), the checks of an increment against the
//! configured propagation, and the nominal and covariance propagation (white increments,
//! with the bias estimate subtracted when they carry the gyro's bias; TRIAID increments with
//! the shared frame error in the state, or as independent for comparison).

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use triaid_measurement::{
    so3, AngularIncrement, GyroIncrements, ImuSample, IncrementSource, MeasurementError, Real,
    Triaid, TriaidConfig,
};

use super::config::{EskfConfig, Propagation, TriaidCorrelation};
use super::gyro_scale;
use super::gyro_scale::{GyroStep, ScaleState};
use super::kernels;
use super::state::{block_mut, rot, with_active, Active, Cov, Nominal, ANCHOR, ATT, BIAS, FRAME};
use super::Eskf;
use crate::{FilterError, FusionOutcome};

/// The built-in increment source that [`EskfConfig::propagation`] selects: the gyro, or
/// TRIAID with the frames of [`EskfConfig::triaid`]. The default source of [`Eskf`], so that
/// every ESKF variant is one type.
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(clippy::large_enum_variant)]
pub enum ConfiguredSource<T: Real> {
    /// Gyro increments ([`Propagation::Gyro`]).
    Gyro(GyroIncrements<T>),
    /// TRIAID increments ([`Propagation::Triaid`]).
    Triaid(Triaid<T>),
}

impl<T: Real> ConfiguredSource<T> {
    /// The source `config` selects; fails on an invalid source configuration.
    pub fn new(config: &EskfConfig<T>) -> Result<Self, FilterError> {
        Ok(match (config.propagation, config.triaid) {
            (Propagation::Triaid, Some(c)) => Self::Triaid(Triaid::new(TriaidConfig {
                triad: c.triad,
                max_dt: config.gyro.max_dt,
                ..TriaidConfig::default()
            })?),
            (Propagation::Triaid, None) => {
                return Err(crate::common::invalid(
                    "triaid",
                    "is required for TRIAID propagation",
                ))
            }
            (Propagation::Gyro, _) => Self::Gyro(GyroIncrements::new(config.gyro)?),
        })
    }
}

impl<T: Real> IncrementSource<T> for ConfiguredSource<T> {
    fn push(
        &mut self,
        sample: &ImuSample<T>,
    ) -> Result<Option<AngularIncrement<T>>, MeasurementError> {
        match self {
            Self::Gyro(s) => s.push(sample),
            Self::Triaid(s) => s.push(sample),
        }
    }

    fn reset(&mut self) {
        match self {
            Self::Gyro(s) => s.reset(),
            Self::Triaid(s) => s.reset(),
        }
    }
}

/// An increment the filter can propagate with, as configured: positive duration, finite
/// rotation and covariance, and a noise and gyro bias that the configured propagation
/// models (white increments with gyro propagation; increments with shared endpoints and no
/// gyro bias with TRIAID propagation).
fn check_increment<T: Real>(
    inc: &AngularIncrement<T>,
    propagation: Propagation,
) -> Result<(), FilterError> {
    inc.check()?;
    let mismatch = match propagation {
        Propagation::Gyro if !inc.is_white() => Some(
            "its noise is shared with its neighbours (made from frames): that needs TRIAID \
             propagation",
        ),
        Propagation::Triaid if inc.is_white() => {
            Some("TRIAID propagation needs increments made from frames (with their shared noise)")
        }
        Propagation::Triaid if inc.carries_gyro_bias => {
            Some("TRIAID propagation estimates no gyro bias")
        }
        _ => None,
    };
    match mismatch {
        Some(reason) => Err(FilterError::IncompatibleIncrement {
            increment: inc.field(),
            t: inc.t,
            reason,
        }),
        None => Ok(()),
    }
}

/// Adds the rate-proportional attitude noise of a gyro step `dtheta` (rad, bias removed)
/// over `dt` (s) to `noise` (rad²): [`EskfConfig::gyro_rate_noise`] and
/// [`EskfConfig::gyro_scale_std`].
pub(super) fn add_rate_noise<T: Real>(
    config: &EskfConfig<T>,
    noise: &mut Matrix3<T>,
    dtheta: &Vector3<T>,
    dt: T,
) {
    if config.gyro_rate_noise > T::zero() && dt > T::zero() {
        let r = config.gyro_rate_noise;
        let v = r * r * dtheta.norm_squared() / dt;
        for i in 0..3 {
            noise[(i, i)] += v;
        }
    }
    if config.gyro_scale_std > T::zero() {
        let scale = config.gyro_scale_std * dtheta.norm();
        for i in 0..3 {
            noise[(i, i)] += scale * scale;
        }
    }
}

impl<T: Real, S: IncrementSource<T> + Clone> Eskf<T, S> {
    /// Propagates with one angular increment, from any [`IncrementSource`]: what it is says
    /// how ([`AngularIncrement::endpoints`], [`AngularIncrement::carries_gyro_bias`]). With
    /// gyro propagation the increment must be white; the bias estimate is subtracted when it
    /// carries the gyro's bias. With TRIAID propagation it must be made from frames (the
    /// shared frame error is handled exactly unless the configuration says independent).
    /// Anything else is an [`FilterError::IncompatibleIncrement`], and nothing changes.
    pub fn predict(&mut self, inc: &AngularIncrement<T>) -> Result<(), FilterError> {
        if self.state.x.is_none() {
            return Err(FilterError::NotInitialised(
                "predict before the first sample",
            ));
        }
        check_increment(inc, self.config.propagation)?;
        self.apply_increment(inc, true);
        Ok(())
    }

    /// The increment that ends at this sample from the source, checked; the source is only
    /// advanced when nothing failed. A sample whose geometry is degenerate for the source
    /// (TRIAID: accelerometer and magnetometer nearly parallel) is skipped: the source is
    /// unchanged and its next increment spans it.
    pub(super) fn next_increment(
        &mut self,
        sample: &ImuSample<T>,
    ) -> Result<Option<AngularIncrement<T>>, FilterError> {
        let mut source = self.state.source.clone();
        let inc = match source.push(sample) {
            Ok(inc) => inc,
            Err(MeasurementError::NearlyParallel { .. }) => return Ok(None),
            Err(e) => return Err(e.into()),
        };
        if let Some(inc) = &inc {
            check_increment(inc, self.config.propagation)?;
        }
        self.state.source = source;
        Ok(inc)
    }

    /// Propagates with the sample's increment, if any, and records it in the status; returns
    /// the body-frame rotation of the step (see [`Self::apply_increment`]; the identity
    /// without an increment), which the low-passes follow.
    pub(super) fn propagate(
        &mut self,
        inc: Option<AngularIncrement<T>>,
    ) -> (UnitQuaternion<T>, Matrix3<T>) {
        let mut body_change = (UnitQuaternion::identity(), Matrix3::identity());
        // No scale error is learnt while the gyro is faulted (see `GyroStep::learn`), from its
        // increment nor from this sample's updates.
        let healthy = !self.status.gyro_health.is_faulted() && !self.state.gyro.bridged;
        if self.coef.active.scale() {
            self.state.scale.held = !healthy;
        }
        if let Some(inc) = inc {
            body_change = self.apply_increment(&inc, healthy);
            let fused = Some(FusionOutcome::Fused {
                innovation: Vector3::zeros(),
                innovation_variance: inc.covariance.diagonal(),
                test_ratio: T::zero(),
            });
            match self.config.propagation {
                Propagation::Gyro => self.status.gyro = fused,
                Propagation::Triaid => self.status.triaid = fused,
            }
        } else if self.coef.active.scale() {
            // The gravity low-pass's sensitivities follow the step's Jacobian columns (set
            // by the propagation): none without an increment.
            self.state.scale.step_columns = (Vector3::zeros(), Vector3::zeros());
        }
        let g = &mut self.state.gravity;
        if g.rejected_since.is_some() {
            g.rejected_rotation += body_change.0.angle();
        }
        body_change
    }

    /// [`Self::predict`] with a checked increment, on an initialised filter.
    ///
    /// Returns the body-frame rotation of the step, `start_from_end`, and its matrix
    /// transposed, `end_from_start` (coordinates in the previous body frame to the new one).
    /// `learn_scale`: whether the gyro scale-factor states, if any, learn from the increment
    /// (false for a faulted gyro's, see `GyroStep::learn`; without the states it is unread).
    pub(super) fn apply_increment(
        &mut self,
        inc: &AngularIncrement<T>,
        learn_scale: bool,
    ) -> (UnitQuaternion<T>, Matrix3<T>) {
        if self.coef.active.scale() {
            let s = &mut self.state;
            let gyro = GyroStep {
                dtheta: inc.dtheta,
                dt: inc.dt,
                covariance: inc.covariance,
                carries_gyro_bias: inc.carries_gyro_bias,
                learn: learn_scale,
            };
            return scaled_increment(
                &self.config,
                self.coef.active,
                &mut s.x,
                &mut s.p,
                &mut s.scale,
                gyro,
            );
        }
        let Some(mut x) = self.state.x else {
            return (UnitQuaternion::identity(), Matrix3::identity());
        };
        let dt = inc.dt;
        let active = self.coef.active;
        let p = &mut self.state.p;
        let correlation = self.config.triaid.map(|c| c.correlation);
        let turn = match (self.config.propagation, inc.endpoints, correlation) {
            (Propagation::Triaid, Some(e), Some(TriaidCorrelation::Exact)) => {
                let da = e.end_from_start();
                let step = so3::exp(&inc.dtheta);
                x.nav_from_body *= step;
                // dtheta' = dA dtheta - dA frame + delta_n; frame' = delta_n.
                let mut phi = Cov::<T>::identity();
                block_mut(&mut phi, ATT, ATT).copy_from(&da);
                block_mut(&mut phi, ATT, FRAME).copy_from(&(-da));
                block_mut(&mut phi, FRAME, FRAME).fill(T::zero());
                let mut pp = phi * *p * phi.transpose();
                let pn = e.end_covariance();
                for (r, c) in [(ATT, ATT), (ATT, FRAME), (FRAME, ATT), (FRAME, FRAME)] {
                    let mut v = block_mut(&mut pp, r, c);
                    v += pn;
                }
                // dtheta - frame has (almost) no tilt variance, so P is nearly singular; a
                // jitter of a thousand roundings keeps it positive definite in f32 (it is
                // negligible in f64).
                let jitter = T::default_epsilon() * T::lit(1e3) * pn.trace();
                for i in ATT.range() {
                    pp[(i, i)] += jitter;
                }
                *p = (pp + pp.transpose()) * T::lit(0.5);
                (step, da)
            }
            (Propagation::Triaid, _, _) => {
                // Independent (for comparison): white noise with the eq. 14 covariance.
                let step = so3::exp(&inc.dtheta);
                x.nav_from_body *= step;
                let phi = rot(&step).transpose();
                with_active!(active, A => kernels::rotate_attitude::<T, A>(p, &phi));
                let mut v = block_mut(p, ATT, ATT);
                v += inc.covariance;
                (step, phi)
            }
            (Propagation::Gyro, _, _) => {
                // White increments; with the gyro's bias, dtheta = (omega + b) dt: the bias
                // estimate is subtracted and the attitude error depends on the bias error.
                let coupling = if inc.carries_gyro_bias { dt } else { T::zero() };
                let dtheta = inc.dtheta - x.bias * coupling;
                let step = so3::exp(&dtheta);
                x.nav_from_body *= step;
                let phi = rot(&step).transpose();
                let mut noise = inc.covariance;
                add_rate_noise(&self.config, &mut noise, &dtheta, dt);
                with_active!(active, A => kernels::propagate_gyro::<T, A>(
                    &mut p.data.0,
                    &phi,
                    coupling,
                    &noise,
                ));
                let k2 = self.config.bias_random_walk * self.config.bias_random_walk * dt;
                for i in BIAS.range() {
                    p[(i, i)] += k2;
                }
                (step, phi)
            }
        };
        if active.anchor() {
            let rw = self.config.anchor_heading_random_walk;
            let c = ANCHOR.start;
            p[(c, c)] += rw * rw * dt;
        }
        kernels::bound_variances(&mut p.data.0);
        x.nav_from_body = UnitQuaternion::new_normalize(x.nav_from_body.into_inner());
        self.state.x = Some(x);
        turn
    }
}

/// [`Eskf::apply_increment`] with the gyro scale states (gyro propagation; `x` the nominal
/// state, `p` the covariance, `scale` the scale state): see [`gyro_scale::propagate`]. Out
/// of line and given only the parts it changes, so that the step without them is the code
/// it was before they existed.
#[cold]
#[inline(never)]
fn scaled_increment<T: Real>(
    config: &EskfConfig<T>,
    active: Active,
    x: &mut Option<Nominal<T>>,
    p: &mut Cov<T>,
    scale: &mut ScaleState<T>,
    inc: GyroStep<T>,
) -> (UnitQuaternion<T>, Matrix3<T>) {
    let Some(x) = x.as_mut() else {
        return (UnitQuaternion::identity(), Matrix3::identity());
    };
    let (step, phi) = gyro_scale::propagate(config, x.bias, p, scale, &inc);
    x.nav_from_body *= step;
    if active.anchor() {
        let rw = config.anchor_heading_random_walk;
        let c = ANCHOR.start;
        p[(c, c)] += rw * rw * inc.dt;
    }
    kernels::bound_variances(&mut p.data.0);
    x.nav_from_body = UnitQuaternion::new_normalize(x.nav_from_body.into_inner());
    (step, phi)
}
