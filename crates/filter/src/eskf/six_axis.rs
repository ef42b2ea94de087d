//! The ESKF without a magnetometer (6-axis): the start from the accelerometer's tilt and a
//! configured heading, the heading kept apart from the covariance while nothing observes it,
//! and the re-anchoring of the heading on the first fresh magnetometer value.
//!
//! The heading error of a 6-axis filter is unobservable and large (at the start,
//! [`EskfConfig::initial_heading_std`](super::EskfConfig::initial_heading_std), a heading
//! spread over the circle). Carried in the body-frame covariance it would not stay apart
//! from the tilt: each injection of a tilt correction `dθ` turns the estimate's up direction
//! by `dθ` but the covariance's heading direction by `dθ / 2` (the first-order reset), and
//! a few radians² of heading variance leaking through such an angle outweigh the tilt
//! variance (about 1e-5 rad²). So the heading variance is kept as a scalar about the
//! estimate's up direction, apart from the covariance:
//! - at each injection, before the reset, the covariance's heading part (the attitude error
//!   along the predicted up, which the propagation and its noise add between injections) is
//!   moved into that scalar: `P <- T P Tᵀ`, `T = I - up upᵀ` on the attitude rows (dropping
//!   the heading's correlations, with the bias among them: nothing uses them);
//! - every update's gain is projected on the tilt (no attitude correction along up), so that
//!   no tilt or rate information shrinks the heading variance or turns the estimate about the
//!   vertical (the Joseph form keeps the covariance right for that gain);
//! - [`AttitudeFilter::attitude_covariance`](crate::AttitudeFilter::attitude_covariance)
//!   gives the covariance's attitude block with the heading variance along up added back.
//!
//! The gyro bias stays in the state on all three axes: its component along the current
//! vertical is not observed by the gravity observation (it only turns the heading), but by
//! the zero-rate updates at rest and, once the body has turned that axis away from the
//! vertical, by the tilt it then causes; the gain's tilt projection leaves the bias part of
//! the gain as the correlations give it.
//!
//! A fresh magnetometer value that reaches a 6-axis filter that may use it
//! ([`MagnetometerUse::Auto`](super::MagnetometerUse::Auto)) re-anchors the heading by a
//! reset, not by a linearised update across an error of any size: the estimate is turned
//! about the nav vertical so that the measured horizontal field points to magnetic north
//! (the tilt is kept), the heading variance becomes that of the initial TRIAD of that sample
//! plus the reference heading's, and the TRIAD anchor and the field reference start from
//! that sample, as at a TRIAD start.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use triaid_measurement::{ImuSample, IncrementSource, Real};

use super::heading::{MagGate, MIN_HORIZONTAL_FRACTION};
use super::state::{block, block_mut, rot, Cov, Nominal, State, ANCHOR, ATT, BIAS, N};
use super::{gravity, Eskf};
use crate::common::initial_triad;
use crate::{FilterError, FusionOutcome};

/// Removes the heading part from `p`: `P <- T P Tᵀ` with `T = I - up upᵀ` on the attitude
/// rows (`up` the body-frame up direction, unit); returns the variance removed, rad²
/// (`upᵀ P_att up`, at least 0).
pub(super) fn drop_heading<T: Real>(p: &mut Cov<T>, up: &Vector3<T>) -> T {
    let pa: Matrix3<T> = block(p, ATT, ATT).into_owned();
    let pu = pa * up;
    let var = up.dot(&pu);
    for j in 0..N {
        if ATT.contains(j) {
            continue;
        }
        let c: Vector3<T> = p.fixed_view::<3, 1>(ATT.start, j).into_owned();
        let c = c - up * up.dot(&c);
        for r in 0..3 {
            p[(ATT.start + r, j)] = c[r];
            p[(j, ATT.start + r)] = c[r];
        }
    }
    let projected = pa - up * pu.transpose() - pu * up.transpose() + up * up.transpose() * var;
    let half = T::lit(0.5);
    block_mut(p, ATT, ATT).copy_from(&((projected + projected.transpose()) * half));
    var.max(T::zero())
}

/// The ZYX (aerospace) yaw of `nav_from_body`, rad: the angle about nav `z` from east to the
/// horizontal projection of the body `x` axis.
fn yaw<T: Real>(q: &UnitQuaternion<T>) -> T {
    let (w, x, y, z) = (q.w, q.i, q.j, q.k);
    let two = T::lit(2.0);
    (two * (w * z + x * y)).atan2(T::one() - two * (y * y + z * z))
}

impl<T: Real, S: IncrementSource<T> + Clone> Eskf<T, S> {
    /// Whether the filter runs 6-axis: started without a magnetometer, and no fresh value
    /// has anchored its heading since (its heading is then the configured
    /// [`initial_heading`](super::EskfConfig::initial_heading) carried by the gyro).
    pub fn six_axis(&self) -> bool {
        self.state.x.is_some() && self.state.six_axis
    }

    /// Whether the heading variance is kept out of the covariance and every gain but a
    /// heading one restricted to the tilt: while 6-axis, and whenever nothing observes the
    /// heading (neither the heading observation nor the TRIAD frames are configured, so that
    /// after a TRIAD start no tilt information turns it).
    pub(super) fn heading_apart(&self) -> bool {
        self.state.six_axis || !self.mag_wanted()
    }

    /// Whether a gyro fault's bridged error is in the attitude: while the gyro is faulted at
    /// this sample, and while the gravity observation recovers after a fault (see
    /// [`Eskf::gravity_after_gyro_fault`]). Attitude observations then leave the bias alone,
    /// and the gravity observation keeps its optimal gain.
    pub(super) fn bridged_error(&self) -> bool {
        self.status.gyro_health.is_faulted() || self.state.gravity.recovering
    }

