//! The heading observation: the magnetometer's disturbance test (field norm and dip against
//! a learned reference, [`MagGate`]), the heading-only innovation of a fresh value, the
//! heading-projected update, and the innovations gathered over a period by their
//! information ([`HeadingMean`], also used by the TRIAD frames' heading).

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use triaid_measurement::{ImuSample, IncrementSource, Real};

use super::kernels::Jacobian;
use super::state::{block, ANCHOR, ATT};
use super::update::Projection;
use super::{period_elapsed, Eskf};
use crate::common::{check_positive, check_positive_f64, lowpass_alpha};
use crate::presets::FIELD_SPREAD_SMOOTHING_TAU;
use crate::{FilterError, FusionOutcome, RejectReason};

/// Magnetic disturbance detection against a reference (norm and dip) learned while the field is
/// undisturbed, re-learned when the field has changed for good.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields, default))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "T: serde::Serialize",
        deserialize = "T: Real + serde::Deserialize<'de>"
    ))
)]
pub struct MagDisturbanceConfig<T> {
    /// Largest relative deviation of the field norm from its reference (unitless, 0.05 = 5 %).
    /// Default [`FIELD_NORM_TOLERANCE`].
    ///
    /// [`FIELD_NORM_TOLERANCE`]: crate::presets::FIELD_NORM_TOLERANCE
    pub norm_tolerance: T,
    /// Largest deviation of the dip from its reference, rad. Default
    /// [`FIELD_DIP_TOLERANCE`].
    ///
    /// [`FIELD_DIP_TOLERANCE`]: crate::presets::FIELD_DIP_TOLERANCE
    pub dip_tolerance: T,
    /// Time constant with which the reference follows the undisturbed field, s. Default
    /// [`FIELD_REFERENCE_TAU`].
    ///
    /// [`FIELD_REFERENCE_TAU`]: crate::presets::FIELD_REFERENCE_TAU
    pub reference_tau: f64,
    /// A new field that stays within the tolerances of itself (norm and dip) for this long,
    /// s, while in motion, replaces the reference. `None`: never re-learn. Default
    /// [`FIELD_RELEARN_AFTER`].
    ///
    /// [`FIELD_RELEARN_AFTER`]: crate::presets::FIELD_RELEARN_AFTER
    #[cfg_attr(feature = "serde", serde(with = "crate::switch::value"))]
    pub relearn_after: Option<f64>,
    /// Time constant of the candidate reference while disturbed, s. Default
    /// [`FIELD_CANDIDATE_TAU`].
    ///
    /// [`FIELD_CANDIDATE_TAU`]: crate::presets::FIELD_CANDIDATE_TAU
    pub candidate_tau: f64,
    /// Time constant of the value the candidate is tested with, s: the norm and dip
    /// low-passed over it, so that single values do not restart a candidate that the field
    /// holds (in motion the norm varies by 1-2 µT from sample to sample with the
    /// orientation, and every value outside the tolerances restarted it: a filter started
    /// next to BROAD's stationary magnet, trial 28, never re-learnt the field). Default
    /// [`FIELD_CURRENT_TAU`].
    ///
    /// [`FIELD_CURRENT_TAU`]: crate::presets::FIELD_CURRENT_TAU
    pub current_tau: f64,
    /// [`relearn_after`](Self::relearn_after) for a reference not yet confirmed, s: the
    /// first value of a (re)started filter is its reference, a single sample that may have
    /// been taken in a disturbed field; the reference is confirmed once values have passed
    /// against it for this long, and until then a new, stable field replaces it after this
    /// long instead. Default [`FIELD_RELEARN_FIRST_AFTER`].
    ///
    /// [`FIELD_RELEARN_FIRST_AFTER`]: crate::presets::FIELD_RELEARN_FIRST_AFTER
    pub relearn_first_after: f64,
}

