//! BROAD's attitude error metric: total, heading and inclination error per sample, and their
//! root mean square over the scored samples.
//!
//! With `q_est` and `q_true` both `nav_from_body` (ENU), the error quaternion is
//! `e = q_est * q_true⁻¹`, the rotation in the navigation frame that takes the true attitude
//! onto the estimate. It splits into a rotation about the vertical (heading) and one about a
//! horizontal axis (inclination):
//! - total error `2 acos|e_w|`,
//! - heading error `2 atan2(|e_z|, |e_w|)`,
//! - inclination error `2 acos(√(e_w² + e_z²))`, the angle between the true and the
//!   estimated "up" direction.
//!
//! The functions here evaluate the same angles through `atan2`, which keeps full precision for
//! small errors where `acos` loses half the digits.

use nalgebra::UnitQuaternion;
use serde::Serialize;
use triaid_measurement::Real;

/// The three error angles of one sample, rad, each in `[0, π]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AttitudeError {
    /// Rotation angle of the whole error, rad.
    pub total: f64,
    /// Angle of the error's rotation about the navigation frame's vertical (z, up), rad.
    pub heading: f64,
    /// Angle of the error's rotation about a horizontal axis (tilt error), rad.
    pub inclination: f64,
}

impl AttitudeError {
    /// The error of `estimate` against `truth` (both `nav_from_body`; either sign of either
    /// quaternion gives the same result).
    pub fn between<T: Real>(estimate: &UnitQuaternion<T>, truth: &UnitQuaternion<T>) -> Self {
        let e = to_f64(estimate) * to_f64(truth).conjugate();
        Self::of_error_quaternion(e.w, e.i, e.j, e.k)
    }

    /// The angles of the error quaternion `(w, x, y, z)` (need not be normalised, must be
    /// non-zero).
    pub fn of_error_quaternion(w: f64, x: f64, y: f64, z: f64) -> Self {
        let n = (w * w + x * x + y * y + z * z).sqrt();
        let (w, x, y, z) = ((w / n).abs(), x / n, y / n, z / n);
        let vertical = (w * w + z * z).sqrt();
        let horizontal = (x * x + y * y).sqrt();
        Self {
            total: 2.0 * (x * x + y * y + z * z).sqrt().atan2(w),
            heading: 2.0 * z.abs().atan2(w),
            inclination: 2.0 * horizontal.atan2(vertical),
        }
    }

    /// The same angles in degrees.
    pub fn to_degrees(self) -> Self {
        Self {
            total: self.total.to_degrees(),
            heading: self.heading.to_degrees(),
            inclination: self.inclination.to_degrees(),
        }
    }
}

/// The quaternion of `q` in `f64` (not renormalised).
pub fn to_f64<T: Real>(q: &UnitQuaternion<T>) -> nalgebra::Quaternion<f64> {
    nalgebra::Quaternion::new(q.w.to_f64(), q.i.to_f64(), q.j.to_f64(), q.k.to_f64())
}

/// Sums of squared errors, for the RMSE over the scored samples.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ErrorAccumulator {
    sum_total: f64,
    sum_heading: f64,
    sum_inclination: f64,
    count: u64,
}

impl ErrorAccumulator {
    /// An empty accumulator.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one sample's error.
    pub fn add(&mut self, e: &AttitudeError) {
        self.sum_total += e.total * e.total;
        self.sum_heading += e.heading * e.heading;
        self.sum_inclination += e.inclination * e.inclination;
        self.count += 1;
    }

    /// Number of samples added.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The RMSE of each angle, in degrees; `heading` is `None` when `uses_magnetometer` is
    /// false (heading is unobservable without a magnetometer, so such a filter is scored on
    /// inclination; its total error is still reported per file but left out of means).
    /// All NaN when no sample was added.
    pub fn scores(&self, uses_magnetometer: bool) -> Scores {
        let rms = |s: f64| {
            if self.count == 0 {
                f64::NAN
            } else {
                (s / self.count as f64).sqrt().to_degrees()
            }
        };
        Scores {
            total_rmse_deg: rms(self.sum_total),
            heading_rmse_deg: uses_magnetometer.then(|| rms(self.sum_heading)),
            inclination_rmse_deg: rms(self.sum_inclination),
            scored_samples: self.count,
        }
    }
}

