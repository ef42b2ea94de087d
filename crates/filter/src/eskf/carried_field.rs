//! The carried field ([`EskfConfig::carried_field`](super::EskfConfig::carried_field)): a
//! magnetic field that moves with the sensor (a magnet attached to it, a ferrous or
//! current-carrying part riding along), tracked with the gyro and subtracted from the
//! magnetometer once it has shown that it turns with the body.
//!
//! (The model and its choices are documented on [`CarriedFieldConfig`].)

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use triaid_measurement::{ImuSample, IncrementSource, Real};

use super::heading::MIN_HORIZONTAL_FRACTION;
use super::Eskf;
use crate::common::{check_non_negative, check_positive, chord2};
use crate::FilterError;

/// Settings of the carried-field tracker. Every magnitude is a fraction of the field norm
/// (the filter's magnetometer unit), so that they hold in µT, gauss or raw counts.
///
/// ## Model
/// A magnetometer value is `m = e + d + n`: `e` the ambient (earth) field seen in the body
/// frame, `d` a field that rides with the body, `n` white noise of `σ` per axis
/// ([`Self::noise_relative`]). Between two values the body turns by `ΔR` (the gyro's
/// bias-corrected increments, as the filter propagates), so `e ← ΔRᵀ e`, while `d` stays
/// (a slow random walk, [`Self::random_walk`]). A 6-state linear Kalman filter over
/// `(e, d)` separates the two: a field that turns with the world is `e`, one that stays in
/// the body as the body turns is `d`. Unlike the sphere fit of the hard-iron estimate
/// ([`HardIronConfig`](super::HardIronConfig)), which finds one offset for the whole run
/// from the values' geometry, it follows an offset that appears and disappears during the
/// run, as soon as it appears: the ambient field `e` is known from the gyro at that moment,
/// so the step in the values is `d`'s. `e` follows the ambient field's slow changes as the
/// sensor moves through it (its random walk, [`Self::ambient_random_walk`]) and the gyro's
/// angle noise.
///
/// ## When it is subtracted
/// The tracker starts with `d = 0` and a small prior ([`Self::initial_std`], a calibrated
/// magnetometer) and is subtracted from the start. A value whose innovation fails a
/// chi-square test ([`Self::gate`], 3 degrees of freedom) opens `d` (its variance raised to
/// [`Self::open_std`]², its correlation with `e` dropped), so that the step goes into `d`
/// and not into `e`. From then on it is not subtracted until the body has turned by
/// [`Self::settle_rotation`] with every value agreeing with the model: a disturbance that
/// is fixed in the world (a magnet on the table) or changing does not turn with the body,
/// and opens `d` again; a carried one does, and is then subtracted. Until then the filter
/// sees the values as they are (its disturbance test rejects them as before).
///
/// ## At the start
/// The filter starts with its first value as the ambient field (`d = 0` within the small
/// prior) and as its magnetic disturbance test's reference. A magnet already riding with the
/// sensor then steps nowhere: the rotation shows it as the ambient field failing to turn with
/// the world, and the values open `d` again and again. So until a carried field has once
/// settled, an opening makes the split of the value between `e` and `d` uncertain as well
/// (`e += a`, `d += s - a`, `a` and the step `s` each of variance [`Self::open_std`]²), which
/// the rotation then resolves; and the first time `d` is subtracted, if the value less `d`
/// fails the disturbance test, the test's reference (learnt from values that carried `d`)
/// is learnt again from the values less `d`: that value seeds it, and one that does not
/// hold is replaced as any unconfirmed reference is. On BROAD started 0.5 s before the
/// motion: the attached magnet at 1 cm 20.3 -> 8.8 deg, at 3 cm 4.8 -> 3.6, at 5 cm 7.1 ->
/// 5.1, the mean 4.99 -> 3.97 (`crates/filter/tests/carried_field.rs` has the simulated
/// cases).
///
/// While the gyro is faulted, the tracker neither learns nor opens (the increments are the
/// bridge's); its `d` is still subtracted, and at the next healthy value `e` restarts from
/// that value less `d`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default),
    serde(bound(deserialize = "T: Real + serde::Deserialize<'de>"))
)]
pub struct CarriedFieldConfig<T> {
    /// Standard deviation per axis of a value's white noise, fraction of the field norm.
    /// Default [`MAG_NOISE_RELATIVE`](crate::presets::MAG_NOISE_RELATIVE).
    pub noise_relative: T,
    /// Random walk of the ambient field seen in the body frame, fraction of the field norm
    /// per √s (the field's non-uniformity as the sensor moves through it). Default
    /// [`CARRIED_AMBIENT_RANDOM_WALK`](crate::presets::CARRIED_AMBIENT_RANDOM_WALK).
    pub ambient_random_walk: T,
    /// Random walk of each carried-field component, fraction of the field norm per √s.
    /// Default [`HARD_IRON_RANDOM_WALK`](crate::presets::HARD_IRON_RANDOM_WALK).
    pub random_walk: T,
    /// Prior standard deviation of each carried-field component at the start, fraction of
    /// the field norm. Default [`CARRIED_INITIAL_STD`](crate::presets::CARRIED_INITIAL_STD).
    ///
    /// While the carried field is not subtracted from the values the heading uses, the
    /// reported attitude covariance adds the heading variance it implies: the mean square
    /// of the estimate's component across the ambient horizontal field (the estimate's
    /// square plus its variance), over that field's square. Simulated with a residual hard
    /// iron drawn from this prior, the mean NEES of `eskf` at 30 s is then within its 95 %
    /// bounds (`tests/eskf_sim.rs::attitude_nees_is_consistent`), 1041 without the term.
    pub initial_std: T,
    /// Standard deviation of each component when a value opens the carried field, fraction
    /// of the field norm. Default [`CARRIED_OPEN_STD`](crate::presets::CARRIED_OPEN_STD).
    pub open_std: T,
    /// Chi-square gate on a value's innovation (3 degrees of freedom). Default
    /// [`CHI2_999_3DOF`](crate::presets::CHI2_999_3DOF).
    pub gate: T,
    /// Rotation of the body, rad, with every value agreeing, after which an opened carried
    /// field is subtracted. Default
    /// [`CARRIED_SETTLE_ROTATION`](crate::presets::CARRIED_SETTLE_ROTATION).
    pub settle_rotation: T,
    /// The carried field is subtracted only while `sqrt(trace)` of its covariance is at most
    /// this, fraction of the field norm. Default
    /// [`HARD_IRON_CONVERGED_STD`](crate::presets::HARD_IRON_CONVERGED_STD).
    pub converged_std: T,
    /// The carried field is subtracted only while its norm is at least this, fraction of the
    /// field norm. Default [`FIELD_NORM_TOLERANCE`](crate::presets::FIELD_NORM_TOLERANCE).
    pub min_field: T,
    /// Uncertainty of the magnetometer's timing against the gyro's, s: a value's field is
    /// where the body was up to this long before or after, which adds `rate x timing` of the
    /// field to its noise. Default [`CARRIED_TIMING`](crate::presets::CARRIED_TIMING).
    pub timing: f64,
}