impl<T: Real> MagDisturbanceConfig<T> {
    pub(crate) fn validate(&self) -> Result<(), FilterError> {
        check_positive(self.norm_tolerance, "mag_disturbance.norm_tolerance")?;
        check_positive(self.dip_tolerance, "mag_disturbance.dip_tolerance")?;
        check_positive_f64(self.reference_tau, "mag_disturbance.reference_tau")?;
        check_positive_f64(self.candidate_tau, "mag_disturbance.candidate_tau")?;
        check_positive_f64(self.current_tau, "mag_disturbance.current_tau")?;
        check_positive_f64(
            self.relearn_first_after,
            "mag_disturbance.relearn_first_after",
        )?;
        if let Some(r) = self.relearn_after {
            check_positive_f64(r, "mag_disturbance.relearn_after")?;
        }
        Ok(())
    }
}

/// The learned field: norm (magnetometer units) and dip (rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldReference<T> {
    /// Field norm, magnetometer units (µT or unitless).
    pub norm: T,
    /// Dip, rad, positive downwards.
    pub dip: T,
}

impl<T: Real> FieldReference<T> {
    /// This reference moved towards `norm` and `dip` by the low-pass fraction `a`.
    fn toward(&self, norm: T, dip: T, a: T) -> Self {
        Self {
            norm: self.norm + (norm - self.norm) * a,
            dip: self.dip + (dip - self.dip) * a,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct MagGate<T: Real> {
    pub reference: Option<FieldReference<T>>,
    candidate: Option<(FieldReference<T>, f64)>,
    /// The norm and dip low-passed over [`MagDisturbanceConfig::current_tau`].
    current: Option<FieldReference<T>>,
    /// Time over which values have passed against the reference since it was set, s.
    confirmed_for: f64,
    last_t: Option<f64>,
}

impl<T: Real> MagGate<T> {
    pub fn new() -> Self {
        Self {
            reference: None,
            candidate: None,
            current: None,
            confirmed_for: 0.0,
            last_t: None,
        }
    }

    /// A gate whose reference is the magnetometer value `mag` of the sample at `t` with
    /// specific force `accel` (both body frame): the first value a (re)started filter uses.
    pub fn seeded(
        cfg: &MagDisturbanceConfig<T>,
        t: f64,
        mag: &Vector3<T>,
        accel: &Vector3<T>,
    ) -> Self {
        let mut gate = Self::new();
        // The first value becomes the reference: the test cannot fail.
        let _ = gate.test(
            cfg,
            t,
            mag.norm(),
            crate::common::dip_angle(accel, mag),
            T::zero(),
        );
        gate
    }

    /// Whether a value of `norm` and `dip` (rad) passes the test against the current
    /// reference, without following it (true before there is one).
    pub fn passes(
        &self,
        cfg: &MagDisturbanceConfig<T>,
        norm: T,
        dip: T,
        dip_uncertainty: T,
    ) -> bool {
        self.reference
            .is_none_or(|r| Self::within(cfg, &r, norm, dip, dip_uncertainty).is_ok())
    }

    fn within(
        cfg: &MagDisturbanceConfig<T>,
        r: &FieldReference<T>,
        norm: T,
        dip: T,
        dip_uncertainty: T,
    ) -> Result<(), RejectReason> {
        if !((norm / r.norm - T::one()).abs() <= cfg.norm_tolerance) {
            return Err(RejectReason::FieldNorm);
        }
        if !((dip - r.dip).abs() <= cfg.dip_tolerance + dip_uncertainty) {
            return Err(RejectReason::FieldDip);
        }
        Ok(())
    }

    /// Tests one fresh magnetometer value (norm, dip) at time `t`; `dip_uncertainty`, rad,
    /// is what the attitude the dip was computed with may add to it (3 sigma of the tilt),
    /// added to the dip tolerance. Negligible at a healthy gyro (0.1-1 deg), it matters
    /// after a gyro fault, whose tilt error kept the heading out until the gravity had
    /// corrected it: BROAD `freeze:10:1` 27.86 -> 27.71 deg, `saturate:250` 23.91 -> 23.58,
    /// `freeze:30:3` 19.50 -> 18.44; `freeze:7:0.5` 26.82 -> 30.88, but that is trial 32
    /// (a magnet 1 cm away) alone, which flips between about 30 and 110 deg under small
    /// changes (the other 14 trials 26.52 -> 25.34).
    pub fn test(
        &mut self,
        cfg: &MagDisturbanceConfig<T>,
        t: f64,
        norm: T,
        dip: T,
        dip_uncertainty: T,
    ) -> Result<(), RejectReason> {
        let dt = self.last_t.map_or(0.0, |p| (t - p).max(0.0));
        self.last_t = Some(t);
        let cur = match self.current {
            Some(c) => c.toward(norm, dip, lowpass_alpha::<T>(dt, cfg.current_tau)),
            None => FieldReference { norm, dip },
        };
        self.current = Some(cur);
        let Some(r) = self.reference else {
            self.reference = Some(FieldReference { norm, dip });
            return Ok(());
        };
        match Self::within(cfg, &r, norm, dip, dip_uncertainty) {
            Ok(()) => {
                self.candidate = None;
                self.confirmed_for += dt;
                self.reference = Some(r.toward(norm, dip, lowpass_alpha(dt, cfg.reference_tau)));
                Ok(())
            }
            Err(reason) => {
                if let Some(relearn) = cfg.relearn_after {
                    match self.candidate {
                        Some((c, since))
                            if Self::within(cfg, &c, cur.norm, cur.dip, T::zero()).is_ok() =>
                        {
                            let c =
                                c.toward(cur.norm, cur.dip, lowpass_alpha(dt, cfg.candidate_tau));
                            let relearn = if self.confirmed_for >= cfg.relearn_first_after {
                                relearn
                            } else {
                                relearn.min(cfg.relearn_first_after)
                            };
                            if t - since >= relearn {
                                self.reference = Some(c);
                                self.candidate = None;
                                self.confirmed_for = 0.0;
                                return Ok(());
                            }
                            self.candidate = Some((c, since));
                        }
                        _ => self.candidate = Some((cur, t)),
                    }
                }
                Err(reason)
            }
        }
    }
}

/// Smallest horizontal part of the field, as a fraction of its norm, for a heading
/// observation (below it, near the magnetic poles or with the field along the vertical, the
/// heading is ill-defined: the value is rejected as degenerate).
pub(super) const MIN_HORIZONTAL_FRACTION: f64 = 0.1;

/// Scalar heading innovations gathered between two updates (see
/// [`HeadingConfig::period`](super::HeadingConfig::period)), combined by their information.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct HeadingMean<T: Real> {
    /// `sum(1 / var_k)`, rad⁻².
    pub information: T,
    /// `sum(y_k / var_k)`, rad⁻¹.
    weighted: T,
    /// Time since the last update, s.
    pub time: f64,
}

impl<T: Real> HeadingMean<T> {
    pub fn new() -> Self {
        Self {
            information: T::zero(),
            weighted: T::zero(),
            time: 0.0,
        }
    }

    /// Adds the innovation `y` (rad) of variance `var` (rad²).
    fn add(&mut self, y: T, var: T) {
        let w = T::one() / var;
        self.information += w;
        self.weighted += y * w;
    }

    /// The prediction moved by `d` rad in the innovations' sense (an injection): each gathered
    /// innovation is now `y_k - d`.
    pub fn shift(&mut self, d: T) {
        self.weighted -= d * self.information;
    }

    /// The combined innovation and its variance, if anything was gathered; starts afresh.
    pub fn take(&mut self) -> Option<(T, T)> {
        let taken = (self.information > T::zero()).then(|| {
            (
                self.weighted / self.information,
                T::one() / self.information,
            )
        });
        *self = Self::new();
        taken
    }
}

/// The spread of the field's direction where the sensor moves, from the dip of the accepted
/// values (see [`HeadingConfig::report_field_spread`](super::HeadingConfig::report_field_spread)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FieldSpread<T: Real> {
    /// The dip's deviation from its reference, low-passed, rad.
    smoothed: T,
    /// Mean square of `smoothed`, rad².
    mean_square: T,
    /// What the sensor noise and the estimate's own tilt error leave of it, rad²: the
    /// variance of one value's dip through the low-pass, `var * a / (2 - a)` for a step's
    /// gain `a`, plus the tilt variance about the axis across the field's horizontal
    /// direction (that tilt moves the dip), averaged like it. Both are reported already.
    known: T,
    /// Time of the last value, s.
    last_t: Option<f64>,
}

impl<T: Real> FieldSpread<T> {
    pub fn new() -> Self {
        Self {
            smoothed: T::zero(),
            mean_square: T::zero(),
            known: T::zero(),
            last_t: None,
        }
    }