/// The RMSEs of one run, degrees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Scores {
    /// RMSE of the total error, deg (for a filter without a magnetometer it includes the
    /// unobservable heading).
    pub total_rmse_deg: f64,
    /// RMSE of the heading error, deg; `None` for a filter without a magnetometer.
    pub heading_rmse_deg: Option<f64>,
    /// RMSE of the inclination error, deg.
    pub inclination_rmse_deg: f64,
    /// Number of samples scored (`moving`, finite truth, estimate present).
    pub scored_samples: u64,
}

/// Means of per-file scores, deg.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeanScores {
    /// Mean total RMSE, deg; `None` if some file was scored without heading.
    pub total_rmse_deg: Option<f64>,
    /// Mean heading RMSE, deg; `None` if some file was scored without heading.
    pub heading_rmse_deg: Option<f64>,
    /// Mean inclination RMSE, deg.
    pub inclination_rmse_deg: f64,
    /// Number of files averaged.
    pub files: usize,
}

/// Whether a record is scored: it lies in a movement phase (`moving` true, or no flag at all,
/// which means every sample is scored) and has a finite ground truth.
pub fn is_scored<T: Real>(truth: Option<&UnitQuaternion<T>>, moving: Option<bool>) -> bool {
    moving.unwrap_or(true) && truth.is_some_and(|q| q.coords.iter().all(|c| c.is_finite()))
}