    /// Initialises 6-axis from one sample: tilt from the accelerometer (its direction noise
    /// per tilt axis), heading [`initial_heading`](super::EskfConfig::initial_heading) with
    /// [`initial_heading_std`](super::EskfConfig::initial_heading_std); any magnetometer
    /// value is ignored. Any previous state is replaced.
    pub fn initialise_tilt(&mut self, sample: &ImuSample<T>) -> Result<(), FilterError> {
        sample.check_all()?;
        let norm = sample.check_accel()?;
        let up = sample.accel / norm;
        // The shortest turn of the body's up onto nav z (half a turn about x when upside
        // down), then about nav z to the configured yaw.
        let tilt = UnitQuaternion::rotation_between(&up, &Vector3::z()).unwrap_or_else(|| {
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), T::lit(core::f64::consts::PI))
        });
        let turn = self.config.initial_heading - yaw(&tilt);
        let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), turn) * tilt;
        let mut source = self.state.source.clone();
        source.reset();
        source.push(sample)?;
        let mut p = Cov::zeros();
        let sa = self.config.init.accel_noise.angular_std(norm);
        let moving = self.start_acceleration_variance(&sample.accel, sa);
        let tilt_cov = (Matrix3::identity() - up * up.transpose()) * (sa * sa + moving);
        block_mut(&mut p, ATT, ATT).copy_from(&tilt_cov);
        let sb = self.config.initial_bias_std;
        block_mut(&mut p, BIAS, BIAS).copy_from(&Matrix3::from_diagonal_element(sb * sb));
        if let Some(g) = &self.config.gyro_scale {
            g.set_prior(&mut p);
        }
        super::kernels::bound_variances(&mut p.data.0);
        let mut state = State::new(source);
        state.x = Some(Nominal {
            nav_from_body: q,
            bias: Vector3::zeros(),
            nav_from_triad: Rotation3::identity(),
        });
        state.p = p;
        state.gravity = gravity::GravityState::started(&sample.accel);
        state.last_t = Some(sample.t);
        state.six_axis = true;
        let sh = self.config.initial_heading_std;
        state.heading_var = sh * sh;
        self.state = state;
        Ok(())
    }

    /// Whether a magnetometer value would be used at all (by the heading observation or the
    /// TRIAD frames).
    pub(super) fn mag_wanted(&self) -> bool {
        self.config.heading.is_some() || self.config.triaid.is_some()
    }

    /// Re-anchors the heading of a 6-axis filter on the fresh magnetometer value of `sample`
    /// (after the sample's 6-axis step; see the module documentation); whether it did. Leaves
    /// the filter 6-axis when the value cannot give a heading (degenerate geometry), to try
    /// the next.
    pub(super) fn reanchor(&mut self, sample: &ImuSample<T>) -> bool {
        let (Some(mag), Some(mut x)) = (sample.mag, self.state.x) else {
            return false;
        };
        let triad_cfg = self.config.triaid.map_or(self.config.init, |c| c.triad);
        let Ok(init) = initial_triad(sample, &triad_cfg, self.config.declination) else {
            return false;
        };
        let h_nav = x.nav_from_body.transform_vector(&mag);
        let hor2 = h_nav.x * h_nav.x + h_nav.y * h_nav.y;
        let min_hor = mag.norm() * T::lit(MIN_HORIZONTAL_FRACTION);
        if !(hor2 > min_hor * min_hor) {
            return false;
        }
        // The turn about nav z from the measured horizontal field to magnetic north.
        let (nx, ny) = self.coef.north;
        let y = (h_nav.x * ny - h_nav.y * nx).atan2(h_nav.x * nx + h_nav.y * ny);
        x.nav_from_body = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), y) * x.nav_from_body;
        let r = rot(&x.nav_from_body);
        let up: Vector3<T> = r.row(2).transpose();
        // As at a TRIAD start: the frame's heading variance and the reference heading's,
        // shared with the anchor.
        let sc2 = self.anchor_variance_in_state();
        let s = &mut self.state;
        drop_heading(&mut s.p, &up);
        let var = up.dot(&(init.covariance * up)) + sc2;
        let pa = block(&s.p, ATT, ATT) + up * up.transpose() * var;
        block_mut(&mut s.p, ATT, ATT).copy_from(&pa);
        if self.coef.active.anchor() {
            x.nav_from_triad =
                Rotation3::from_matrix_unchecked(rot(&init.nav_from_body) * init.frame.matrix);
            let c = ANCHOR.start;
            for j in 0..N {
                s.p[(c, j)] = T::zero();
                s.p[(j, c)] = T::zero();
            }
            block_mut(&mut s.p, ATT, ANCHOR).copy_from(&(up * sc2));
            block_mut(&mut s.p, ANCHOR, ATT).copy_from(&(up * sc2).transpose());
            s.p[(c, c)] = sc2;
        }
        let gate = MagGate::seeded(&self.config.mag_disturbance, sample.t, &mag, &sample.accel);
        s.heading.gate = gate;
        s.heading.mean = super::heading::HeadingMean::new();
        s.frame.mean = super::heading::HeadingMean::new();
        s.x = Some(x);
        s.six_axis = false;
        s.heading_var = T::zero();
        self.status.heading = Some(FusionOutcome::Fused {
            innovation: Vector3::new(y, T::zero(), T::zero()),
            innovation_variance: Vector3::new(var, T::zero(), T::zero()),
            test_ratio: T::zero(),
        });
        true
    }
}