    /// Adds a value at time `t` whose dip deviates by `deviation` (rad) from the reference,
    /// with the dip's noise variance `noise_var` and the reported tilt variance about the
    /// horizontal axis across the field `across_var` (rad²); `tau`, s, the averaging of the
    /// mean square.
    fn follow(&mut self, t: f64, deviation: T, noise_var: T, across_var: T, tau: f64) {
        let dt = self.last_t.map_or(0.0, |p| (t - p).max(0.0));
        self.last_t = Some(t);
        let a = lowpass_alpha::<T>(dt, FIELD_SPREAD_SMOOTHING_TAU);
        self.smoothed += (deviation - self.smoothed) * a;
        let b = lowpass_alpha::<T>(dt, tau);
        self.mean_square += (self.smoothed * self.smoothed - self.mean_square) * b;
        let known = noise_var * a / (T::lit(2.0) - a) + across_var;
        self.known += (known - self.known) * b;
    }

    /// The direction's variance, rad²: the mean square less the known part.
    pub(super) fn variance(&self) -> T {
        (self.mean_square - self.known).max(T::zero())
    }
}

/// The magnetometer's running state: the disturbance test and the gathered innovations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct HeadingState<T: Real> {
    /// The learned field and the disturbance test.
    pub gate: MagGate<T>,
    /// Heading innovations gathered since the last heading update.
    pub mean: HeadingMean<T>,
    /// Until when, s, the heading recovers from a gyro fault (see
    /// [`Eskf::gravity_after_gyro_fault`]).
    pub recover_until: Option<f64>,
    /// While recovering: the previous update's innovation left after its correction, and
    /// its variance, rad and rad².
    previous: Option<(T, T)>,
    /// The field's direction spread ([`HeadingConfig::report_field_spread`]).
    ///
    /// [`HeadingConfig::report_field_spread`]: super::HeadingConfig::report_field_spread
    pub spread: FieldSpread<T>,
}

