//! The environment of a simulation: gravity, the Earth's magnetic field (World Magnetic
//! Model or a constant), magnetic disturbances, and extra motion acceleration.
//!
//! Frames: nav = ENU (x east, y north, z up). Unless [`NorthReference::Geographic`] is chosen,
//! y is *magnetic* north (the project's default, as in BROAD): the field then has no east
//! component.

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use world_magnetic_model::time::{Date, Month};
use world_magnetic_model::uom::si::angle::degree;
use world_magnetic_model::uom::si::f32::{Angle, Length};
use world_magnetic_model::uom::si::length::meter;
use world_magnetic_model::uom::si::magnetic_flux_density::nanotesla;
use world_magnetic_model::GeomagneticField;

/// Why an environment could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum EnvironmentError {
    /// The date is not a calendar date.
    #[error("invalid date {year:04}-{month:02}-{day:02}")]
    BadDate {
        /// Year.
        year: i32,
        /// Month 1..=12.
        month: u8,
        /// Day of month.
        day: u8,
    },
    /// The magnetic model refused the input (date outside 2020-01-01..=2029-12-31, height
    /// outside −1..850 km, ...).
    #[error("World Magnetic Model: {0}")]
    Wmm(String),
}

/// Which north the nav frame's y axis points to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum NorthReference {
    /// Magnetic north (declination removed): the project's default, as in BROAD.
    #[default]
    Magnetic,
    /// Geographic (true) north: the field has the east component of the declination.
    Geographic,
}

/// A place and date for the World Magnetic Model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Site {
    /// Geodetic latitude (WGS 84), degrees north.
    pub latitude_deg: f64,
    /// Longitude, degrees east.
    pub longitude_deg: f64,
    /// Height above the WGS 84 ellipsoid, m.
    pub height_m: f64,
    /// Date `(year, month 1..=12, day)`; the bundled models (WMM2020, WMM2025) cover
    /// 2020-01-01 to 2029-12-31 only.
    pub date: (i32, u8, u8),
}

impl Default for Site {
    /// Changchun (Jilin University, the paper's lab): 43.82 N, 125.30 E, 220 m, on 2020-01-01.
    ///
    /// The date is the earliest the model covers; the paper's experiments (2017-2018) predate
    /// it. research/sensors.md §4 gives the difference: 2017-06-01 (WMM2015) has F 54.738 µT,
    /// I 61.79°, D −9.98°; 2020-01-01 (WMM2020) F 54.846 µT, I 61.83°, D −10.26°.
    fn default() -> Self {
        Self {
            latitude_deg: 43.82,
            longitude_deg: 125.30,
            height_m: 220.0,
            date: (2020, 1, 1),
        }
    }
}

/// The Earth's field at a site, from the World Magnetic Model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EarthField {
    /// North component X, µT (geographic north).
    pub north_ut: f64,
    /// East component Y, µT.
    pub east_ut: f64,
    /// Down component Z, µT.
    pub down_ut: f64,
}

impl EarthField {
    /// Evaluates the WMM (f32 inside the crate) at `site`.
    pub fn wmm(site: &Site) -> Result<Self, EnvironmentError> {
        let (y, m, d) = site.date;
        let bad = EnvironmentError::BadDate {
            year: y,
            month: m,
            day: d,
        };
        let month = Month::try_from(m).map_err(|_| bad.clone())?;
        let date = Date::from_calendar_date(y, month, d).map_err(|_| bad)?;
        let f = GeomagneticField::new(
            Length::new::<meter>(site.height_m as f32),
            Angle::new::<degree>(site.latitude_deg as f32),
            Angle::new::<degree>(site.longitude_deg as f32),
            date,
        )
        .map_err(|e| EnvironmentError::Wmm(e.to_string()))?;
        let ut = |b: world_magnetic_model::uom::si::f32::MagneticFluxDensity| {
            f64::from(b.get::<nanotesla>()) * 1e-3
        };
        Ok(Self {
            north_ut: ut(f.x()),
            east_ut: ut(f.y()),
            down_ut: ut(f.z()),
        })
    }

