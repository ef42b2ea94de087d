//! TRIAD (Zhu et al. 2018, eqs. 5-7) and its error covariance (eq. 15, corrected).

use nalgebra::{Matrix3, Rotation3, Unit, UnitQuaternion, Vector3};

use crate::sample::check_direction;
use crate::{
    AttitudeObservation, AttitudeObserver, ImuSample, MeasurementError, Real, SampleField,
    VectorNoise,
};

/// Which vector TRIAD trusts fully (its direction is matched exactly; the other vector only
/// fixes the rotation about it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum Anchor {
    /// The accelerometer: tilt stays clean under magnetic disturbance (the default).
    #[default]
    Accelerometer,
    /// The magnetometer, as in the paper (`W_1` is the magnetometer there).
    Magnetometer,
}

/// Reference directions in the navigation frame (ENU).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct References<T: Real> {
    /// Direction of the specific force at rest, nav frame (ENU: `+z`, up).
    pub up: Unit<Vector3<T>>,
    /// Direction of the Earth's magnetic field, nav frame.
    pub field: Unit<Vector3<T>>,
}

impl<T: Real> References<T> {
    /// Up along `+z` and a field of the given inclination (dip, rad, positive when the field
    /// points down, as in the northern hemisphere) and declination (rad, positive east of
    /// north). With zero declination, `+y` is magnetic north.
    pub fn from_inclination_declination(inclination: T, declination: T) -> Self {
        let (si, ci) = inclination.sin_cos();
        let (sd, cd) = declination.sin_cos();
        Self {
            up: Vector3::z_axis(),
            field: Unit::new_unchecked(Vector3::new(ci * sd, ci * cd, -si)),
        }
    }

    /// Up along `+z` and the field along `field_enu` (any non-zero length and unit).
    pub fn from_field(field_enu: Vector3<T>) -> Result<Self, MeasurementError> {
        let n = check_direction(&field_enu, SampleField::Mag, 0.0).map_err(|_| {
            MeasurementError::InvalidConfig {
                field: "reference field",
                reason: "must be finite and non-zero",
            }
        })?;
        Ok(Self {
            up: Vector3::z_axis(),
            field: Unit::new_unchecked(field_enu / n),
        })
    }
}

/// Configuration of TRIAD.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields, default))]
pub struct TriadConfig<T> {
    /// Which vector is the anchor. Default: the accelerometer.
    pub anchor: Anchor,
    /// Smallest accepted angle between accelerometer and magnetometer (or its supplement),
    /// rad. Below it the frame is ill-conditioned and an error is returned. Default 5 deg.
    pub min_angle: T,
    /// Accelerometer noise, m/s². Default: 0.03 m/s² std (about 3 mg, the ADXL345 at 100 Hz),
    /// 3.9 mg quantisation.
    pub accel_noise: VectorNoise<T>,
    /// Magnetometer noise, in the magnetometer's units. Default: 0.2 µT std, 0.227 µT
    /// quantisation (HMC5883L at gain 4).
    pub mag_noise: VectorNoise<T>,
}

impl<T: Real> Default for TriadConfig<T> {
    fn default() -> Self {
        Self {
            anchor: Anchor::Accelerometer,
            min_angle: T::lit(5f64.to_radians()),
            accel_noise: VectorNoise {
                noise_std: T::lit(0.03),
                quantisation_step: Some(T::lit(0.0039 * 9.80665)),
            },
            mag_noise: VectorNoise {
                noise_std: T::lit(0.2),
                quantisation_step: Some(T::lit(0.227)),
            },
        }
    }
}

impl<T: Real> TriadConfig<T> {
    /// `sin²(min_angle)`, the threshold on `|w1 x w2|²` below which a frame is refused.
    pub fn min_sin2(&self) -> T {
        let s = self.min_angle.sin();
        s * s
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), MeasurementError> {
        if !(self.min_angle.is_finite()
            && self.min_angle > T::zero()
            && self.min_angle < T::frac_pi_2())
        {
            return Err(MeasurementError::InvalidConfig {
                field: "min_angle",
                reason: "must lie in (0, pi/2) rad",
            });
        }
        self.accel_noise.validate("accel_noise")?;
        self.mag_noise.validate("mag_noise")
    }
}