impl<T: Real> HeadingState<T> {
    pub fn new() -> Self {
        Self {
            gate: MagGate::new(),
            mean: HeadingMean::new(),
            recover_until: None,
            previous: None,
            spread: FieldSpread::new(),
        }
    }
}

/// The observation row of a heading innovation about the body-frame `up`: its attitude part
/// and its anchor entry; `upᵀ` and 0 for the magnetometer, `-upᵀ` and 1 for a TRIAD frame
/// (whose heading is measured against the anchor).
pub(super) fn heading_row<T: Real>(up: &Vector3<T>, frame: bool) -> (Vector3<T>, T) {
    if frame {
        (-up, T::one())
    } else {
        (*up, T::zero())
    }
}

/// `atan2(s, c)`, by the Taylor series of `atan(s / c)` when that ratio is below 0.05
/// (`c > 0`; the heading innovations of a tracking filter), where the terms to the 11th
/// power are exact to f64 rounding (the first omitted, `z^13 / 13`, is below 1e-18 of `z`),
/// and by `atan2` otherwise.
fn small_atan2<T: Real>(s: T, c: T) -> T {
    if c > T::zero() && s.abs() <= T::lit(0.05) * c {
        let z = s / c;
        let z2 = z * z;
        let series = T::lit(-1.0 / 11.0);
        let series = series * z2 + T::lit(1.0 / 9.0);
        let series = series * z2 - T::lit(1.0 / 7.0);
        let series = series * z2 + T::lit(1.0 / 5.0);
        let series = series * z2 - T::lit(1.0 / 3.0);
        z + z * z2 * series
    } else {
        s.atan2(c)
    }
}

