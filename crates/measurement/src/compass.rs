//! The tilt compass of the paper's eqs. 1-3, written for this project's frames.

use nalgebra::Vector3;

use crate::triad::ObservationFrame;
use crate::{
    Anchor, AttitudeObservation, AttitudeObserver, EulerZyx, ImuSample, MeasurementError, Real,
    TriadConfig,
};

/// Roll and pitch (rad) of `nav_from_body` from the accelerometer alone (eqs. 1-2 with
/// `atan2`, ENU, specific force), with zero yaw: `roll = atan2(a_y, a_z)`,
/// `pitch = atan2(-a_x, sqrt(a_y² + a_z²))`. The caller checks that `accel` is finite and
/// non-zero ([`ImuSample::check_accel`]).
pub fn tilt_angles<T: Real>(accel: &Vector3<T>) -> EulerZyx<T> {
    let a = accel;
    EulerZyx {
        roll: a.y.atan2(a.z),
        pitch: (-a.x).atan2((a.y * a.y + a.z * a.z).sqrt()),
        yaw: T::zero(),
    }
}

/// Roll and pitch from the accelerometer, then yaw from the magnetometer rotated into the
/// horizontal plane (the paper's eqs. 1-3), in this project's frames: ENU navigation frame,
/// specific force (pointing up at rest), `nav_from_body = Rz(yaw) Ry(pitch) Rx(roll)`:
///
/// - `roll = atan2(a_y, a_z)`
/// - `pitch = atan2(-a_x, sqrt(a_y² + a_z²))`
/// - `h = Ry(pitch) Rx(roll) m` (the field in a level frame that shares the body's yaw)
/// - `yaw = atan2(h_x, h_y) - declination` (counter-clockwise from east, ENU)
///
/// Where the printed equations are ambiguous or wrong for these frames:
/// - eq. 1 `theta = asin(A_x / g)` uses the nominal `g`, so it fails (|arg| > 1) under any
///   acceleration and its sign depends on whether the sensor reports gravity or specific
///   force; `atan2` against the measured norm avoids both.
/// - eq. 2 `phi = atan(A_y / A_z)` loses the quadrant: upside down it reports a small roll.
/// - eq. 3 uses a roll angle named `gamma` that eqs. 1-2 never define (it must be `phi`), and
///   `atan` of a ratio again loses the quadrant (a 180 deg heading ambiguity).
///
/// The result is exactly the accelerometer-anchored TRIAD attitude (both match tilt to the
/// accelerometer and heading to the horizontal field), so its covariance is TRIAD's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TiltCompass<T: Real> {
    config: TriadConfig<T>,
    declination: T,
}

impl<T: Real> TiltCompass<T> {
    /// A tilt compass with the noise models and minimum angle of `config` (its anchor is
    /// ignored: the accelerometer always anchors) and the given declination (rad, positive
    /// east; zero gives yaw against magnetic north).
    pub fn new(config: TriadConfig<T>, declination: T) -> Result<Self, MeasurementError> {
        config.validate()?;
        if !declination.is_finite() {
            return Err(MeasurementError::InvalidConfig {
                field: "declination",
                reason: "must be finite",
            });
        }
        Ok(Self {
            config: TriadConfig {
                anchor: Anchor::Accelerometer,
                ..config
            },
            declination,
        })
    }

    /// Roll, pitch and yaw (rad) of `nav_from_body`, ENU.
    pub fn angles(
        &self,
        accel: &Vector3<T>,
        mag: &Vector3<T>,
        t: f64,
    ) -> Result<EulerZyx<T>, MeasurementError> {
        // Validates both vectors and the geometry exactly like TRIAD does.
        ObservationFrame::from_vectors(accel, mag, &self.config, t)?;
        Ok(self.angles_unchecked(accel, mag))
    }

    fn angles_unchecked(&self, a: &Vector3<T>, m: &Vector3<T>) -> EulerZyx<T> {
        let EulerZyx { roll, pitch, .. } = tilt_angles(a);
        let (sr, cr) = roll.sin_cos();
        let (sp, cp) = pitch.sin_cos();
        // Rx(roll) m, then Ry(pitch) of that; only the horizontal components are needed.
        let my = cr * m.y - sr * m.z;
        let mz = sr * m.y + cr * m.z;
        let hx = cp * m.x + sp * mz;
        let hy = my;
        let mut yaw = hx.atan2(hy) - self.declination;
        if yaw > T::pi() {
            yaw -= T::two_pi();
        } else if yaw <= -T::pi() {
            yaw += T::two_pi();
        }
        EulerZyx { roll, pitch, yaw }
    }
}

impl<T: Real> AttitudeObserver<T> for TiltCompass<T> {
    fn observe(&self, sample: &ImuSample<T>) -> Result<AttitudeObservation<T>, MeasurementError> {
        sample.check_time()?;
        let mag = sample
            .mag
            .ok_or(MeasurementError::MissingMagnetometer { t: sample.t })?;
        let frame = ObservationFrame::from_vectors(&sample.accel, &mag, &self.config, sample.t)?;
        Ok(AttitudeObservation {
            t: sample.t,
            nav_from_body: self.angles_unchecked(&sample.accel, &mag).to_rotation(),
            covariance: frame.covariance(),
        })
    }
}