/// The orthonormal TRIAD frame built from two body-frame vectors, with its error covariance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObservationFrame<T: Real> {
    /// `M_obs = [s1 s2 s3]` (columns): `s1 = w1`, `s2 = unit(w1 x w2)`, `s3 = s1 x s2`, with
    /// `w1` the anchor. It is `body_from_triad`, the triad frame seen in body axes.
    pub matrix: Matrix3<T>,
    /// Covariance of the frame's error in the frame's own axes, where it is sparse;
    /// [`covariance`](Self::covariance) gives it in the body frame.
    pub frame_covariance: FrameCovariance<T>,
}

/// The TRIAD covariance expressed in the axes `(s1, s2, s3)` of its own frame, rad².
///
/// There `w1 = s1` and `w2 = cos(a) s1 - sin(a) s3` (`a` the angle between them), so eq. 15
/// has only three distinct entries: `P_f = iso I + extra e1 e1ᵀ + cross (e1 e3ᵀ + e3 e1ᵀ)`.
/// In the body frame `P = M P_f Mᵀ = iso I + extra s1 s1ᵀ + cross (s1 s3ᵀ + s3 s1ᵀ)` (as
/// `M Mᵀ = I`), and a frame error carried into another frame by the measured rotation
/// between the two frames, `dA P dAᵀ` with `dA = M_n M_{n-1}ᵀ`, is `M_n P_f Mₙᵀ`: the
/// eq. 14 covariance of a TRIAID increment is the sum of the two `P_f` seen through `M_n`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameCovariance<T> {
    /// `sigma1²`, the isotropic part, rad².
    pub iso: T,
    /// `(2 sigma1² cos² a + sigma2² - sigma1²) / sin² a`, added along the anchor `s1`, rad².
    pub extra: T,
    /// `-sigma1² cos a / sin a`, the `s1`-`s3` coupling, rad².
    pub cross: T,
}

impl<T: Real> FrameCovariance<T> {
    /// The body-frame matrix for a frame `m = [s1 s2 s3]`.
    ///
    /// Entry by entry, `iso [i = j] + extra s1_i s1_j + cross (s1_i s3_j + s1_j s3_i)`: the
    /// six distinct entries are computed once and mirrored, so the result is exactly
    /// symmetric.
    #[inline(always)]
    pub fn in_body(&self, m: &Matrix3<T>) -> Matrix3<T> {
        let s1 = [m[(0, 0)], m[(1, 0)], m[(2, 0)]];
        let s3 = [m[(0, 2)], m[(1, 2)], m[(2, 2)]];
        let (a, c) = self.parts(&s1, &s3, 0, 0);
        let d0 = self.iso + a + c;
        let (a, c) = self.parts(&s1, &s3, 1, 1);
        let d1 = self.iso + a + c;
        let (a, c) = self.parts(&s1, &s3, 2, 2);
        let d2 = self.iso + a + c;
        let (a, c) = self.parts(&s1, &s3, 0, 1);
        let e01 = a + c;
        let (a, c) = self.parts(&s1, &s3, 0, 2);
        let e02 = a + c;
        let (a, c) = self.parts(&s1, &s3, 1, 2);
        let e12 = a + c;
        Matrix3::new(d0, e01, e02, e01, d1, e12, e02, e12, d2)
    }

    /// Entry `(i, j)` of `extra s1 s1ᵀ` and of `cross (s1 s3ᵀ + s3 s1ᵀ)`.
    #[inline(always)]
    fn parts(&self, s1: &[T; 3], s3: &[T; 3], i: usize, j: usize) -> (T, T) {
        (
            s1[i] * s1[j] * self.extra,
            (s1[i] * s3[j] + s1[j] * s3[i]) * self.cross,
        )
    }

    /// The entry-wise sum (the covariance of the sum of two independent errors expressed in
    /// the same frame axes).
    #[inline]
    pub fn plus(&self, other: &Self) -> Self {
        Self {
            iso: self.iso + other.iso,
            extra: self.extra + other.extra,
            cross: self.cross + other.cross,
        }
    }
}

impl<T: Real> ObservationFrame<T> {
    /// Covariance of the frame's body-frame error, rad² (eq. 15 with `|w1 x w2|²`).
    #[inline]
    pub fn covariance(&self) -> Matrix3<T> {
        self.frame_covariance.in_body(&self.matrix)
    }

    /// Builds the frame from the accelerometer and magnetometer of one sample.
    ///
    /// `t` is only used in error messages.
    pub fn from_vectors(
        accel: &Vector3<T>,
        mag: &Vector3<T>,
        config: &TriadConfig<T>,
        t: f64,
    ) -> Result<Self, MeasurementError> {
        Self::from_vectors_with(accel, mag, config, config.min_sin2(), t)
    }