impl<T: Real, S: IncrementSource<T> + Clone> Eskf<T, S> {
    /// What a unit tilt variance about each horizontal axis adds to the attitude covariance
    /// besides itself (body frame, `up` the body-frame vertical) while the magnetometer
    /// holds the heading: `t² up upᵀ - t (n upᵀ + up nᵀ)`, `n` magnetic north's horizontal
    /// direction and `t = tan(dip)` of the learned field. The heading observation turns the
    /// estimate about the vertical until the field's horizontal part points north again;
    /// after a tilt error `a` about `n` that takes a heading error of `-t a`, so that the
    /// error is a turn about the field itself (`n - t up` per unit of `a`), which leaves the
    /// magnetometer nothing to see. A tilt about the horizontal axis across the field only
    /// moves the dip and leaves the heading alone. `None` without a magnetometer heading
    /// (6-axis, no heading observation, no field learned yet).
    pub(super) fn tilt_heading_coupling(&self, up: &Vector3<T>) -> Option<Matrix3<T>> {
        self.config.heading.as_ref()?;
        if self.state.six_axis {
            return None;
        }
        let reference = self.state.heading.gate.reference?;
        let x = self.state.x.as_ref()?;
        let (nx, ny) = self.coef.north;
        let north = x
            .nav_from_body
            .inverse_transform_vector(&Vector3::new(nx, ny, T::zero()));
        let north = (north - up * up.dot(&north)).try_normalize(T::zero())?;
        let (s, c) = reference.dip.sin_cos();
        let t = s / c.max(T::lit(MIN_HORIZONTAL_FRACTION));
        let cross = north * up.transpose() + up * north.transpose();
        Some(up * up.transpose() * (t * t) - cross * t)
    }

    /// Fuses a fresh magnetometer value (body frame, magnetometer units: it is scaled as every
    /// value is, see [`HeadingConfig::mag_noise_relative`](super::HeadingConfig::mag_noise_relative))
    /// as a heading observation, after the disturbance test. The correction turns the
    /// estimate only about the nav vertical. With an applied hard-iron estimate, the value
    /// is corrected by it first (a value it leaves at nearly zero is rejected as
    /// degenerate).
    pub fn correct_heading(&mut self, mag: &Vector3<T>) -> FusionOutcome<T> {
        let mag = mag * self.state.mag_scale.unwrap_or_else(T::one);
        let Some(mag) = self.corrected_mag(&mag) else {
            return FusionOutcome::Rejected {
                reason: RejectReason::Degenerate,
                test_ratio: None,
            };
        };
        let outcome = self.observe_heading(&mag);
        self.inject();
        outcome
    }

    /// The magnetic disturbance test, once per fresh value, against the attitude as
    /// corrected by the observations fused so far (to first order, not injected yet; so
    /// that the dip is as clean as it gets). `Ok` when there is nothing to test.
    pub(super) fn test_mag(&mut self, sample: &ImuSample<T>) -> Result<(), RejectReason> {
        let Some(m) = sample.mag else { return Ok(()) };
        if self.config.heading.is_none() && self.config.triaid.is_none() {
            return Ok(());
        }
        let Some(x) = self.state.x else { return Ok(()) };
        let dth = ATT.of(&self.state.pending);
        let h_nav = x.nav_from_body.transform_vector(&(m + dth.cross(&m)));
        let n = m.norm();
        let dip = (-h_nav.z / n).clamp(-T::one(), T::one()).asin();
        // The dip is off by up to the tilt error (raised after a gyro fault, see
        // `Eskf::external_acceleration`): 3 sigma of it widen the tolerance.
        let tilt_var = self.state.tilt_variance(&self.state.predicted_up());
        let uncertainty = T::lit(3.0) * tilt_var.max(T::zero()).sqrt();
        let tested = self.state.heading.gate.test(
            &self.config.mag_disturbance,
            sample.t,
            n,
            dip,
            uncertainty,
        );
        if tested.is_ok() && !self.status.at_rest {
            self.follow_field_spread(sample.t, dip, tilt_var);
        }
        tested
    }

    /// Follows the field's direction spread with an accepted value's `dip` (rad) at time `t`
    /// in motion (see [`HeadingConfig::report_field_spread`](super::HeadingConfig::report_field_spread)),
    /// `tilt_var` the filter's tilt variance (both axes). Half of it and the tilt variance
    /// the covariance leaves out ([`Self::unestimated_tilt_variance`], per axis) are the
    /// tilt about the axis across the field, which moves the dip without being the field's.
    fn follow_field_spread(&mut self, t: f64, dip: T, tilt_var: T) {
        let Some(h) = self
            .config
            .heading
            .as_ref()
            .filter(|h| h.report_field_spread)
        else {
            return;
        };
        let Some(reference) = self.state.heading.gate.reference else {
            return;
        };
        let tau = self.config.mag_disturbance.reference_tau;
        self.state.heading.spread.follow(
            t,
            dip - reference.dip,
            h.mag_noise_relative * h.mag_noise_relative,
            tilt_var * T::lit(0.5) + self.unestimated_tilt_variance(),
            tau,
        );
    }

