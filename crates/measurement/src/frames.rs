//! Frame conversions, in one place: ENU and NED navigation frames, and ZYX Euler angles.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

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

/// A sensor's axes as the body frame's: which of the sensor's axes, with which sign, is the
/// body's x, y and z (a signed permutation). Written as three signed axis letters, e.g.
/// `y,x,-z` (or `yx-z`, `+y+x-z`): body x = sensor y, body y = sensor x, body z = -sensor z,
/// the usual form of a magnetometer whose chip is mounted turned against the accelerometer's.
/// A map that mirrors (determinant -1, e.g. `-x,y,z`) is accepted as written: whether the
/// sensor's own axes are right-handed is its datasheet's to say.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct AxisMap {
    /// Per body axis: the sensor axis (0, 1, 2) and whether its sign is flipped.
    axes: [(u8, bool); 3],
}

impl Default for AxisMap {
    fn default() -> Self {
        Self::IDENTITY
    }
}

/// Why a text is not an [`AxisMap`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum AxisMapError {
    /// Not three signed axis letters.
    #[error("expected three signed axes such as `y,x,-z` (each of x, y, z once)")]
    Form,
    /// An axis named twice (the map would lose one).
    #[error("axis {0} is named twice (each of x, y, z once)")]
    Repeated(char),
}

impl AxisMap {
    /// The sensor's axes are the body's.
    pub const IDENTITY: Self = Self {
        axes: [(0, false), (1, false), (2, false)],
    };

    /// The map from `(axis, flipped)` per body axis; `None` unless each sensor axis appears
    /// once.
    pub fn new(axes: [(u8, bool); 3]) -> Option<Self> {
        let mut seen = [false; 3];
        for (a, _) in axes {
            if a > 2 || core::mem::replace(&mut seen[a as usize], true) {
                return None;
            }
        }
        Some(Self { axes })
    }

    /// Whether this is the identity.
    pub fn is_identity(&self) -> bool {
        *self == Self::IDENTITY
    }

    /// Whether the map mirrors (determinant -1).
    pub fn is_mirror(&self) -> bool {
        self.matrix::<f64>().determinant() < 0.0
    }

    /// The vector `v` in sensor axes, in body axes.
    pub fn apply<T: Real>(&self, v: &Vector3<T>) -> Vector3<T> {
        Vector3::from_fn(|i, _| {
            let (a, flip) = self.axes[i];
            let x = v[a as usize];
            if flip {
                -x
            } else {
                x
            }
        })
    }

    /// The map as a matrix, `body = M sensor`.
    pub fn matrix<T: Real>(&self) -> Matrix3<T> {
        Matrix3::from_fn(|i, j| {
            let (a, flip) = self.axes[i];
            match (a as usize == j, flip) {
                (false, _) => T::zero(),
                (true, false) => T::one(),
                (true, true) => -T::one(),
            }
        })
    }
}

impl core::fmt::Display for AxisMap {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        for (i, (a, flip)) in self.axes.iter().enumerate() {
            if i > 0 {
                f.write_str(",")?;
            }
            if *flip {
                f.write_str("-")?;
            }
            f.write_str(["x", "y", "z"][*a as usize])?;
        }
        Ok(())
    }
}

impl core::str::FromStr for AxisMap {
    type Err = AxisMapError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let mut axes = [(0u8, false); 3];
        let mut n = 0;
        let mut sign = None;
        for c in text.chars().filter(|c| !c.is_whitespace() && *c != ',') {
            match c.to_ascii_lowercase() {
                '+' | '-' if sign.is_none() => sign = Some(c == '-'),
                a @ ('x' | 'y' | 'z') if n < 3 => {
                    axes[n] = (a as u8 - b'x', sign.take().unwrap_or(false));
                    n += 1;
                }
                _ => return Err(AxisMapError::Form),
            }
        }
        if n < 3 || sign.is_some() {
            return Err(AxisMapError::Form);
        }
        Self::new(axes).ok_or_else(|| {
            let twice = (0..3)
                .find(|&k| axes.iter().filter(|(a, _)| *a == k).count() > 1)
                .unwrap_or(0);
            AxisMapError::Repeated(char::from(b'x' + twice))
        })
    }
}