    /// As [`from_vectors`](Self::from_vectors), with `sin²(config.min_angle)` precomputed
    /// ([`TriadConfig::min_sin2`]) so that a per-sample caller does not evaluate a sine.
    #[inline(always)]
    pub fn from_vectors_with(
        accel: &Vector3<T>,
        mag: &Vector3<T>,
        config: &TriadConfig<T>,
        min_sin2: T,
        t: f64,
    ) -> Result<Self, MeasurementError> {
        let na = check_direction(accel, SampleField::Accel, t)?;
        let nm = check_direction(mag, SampleField::Mag, t)?;
        // One division per vector, then products (the per-sample path).
        let (ia, im) = (T::one() / na, T::one() / nm);
        let a = accel * ia;
        let m = mag * im;
        // Angular variances sigma² = axis variance / |v|², no square roots needed.
        let va = config.accel_noise.axis_variance() * ia * ia;
        let vm = config.mag_noise.axis_variance() * im * im;
        // A vector no longer than its noise's standard deviation has no direction to speak
        // of (and its variance, far beyond a radian squared, would swamp every covariance it
        // enters, in f32 beyond its digits).
        for (v, field) in [(va, SampleField::Accel), (vm, SampleField::Mag)] {
            if !(v < T::one()) {
                return Err(MeasurementError::OutOfRange {
                    field,
                    t,
                    reason: "its length is within its noise (no direction)",
                });
            }
        }
        let (w1, w2, v1, v2) = match config.anchor {
            Anchor::Accelerometer => (a, m, va, vm),
            Anchor::Magnetometer => (m, a, vm, va),
        };
        let c = w1.cross(&w2);
        let sin2 = c.norm_squared();
        if !(sin2 >= min_sin2) {
            let angle = sin2.sqrt().min(T::one()).asin().to_f64();
            return Err(MeasurementError::NearlyParallel {
                t,
                angle_deg: angle.to_degrees(),
                min_angle_deg: config.min_angle.to_f64().to_degrees(),
            });
        }
        let inv_sin = T::one() / sin2.sqrt();
        let r2 = c * inv_sin;
        let r3 = w1.cross(&r2);
        let cos = w1.dot(&w2);
        let frame_covariance = FrameCovariance {
            iso: v1,
            extra: (T::lit(2.0) * v1 * cos * cos + v2 - v1) * (inv_sin * inv_sin),
            cross: -(v1 * cos) * inv_sin,
        };
        Ok(Self {
            matrix: Matrix3::from_columns(&[w1, r2, r3]),
            frame_covariance,
        })
    }
}

/// The TRIAD error covariance (Shuster and Oh; the paper's eq. 15 with its denominator
/// corrected to `|w1 x w2|²`), body frame, rad²:
///
/// `P = s1² I + (1/|w1 x w2|²) [ s1² (w1.w2)(w1 w2ᵀ + w2 w1ᵀ) + (s2² - s1²) w1 w1ᵀ ]`
///
/// `w1` (anchor) and `w2` are unit vectors in the body frame; `sigma1` and `sigma2` are their
/// angular noise standard deviations per perpendicular axis, rad. The paper prints
/// `|w1 + w2|²` in the denominator: that cannot be right (it would stay finite for
/// anti-parallel vectors, where TRIAD is undefined), and a Monte-Carlo test in this crate
/// confirms the cross-product form.
pub fn triad_covariance<T: Real>(
    w1: &Unit<Vector3<T>>,
    w2: &Unit<Vector3<T>>,
    sigma1: T,
    sigma2: T,
) -> Matrix3<T> {
    let v1 = sigma1 * sigma1;
    let v2 = sigma2 * sigma2;
    let dot = w1.dot(w2);
    let k = T::one() / w1.cross(w2).norm_squared();
    let sym = w1.as_ref() * w2.transpose();
    let sym = sym + sym.transpose();
    Matrix3::from_diagonal_element(v1)
        + (sym * (v1 * dot) + w1.as_ref() * w1.transpose() * (v2 - v1)) * k
}

/// The result of TRIAD for one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TriadSolution<T: Real> {
    /// Orientation, body to nav (`M_ref * M_obsᵀ`).
    pub nav_from_body: UnitQuaternion<T>,
    /// Covariance of the body-frame attitude error, rad².
    pub covariance: Matrix3<T>,
}