    /// The heading variance the field's direction spread adds to the reported covariance,
    /// rad²: `spread² / cos²(dip)` (zero until learnt, or when not asked for).
    pub(super) fn field_spread_variance(&self) -> T {
        let Some(reference) = self.state.heading.gate.reference else {
            return T::zero();
        };
        if !self.config.heading.is_some_and(|h| h.report_field_spread) {
            return T::zero();
        }
        let c = reference.dip.cos();
        let floor = T::lit(MIN_HORIZONTAL_FRACTION * MIN_HORIZONTAL_FRACTION);
        self.state.heading.spread.variance() / (c * c).max(floor)
    }

    /// The heading observation of a sample after a step `dt` (s), `mag_ok` the disturbance
    /// test of its magnetometer value: gathered over the period with gyro propagation, fused
    /// at once otherwise.
    pub(super) fn update_heading(
        &mut self,
        sample: &ImuSample<T>,
        dt: f64,
        mag_ok: Result<(), RejectReason>,
    ) {
        let Some((period, gate)) = self.config.heading.as_ref().map(|h| (h.period, h.gate)) else {
            return;
        };
        let gathered = period > 0.0 && self.config.propagation == super::Propagation::Gyro;
        if let Some(m) = sample.mag {
            self.status.heading = match mag_ok {
                Ok(()) if gathered => match self.heading_innovation(&m) {
                    Ok((y, var, up)) => {
                        self.observe_drift(sample.t, &m, &sample.accel, (y, var, &up));
                        self.gather(y, var, &up, false, gate)
                    }
                    Err(rejected) => Some(rejected),
                },
                Ok(()) => Some(self.observe_heading(&m)),
                Err(reason) => Some(FusionOutcome::Rejected {
                    reason,
                    test_ratio: None,
                }),
            };
        }
        if gathered {
            let mean = &mut self.state.heading.mean;
            mean.time += dt;
            if period_elapsed(mean.time, dt, period) {
                if let Some((y, var)) = mean.take() {
                    let up = self.state.predicted_up();
                    self.recover_heading(sample.t, y, var, &up);
                    self.status.heading = Some(self.fuse_heading(y, var, &up, false, None));
                }
            }
        }
    }

    /// During a gyro fault of all axes and while the heading recovers after it (see
    /// [`Eskf::gravity_after_gyro_fault`]), the prediction carries the bridge's error, which
    /// its covariance does not foresee (a held rate's, measured on the motion before: on
    /// BROAD's hand-held motion 0.1 deg of heading std with 50 deg of error). When the
    /// innovation `y` (rad, variance `var`, about the body-frame `up`) is larger than its
    /// predicted spread and agrees with the previous update's (what that update left of its
    /// innovation, within 3 sigma of the two values' noise), the heading variance is raised
    /// by the excess, so that the update corrects at the speed the disagreement calls for.
    /// A bridge's error changes little from one update to the next; a disturbance coming on
    /// (values that still pass the norm and dip tests) moves the innovation, and is not
    /// followed. BROAD, mean total over the 15 public trials: `freeze:10:1` 29.49 -> 27.86
    /// deg, `drop:10:1` 29.28 -> 27.29, `freeze:20:2` 20.45 -> 19.22, `freeze:30:3` 20.50
    /// -> 19.50, `freeze:7:0.5` 28.85 -> 26.82; without the agreement test 29.32 (trial 32,
    /// a magnet attached, followed its onset by 50 deg). Not after clipping: in the fast
    /// rotation that clips, the magnetometer's latency errs by as much as the clipping lost
    /// (`saturate:500` 8.50 -> 9.62, `saturate:250` 23.91 -> 28.88 with it).
    fn recover_heading(&mut self, t: f64, y: T, var: T, up: &Vector3<T>) {
        let hs = &mut self.state.heading;
        let Some(until) = hs.recover_until else {
            return;
        };
        if t >= until {
            hs.recover_until = None;
            hs.previous = None;
            return;
        }
        let previous = hs.previous;
        let mut pa = super::state::block_mut(&mut self.state.p, ATT, ATT);
        let s = (up.transpose() * &pa * up)[(0, 0)] + var;
        let agrees = previous.is_some_and(|(left, left_var)| {
            let d = y - left;
            d * d <= T::lit(9.0) * (var + left_var)
        });
        let raised = agrees && y * y > s;
        if raised {
            pa += up * up.transpose() * (y * y - s);
        }
        let s = if raised { y * y } else { s };
        self.state.heading.previous = Some((y * var / s, var));
    }