/// Mean of per-file scores with equal weight per file (BROAD's way); `None` for no files.
/// Total and heading are `None` if any file has no heading score (a filter without a
/// magnetometer).
pub fn mean_scores<'a>(scores: impl IntoIterator<Item = &'a Scores>) -> Option<MeanScores> {
    let mut n = 0usize;
    let (mut total, mut heading, mut incl) = (Some(0.0), Some(0.0), 0.0);
    for s in scores {
        n += 1;
        heading = heading.zip(s.heading_rmse_deg).map(|(a, b)| a + b);
        total = total
            .filter(|_| s.heading_rmse_deg.is_some())
            .map(|a| a + s.total_rmse_deg);
        incl += s.inclination_rmse_deg;
    }
    (n > 0).then(|| {
        let k = n as f64;
        MeanScores {
            total_rmse_deg: total.map(|v| v / k),
            heading_rmse_deg: heading.map(|v| v / k),
            inclination_rmse_deg: incl / k,
            files: n,
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::Vector3;

    fn deg(e: AttitudeError) -> AttitudeError {
        e.to_degrees()
    }

    #[test]
    fn pure_heading() {
        let e = deg(AttitudeError::of_error_quaternion(
            15f64.to_radians().cos(),
            0.0,
            0.0,
            15f64.to_radians().sin(),
        ));
        assert_relative_eq!(e.total, 30.0, epsilon = 1e-12);
        assert_relative_eq!(e.heading, 30.0, epsilon = 1e-12);
        assert_relative_eq!(e.inclination, 0.0, epsilon = 1e-12);
    }

    #[test]
    fn pure_tilt() {
        // 20 deg about a horizontal axis halfway between x and y.
        let (c, s) = (10f64.to_radians().cos(), 10f64.to_radians().sin());
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let e = deg(AttitudeError::of_error_quaternion(c, s * h, s * h, 0.0));
        assert_relative_eq!(e.total, 20.0, epsilon = 1e-12);
        assert_relative_eq!(e.heading, 0.0, epsilon = 1e-12);
        assert_relative_eq!(e.inclination, 20.0, epsilon = 1e-12);
    }

    #[test]
    fn mixed_heading_then_tilt() {
        // e = Rz(30 deg) * Rx(20 deg) = (c15 c10, c15 s10, s15 s10, s15 c10):
        // e_w² + e_z² = c10², so inclination 20; heading 2 atan(s15/c15) = 30;
        // total 2 acos(c15 c10) = 35.9277... deg.
        let (c15, s15) = (15f64.to_radians().cos(), 15f64.to_radians().sin());
        let (c10, s10) = (10f64.to_radians().cos(), 10f64.to_radians().sin());
        let e = deg(AttitudeError::of_error_quaternion(
            c15 * c10,
            c15 * s10,
            s15 * s10,
            s15 * c10,
        ));
        let total = 2.0 * (c15 * c10).acos().to_degrees();
        assert_relative_eq!(e.total, total, epsilon = 1e-10);
        assert_relative_eq!(e.total, 35.927_72, epsilon = 1e-5);
        assert_relative_eq!(e.heading, 30.0, epsilon = 1e-10);
        assert_relative_eq!(e.inclination, 20.0, epsilon = 1e-10);
    }

    #[test]
    fn error_is_taken_in_the_nav_frame_and_ignores_signs() {
        let truth = UnitQuaternion::from_euler_angles(0.3, -0.7, 2.0);
        let err = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.25);
        let est = err * truth;
        let e = AttitudeError::between(&est, &truth);
        assert_relative_eq!(e.heading, 0.25, epsilon = 1e-12);
        assert_relative_eq!(e.inclination, 0.0, epsilon = 1e-12);
        let neg = UnitQuaternion::new_unchecked(-est.into_inner());
        let e2 = AttitudeError::between(&neg, &truth);
        assert_relative_eq!(e2.total, 0.25, epsilon = 1e-12);
        // The same error applied on the body side is not a pure heading error.
        let body_side = truth * err;
        assert!(AttitudeError::between(&body_side, &truth).inclination > 0.05);
    }

    #[test]
    fn small_errors_keep_precision() {
        let truth = UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3);
        let est = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 1e-9) * truth;
        let e = AttitudeError::between(&est, &truth);
        assert_relative_eq!(e.total, 1e-9, max_relative = 1e-6);
        assert_relative_eq!(e.inclination, 1e-9, max_relative = 1e-6);
    }

    #[test]
    fn rmse_and_means() {
        let mut acc = ErrorAccumulator::new();
        acc.add(&AttitudeError {
            total: 3f64.to_radians(),
            heading: 0.0,
            inclination: 3f64.to_radians(),
        });
        acc.add(&AttitudeError {
            total: 4f64.to_radians(),
            heading: 0.0,
            inclination: 4f64.to_radians(),
        });
        let s = acc.scores(true);
        assert_relative_eq!(s.total_rmse_deg, 12.5f64.sqrt(), epsilon = 1e-12);
        assert_eq!(s.heading_rmse_deg, Some(0.0));
        assert_eq!(acc.scores(false).heading_rmse_deg, None);
        let a = Scores {
            total_rmse_deg: 2.0,
            heading_rmse_deg: Some(1.0),
            inclination_rmse_deg: 1.0,
            scored_samples: 10,
        };
        let b = Scores {
            total_rmse_deg: 4.0,
            heading_rmse_deg: Some(3.0),
            inclination_rmse_deg: 2.0,
            scored_samples: 1000,
        };
        // Equal weight per file, whatever its length.
        let m = mean_scores([&a, &b]).unwrap();
        assert_eq!(m.total_rmse_deg, Some(3.0));
        assert_eq!(m.heading_rmse_deg, Some(2.0));
        assert_eq!(m.inclination_rmse_deg, 1.5);
        let c = Scores {
            heading_rmse_deg: None,
            ..b
        };
        let m = mean_scores([&a, &c]).unwrap();
        assert_eq!((m.total_rmse_deg, m.heading_rmse_deg), (None, None));
        assert!(mean_scores([]).is_none());
    }
}