impl<T: Real> CarriedFieldConfig<T> {
    pub(crate) fn validate(&self) -> Result<(), FilterError> {
        check_positive(self.noise_relative, "carried_field.noise_relative")?;
        check_non_negative(
            self.ambient_random_walk,
            "carried_field.ambient_random_walk",
        )?;
        check_non_negative(self.random_walk, "carried_field.random_walk")?;
        check_positive(self.initial_std, "carried_field.initial_std")?;
        check_positive(self.open_std, "carried_field.open_std")?;
        check_positive(self.gate, "carried_field.gate")?;
        check_non_negative(self.settle_rotation, "carried_field.settle_rotation")?;
        check_positive(self.converged_std, "carried_field.converged_std")?;
        check_non_negative(self.min_field, "carried_field.min_field")?;
        if !(self.timing >= 0.0 && self.timing.is_finite()) {
            return Err(crate::common::invalid(
                "carried_field.timing",
                "must be finite and non-negative",
            ));
        }
        Ok(())
    }
}

/// The carried field as the filter reports it, magnetometer units, body frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CarriedFieldEstimate<T> {
    /// The carried field `d` (a value is ambient + `d`), magnetometer units, body frame.
    pub field: Vector3<T>,
    /// Its standard deviation per axis, magnetometer units.
    pub std: Vector3<T>,
    /// Whether it is subtracted from the values: it has turned with the body (by
    /// [`CarriedFieldConfig::settle_rotation`]), its covariance is within
    /// [`CarriedFieldConfig::converged_std`] and its norm at least
    /// [`CarriedFieldConfig::min_field`].
    pub applied: bool,
    /// Whether, after a gyro fault and until the field has turned with the body again, it is
    /// subtracted only from values the disturbance test would reject as they are.
    pub rescue_only: bool,
    /// How many times a value has opened it.
    pub openings: u32,
}

