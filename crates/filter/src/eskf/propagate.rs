//! Propagation: the increment of a sample from the configured source, its checks, and the
//! nominal and covariance propagation (gyro increments with the bias subtracted; TRIAID
//! increments with the shared frame error in the state, or as independent for comparison).

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use triaid_measurement::{
    so3, AngularIncrement, ImuSample, IncrementSource, ObservationFrame, Real,
};

use super::config::{Propagation, TriaidCorrelation};
use super::kernels;
use super::state::{block_mut, rot, with_active, Cov, ANCHOR, ATT, BIAS, FRAME};
use super::Eskf;
use crate::{FilterError, FusionOutcome};
use triaid_measurement::MeasurementError;

/// An increment the filter can propagate with: positive duration, finite rotation.
fn check_increment<T: Real>(inc: &AngularIncrement<T>) -> Result<(), FilterError> {
    if !(inc.dt > T::zero()) || !inc.dtheta.iter().all(|v| v.is_finite()) {
        return Err(MeasurementError::NonFinite {
            field: triaid_measurement::SampleField::Gyro,
            t: inc.t,
        }
        .into());
    }
    Ok(())
}

impl<T: Real> Eskf<T> {
    /// Propagates with one angular increment from any [`IncrementSource`]: a gyro increment
    /// (`endpoints: None`, white noise; the bias estimate is subtracted), or a TRIAID
    /// increment (`endpoints: Some`, the shared frame error is handled exactly unless the
    /// configuration says independent; no bias is subtracted).
    pub fn predict(&mut self, inc: &AngularIncrement<T>) -> Result<(), FilterError> {
        if self.state.x.is_none() {
            return Err(FilterError::NotInitialised(
                "predict before the first sample",
            ));
        }
        check_increment(inc)?;
        self.apply_increment(inc);
        Ok(())
    }

    /// The increment that ends at this sample from the propagation source, checked; the
    /// source is only advanced when nothing failed. `frame` is the sample's TRIAD frame, if
    /// it has one: TRIAID skips a sample whose frame is degenerate (the next increment spans
    /// it). (Each source is pushed only when it propagates: the other is not used.)
    pub(super) fn next_increment(
        &mut self,
        sample: &ImuSample<T>,
        frame: Option<&ObservationFrame<T>>,
    ) -> Result<Option<AngularIncrement<T>>, FilterError> {
        let mut gyro_after = None;
        let mut triaid_after = None;
        let inc = match self.config.propagation {
            Propagation::Gyro => {
                let mut gyro = self.state.gyro;
                let inc = gyro.push(sample)?;
                gyro_after = Some(gyro);
                inc
            }
            Propagation::Triaid => {
                let mut triaid = self.state.triaid;
                let inc = match (frame.is_some(), triaid.as_mut()) {
                    (true, Some(src)) => src.push(sample)?,
                    _ => None,
                };
                triaid_after = Some(triaid);
                inc
            }
        };
        if let Some(inc) = &inc {
            check_increment(inc)?;
        }
        if let Some(g) = gyro_after {
            self.state.gyro = g;
        }
        if let Some(t) = triaid_after {
            self.state.triaid = t;
        }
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
        if let Some(inc) = inc {
            body_change = self.apply_increment(&inc);
            let fused = Some(FusionOutcome::Fused {
                innovation: Vector3::zeros(),
                innovation_variance: inc.covariance.diagonal(),
                test_ratio: T::zero(),
            });
            match self.config.propagation {
                Propagation::Gyro => self.status.gyro = fused,
                Propagation::Triaid => self.status.triaid = fused,
            }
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
    pub(super) fn apply_increment(
        &mut self,
        inc: &AngularIncrement<T>,
    ) -> (UnitQuaternion<T>, Matrix3<T>) {
        let Some(mut x) = self.state.x else {
            return (UnitQuaternion::identity(), Matrix3::identity());
        };
        let dt = inc.dt;
        let active = self.coef.active;
        let p = &mut self.state.p;
        let turn = match (inc.endpoints, self.config.triaid.map(|c| c.correlation)) {
            (Some(e), Some(TriaidCorrelation::Exact)) => {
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
            (Some(_), _) => {
                // Independent (for comparison): white noise with the eq. 14 covariance.
                let step = so3::exp(&inc.dtheta);
                x.nav_from_body *= step;
                let phi = rot(&step).transpose();
                with_active!(active, A => kernels::rotate_attitude::<T, A>(p, &phi));
                let mut v = block_mut(p, ATT, ATT);
                v += inc.covariance;
                (step, phi)
            }
            (None, _) => {
                let dtheta = inc.dtheta - x.bias * dt;
                let step = so3::exp(&dtheta);
                x.nav_from_body *= step;
                let phi = rot(&step).transpose();
                let mut noise = inc.covariance;
                if self.config.gyro_rate_noise > T::zero() && dt > T::zero() {
                    let r = self.config.gyro_rate_noise;
                    let v = r * r * dtheta.norm_squared() / dt;
                    for i in 0..3 {
                        noise[(i, i)] += v;
                    }
                }
                if self.config.gyro_scale_std > T::zero() {
                    let scale = self.config.gyro_scale_std * dtheta.norm();
                    for i in 0..3 {
                        noise[(i, i)] += scale * scale;
                    }
                }
                with_active!(active, A => kernels::propagate_gyro::<T, A>(&mut p.data.0, &phi, dt, &noise));
                let k2 = self.config.bias_random_walk * self.config.bias_random_walk * dt;
                for i in BIAS.range() {
                    p[(i, i)] += k2;
                }
                (step, phi)
            }
        };
        if active.has(ANCHOR) {
            let rw = self.config.anchor_heading_random_walk;
            let c = ANCHOR.start;
            p[(c, c)] += rw * rw * dt;
        }
        x.nav_from_body = UnitQuaternion::new_normalize(x.nav_from_body.into_inner());
        self.state.x = Some(x);
        turn
    }
}