#[cfg(feature = "serde")]
impl serde::Serialize for AxisMap {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

#[cfg(feature = "serde")]
impl<'de> serde::Deserialize<'de> for AxisMap {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Visitor;
        impl serde::de::Visitor<'_> for Visitor {
            type Value = AxisMap;
            fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                f.write_str("three signed axes such as \"y,x,-z\"")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<AxisMap, E> {
                v.parse().map_err(E::custom)
            }
        }
        d.deserialize_str(Visitor)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every signed permutation, parsed from its text and written back.
    fn all() -> impl Iterator<Item = AxisMap> {
        let perms = [
            [0, 1, 2],
            [0, 2, 1],
            [1, 0, 2],
            [1, 2, 0],
            [2, 0, 1],
            [2, 1, 0],
        ];
        perms.into_iter().flat_map(|p| {
            (0..8u8)
                .map(move |s| AxisMap::new([0, 1, 2].map(|i| (p[i], s & (1 << i) != 0))).unwrap())
        })
    }

    #[test]
    fn each_map_is_its_matrix_and_its_text() {
        let v = Vector3::new(1.5, -2.25, 4.0);
        let mut mirrors = 0;
        for m in all() {
            let mat = m.matrix::<f64>();
            assert_eq!(m.apply(&v), mat * v, "{m}");
            // Orthogonal with entries of one sign each: a rotation or a mirror.
            assert_eq!(mat * mat.transpose(), Matrix3::identity(), "{m}");
            mirrors += usize::from(m.is_mirror());
            assert_eq!(m.to_string().parse::<AxisMap>(), Ok(m));
        }
        assert_eq!(mirrors, 24, "24 rotations and 24 mirrors");
    }

    proptest::proptest! {
        /// Any text: parsed without a panic, and a map that parses is written back as a text
        /// that parses to it.
        #[test]
        fn any_text_parses_or_is_refused(text in "[xyzXYZ+, \\-a1=]{0,12}") {
            if let Ok(m) = text.parse::<AxisMap>() {
                proptest::prop_assert_eq!(m.to_string().parse::<AxisMap>(), Ok(m));
            }
        }
    }

    #[test]
    fn the_written_forms_parse_alike_and_bad_ones_are_named() {
        let m: AxisMap = "y,x,-z".parse().unwrap();
        for text in ["yx-z", "+y+x-z", " Y, X, -Z "] {
            assert_eq!(text.parse::<AxisMap>(), Ok(m), "{text}");
        }
        assert_eq!(
            m.apply(&Vector3::new(1.0, 2.0, 3.0)),
            Vector3::new(2.0, 1.0, -3.0)
        );
        assert!(!m.is_mirror(), "a half turn about x = y");
        // A swap of two axes or one flipped axis mirrors; a cyclic shift or two flips turn.
        for (text, mirror) in [
            ("y,x,z", true),
            ("-x,y,z", true),
            ("-x,-y,-z", true),
            ("y,z,x", false),
            ("-x,-y,z", false),
            ("z,y,-x", false),
        ] {
            assert_eq!(
                text.parse::<AxisMap>().unwrap().is_mirror(),
                mirror,
                "{text}"
            );
        }
        assert!("xyz".parse::<AxisMap>().unwrap().is_identity());
        assert_eq!("x,x,z".parse::<AxisMap>(), Err(AxisMapError::Repeated('x')));
        for bad in ["", "xy", "xyzx", "x,y,w", "--x,y,z", "x,y,z-", "1,2,3"] {
            assert_eq!(bad.parse::<AxisMap>(), Err(AxisMapError::Form), "{bad}");
        }
    }
}