/// The covariance of `(e, d)` by its 3x3 blocks (`de` is `edᵀ`).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Blocks<T: Real> {
    ee: Matrix3<T>,
    ed: Matrix3<T>,
    dd: Matrix3<T>,
}

impl<T: Real> Blocks<T> {
    /// Whether every entry is finite (a NaN or an infinity makes the sum so; a sum that
    /// overflows is refused too, as it should be).
    fn is_finite(&self) -> bool {
        (self.ee.sum() + self.ed.sum() + self.dd.sum()).is_finite()
    }
}

/// The symmetric part of `m`.
fn sym<T: Real>(m: &Matrix3<T>) -> Matrix3<T> {
    (m + m.transpose()) * T::lit(0.5)
}

/// The tracker's state, in the filter's magnetometer unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct CarriedFieldState<T: Real> {
    /// Ambient field in the body frame `e`, and carried field `d`; `None` before the first
    /// value.
    x: Option<(Vector3<T>, Vector3<T>)>,
    /// Covariance of `(e, d)`, by blocks.
    p: Blocks<T>,
    /// The body's rotation since the last value, `start_from_end`.
    turned: UnitQuaternion<T>,
    /// The gyro's angle variance over that rotation, rad², and its time, s.
    angle_var: T,
    elapsed: f64,
    /// The body's rotation since the settling (re)started (`start_from_end`), and the carried
    /// field, the trace of its covariance and `|d|² cos(settle_rotation)` then.
    settling: UnitQuaternion<T>,
    anchor: Option<(Vector3<T>, T, T)>,
    /// Whether `d` is subtracted.
    pub applied: bool,
    /// Whether `e` must restart from the next value (after a gyro fault).
    stale: bool,
    /// Whether the field has turned with the body since the last gyro fault (by
    /// `settle_rotation`): until then it is subtracted only from values that the
    /// disturbance test would reject as they are.
    trusted: bool,
    /// Openings so far.
    openings: u32,
    /// Consecutive values that failed the gate.
    failing: u8,
    /// Whether a carried field has turned with the body once since the start (settled):
    /// until then the start's split of the values into ambient and carried is unverified.
    settled_once: bool,
}

/// Consecutive values failing the gate that open the carried field: 3 (a single value
/// beyond a 99.9 % gate is an outlier once in a thousand; three in a row, once in 1e9 for
/// white noise, while a step persists).
const OPEN_AFTER: u8 = 3;

impl<T: Real> CarriedFieldState<T> {
    pub fn new() -> Self {
        Self {
            x: None,
            p: Blocks {
                ee: Matrix3::zeros(),
                ed: Matrix3::zeros(),
                dd: Matrix3::zeros(),
            },
            turned: UnitQuaternion::identity(),
            angle_var: T::zero(),
            elapsed: 0.0,
            settling: UnitQuaternion::identity(),
            anchor: None,
            applied: true,
            stale: false,
            trusted: true,
            openings: 0,
            failing: 0,
            settled_once: false,
        }
    }

    /// The carried field to subtract from a value, when it is applied, and whether only
    /// from values the disturbance test would reject as they are.
    pub fn correction(&self, cfg: &CarriedFieldConfig<T>) -> Option<(Vector3<T>, bool)> {
        let (_, d) = self.x?;
        let known = self.p.dd.trace().sqrt() <= cfg.converged_std;
        (self.applied && known && d.norm() >= cfg.min_field).then_some((d, !self.trusted))
    }