    /// Total intensity F, µT.
    pub fn intensity(&self) -> f64 {
        self.enu(NorthReference::Geographic).norm()
    }

    /// Inclination (dip), rad, positive down.
    pub fn inclination(&self) -> f64 {
        self.down_ut.atan2(self.north_ut.hypot(self.east_ut))
    }

    /// Declination, rad, positive east of geographic north.
    pub fn declination(&self) -> f64 {
        self.east_ut.atan2(self.north_ut)
    }

    /// The field in the ENU nav frame, µT, with y along the chosen north.
    pub fn enu(&self, north: NorthReference) -> Vector3<f64> {
        match north {
            NorthReference::Geographic => Vector3::new(self.east_ut, self.north_ut, -self.down_ut),
            NorthReference::Magnetic => {
                Vector3::new(0.0, self.north_ut.hypot(self.east_ut), -self.down_ut)
            }
        }
    }
}

/// Normal gravity on the WGS 84 ellipsoid (Somigliana's formula) at geodetic latitude
/// `latitude_deg`, reduced to height `height_m` with the free-air gradient 3.086e-6 s^-2;
/// m/s². About 9.8045 m/s² at Changchun (43.82 N, 220 m).
pub fn normal_gravity(latitude_deg: f64, height_m: f64) -> f64 {
    // WGS 84: equatorial gravity, Somigliana constant k, first eccentricity squared.
    let (ge, k, e2) = (9.780_325_335_9, 0.001_931_852_652_41, 0.006_694_379_990_14);
    let s2 = latitude_deg.to_radians().sin().powi(2);
    ge * (1.0 + k * s2) / (1.0 - e2 * s2).sqrt() - 3.086e-6 * height_m
}

/// A magnetic or motion disturbance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Disturbance {
    /// A magnetic dipole moving past the sensor in a straight line: its position relative to
    /// the sensor is `closest + velocity * (t - t_closest)` (nav frame, m), its moment
    /// `moment` (nav frame, A·m²; a small neodymium magnet is about 0.1-1 A·m²). The field
    /// `mu0/(4 pi) (3 (m.r) r - m |r|²) / |r|^5` is evaluated with `|r|` floored at 1 cm.
    PassingDipole {
        /// Dipole moment, nav frame, A·m².
        moment: Vector3<f64>,
        /// Dipole position relative to the sensor at `t_closest`, nav frame, m.
        closest: Vector3<f64>,
        /// Dipole velocity relative to the sensor, nav frame, m/s.
        velocity: Vector3<f64>,
        /// Time of closest approach, s.
        t_closest: f64,
    },
    /// A region of offset field: from `start` to `end` (s) the nav-frame field gains
    /// `offset` (µT), faded in and out over `ramp` s (raised cosine; 0 for a step).
    FieldRegion {
        /// Offset field, nav frame, µT.
        offset: Vector3<f64>,
        /// Start, s.
        start: f64,
        /// End, s.
        end: f64,
        /// Fade duration, s.
        ramp: f64,
    },
    /// A magnet attached to the body from `start` to `end` (s): a constant body-frame field
    /// `field` (µT), i.e. a temporary hard iron.
    AttachedMagnet {
        /// Field at the sensor, body frame, µT.
        field: Vector3<f64>,
        /// Start, s.
        start: f64,
        /// End, s.
        end: f64,
    },
    /// Sinusoidal vibration of the body from `start` to `end` (s): an extra specific force
    /// `amplitude * sin(2 pi frequency_hz t)` in the body frame, m/s² (its attitude effect is
    /// neglected, as for a small displacement).
    Vibration {
        /// Amplitude, body frame, m/s².
        amplitude: Vector3<f64>,
        /// Frequency, Hz.
        frequency_hz: f64,
        /// Start, s.
        start: f64,
        /// End, s.
        end: f64,
    },
}

/// Vacuum permeability over 4 pi, T·m/A.
const MU0_OVER_4PI: f64 = 1e-7;