    /// [`Self::correct_heading`] without the injection.
    fn observe_heading(&mut self, mag: &Vector3<T>) -> FusionOutcome<T> {
        match self.heading_innovation(mag) {
            Ok((y, var, up)) => {
                self.fuse_heading(y, var, &up, false, self.config.heading.and_then(|h| h.gate))
            }
            Err(rejected) => rejected,
        }
    }

    /// The heading innovation of a fresh magnetometer value (body frame): the angle, rad,
    /// from the measured horizontal field to magnetic north, its variance, rad², and the
    /// body-frame up direction it was taken about.
    fn heading_innovation(&self, mag: &Vector3<T>) -> Result<(T, T, Vector3<T>), FusionOutcome<T>> {
        let (Some(x), Some(cfg)) = (self.state.x.as_ref(), self.config.heading.as_ref()) else {
            return Err(FusionOutcome::Rejected {
                reason: RejectReason::Stale,
                test_ratio: None,
            });
        };
        let norm = mag.norm();
        let h_nav = x.nav_from_body.transform_vector(mag);
        let hor2 = h_nav.x * h_nav.x + h_nav.y * h_nav.y;
        let min_hor = norm * T::lit(MIN_HORIZONTAL_FRACTION);
        if !(hor2 > min_hor * min_hor) {
            return Err(FusionOutcome::Rejected {
                reason: RejectReason::Degenerate,
                test_ratio: None,
            });
        }
        // The angle from the horizontal field to magnetic north (unit vector `n` in the nav
        // horizontal plane), positive about nav z: atan2(h x n, h . n), within (-pi, pi].
        let (nx, ny) = self.coef.north;
        let y = small_atan2(h_nav.x * ny - h_nav.y * nx, h_nav.x * nx + h_nav.y * ny);
        let up = self.state.predicted_up();
        let var = (cfg.mag_noise_relative * cfg.mag_noise_relative + self.state.carried_var) / hor2
            + cfg.noise_floor * cfg.noise_floor;
        Ok((y, var, up))
    }

    /// Fuses a heading innovation `y` (rad, variance `var`) about the body-frame `up`: of the
    /// magnetometer (Jacobian `upᵀ` on the attitude) or of a TRIAD frame (`-upᵀ` on the
    /// attitude, 1 on the anchor).
    pub(super) fn fuse_heading(
        &mut self,
        y: T,
        var: T,
        up: &Vector3<T>,
        frame: bool,
        gate: Option<T>,
    ) -> FusionOutcome<T> {
        let (att, anchor) = heading_row(up, frame);
        let h = Jacobian {
            att: Some(att.transpose()),
            bias: None,
            anchor: frame.then(|| SVector::<T, 1>::new(anchor)),
            scale: None,
        };
        let y = SVector::<T, 1>::new(y);
        let r = SMatrix::<T, 1, 1>::new(var);
        self.fuse(&y, &h, &r, gate, Projection::Heading(up), T::one())
    }