    /// The heading variance, rad², that the carried field adds while it is not subtracted
    /// from the values the heading uses (not applied, or only to values the disturbance test
    /// rejects as they are): those values carry it, and it turns their horizontal field by
    /// about its component across the ambient horizontal field over that field's size, of
    /// which the estimate `d` and its covariance give the mean square. Zero before the first
    /// value, and when the ambient field has no horizontal part to speak of (less of its norm
    /// than the heading observation takes, [`MIN_HORIZONTAL_FRACTION`]). `nav_from_body`: the
    /// attitude the fields are seen from.
    pub fn unsubtracted_heading_variance(
        &self,
        cfg: &CarriedFieldConfig<T>,
        nav_from_body: &UnitQuaternion<T>,
    ) -> T {
        let Some((e, d)) = self.x else {
            return T::zero();
        };
        if self
            .correction(cfg)
            .is_some_and(|(_, rescue_only)| !rescue_only)
        {
            return T::zero();
        }
        let e_nav = nav_from_body.transform_vector(&e);
        let h2 = e_nav.x * e_nav.x + e_nav.y * e_nav.y;
        let floor = T::lit(MIN_HORIZONTAL_FRACTION) * e.norm();
        if !(h2 > floor * floor) {
            return T::zero();
        }
        // The horizontal direction across the ambient horizontal field, in the body frame.
        let h = h2.sqrt();
        let across = nav_from_body.inverse_transform_vector(&Vector3::new(
            -e_nav.y / h,
            e_nav.x / h,
            T::zero(),
        ));
        let d_across = across.dot(&d);
        let var_across = (across.transpose() * self.p.dd * across)[(0, 0)].max(T::zero());
        (d_across * d_across + var_across) / h2
    }

    /// The carried field's variance per axis (a third of its covariance's trace).
    pub fn variance_per_axis(&self) -> T {
        self.p.dd.trace() / T::lit(3.0)
    }

    /// The body turned by `start_from_end` in a step of `dt` s, with angle variance
    /// `angle_var` rad²; `healthy`: whether the gyro was.
    pub fn advance(
        &mut self,
        start_from_end: &UnitQuaternion<T>,
        angle_var: T,
        dt: f64,
        healthy: bool,
    ) {
        self.turned *= start_from_end;
        self.angle_var += angle_var;
        self.elapsed += dt;
        if !healthy {
            self.stale = true;
        }
    }

    /// Starts `e` from the value `m` less the carried field, whose covariance it keeps.
    fn restart(
        &mut self,
        cfg: &CarriedFieldConfig<T>,
        m: &Vector3<T>,
        d: Vector3<T>,
        pd: Matrix3<T>,
    ) {
        let r = Matrix3::identity() * (cfg.noise_relative * cfg.noise_relative);
        self.x = Some((m - d, d));
        self.p = Blocks {
            ee: pd + r,
            ed: -pd,
            dd: pd,
        };
        self.stale = false;
    }

    fn clear_motion(&mut self) {
        self.turned = UnitQuaternion::identity();
        self.angle_var = T::zero();
        self.elapsed = 0.0;
    }