fn fade(t: f64, start: f64, end: f64, ramp: f64) -> f64 {
    if !(t >= start && t <= end) {
        return 0.0;
    }
    if ramp <= 0.0 {
        return 1.0;
    }
    let u = ((t - start) / ramp).min((end - t) / ramp).min(1.0);
    0.5 - 0.5 * (std::f64::consts::PI * u).cos()
}

impl Disturbance {
    /// The field this disturbance adds at time `t`: `(nav-frame part, body-frame part)`, µT.
    pub fn field(&self, t: f64) -> (Vector3<f64>, Vector3<f64>) {
        let z = Vector3::zeros();
        match *self {
            Disturbance::PassingDipole {
                moment,
                closest,
                velocity,
                t_closest,
            } => {
                // r: from the dipole to the sensor.
                let r = -(closest + velocity * (t - t_closest));
                let d = r.norm().max(0.01);
                let rh = if r.norm() > 0.0 {
                    r / r.norm()
                } else {
                    Vector3::z()
                };
                let b = (rh * (3.0 * moment.dot(&rh)) - moment) * (MU0_OVER_4PI / d.powi(3));
                (b * 1e6, z)
            }
            Disturbance::FieldRegion {
                offset,
                start,
                end,
                ramp,
            } => (offset * fade(t, start, end, ramp), z),
            Disturbance::AttachedMagnet { field, start, end } => {
                (z, if t >= start && t <= end { field } else { z })
            }
            Disturbance::Vibration { .. } => (z, z),
        }
    }

    /// The specific force this disturbance adds at time `t`, body frame, m/s².
    pub fn specific_force(&self, t: f64) -> Vector3<f64> {
        match *self {
            Disturbance::Vibration {
                amplitude,
                frequency_hz,
                start,
                end,
            } if t >= start && t <= end => {
                amplitude * (2.0 * std::f64::consts::PI * frequency_hz * t).sin()
            }
            _ => Vector3::zeros(),
        }
    }
}

/// Gravity, Earth field and disturbances.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Environment {
    /// Magnitude of gravity, m/s² (acting along −z of the nav frame).
    pub gravity: f64,
    /// The undisturbed Earth field, nav frame (ENU), µT.
    pub field: Vector3<f64>,
    /// Disturbances, applied in order.
    pub disturbances: Vec<Disturbance>,
}

impl Default for Environment {
    /// [`Environment::changchun`].
    fn default() -> Self {
        Self::changchun()
    }
}

impl Environment {
    /// Changchun on 2020-01-01 ([`Site::default`]), nav y = magnetic north, normal gravity:
    /// about 9.8045 m/s², F 54.85 µT, dip 61.8°.
    pub fn changchun() -> Self {
        // The default site is inside the model's range, so this cannot fail; keep a constant
        // fallback (research/sensors.md §4, WMM2020 values) rather than panic.
        Self::at_site(&Site::default(), NorthReference::Magnetic).unwrap_or_else(|_| {
            Self::constant(
                normal_gravity(43.82, 220.0),
                Vector3::new(0.0, 25.897, -48.347),
            )
        })
    }

    /// A site's gravity and WMM field.
    pub fn at_site(site: &Site, north: NorthReference) -> Result<Self, EnvironmentError> {
        let f = EarthField::wmm(site)?;
        Ok(Self {
            gravity: normal_gravity(site.latitude_deg, site.height_m),
            field: f.enu(north),
            disturbances: Vec::new(),
        })
    }

    /// A constant gravity (m/s²) and field (nav frame, µT or any unit).
    pub fn constant(gravity: f64, field: Vector3<f64>) -> Self {
        Self {
            gravity,
            field,
            disturbances: Vec::new(),
        }
    }

    /// Adds a disturbance.
    pub fn with(mut self, d: Disturbance) -> Self {
        self.disturbances.push(d);
        self
    }

