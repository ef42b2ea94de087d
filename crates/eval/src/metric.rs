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
//!
//! A filter that reports a covariance is checked against it too ([`ConsistencyAccumulator`]):
//! the mean over the scored samples of each squared error over the variance the filter
//! claimed for it, 1 for an honest filter.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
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
            consistency: None,
        }
    }
}

/// Whether the errors of one run match the covariance the filter reported: per scored sample,
/// squared error over claimed variance, averaged (see [`ConsistencyAccumulator`]). 1 is
/// honest; larger means the filter claims more accuracy than it has, smaller less.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Consistency {
    /// Mean of `e_h² / s_h` (heading error over heading variance); `None` for a filter without
    /// a magnetometer (heading is not scored). NaN when no sample was used.
    pub heading: Option<f64>,
    /// Mean of `e_i² / s_t` (inclination error over the variance of both tilt axes). NaN when
    /// no sample was used.
    pub inclination: f64,
    /// Scored samples with a covariance whose variances were usable (finite, > 0).
    pub samples: u64,
    /// Scored samples with a covariance whose variances were not (not finite, or not > 0).
    pub skipped: u64,
}

/// Sums of squared error over variance, for [`Consistency`].
///
/// The covariance `P` (rad²) is that of the body-frame attitude error
/// ([`AttitudeFilter::attitude_covariance`](triaid_filter::AttitudeFilter::attitude_covariance):
/// `q_true = q_est * Exp(δ)`). The metric's error is taken in the navigation frame, where it is
/// `-R_est δ` to first order; its vertical component, the heading error, has the variance
/// `s_h = up_bᵀ P up_b` with `up_b = q_est⁻¹ * z` the vertical in the body frame, and its
/// horizontal part, the tilt error, the variance `s_t = trace(P) - s_h` (both tilt axes
/// together: `E[e_i²] = s_t`). For an honest Gaussian filter `e_h² / s_h` is χ²(1) and
/// `e_i² / s_t` has mean 1, so the means of both are 1 to within their sampling error.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ConsistencyAccumulator {
    sum_heading: f64,
    sum_inclination: f64,
    count: u64,
    skipped: u64,
}

impl ConsistencyAccumulator {
    /// An empty accumulator.
    pub fn new() -> Self {
        Self::default()
    }

    /// The heading and tilt variances (rad²) that `covariance` (body-frame attitude error of
    /// `estimate`, `nav_from_body`) gives: `(s_h, s_t)`, see the type's documentation.
    pub fn variances(estimate: &UnitQuaternion<f64>, covariance: &Matrix3<f64>) -> (f64, f64) {
        let up_b = estimate.inverse_transform_vector(&Vector3::z());
        let s_h = up_b.dot(&(covariance * up_b));
        (s_h, covariance.trace() - s_h)
    }

    /// Adds one scored sample: its error `e` against the truth, its estimate and the
    /// covariance reported with it. `heading`: whether heading is scored (the filter uses the
    /// magnetometer); without it only the tilt variance must be usable. A sample whose
    /// variances are not finite or not > 0 is counted as skipped.
    pub fn add(
        &mut self,
        e: &AttitudeError,
        estimate: &UnitQuaternion<f64>,
        covariance: &Matrix3<f64>,
        heading: bool,
    ) {
        let (s_h, s_t) = Self::variances(estimate, covariance);
        let usable = |s: f64| s.is_finite() && s > 0.0;
        if !usable(s_t) || (heading && !usable(s_h)) {
            self.skipped += 1;
            return;
        }
        if heading {
            self.sum_heading += e.heading * e.heading / s_h;
        }
        self.sum_inclination += e.inclination * e.inclination / s_t;
        self.count += 1;
    }