    /// A fresh value `m` (filter units, before the carried field is subtracted).
    pub fn observe(&mut self, cfg: &CarriedFieldConfig<T>, m: &Vector3<T>) {
        if !triaid_measurement::all_finite(m.iter()) {
            return;
        }
        let Some((e, d)) = self.x else {
            let s2 = cfg.initial_std * cfg.initial_std;
            self.restart(cfg, m, Vector3::zeros(), Matrix3::identity() * s2);
            self.clear_motion();
            return;
        };
        if self.stale {
            self.trusted = false;
            self.settling = UnitQuaternion::identity();
            self.anchor = None;
            let pd = self.p.dd;
            self.restart(cfg, m, d, pd);
            self.clear_motion();
            return;
        }
        // Propagation: e <- ΔRᵀ e (end_from_start), d unchanged.
        let a = self.turned.inverse().to_rotation_matrix().into_inner();
        let dt = T::lit(self.elapsed);
        let turned = self.turned;
        let qe = self.angle_var * e.norm_squared()
            + cfg.ambient_random_walk * cfg.ambient_random_walk * dt;
        let qd = cfg.random_walk * cfg.random_walk * dt;
        let mut p = Blocks {
            ee: a * self.p.ee * a.transpose() + Matrix3::identity() * qe,
            ed: a * self.p.ed,
            dd: self.p.dd + Matrix3::identity() * qd,
        };
        let e = a * e;
        self.clear_motion();
        // The value's noise, and what a timing mismatch between the magnetometer and the gyro
        // makes of the rotation: the field turns by `rate x timing` between the two.
        let rate = if dt > T::zero() {
            chord2(&turned).sqrt() / dt
        } else {
            T::zero()
        };
        let lag = rate * T::lit(cfg.timing) * e.norm();
        let r = Matrix3::identity() * (cfg.noise_relative * cfg.noise_relative + lag * lag);
        let y = m - e - d;
        // With H = [I I]: P Hᵀ = (u, v), u = Pee + Ped, v = Pedᵀ + Pdd; S = u + v + R.
        let mut u = p.ee + p.ed;
        let mut v = p.ed.transpose() + p.dd;
        let Some(mut si) = (u + v + r).try_inverse() else {
            return;
        };
        let nis = y.dot(&(si * y));
        if !nis.is_finite() {
            return;
        }
        if nis > cfg.gate {
            self.failing = self.failing.saturating_add(1);
            if self.failing < OPEN_AFTER {
                return;
            }
        } else {
            self.failing = 0;
        }
        if self.failing >= OPEN_AFTER {
            self.failing = 0;
            // Open: the step goes into d; before the first settling the split of what was
            // there already between e and d is open too (see "At the start" on the config):
            // e += a, d += s - a with a and s of variance open_std² each, so that the value's
            // sum is uncertain by one open_std and the split by another.
            let s2 = cfg.open_std * cfg.open_std;
            if !self.settled_once {
                p.ee += Matrix3::identity() * s2;
                p.ed = -Matrix3::identity() * s2;
                p.dd = Matrix3::identity() * (s2 * T::lit(2.0));
            } else {
                p.ed = Matrix3::zeros();
                p.dd = Matrix3::identity() * s2;
            }
            u = p.ee + p.ed;
            v = p.ed.transpose() + p.dd;
            let Some(inv) = (u + v + r).try_inverse() else {
                return;
            };
            si = inv;
            self.applied = false;
            self.trusted = false;
            self.settling = UnitQuaternion::identity();
            self.anchor = None;
            self.openings = self.openings.saturating_add(1);
        }
        let (ke, kd) = (u * si, v * si);
        let p = Blocks {
            ee: sym(&(p.ee - ke * u.transpose())),
            ed: p.ed - ke * v.transpose(),
            dd: sym(&(p.dd - kd * v.transpose())),
        };
        let (de, dd) = (ke * y, kd * y);
        if !((de.sum() + dd.sum()).is_finite() && p.is_finite()) {
            return;
        }
        let d = d + dd;
        self.x = Some((e + de, d));
        self.p = p;
        if !(self.applied && self.trusted) {
            self.settle(cfg, &d, &turned);
        }
    }

    /// While settling: the carried field `d` (after the update) must stay where it was when
    /// the settling started (within the chi-square gate of the two estimates' variances)
    /// while the body turns by `angle` rad more; a field that moves in the body frame as the
    /// body turns is not carried, and starts the settling again from where it is now.
    fn settle(&mut self, cfg: &CarriedFieldConfig<T>, d: &Vector3<T>, turned: &UnitQuaternion<T>) {
        let var = self.p.dd.trace();
        // Turned by `settle_rotation` away from `d0` is `d0 . moved <= |d0|² cos(angle)`
        // (`moved` has `d0`'s norm): the bound is worked out once per anchor.
        let anchor = |d: &Vector3<T>| (*d, var, d.norm_squared() * cfg.settle_rotation.cos());
        let Some((d0, var0, bound)) = self.anchor else {
            self.anchor = Some(anchor(d));
            return;
        };
        let drift = (d - d0).norm_squared();
        if drift * T::lit(3.0) > cfg.gate * (var + var0) {
            self.anchor = Some(anchor(d));
            self.settling = UnitQuaternion::identity();
            return;
        }
        // How far a field fixed in the world, equal to `d` at the start, would have turned
        // away from `d` in the body frame: the rotation about `d` itself reveals nothing.
        self.settling *= turned;
        let moved = self.settling.inverse_transform_vector(&d0);
        if cfg.settle_rotation <= T::zero() || d0.dot(&moved) <= bound {
            self.applied = true;
            self.trusted = true;
            self.anchor = None;
            self.settled_once = true;
        }
    }

