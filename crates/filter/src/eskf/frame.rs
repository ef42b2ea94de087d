//! TRIAD frames as a measurement (with gyro propagation): the frame built from a sample, its
//! innovation `log(M̃ M̂ᵀ)` against the prediction `R̂ᵀ Ĉ` (the anchor `C` in the state), fused
//! whole or by its heading only, gathered over a period like the magnetometer's heading.

use nalgebra::{Matrix3, Vector3};
use triaid_measurement::{
    so3, ImuSample, IncrementSource, MeasurementError, ObservationFrame, Real,
};

use super::config::FrameComponents;
use super::gravity::{tangent_basis, NormDeviation};
use super::heading::HeadingMean;
use super::kernels::Jacobian;
use super::state::rot;
use super::update::Projection;
use super::{period_elapsed, Eskf};
use crate::presets::ACCEL_LOWPASS_TAU;
use crate::{FilterError, FusionOutcome, RejectReason};

/// The frames' running state: their heading innovations gathered since the last update (see
/// [`TriaidFusionConfig::period`](super::TriaidFusionConfig::period)), and what the reported
/// covariance takes from the fused frames where they are the only tilt reference (see
/// [`TriaidFusionConfig::report_acceleration`](super::TriaidFusionConfig::report_acceleration)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FrameState<T: Real> {
    pub mean: HeadingMean<T>,
    /// The raw accelerometer's relative norm deviation at the fused frames.
    pub accel_deviation: NormDeviation<T>,
    /// Time of the last fused frame, s.
    pub last_fused: Option<f64>,
    /// The last fused frame's accelerometer direction variance per axis, rad² (its `iso`,
    /// times the noise scale it was fused with).
    pub anchor_var: T,
}

impl<T: Real> FrameState<T> {
    pub fn new() -> Self {
        Self {
            mean: HeadingMean::new(),
            accel_deviation: NormDeviation::new(),
            last_fused: None,
            anchor_var: T::zero(),
        }
    }

    /// The tilt variance per axis the fused frames' linear acceleration adds to the reported
    /// covariance, given the estimate's `tilt_var` per axis (rad²; see
    /// [`TriaidFusionConfig::report_acceleration`](super::TriaidFusionConfig::report_acceleration)):
    /// `tilt_var` times the frames' variance beyond the one they were weighed with, over it.
    pub fn acceleration_variance(&self, tilt_var: T) -> T {
        if !(self.anchor_var > T::zero()) {
            return T::zero();
        }
        tilt_var * self.accel_deviation.beyond(self.anchor_var) / self.anchor_var
    }
}

/// The heading component of a TRIAD frame innovation `log(M̃ M̂ᵀ) = y` about the body-frame
/// `up`, and its marginal variance: the (0, 0) entry of `B P Bᵀ` for the basis `B` whose
/// first row is `upᵀ`; with `P` in the frame's axes and `upᵀ M = (up.s1, up.s2, up.s3)`, that
/// is `iso + extra (up.s1)² + 2 cross (up.s1) (up.s3)`, times `noise_scale`.
fn frame_heading<T: Real>(
    frame: &ObservationFrame<T>,
    y: &Vector3<T>,
    up: &Vector3<T>,
    noise_scale: T,
) -> (T, T) {
    let f = &frame.frame_covariance;
    let (u1, u3) = (
        up.dot(&frame.matrix.column(0)),
        up.dot(&frame.matrix.column(2)),
    );
    let var = (f.iso + f.extra * u1 * u1 + T::lit(2.0) * f.cross * u1 * u3) * noise_scale;
    (up.dot(y), var)
}

impl<T: Real, S: IncrementSource<T> + Clone> Eskf<T, S> {
    /// Fuses a TRIAD frame (built from this sample) against the prediction `R̂ᵀ Ĉ`.
    pub fn correct_frame(
        &mut self,
        frame: &ObservationFrame<T>,
        components: FrameComponents,
        noise_scale: T,
        gate: Option<T>,
    ) -> FusionOutcome<T> {
        let outcome = self.observe_frame(frame, components, noise_scale, gate);
        self.inject();
        outcome
    }

    /// The TRIAD frame of a sample, when TRIAID is configured and the sample has a fresh
    /// magnetometer value; a degenerate frame is `None` with its rejection (built first, so
    /// that a sample that cannot give a frame does not change the state).
    #[allow(clippy::type_complexity)]
    pub(super) fn build_frame(
        &self,
        sample: &ImuSample<T>,
    ) -> Result<(Option<ObservationFrame<T>>, Option<FusionOutcome<T>>), FilterError> {
        let (Some(c), Some(m)) = (&self.config.triaid, sample.mag) else {
            return Ok((None, None));
        };
        match ObservationFrame::from_vectors_with(
            &sample.accel,
            &m,
            &c.triad,
            self.coef.frame_min_sin2,
            sample.t,
        ) {
            Ok(f) => Ok((Some(f), None)),
            Err(MeasurementError::NearlyParallel { .. }) => Ok((
                None,
                Some(FusionOutcome::Rejected {
                    reason: RejectReason::Degenerate,
                    test_ratio: None,
                }),
            )),
            Err(e) => Err(e.into()),
        }
    }