    /// Number of samples used.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The means; `heading` as given to [`ConsistencyAccumulator::add`]. NaN means when no
    /// sample was used.
    pub fn consistency(&self, heading: bool) -> Consistency {
        let mean = |s: f64| {
            if self.count == 0 {
                f64::NAN
            } else {
                s / self.count as f64
            }
        };
        Consistency {
            heading: heading.then(|| mean(self.sum_heading)),
            inclination: mean(self.sum_inclination),
            samples: self.count,
            skipped: self.skipped,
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
    /// Whether the errors match the reported covariance; `None` for a filter that reported
    /// none (set by [`crate::run_filter`]; [`ErrorAccumulator::scores`] leaves it `None`).
    pub consistency: Option<Consistency>,
}

/// Mean and median over files of the per-file [`Consistency`] ratios (the ratios are
/// heavy-tailed, so the median says more about the typical file).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeanConsistency {
    /// Mean over files of the heading ratio; `None` if some file has none.
    pub heading_mean: Option<f64>,
    /// Median over files of the heading ratio; `None` if some file has none.
    pub heading_median: Option<f64>,
    /// Mean over files of the inclination ratio.
    pub inclination_mean: f64,
    /// Median over files of the inclination ratio.
    pub inclination_median: f64,
    /// Number of files averaged (those with a covariance).
    pub files: usize,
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
    /// Mean and median of the consistency ratios over the files that have them; `None` when
    /// no file has.
    pub consistency: Option<MeanConsistency>,
}

/// The median of `values` (the mean of the middle two for an even count); NaN if any value is
/// NaN or there is none.
pub fn median(values: &[f64]) -> f64 {
    if values.is_empty() || values.iter().any(|v| v.is_nan()) {
        return f64::NAN;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Mean and median over files of per-file consistencies (equal weight per file); `None` for
/// none. Heading is `None` if any file has no heading ratio.
pub fn mean_consistency<'a>(
    per_file: impl IntoIterator<Item = &'a Consistency>,
) -> Option<MeanConsistency> {
    let (mut heading, mut incl) = (Some(Vec::new()), Vec::new());
    for c in per_file {
        heading = heading.zip(c.heading).map(|(mut v, h)| {
            v.push(h);
            v
        });
        incl.push(c.inclination);
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    (!incl.is_empty()).then(|| MeanConsistency {
        heading_mean: heading.as_deref().map(mean),
        heading_median: heading.as_deref().map(median),
        inclination_mean: mean(&incl),
        inclination_median: median(&incl),
        files: incl.len(),
    })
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
    let mut consistency = Vec::new();
    for s in scores {
        n += 1;
        consistency.extend(s.consistency);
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
            consistency: mean_consistency(&consistency),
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
            consistency: None,
        };
        let b = Scores {
            total_rmse_deg: 4.0,
            heading_rmse_deg: Some(3.0),
            inclination_rmse_deg: 2.0,
            scored_samples: 1000,
            consistency: None,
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

    /// The variances the covariance gives: heading along the body-frame vertical, tilt the
    /// rest of the trace.
    #[test]
    fn heading_and_tilt_variances() {
        let p = Matrix3::new(4.0, 1.0, 0.5, 1.0, 9.0, -2.0, 0.5, -2.0, 16.0);
        // Level: up_b = z.
        let (s_h, s_t) = ConsistencyAccumulator::variances(&UnitQuaternion::identity(), &p);
        assert_relative_eq!(s_h, 16.0, epsilon = 1e-12);
        assert_relative_eq!(s_t, 13.0, epsilon = 1e-12);
        // Heading does not change up_b; a body rotated so that y points up takes P_yy.
        let yaw = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 1.0);
        assert_relative_eq!(
            ConsistencyAccumulator::variances(&yaw, &p).0,
            16.0,
            epsilon = 1e-12
        );
        let y_up = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);
        let (s_h, s_t) = ConsistencyAccumulator::variances(&y_up, &p);
        assert_relative_eq!(s_h, 9.0, epsilon = 1e-12);
        assert_relative_eq!(s_t, 20.0, epsilon = 1e-12);
    }

    #[test]
    fn consistency_means_and_medians_over_files() {
        let c = |heading: Option<f64>, inclination: f64| Consistency {
            heading,
            inclination,
            samples: 10,
            skipped: 0,
        };
        let files = [c(Some(1.0), 2.0), c(Some(2.0), 4.0), c(Some(9.0), 30.0)];
        let m = mean_consistency(&files).unwrap();
        assert_eq!(m.files, 3);
        assert_eq!((m.heading_mean, m.heading_median), (Some(4.0), Some(2.0)));
        assert_eq!((m.inclination_mean, m.inclination_median), (12.0, 4.0));
        // Even count: the middle two's mean; a file without heading: no heading figures.
        let m = mean_consistency(&[files[0], files[1], c(None, 6.0), files[2]]).unwrap();
        assert_eq!((m.heading_mean, m.heading_median), (None, None));
        assert_eq!((m.inclination_mean, m.inclination_median), (10.5, 5.0));
        assert!(mean_consistency(&[]).is_none());
        assert!(median(&[1.0, f64::NAN, 2.0]).is_nan());
        // Through mean_scores: files without consistency are left out of its means.
        let s = |consistency| Scores {
            total_rmse_deg: 1.0,
            heading_rmse_deg: Some(1.0),
            inclination_rmse_deg: 1.0,
            scored_samples: 10,
            consistency,
        };
        let m = mean_scores(&[s(Some(files[0])), s(None), s(Some(files[2]))]).unwrap();
        let mc = m.consistency.unwrap();
        assert_eq!((m.files, mc.files), (3, 2));
        assert_eq!(mc.inclination_mean, 16.0);
        assert!(mean_scores(&[s(None)]).unwrap().consistency.is_none());
    }
}