/// TRIAD attitude determination from the accelerometer and magnetometer (eqs. 5-7):
/// `body_from_nav = M_obs * M_refᵀ`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Triad<T: Real> {
    config: TriadConfig<T>,
    references: References<T>,
    /// `M_ref = [r1 r2 r3]`, nav frame, precomputed.
    m_ref: Matrix3<T>,
    /// `sin²(config.min_angle)`, precomputed.
    min_sin2: T,
}

impl<T: Real> Triad<T> {
    /// Creates a TRIAD solver; fails if the configuration is invalid or the references are
    /// closer to parallel than `config.min_angle`.
    pub fn new(
        config: TriadConfig<T>,
        references: References<T>,
    ) -> Result<Self, MeasurementError> {
        config.validate()?;
        let (v1, v2) = match config.anchor {
            Anchor::Accelerometer => (references.up, references.field),
            Anchor::Magnetometer => (references.field, references.up),
        };
        // The reference frame is built like an observation frame, with zero noise.
        let noiseless = TriadConfig {
            accel_noise: VectorNoise::white(T::zero()),
            mag_noise: VectorNoise::white(T::zero()),
            anchor: Anchor::Accelerometer,
            ..config
        };
        let m_ref = ObservationFrame::from_vectors(&v1, &v2, &noiseless, 0.0)
            .map_err(|_| MeasurementError::InvalidConfig {
                field: "references",
                reason: "up and field are (nearly) parallel",
            })?
            .matrix;
        Ok(Self {
            min_sin2: config.min_sin2(),
            config,
            references,
            m_ref,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &TriadConfig<T> {
        &self.config
    }

    /// The reference directions.
    pub fn references(&self) -> &References<T> {
        &self.references
    }

    /// TRIAD from one accelerometer and one magnetometer vector (body frame).
    pub fn solve(
        &self,
        accel: &Vector3<T>,
        mag: &Vector3<T>,
        t: f64,
    ) -> Result<TriadSolution<T>, MeasurementError> {
        let frame =
            ObservationFrame::from_vectors_with(accel, mag, &self.config, self.min_sin2, t)?;
        Ok(self.solve_frame(&frame))
    }

    /// TRIAD from an already built observation frame.
    pub fn solve_frame(&self, frame: &ObservationFrame<T>) -> TriadSolution<T> {
        let nav_from_body = self.m_ref * frame.matrix.transpose();
        TriadSolution {
            nav_from_body: UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
                nav_from_body,
            )),
            covariance: frame.covariance(),
        }
    }
}

impl<T: Real> AttitudeObserver<T> for Triad<T> {
    fn observe(&self, sample: &ImuSample<T>) -> Result<AttitudeObservation<T>, MeasurementError> {
        sample.check_time()?;
        let mag = sample
            .mag
            .ok_or(MeasurementError::MissingMagnetometer { t: sample.t })?;
        let s = self.solve(&sample.accel, &mag, sample.t)?;
        Ok(AttitudeObservation {
            t: sample.t,
            nav_from_body: s.nav_from_body,
            covariance: s.covariance,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_form_equals_eq_15() {
        // The sparse frame-axis form and the printed (corrected) body-frame formula agree, for
        // both anchors and angles from 10 to 170 deg.
        for anchor in [Anchor::Accelerometer, Anchor::Magnetometer] {
            for k in 1..=16 {
                let a = (10.0 * k as f64).to_radians();
                let accel = Vector3::new(0.1, -0.2, 9.8);
                let axis = Vector3::new(0.3, 1.0, 0.2).cross(&accel).normalize();
                let mag = Rotation3::from_axis_angle(&Unit::new_normalize(axis), a) * accel * 5.0;
                let config = TriadConfig {
                    anchor,
                    ..TriadConfig::<f64>::default()
                };
                let f = ObservationFrame::from_vectors(&accel, &mag, &config, 0.0).unwrap();
                let (ua, um) = (Unit::new_normalize(accel), Unit::new_normalize(mag));
                let (sa, sm) = (
                    config.accel_noise.angular_std(accel.norm()),
                    config.mag_noise.angular_std(mag.norm()),
                );
                let p = match anchor {
                    Anchor::Accelerometer => triad_covariance(&ua, &um, sa, sm),
                    Anchor::Magnetometer => triad_covariance(&um, &ua, sm, sa),
                };
                assert!(
                    (f.covariance() - p).norm() <= 1e-12 * p.norm(),
                    "{anchor:?} {k}"
                );
            }
        }
    }
}