    /// Gathers a heading innovation (see [`Self::fuse_heading`] for `frame`) for the next
    /// update, after its own chi-square test against the current prediction (so that an
    /// outlier is left out alone, as when each value is fused); returns the rejection.
    pub(super) fn gather(
        &mut self,
        y: T,
        var: T,
        up: &Vector3<T>,
        frame: bool,
        gate: Option<T>,
    ) -> Option<FusionOutcome<T>> {
        // With the row h of `fuse_heading`: y - h dx_pending and h P hᵀ + var.
        let (att, anchor) = heading_row(up, frame);
        let (p, pending) = (&self.state.p, &self.state.pending);
        let pa = block(p, ATT, ATT);
        let mut s = (att.transpose() * pa * att)[(0, 0)] + var;
        let mut ye = y - att.dot(&ATT.of(pending));
        if frame && self.coef.active.anchor() {
            let pac = block(p, ATT, ANCHOR).into_owned();
            let c = ANCHOR.start;
            s += anchor * anchor * p[(c, c)] + T::lit(2.0) * anchor * att.dot(&pac);
            ye -= anchor * pending[c];
        }
        if let Some(g) = gate {
            let ratio = ye * ye / s / g;
            if !(ratio <= T::one()) {
                return Some(FusionOutcome::Rejected {
                    reason: RejectReason::InnovationGate,
                    test_ratio: Some(ratio),
                });
            }
        }
        let mean = if frame {
            &mut self.state.frame.mean
        } else {
            &mut self.state.heading.mean
        };
        mean.add(y, var);
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RATE: f64 = 286.0;

    /// Feeds norms (µT, dip 60 deg) at `RATE` from `t0` for `duration` s, `norm_at(k)` for the
    /// k-th value; returns the time of the first value accepted, if any.
    fn feed(
        gate: &mut MagGate<f64>,
        cfg: &MagDisturbanceConfig<f64>,
        t0: f64,
        duration: f64,
        norm_at: impl Fn(usize) -> f64,
    ) -> Option<f64> {
        let dip = 60f64.to_radians();
        let n = (duration * RATE) as usize;
        (0..n).find_map(|k| {
            let t = t0 + k as f64 / RATE;
            gate.test(cfg, t, norm_at(k), dip, 0.0).is_ok().then_some(t)
        })
    }

    /// A field of 44 µT varying by +-1.5 µT from value to value, with one value 3 µT off
    /// (beyond 5 % of 44) every 0.5 s: what the norm does in motion.
    fn moving_field(k: usize) -> f64 {
        let wobble = if k % 2 == 0 { 1.5 } else { -1.5 };
        44.0 + if k % 143 == 0 { 3.0 } else { wobble }
    }

    /// Seeded from one value of 70 µT (next to a magnet), the gate takes the real field after
    /// `relearn_first_after` (5 s) of it, not `relearn_after` (20 s), and the occasional
    /// value beyond the tolerances does not restart the candidate; tested value by value (a
    /// `current_tau` far below the sample interval, the gate as it was) it never does.
    #[test]
    fn a_seeded_reference_gives_way_to_the_field_after_five_seconds() {
        let cfg = MagDisturbanceConfig::<f64>::default();
        let mut gate = MagGate::new();
        assert!(gate.test(&cfg, 0.0, 70.0, 60f64.to_radians(), 0.0).is_ok());
        let accepted = feed(&mut gate, &cfg, 0.01, 30.0, moving_field).expect("re-learnt");
        assert!(
            (cfg.relearn_first_after..cfg.relearn_first_after + 0.5).contains(&accepted),
            "accepted at {accepted} s"
        );
        let raw = MagDisturbanceConfig {
            current_tau: 1e-9,
            ..cfg
        };
        let mut gate = MagGate::new();
        assert!(gate.test(&raw, 0.0, 70.0, 60f64.to_radians(), 0.0).is_ok());
        assert_eq!(feed(&mut gate, &raw, 0.01, 30.0, moving_field), None);
    }

    /// A reference that values have passed against for longer than `relearn_first_after` is
    /// confirmed: a new stable field replaces it only after `relearn_after` (20 s).
    #[test]
    fn a_confirmed_reference_gives_way_only_after_twenty_seconds() {
        let cfg = MagDisturbanceConfig::<f64>::default();
        let mut gate = MagGate::new();
        let dip = 60f64.to_radians();
        for k in 0..(10.0 * RATE) as usize {
            let t = k as f64 / RATE;
            assert!(gate.test(&cfg, t, 44.0, dip, 0.0).is_ok());
        }
        let start = 10.0;
        let accepted = feed(&mut gate, &cfg, start, 40.0, |_| 50.0).expect("re-learnt");
        let relearn = cfg.relearn_after.expect("on by default");
        assert!(
            (start + relearn..start + relearn + 0.5).contains(&accepted),
            "accepted at {accepted} s"
        );
    }
}