    /// TRIAID as a measurement, with gyro propagation: the frame of this sample (if any)
    /// after a step `dt` (s), `mag_ok` the disturbance test of its magnetometer value,
    /// `external_acceleration` that of the gravity observation. (Growing the frame's
    /// accelerometer noise with the recent linear acceleration was tried: the estimate of
    /// that acceleration includes the tilt error, so a tilted estimate stops being
    /// corrected; on BROAD it ran away.)
    pub(super) fn update_frame(
        &mut self,
        sample: &ImuSample<T>,
        dt: f64,
        frame: Option<&ObservationFrame<T>>,
        mag_ok: Result<(), RejectReason>,
        external_acceleration: bool,
    ) {
        let Some(c) = self.config.triaid.as_ref().map(|c| {
            (
                c.max_accel_deviation,
                c.components,
                c.noise_scale,
                c.gate,
                c.period,
            )
        }) else {
            return;
        };
        let (max_accel_deviation, components, noise_scale, gate, period) = c;
        if components == FrameComponents::None {
            return;
        }
        // Heading-only frames are gathered over `period` (see `TriaidFusionConfig`).
        let gathered = components == FrameComponents::Heading && period > 0.0;
        if let Some(f) = frame {
            let accelerated = match (max_accel_deviation, self.state.gravity.accel_lp) {
                (Some(max), Some(lp)) => !(sample.accel.angle(&lp) <= max),
                _ => false,
            } || external_acceleration;
            let outcome = match mag_ok {
                Ok(()) if accelerated => Some(FusionOutcome::Rejected {
                    reason: RejectReason::ExternalAcceleration,
                    test_ratio: None,
                }),
                Ok(()) if gathered => match self.frame_innovation(f) {
                    Some((y, up)) => {
                        let (y, var) = frame_heading(f, &y, &up, noise_scale);
                        self.gather(y, var, &up, true, gate)
                    }
                    None => None,
                },
                Ok(()) => {
                    let outcome = self.observe_frame(f, components, noise_scale, gate);
                    // Followed only where it is reported.
                    let reported = self
                        .frames_only_tilt_reference()
                        .is_some_and(|c| c.report_acceleration);
                    if reported && matches!(outcome, FusionOutcome::Fused { .. }) {
                        self.follow_fused_frame(sample, f, noise_scale);
                    }
                    Some(outcome)
                }
                Err(reason) => Some(FusionOutcome::Rejected {
                    reason,
                    test_ratio: None,
                }),
            };
            self.status.triaid = outcome;
        }
        if gathered {
            let mean = &mut self.state.frame.mean;
            mean.time += dt;
            if period_elapsed(mean.time, dt, period) {
                if let Some((y, var)) = mean.take() {
                    let up = self.state.predicted_up();
                    self.status.triaid = Some(self.fuse_heading(y, var, &up, true, None));
                }
            }
        }
    }

    /// Follows a fused frame `f` of `sample`, weighed with `noise_scale`, for the reported
    /// covariance (see
    /// [`TriaidFusionConfig::report_acceleration`](super::TriaidFusionConfig::report_acceleration)).
    fn follow_fused_frame(
        &mut self,
        sample: &ImuSample<T>,
        f: &ObservationFrame<T>,
        noise_scale: T,
    ) {
        let g = self.state.gravity.magnitude;
        let fs = &mut self.state.frame;
        let elapsed = fs.last_fused.map_or(0.0, |t| sample.t - t);
        fs.last_fused = Some(sample.t);
        fs.anchor_var = f.frame_covariance.iso * noise_scale;
        if g > T::zero() {
            fs.accel_deviation
                .follow(&sample.accel, g, elapsed, ACCEL_LOWPASS_TAU);
        }
    }

    /// The innovation `log(M̃ M̂ᵀ)` of a TRIAD frame against the prediction `M̂ = R̂ᵀ Ĉ`, rad,
    /// body frame, and the body-frame up direction; `None` before initialisation.
    fn frame_innovation(&self, frame: &ObservationFrame<T>) -> Option<(Vector3<T>, Vector3<T>)> {
        let x = self.state.x.as_ref()?;
        let r_hat = rot(&x.nav_from_body);
        let predicted = r_hat.transpose() * x.nav_from_triad.into_inner();
        let y = so3::log_matrix(&(frame.matrix * predicted.transpose()));
        Some((y, r_hat.row(2).transpose()))
    }

    /// [`Self::correct_frame`] without the injection.
    fn observe_frame(
        &mut self,
        frame: &ObservationFrame<T>,
        components: FrameComponents,
        noise_scale: T,
        gate: Option<T>,
    ) -> FusionOutcome<T> {
        let Some((y, up)) = self.frame_innovation(frame) else {
            return FusionOutcome::Rejected {
                reason: RejectReason::Stale,
                test_ratio: None,
            };
        };
        // Express the innovation in the basis (up, e1, e2) of the predicted body frame: the
        // component about up is the magnetometer's (heading); it may only turn the estimate
        // about the vertical, like the heading observation, so a magnetic disturbance that
        // passes the tests still cannot tilt the estimate.
        if components == FrameComponents::Heading {
            let (y, var) = frame_heading(frame, &y, &up, noise_scale);
            return self.fuse_heading(y, var, &up, true, gate);
        }
        let (e1, e2) = tangent_basis(&up);
        let b = Matrix3::from_rows(&[up.transpose(), e1.transpose(), e2.transpose()]);
        let y = b * y;
        // H = B [-I at ATT, R̂ᵀ z at ANCHOR], and B R̂ᵀ z = B up = (1, 0, 0): the anchor's
        // heading enters the heading component only.
        let h = Jacobian {
            att: Some(-b),
            bias: None,
            anchor: Some(Vector3::x()),
            scale: None,
        };
        // B P Bᵀ, with P in its frame's axes: the frame seen in the basis B is B M.
        let r = frame.frame_covariance.in_body(&(b * frame.matrix)) * noise_scale;
        self.fuse(&y, &h, &r, gate, Projection::Heading(&up), T::one())
    }
}
