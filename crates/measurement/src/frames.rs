//! Frame conversions, in one place: ENU and NED navigation frames, and ZYX Euler angles.

use nalgebra::{Quaternion, UnitQuaternion};

use crate::Real;

/// The rotation taking ENU coordinates to NED coordinates (`v_ned = ned_from_enu * v_enu`):
/// swap x and y, negate z. It is its own inverse.
pub fn ned_from_enu<T: Real>() -> UnitQuaternion<T> {
    let h = T::lit(core::f64::consts::FRAC_1_SQRT_2);
    UnitQuaternion::new_unchecked(Quaternion::new(T::zero(), h, h, T::zero()))
}

/// Converts an ENU-referenced orientation `enu_from_body` into `ned_from_body`.
pub fn ned_from_body<T: Real>(enu_from_body: &UnitQuaternion<T>) -> UnitQuaternion<T> {
    ned_from_enu::<T>() * enu_from_body
}

/// Converts an NED-referenced orientation `ned_from_body` into `enu_from_body`.
pub fn enu_from_body<T: Real>(ned_from_body: &UnitQuaternion<T>) -> UnitQuaternion<T> {
    ned_from_enu::<T>() * ned_from_body
}

/// Euler angles of the ZYX (yaw, then pitch, then roll; intrinsic) sequence, rad:
/// `R = Rz(yaw) * Ry(pitch) * Rx(roll)`.
///
/// Applied to `ned_from_body` with a forward-right-down body frame, these are the aerospace
/// roll, pitch and yaw (yaw clockwise from north). Applied to `enu_from_body`, yaw is measured
/// counter-clockwise from east.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct EulerZyx<T> {
    /// Rotation about x, rad, in `(-pi, pi]`.
    pub roll: T,
    /// Rotation about y, rad, in `[-pi/2, pi/2]`.
    pub pitch: T,
    /// Rotation about z, rad, in `(-pi, pi]`.
    pub yaw: T,
}

impl<T: Real> EulerZyx<T> {
    /// Decomposes `r` (the pitch is clamped to ±pi/2 at gimbal lock).
    pub fn from_rotation(r: &UnitQuaternion<T>) -> Self {
        let (w, x, y, z) = (r.w, r.i, r.j, r.k);
        let two = T::lit(2.0);
        let roll = (two * (w * x + y * z)).atan2(T::one() - two * (x * x + y * y));
        let sp = (two * (w * y - z * x)).clamp(-T::one(), T::one());
        let pitch = sp.asin();
        let yaw = (two * (w * z + x * y)).atan2(T::one() - two * (y * y + z * z));
        Self { roll, pitch, yaw }
    }

    /// The rotation `Rz(yaw) * Ry(pitch) * Rx(roll)`.
    pub fn to_rotation(&self) -> UnitQuaternion<T> {
        UnitQuaternion::from_euler_angles(self.roll, self.pitch, self.yaw)
    }
}