    /// The estimate in magnetometer units, the filter's unit being `1 / scale` of them.
    pub fn estimate(
        &self,
        cfg: &CarriedFieldConfig<T>,
        scale: T,
    ) -> Option<CarriedFieldEstimate<T>> {
        let (_, d) = self.x?;
        let std = self.p.dd.diagonal().map(|v| v.max(T::zero()).sqrt());
        let correction = self.correction(cfg);
        Some(CarriedFieldEstimate {
            field: d / scale,
            std: std / scale,
            applied: correction.is_some(),
            rescue_only: correction.is_some_and(|c| c.1),
            openings: self.openings,
        })
    }
}

impl<T: Real, S: IncrementSource<T> + Clone> Eskf<T, S> {
    /// The carried field to subtract, when it is applied, and whether only from values the
    /// disturbance test rejects as they are.
    pub(super) fn carried_correction(&self) -> Option<(Vector3<T>, bool)> {
        self.config.carried_field?;
        if self.state.six_axis {
            return None;
        }
        self.state.carried.correction(&self.config.carried_field?)
    }

    /// Before the fresh value `m` (filter units, before the carried field is subtracted), the
    /// carried field `d` being subtracted from it in full: the first time since the start
    /// (see [`CarriedFieldConfig`], "At the start"), when `m - d` fails the disturbance test,
    /// the test's reference, learnt from values that carried `d`, is dropped, and `m - d`
    /// seeds it again; not after the online hard-iron estimate has re-anchored it. (Dropped
    /// whether `m - d` failed or not, a reference seeded by one value erred in dip enough to
    /// move the reported heading of a clean simulation by 18 %.)
    pub(super) fn relearn_reference_at_first_subtraction(
        &mut self,
        m: &Vector3<T>,
        d: &Vector3<T>,
    ) {
        // Not while the attitude recovers from a gyro fault: the dip the test takes from it
        // is the bridge's (the next value after the recovery decides).
        if self.state.reference_relearnt || self.recovering_from_gyro_fault() {
            return;
        }
        self.state.reference_relearnt = true;
        if self.disturbed_as_is(&(m - d)) {
            self.state.heading.gate = super::heading::MagGate::new();
        }
    }

    /// Whether the value `m` (filter units) would fail the magnetic disturbance test as it
    /// is, at the current attitude (the test's reference is not followed).
    pub(super) fn disturbed_as_is(&self, m: &Vector3<T>) -> bool {
        if self.state.x.is_none() {
            return false;
        }
        let up = self.state.predicted_up();
        let dip = crate::common::dip_angle(&up, m);
        let tilt_var = self.state.tilt_variance(&up);
        let uncertainty = T::lit(3.0) * tilt_var.max(T::zero()).sqrt();
        !self
            .state
            .heading
            .gate
            .passes(&self.config.mag_disturbance, m.norm(), dip, uncertainty)
    }

    /// Follows the carried field at the end of a step: the body's rotation of the step
    /// (`start_from_end`, over `dt` s), and the step's fresh value `m` before the carried field
    /// is subtracted; `healthy`: whether the gyro was.
    pub(super) fn track_carried_field(
        &mut self,
        start_from_end: &UnitQuaternion<T>,
        dt: f64,
        m: Option<Vector3<T>>,
        healthy: bool,
        suspect: bool,
    ) {
        let Some(cfg) = self.config.carried_field else {
            return;
        };
        if self.state.six_axis {
            return;
        }
        let nd = self.config.gyro.noise_density;
        // The step's angle squared, to second order (no trigonometry per sample).
        let angle2 = chord2(start_from_end);
        let dtt = T::lit(dt);
        let r = self.config.gyro_rate_noise;
        let var = nd * nd * dtt
            + if dt > 0.0 {
                r * r * angle2 / dtt
            } else {
                T::zero()
            };
        self.state.carried.advance(start_from_end, var, dt, healthy);
        if let (Some(m), true, false) = (m, healthy, suspect) {
            self.state.carried.observe(&cfg, &m);
        }
    }

    /// `sample` with the carried field subtracted ([`Self::carried_correction`]).
    pub(super) fn without_carried(sample: &ImuSample<T>, d: &Vector3<T>) -> ImuSample<T> {
        ImuSample {
            mag: sample.mag.map(|m| m - d),
            ..*sample
        }
    }
}
