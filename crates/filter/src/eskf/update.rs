//! The update shared by every observation: fusing into the pending error estimate (the
//! Joseph kernel on the active states) and injecting the estimate once, at the end of a
//! sample, with the covariance reset.

use nalgebra::{Rotation3, SMatrix, SVector, UnitQuaternion, Vector3};
use triaid_measurement::{so3, IncrementSource, Real};

use super::heading::heading_row;
use super::kernels::{self, GainProjection, Jacobian};
use super::state::{with_active, StateVec, ANCHOR, ATT, BIAS, SCALE};
use super::Eskf;
use crate::FusionOutcome;

/// The part of the attitude an update may correct (see [`Eskf::fuse`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Projection<'a, T> {
    /// All of it (the optimal gain).
    Optimal,
    /// The heading only, about the body-frame up direction given.
    Heading(&'a Vector3<T>),
    /// The tilt only, about the predicted up direction.
    Tilt,
}

impl<T: Real, S: IncrementSource<T> + Clone> Eskf<T, S> {
    /// The Kalman update with innovation `y` (taken at the nominal state), Jacobian `h` and
    /// noise `r`, on the active states (see [`kernels::joseph_update`]), its gain restricted
    /// as `projection` asks; while the heading is kept apart (six-axis, or nothing observes
    /// it), every gain but a heading one is restricted to the tilt. While the gyro
    /// is faulted at this sample (clipped, frozen, missing), and while the gravity
    /// observation recovers from a fault or a timed-out rejection (see
    /// [`Eskf::gravity_after_gyro_fault`]), observations of the attitude leave the bias
    /// alone (the zero-rate update, which observes the bias itself, still fuses): the
    /// attitude error that the bridged increments leave (the rotation lost to clipping, a
    /// held rate's error) is not a bias, and learnt as one it turns the estimate after the
    /// fault (simulated: a 2 rad/s clip of 3 rad/s motion left 25-45 deg/s of bias, and the
    /// estimate drifted at rest; BROAD's faulted means move by under 0.07 deg). Otherwise
    /// the gain's bias rows are scaled by `bias_gain` (1 for the optimal gain; see
    /// [`GravityConfig::acceleration_weighted_bias`](super::GravityConfig::acceleration_weighted_bias)).
    /// The error estimate is accumulated in `pending`, not injected.
    pub(super) fn fuse<const M: usize>(
        &mut self,
        y: &SVector<T, M>,
        h: &Jacobian<T, M>,
        r: &SMatrix<T, M, M>,
        gate: Option<T>,
        projection: Projection<'_, T>,
        bias_gain: T,
    ) -> FusionOutcome<T> {
        // The rows of P beyond the active states are zero, so are those of U, K and V: the
        // arithmetic is done on the active states only, with sizes known at compile time.
        let tilt = self.heading_apart() || projection == Projection::Tilt;
        let bias_gain = if h.att.is_some() && self.bridged_error() {
            T::zero()
        } else {
            bias_gain
        };
        let s = &mut self.state;
        let tilt_up = tilt.then(|| s.predicted_up());
        let projection = match (projection, tilt_up.as_ref()) {
            (Projection::Heading(up), _) => GainProjection::Heading(up),
            (_, Some(up)) => GainProjection::Tilt(up),
            (_, None) => GainProjection::None,
        };
        // While the gyro is faulted the scale-factor states are held (see `ScaleState::held`).
        let hold_scale = s.scale.held;
        with_active!(self.coef.active, A => kernels::joseph_update::<T, A, M>(
            &mut s.p.data.0,
            &mut s.pending,
            y,
            h,
            r,
            gate,
            projection,
            hold_scale,
            bias_gain,
        ))
    }

    /// Injects the pending error estimate into the nominal state and resets the covariance.
    pub(super) fn inject(&mut self) {
        let apart = self.heading_apart();
        let s = &mut self.state;
        let dx = s.pending;
        s.pending = StateVec::zeros();
        let Some(mut x) = s.x else { return };
        if dx.iter().all(|v| *v == T::zero()) {
            return;
        }
        let anchor = self.coef.active.anchor();
        let dth = ATT.of(&dx);
        // Heading innovations gathered for a later update are relative to the prediction:
        // this correction moves it by `H dx` (`up . dth` for the magnetometer, `-up . dth +
        // dc` for the frames).
        let gathering =
            s.heading.mean.information > T::zero() || s.frame.mean.information > T::zero();
        if gathering || s.drift.open() {
            let up = s.predicted_up();
            // The drift test follows the heading the updates take out (see `gyro_drift`).
            s.drift.corrections += up.dot(&dth);
            let dc = if anchor { dx[ANCHOR.start] } else { T::zero() };
            if gathering {
                for (mean, frame) in [(&mut s.heading.mean, false), (&mut s.frame.mean, true)] {
                    let (att, anchor) = heading_row(&up, frame);
                    mean.shift(att.dot(&dth) + anchor * dc);
                }
            }
        }
        if let Some(v) = s.gyro.injected.as_mut() {
            *v += dth;
        }
        x.nav_from_body =
            UnitQuaternion::new_normalize((x.nav_from_body * so3::exp(&dth)).into_inner());
        let db = BIAS.of(&dx);
        x.bias += db;
        // Re-express the low-passed accelerometer as if it had been filtered with the new bias
        // (and scale).
        let g = &mut s.gravity;
        if let Some(lp) = g.accel_lp.as_mut() {
            *lp += g.accel_lp_bias * db;
        }
        if self.coef.active.scale() {
            let ds = SCALE.of(&dx);
            s.scale.estimate += ds;
            if let Some(lp) = g.accel_lp.as_mut() {
                *lp += s.scale.accel_lp * ds;
            }
        }
        if anchor {
            // C <- Rz(dc) C. A turn about the fixed nav vertical leaves the anchor's heading
            // error as it is: no reset term.
            let half_turn = so3::exp(&Vector3::new(T::zero(), T::zero(), dx[ANCHOR.start]));
            let (w, z) = (half_turn.w, half_turn.k);
            let (sin, cos) = (T::lit(2.0) * w * z, w * w - z * z);
            let mut c = x.nav_from_triad.into_inner();
            for col in 0..3 {
                let (c0, c1) = (c[(0, col)], c[(1, col)]);
                c[(0, col)] = cos * c0 - sin * c1;
                c[(1, col)] = sin * c0 + cos * c1;
            }
            x.nav_from_triad = Rotation3::from_matrix_unchecked(c);
        }
        if apart {
            // The heading part of the covariance joins the heading variance kept apart,
            // about the up direction it was taken about (see `six_axis.rs`).
            let up = s.predicted_up();
            s.heading_var += super::six_axis::drop_heading(&mut s.p, &up);
        }
        s.x = Some(x);
        // Reset Jacobian of the body-frame attitude error: G = I - [dth/2]x.
        let a = dth * T::lit(0.5);
        with_active!(self.coef.active, A => kernels::reset_attitude::<T, A>(&mut s.p.data.0, &a));
    }
}