    /// The field at the sensor at time `t` with orientation `nav_from_body`, body frame, µT.
    pub fn field_body(&self, t: f64, nav_from_body: &UnitQuaternion<f64>) -> Vector3<f64> {
        let mut nav = self.field;
        let mut body = Vector3::zeros();
        for d in &self.disturbances {
            let (n, b) = d.field(t);
            nav += n;
            body += b;
        }
        nav_from_body.inverse_transform_vector(&nav) + body
    }

    /// The specific force at the sensor, body frame, m/s²: `R^T (a + g z) + vibration`, with
    /// `linear_accel` the kinematic acceleration in the nav frame.
    pub fn specific_force_body(
        &self,
        t: f64,
        nav_from_body: &UnitQuaternion<f64>,
        linear_accel: &Vector3<f64>,
    ) -> Vector3<f64> {
        let f_nav = linear_accel + Vector3::new(0.0, 0.0, self.gravity);
        let mut f = nav_from_body.inverse_transform_vector(&f_nav);
        for d in &self.disturbances {
            f += d.specific_force(t);
        }
        f
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wmm_at_changchun_matches_the_research_note() {
        // research/sensors.md §4, 2020-01-01 (WMM2020): X 25 482, Y -4 614, Z 48 347 nT.
        let f = EarthField::wmm(&Site::default()).unwrap();
        assert!((f.north_ut - 25.482).abs() < 0.01, "{f:?}");
        assert!((f.east_ut + 4.614).abs() < 0.01, "{f:?}");
        assert!((f.down_ut - 48.347).abs() < 0.01, "{f:?}");
        assert!((f.inclination().to_degrees() - 61.83).abs() < 0.01);
        assert!((f.declination().to_degrees() + 10.26).abs() < 0.01);
        let mag = f.enu(NorthReference::Magnetic);
        assert!(mag.x.abs() < 1e-12 && (mag.norm() - f.intensity()).abs() < 1e-9);
        // 2025-01-01 (WMM2025): X 25 438, Y -4 745, Z 48 482 nT.
        let f = EarthField::wmm(&Site {
            date: (2025, 1, 1),
            ..Site::default()
        })
        .unwrap();
        assert!((f.north_ut - 25.438).abs() < 0.01 && (f.down_ut - 48.482).abs() < 0.01);
    }

    #[test]
    fn wmm_rejects_dates_outside_its_range() {
        let e = EarthField::wmm(&Site {
            date: (2017, 6, 1),
            ..Site::default()
        });
        assert!(matches!(e, Err(EnvironmentError::Wmm(_))));
        let e = EarthField::wmm(&Site {
            date: (2021, 2, 30),
            ..Site::default()
        });
        assert!(matches!(e, Err(EnvironmentError::BadDate { .. })));
    }

    #[test]
    fn gravity_formula() {
        assert!((normal_gravity(0.0, 0.0) - 9.7803253359).abs() < 1e-9);
        assert!((normal_gravity(90.0, 0.0) - 9.8321849378).abs() < 1e-6);
        let g = normal_gravity(43.82, 220.0);
        assert!((g - 9.8045).abs() < 1e-4, "{g}");
    }

    #[test]
    fn dipole_field_on_axis() {
        // On the axis at 10 cm, B = mu0/(4 pi) 2 m / r³ = 1e-7 * 2 * 1 / 1e-3 T = 200 µT.
        let d = Disturbance::PassingDipole {
            moment: Vector3::new(0.0, 0.0, 1.0),
            closest: Vector3::new(0.0, 0.0, 0.1),
            velocity: Vector3::zeros(),
            t_closest: 0.0,
        };
        let (b, _) = d.field(0.0);
        assert!((b - Vector3::new(0.0, 0.0, 200.0)).norm() < 1e-9, "{b}");
        // Broadside: -m/r³ = -100 µT.
        let d = Disturbance::PassingDipole {
            moment: Vector3::new(0.0, 0.0, 1.0),
            closest: Vector3::new(0.1, 0.0, 0.0),
            velocity: Vector3::zeros(),
            t_closest: 0.0,
        };
        assert!((d.field(0.0).0 - Vector3::new(0.0, 0.0, -100.0)).norm() < 1e-9);
    }
}
