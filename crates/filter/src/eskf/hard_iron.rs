//! The online hard-iron estimate ([`EskfConfig::hard_iron`](super::EskfConfig::hard_iron),
//! off by default): the magnetometer's constant offset `b` (body frame) learned while the
//! device turns, and subtracted from every fresh value before the disturbance test, the
//! heading observation and the TRIAD frames once the estimate's own covariance says it has
//! converged.
//!
//! (The model and its choices are documented on [`HardIronConfig`].)

use nalgebra::{Matrix3, SMatrix, SVector, UnitQuaternion, Vector3};
use triaid_measurement::{ImuSample, IncrementSource, Real};

use super::Eskf;
use crate::common::{check_non_negative, check_positive, invalid};
use crate::{FilterError, FusionOutcome, RejectReason};

/// Smallest norm of a corrected value, as a fraction of the estimated field norm: a value
/// the correction brings (nearly) to zero is no field direction (and far beyond any
/// disturbance gate); it is dropped as if there were no fresh value.
const MIN_CORRECTED_FRACTION: f64 = 0.1;

/// Settings of the online hard-iron estimate. Every magnitude is a fraction of the field
/// norm (unitless), so that they hold in µT, gauss or raw counts.
///
/// ## Model
/// An offset moves the sphere of the readings off the origin: `|m - b|² = r²`, with `r` the
/// field's norm. Written `|m|² = 2 mᵀ b + c` with `c = r² - |b|²`, it is **linear** in
/// `θ = (b, c)`: a 4-state Kalman filter over `θ` (the recursive form of the algebraic
/// sphere fit that offline calibrations start from) with the scalar observation `z = |m|²`,
/// `H = (2 mᵀ, 1)`. Its noise: with per-axis noise `σ r` on `m` (`σ` =
/// [`HardIronConfig::noise_relative`], a fraction of the field norm), the residual
/// `|m - b|² - r² = 2 (m_true - b)ᵀ n + |n|²` has variance `4 σ² r⁴` (to first order; its
/// mean `3 σ² r²` is taken up by `c` and leaves `b` alone). The offset follows a random walk
/// ([`HardIronConfig::random_walk`]), so the estimate follows a slow change and its variance
/// grows, slowly, while nothing observes it.
///
/// The estimate does not use the attitude. The alternative, `m = Rᵀ m_nav + b` with the
/// attitude `R` and the nav field in the state, observes `b` through the heading the same
/// magnetometer gives, so a wrong offset is partly absorbed as a heading error (and a
/// magnetic disturbance as an offset); the sphere needs no attitude and is observable from
/// the readings' geometry alone, which is what decides whether an offset can be learned at
/// all. Its price is that it needs rotation about more than one axis: turning about one axis
/// traces a circle, which leaves the offset along that axis unobserved; the covariance says
/// so and the estimate is then not applied.
///
/// ## What enters
/// - **Only new orientations.** A value enters only once the body (the filter's attitude,
///   which the gyro keeps accurate from one value to the next whatever the offset) has
///   turned by [`HardIronConfig::min_rotation`] since the last value that entered. A still
///   sensor adds nothing: its noise cloud is no sphere, and fitting one to it, value after
///   value, would make up information (`N / r²` after `N` values, from the noise's own
///   spread) and an offset. So the estimate of a still sensor does not move at all, and its
///   covariance stays the prior's: it says that it is unobserved. (A test on the values
///   themselves, a step of some fraction of the field norm, needs the noise in the
///   magnetometer's units, which the offset hides until it is known: on BROAD trial 05 with
///   15/-8/22 µT injected, the first value's norm is 25 µT, not 44, and the noise of the
///   first 35 s at rest passed such a step and started a wrong fit.)
/// - **The fit must hold.** The mean normalised squared residual of the recent values must be
///   at most 4 for the estimate to be applied: values that do not lie on one sphere (a
///   magnet attached during the run mixes two offsets; BROAD trial 32 was at 100 deg total
///   RMSE without this test) are not taken for an offset.
/// - **Not a disturbance.** Once the estimate is applied, a value that the magnetic
///   disturbance test ([`MagDisturbanceConfig`](super::MagDisturbanceConfig): norm and dip
///   against the learned field, on the corrected value) rejects does not enter; before that
///   the test sees the offset itself (the raw norm varies by `±|b|` as the device turns), so
///   only the estimator's own test guards it.
/// - **Not an outlier.** A value whose residual fails a chi-square test against the
///   estimate's prediction ([`HardIronConfig::gate`]) does not enter.
/// - **Bounded.** An estimate whose `|b|` exceeds [`HardIronConfig::max_offset`] times the
///   estimated field norm is never applied. (It is not projected onto that ball: a
///   projection moves the estimate without its covariance, whose residuals then fail the
///   gate, and the estimate locks onto the projected value; on one simulated seed out of
///   eight an early estimate beyond the bound did just that, 28 µT off. Left alone, the
///   filter's next values bring it back.) NaN and infinity never enter: a value or an
///   update that is not finite is dropped and the estimate is unchanged.
///
/// ## Applied once converged
/// The estimate is applied once the root of the trace of its offset covariance is at most
/// [`HardIronConfig::converged_std`] of the field norm. At that moment the filter's
/// magnetometer unit becomes the estimated field norm (the noise figures are fractions of
/// the field norm: before, the unit was the norm of the first raw value, which the offset
/// shifts), the heading is re-anchored on the corrected value by a reset, as a 6-axis
/// filter's is on its first value (the estimate turned about the vertical onto it, the
/// heading variance that of a TRIAD start, the TRIAD anchor and the field reference of the
/// disturbance test from that value): the heading learned from the uncorrected values may be
/// tens of degrees off, too far for a linearised update. From then on every fresh value is
/// corrected with the current estimate, which keeps being refined, for the rest of the run
/// (the estimate is part of the filter's state: [`AttitudeFilter::reset`] and a time jump
/// start it afresh).
///
/// [`AttitudeFilter::reset`]: crate::AttitudeFilter::reset
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default),
    serde(bound(deserialize = "T: Real + serde::Deserialize<'de>"))
)]
pub struct HardIronConfig<T> {
    /// Standard deviation per axis of a value about the sphere (white noise and the field's
    /// non-uniformity), fraction of the field norm. Default
    /// [`MAG_NOISE_RELATIVE`](crate::presets::MAG_NOISE_RELATIVE) (the BROAD IMU's 0.7 µT
    /// in 44 µT; its offline fit leaves a 1.8 % radial residual, the same order).
    pub noise_relative: T,
    /// Prior standard deviation of each offset component, fraction of the first value's
    /// norm (a diffuse prior). Default [`HARD_IRON_INITIAL_STD`].
    ///
    /// [`HARD_IRON_INITIAL_STD`]: crate::presets::HARD_IRON_INITIAL_STD
    pub initial_std: T,
    /// Largest offset norm, fraction of the estimated field norm: an estimate beyond it is not
    /// applied. Default [`HARD_IRON_MAX_OFFSET`].
    ///
    /// [`HARD_IRON_MAX_OFFSET`]: crate::presets::HARD_IRON_MAX_OFFSET
    pub max_offset: T,
    /// The estimate is applied once `sqrt(trace)` of its offset covariance is at most this,
    /// fraction of the field norm. Default [`HARD_IRON_CONVERGED_STD`].
    ///
    /// [`HARD_IRON_CONVERGED_STD`]: crate::presets::HARD_IRON_CONVERGED_STD
    pub converged_std: T,
    /// Smallest rotation of the body (the filter's attitude) since the last value that
    /// entered, for a value to enter, rad. Default [`HARD_IRON_MIN_ROTATION`].
    ///
    /// [`HARD_IRON_MIN_ROTATION`]: crate::presets::HARD_IRON_MIN_ROTATION
    pub min_rotation: T,
    /// Random walk of each offset component, fraction of the field norm per √s. Default
    /// [`HARD_IRON_RANDOM_WALK`].
    ///
    /// [`HARD_IRON_RANDOM_WALK`]: crate::presets::HARD_IRON_RANDOM_WALK
    pub random_walk: T,
    /// Chi-square gate on the residual of a value (squared over its predicted variance);
    /// `None` disables it. Default [`CHI2_999_1DOF`](crate::presets::CHI2_999_1DOF).
    #[cfg_attr(feature = "serde", serde(with = "crate::switch::value"))]
    pub gate: Option<T>,
}

impl<T: Real> HardIronConfig<T> {
    pub(crate) fn validate(&self) -> Result<(), FilterError> {
        check_positive(self.noise_relative, "hard_iron.noise_relative")?;
        check_positive(self.initial_std, "hard_iron.initial_std")?;
        check_positive(self.max_offset, "hard_iron.max_offset")?;
        check_positive(self.converged_std, "hard_iron.converged_std")?;
        check_non_negative(self.min_rotation, "hard_iron.min_rotation")?;
        check_non_negative(self.random_walk, "hard_iron.random_walk")?;
        if let Some(g) = self.gate {
            check_positive(g, "hard_iron.gate")?;
        }
        if !(self.converged_std < self.initial_std) {
            return Err(invalid(
                "hard_iron.converged_std",
                "must be below hard_iron.initial_std (the prior would count as converged)",
            ));
        }
        Ok(())
    }
}

/// The hard-iron estimate as the filter reports it ([`AttitudeFilter::hard_iron`](crate::AttitudeFilter::hard_iron)),
/// in magnetometer units (those of [`ImuSample::mag`](triaid_measurement::ImuSample::mag)),
/// body frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HardIronEstimate<T> {
    /// The offset `b` (raw = field + `b`), magnetometer units, body frame.
    pub offset: Vector3<T>,
    /// Its standard deviation per axis, magnetometer units.
    pub std: Vector3<T>,
    /// The field norm the estimate implies (the sphere's radius), magnetometer units.
    pub field_norm: T,
    /// Whether the estimate is subtracted from the values (it has converged once).
    pub applied: bool,
    /// Number of values that entered the estimate.
    pub values: u32,
}

/// The estimator's state, in the filter's magnetometer unit (see the module documentation).
///
/// The covariance is kept *normalised*: the Kalman filter runs with the residual variance
/// `4 σ²` of a unit field (`σ` = [`HardIronConfig::noise_relative`]), and the covariance in
/// the filter's unit is `P r̂⁴`, with `r̂` the current radius. Every value's noise, `4 σ² r⁴`,
/// has the same (unknown) `r`, so its scale changes no estimate; keeping it out means that a
/// radius that is still wrong at the start (with an offset, the first values all sit at one
/// end of the sphere, and their norm is not the field's) makes no value count more or less
/// than another.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct HardIronState<T: Real> {
    /// `(b, c)`, `c = r² - |b|²`; `None` before the first value.
    theta: Option<SVector<T, 4>>,
    /// Normalised covariance of `theta` (see above).
    p: SMatrix<T, 4, 4>,
    /// The attitude (`nav_from_body`) and time, s, of the last value that entered.
    last: Option<(UnitQuaternion<T>, f64)>,
    /// Whether the estimate is applied.
    pub applied: bool,
    /// Values that entered.
    pub values: u32,
    /// Mean squared norm of the values that entered.
    mean_norm2: T,
    /// The squared radius that scales the normalised covariance (see `noise_radius2`), as of
    /// the last value that entered.
    scale2: Option<T>,
    /// Mean normalised squared residual of the recent values that entered (see
    /// [`FIT_WINDOW`]).
    nis: T,
}

/// Number of recent values over which the residuals are averaged for the fit test: the
/// weight of each new value is `1 / min(n, FIT_WINDOW)`.
const FIT_WINDOW: f64 = 50.0;
/// Largest mean normalised squared residual of the recent values for the estimate to be
/// applied: 4, the values lying on the sphere within twice the noise figure. Values that
/// do not lie on one sphere (a magnet attached during the run, so that two offsets are
/// mixed; a field that changes from place to place) fail it, and the estimate is not
/// applied.
const MAX_FIT_NIS: f64 = 4.0;

impl<T: Real> HardIronState<T> {
    pub fn new() -> Self {
        Self {
            theta: None,
            p: SMatrix::zeros(),
            last: None,
            applied: false,
            values: 0,
            mean_norm2: T::zero(),
            scale2: None,
            nis: T::zero(),
        }
    }

    /// The prior: no offset, radius 1 (the unit is the first value's norm), `c = 1 - 2 m0ᵀ b`
    /// uncertain by what the offset's prior makes of it (`2 s` for a unit `m0`) and by 1.
    fn start(cfg: &HardIronConfig<T>) -> (SVector<T, 4>, SMatrix<T, 4, 4>) {
        let s2 = cfg.initial_std * cfg.initial_std;
        let sc = T::one() + T::lit(2.0) * cfg.initial_std;
        let p = SMatrix::<T, 4, 4>::from_diagonal(&SVector::<T, 4>::new(s2, s2, s2, sc * sc));
        (
            SVector::<T, 4>::new(T::zero(), T::zero(), T::zero(), T::one()),
            p,
        )
    }

    /// The offset, if any value has entered.
    pub fn offset(&self) -> Option<Vector3<T>> {
        self.theta.map(|t| t.fixed_rows::<3>(0).into_owned())
    }

    /// The squared field norm, `c + |b|²` (positive for a valid estimate).
    fn radius2(theta: &SVector<T, 4>) -> T {
        let b = theta.fixed_rows::<3>(0);
        theta[3] + b.dot(&b)
    }

    /// The estimated field norm, when the estimate gives one.
    pub fn radius(&self) -> Option<T> {
        let r2 = Self::radius2(self.theta.as_ref()?);
        (r2 > T::zero() && r2.is_finite()).then(|| r2.sqrt())
    }

    /// `P r̂⁴` for the squared radius `r2`.
    fn scaled(p: &SMatrix<T, 4, 4>, r2: T) -> SMatrix<T, 4, 4> {
        p * (r2 * r2)
    }

    /// The squared radius that scales the noise: the estimate's, but at least the smallest
    /// one an admissible offset allows for the values seen (`|m| <= (1 + max_offset) r`, with
    /// the rms norm of the values for `|m|`). A fit to a small patch of the sphere can put
    /// its centre near the values and its radius near zero; scaled by that radius, its
    /// covariance would look as small as it likes (and the gate then keeps out the values that
    /// would correct it).
    fn noise_radius2(&self, cfg: &HardIronConfig<T>, theta: &SVector<T, 4>, mean_norm2: T) -> T {
        let f = T::one() + cfg.max_offset;
        let floor = mean_norm2 / (f * f);
        let r2 = Self::radius2(theta);
        if r2.is_finite() && r2 > floor {
            r2
        } else {
            floor
        }
    }

    /// The squared radius when the estimate knows it to 10 % (its square to 20 %, one
    /// standard deviation: `J P Jᵀ` with `J = (2 bᵀ, 1)`).
    fn radius_known(theta: &SVector<T, 4>, p: &SMatrix<T, 4, 4>, scale2: T) -> Option<T> {
        let r2 = Self::radius2(theta);
        if !(r2 > T::zero() && r2.is_finite()) {
            return None;
        }
        let b = theta.fixed_rows::<3>(0);
        let two = T::lit(2.0);
        let j = SVector::<T, 4>::new(b[0] * two, b[1] * two, b[2] * two, T::one());
        let var = j.dot(&(Self::scaled(p, scale2) * j));
        let tol = T::lit(0.2) * r2;
        (var <= tol * tol).then_some(r2)
    }

    /// The offset's covariance block, in the filter's unit (zero before the first value).
    pub fn offset_covariance(&self) -> Matrix3<T> {
        let r2 = self.scale2.unwrap_or_else(T::one);
        Self::scaled(&self.p, r2)
            .fixed_view::<3, 3>(0, 0)
            .into_owned()
    }

    /// Whether the estimate may be applied: a valid radius, the offset within its bound,
    /// the recent values on the sphere ([`MAX_FIT_NIS`]) and `sqrt(trace)` of its covariance
    /// within `converged_std` of the radius.
    pub fn converged(&self, cfg: &HardIronConfig<T>) -> bool {
        let (Some(theta), Some(r)) = (self.theta, self.radius()) else {
            return false;
        };
        let b = theta.fixed_rows::<3>(0);
        let tr = self.offset_covariance().trace();
        tr.is_finite()
            && self.nis <= T::lit(MAX_FIT_NIS)
            && tr.sqrt() <= cfg.converged_std * r
            && b.norm() <= cfg.max_offset * r
    }

    /// The unit changes: every value is multiplied by `k` from now on (the normalised
    /// covariance of `D θ`, `D = diag(k, k, k, k²)`, is `D P D / k⁴`).
    pub fn rescale(&mut self, k: T) {
        let d = SVector::<T, 4>::new(k, k, k, k * k);
        if let Some(theta) = self.theta.as_mut() {
            theta.component_mul_assign(&d);
        }
        let dm = SMatrix::<T, 4, 4>::from_diagonal(&d);
        let k2 = k * k;
        self.p = dm * self.p * dm / (k2 * k2);
        self.mean_norm2 *= k2;
        if let Some(s2) = self.scale2.as_mut() {
            *s2 *= k2;
        }
    }

    /// Offers a fresh value `m` (filter units, uncorrected) at time `t` (s), the filter's
    /// attitude being `q`; `gate` the disturbance test's verdict (ignored before the estimate
    /// is applied). `None` when the value brings nothing new (the body has turned less than
    /// `min_rotation` since the last value that entered), otherwise whether it entered.
    pub fn offer(
        &mut self,
        cfg: &HardIronConfig<T>,
        m: &Vector3<T>,
        q: &UnitQuaternion<T>,
        t: f64,
        gate: Result<(), RejectReason>,
    ) -> Option<FusionOutcome<T>> {
        let rejected = |reason, test_ratio| Some(FusionOutcome::Rejected { reason, test_ratio });
        if !(m.iter().all(|x| x.is_finite())
            && t.is_finite()
            && q.coords.iter().all(|x| x.is_finite()))
        {
            return rejected(RejectReason::Degenerate, None);
        }
        if let Some((q0, _)) = &self.last {
            if !(q0.angle_to(q) >= cfg.min_rotation) {
                return None;
            }
        }
        if self.applied {
            if let Err(reason) = gate {
                return rejected(reason, None);
            }
        }
        let (theta, mut p) = match self.theta {
            Some(theta) => (theta, self.p),
            None => Self::start(cfg),
        };
        let n = T::lit(f64::from(self.values) + 1.0);
        let mean_norm2 = (self.mean_norm2 * (n - T::one()) + m.norm_squared()) / n;
        let r2 = self.noise_radius2(cfg, &theta, mean_norm2);
        // The random walk since the last value that entered, `b += w` (so that
        // `c = r² - |b|²` moves by `-2 bᵀ w`: G = [I; -2 bᵀ]), of variance `(q r)² dt` per
        // axis, normalised by `r⁴`.
        if let Some((_, t0)) = self.last {
            let dt = (t - t0).max(0.0);
            let w = cfg.random_walk * cfg.random_walk * T::lit(dt) / r2;
            let b: Vector3<T> = theta.fixed_rows::<3>(0).into_owned();
            let mut g = SMatrix::<T, 4, 3>::zeros();
            g.fixed_view_mut::<3, 3>(0, 0).fill_with_identity();
            g.fixed_view_mut::<1, 3>(3, 0)
                .copy_from(&(b.transpose() * T::lit(-2.0)));
            p += g * g.transpose() * w;
        }
        let two = T::lit(2.0);
        let h = SVector::<T, 4>::new(m.x * two, m.y * two, m.z * two, T::one());
        let y = m.norm_squared() - h.dot(&theta);
        let sigma = cfg.noise_relative;
        let noise = T::lit(4.0) * sigma * sigma;
        let ph = p * h;
        let s = h.dot(&ph) + noise;
        if !(s > T::zero() && s.is_finite() && y.is_finite()) {
            return rejected(RejectReason::Degenerate, None);
        }
        // The residual against its variance in the filter's unit; the gate waits until the
        // radius is known (before, `r̂⁴` is not the noise's scale).
        let ratio = y * y / (s * r2 * r2);
        if let (Some(g), Some(_)) = (cfg.gate, Self::radius_known(&theta, &p, r2)) {
            if !(ratio <= g) {
                return rejected(RejectReason::InnovationGate, Some(ratio / g));
            }
        }
        let k = ph / s;
        let theta = theta + k * y;
        // Joseph form: stays symmetric and positive in f32 over many updates.
        let a = SMatrix::<T, 4, 4>::identity() - k * h.transpose();
        let mut p = a * p * a.transpose() + k * k.transpose() * noise;
        p = (p + p.transpose()) * T::lit(0.5);
        if !(theta.iter().all(|x| x.is_finite()) && p.iter().all(|x| x.is_finite())) {
            return rejected(RejectReason::Degenerate, None);
        }
        let scale2 = self.noise_radius2(cfg, &theta, mean_norm2);
        self.theta = Some(theta);
        self.p = p;
        self.mean_norm2 = mean_norm2;
        self.scale2 = Some(scale2);
        // The normalised squared innovation: 1 on average when the values lie on a sphere
        // with the configured noise.
        let w = T::one() / n.min(T::lit(FIT_WINDOW));
        self.nis += (ratio - self.nis) * w;
        self.last = Some((*q, t));
        self.values = self.values.saturating_add(1);
        Some(FusionOutcome::Fused {
            innovation: Vector3::new(y, T::zero(), T::zero()),
            innovation_variance: Vector3::new(s * r2 * r2, T::zero(), T::zero()),
            test_ratio: cfg.gate.map_or(ratio, |g| ratio / g),
        })
    }

    /// The estimate in magnetometer units, the filter's unit being `1 / scale` of them.
    pub fn estimate(&self, scale: T) -> Option<HardIronEstimate<T>> {
        let b = self.offset()?;
        let pb = self.offset_covariance();
        let std = pb.diagonal().map(|v| v.max(T::zero()).sqrt());
        Some(HardIronEstimate {
            offset: b / scale,
            std: std / scale,
            field_norm: self.radius().unwrap_or_else(T::zero) / scale,
            applied: self.applied,
            values: self.values,
        })
    }
}

impl<T: Real, S: IncrementSource<T> + Clone> Eskf<T, S> {
    /// A fresh value (filter units) as the filter uses it: corrected by the hard-iron
    /// estimate once that is applied; `None` when the correction leaves (nearly) nothing.
    pub(super) fn corrected_mag(&self, m: &Vector3<T>) -> Option<Vector3<T>> {
        let h = &self.state.hard_iron;
        if !h.applied {
            return Some(*m);
        }
        let (Some(b), Some(r)) = (h.offset(), h.radius()) else {
            return Some(*m);
        };
        let c = m - b;
        (c.norm() > r * T::lit(MIN_CORRECTED_FRACTION)).then_some(c)
    }

    /// `sample` with its magnetometer value corrected ([`Self::corrected_mag`]).
    pub(super) fn corrected_sample(&self, sample: &ImuSample<T>) -> ImuSample<T> {
        ImuSample {
            mag: sample.mag.and_then(|m| self.corrected_mag(&m)),
            ..*sample
        }
    }

    /// Whether values are corrected.
    pub(super) fn hard_iron_applied(&self) -> bool {
        self.config.hard_iron.is_some() && self.state.hard_iron.applied
    }

    /// Offers the uncorrected fresh value `raw` (filter units) of `sample` to the estimate,
    /// `mag_ok` the disturbance test of the (corrected) value, at the end of a step; applies
    /// the estimate once it has converged (see the module documentation).
    pub(super) fn learn_hard_iron(
        &mut self,
        sample: &ImuSample<T>,
        raw: Option<Vector3<T>>,
        mag_ok: Result<(), RejectReason>,
    ) {
        let (Some(cfg), Some(m)) = (self.config.hard_iron, raw) else {
            return;
        };
        if self.state.six_axis {
            return;
        }
        let Some(q) = self.state.x.map(|x| x.nav_from_body) else {
            return;
        };
        self.status.hard_iron = self.state.hard_iron.offer(&cfg, &m, &q, sample.t, mag_ok);
        if self.state.hard_iron.applied || !self.state.hard_iron.converged(&cfg) {
            return;
        }
        let (Some(r), Some(scale)) = (self.state.hard_iron.radius(), self.state.mag_scale) else {
            return;
        };
        // The field norm becomes the unit, and the heading is re-anchored on the corrected
        // value; when that value cannot give a heading, the next one is tried.
        let k = T::one() / r;
        let mut h = self.state.hard_iron;
        h.rescale(k);
        h.applied = true;
        let Some(b) = h.offset() else { return };
        let corrected = ImuSample {
            mag: Some(m * k - b),
            ..*sample
        };
        let heading = self.status.heading;
        if self.reanchor(&corrected) {
            self.state.hard_iron = h;
            self.state.mag_scale = Some(scale * k);
            // The disturbance test's reference is learnt again from the corrected value:
            // the carried field's first subtraction leaves it alone.
            self.state.reference_relearnt = true;
        } else {
            self.status.heading = heading;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> HardIronConfig<f64> {
        HardIronConfig::default()
    }

    /// An attitude 0.2 rad (more than `min_rotation`) from that of `i - 1`.
    fn turn<T: Real>(i: usize) -> UnitQuaternion<T> {
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), T::lit(0.2 * i as f64))
    }

    /// Directions spread over the sphere (a Fibonacci lattice).
    fn direction(i: usize, n: usize) -> Vector3<f64> {
        let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
        let a = i as f64 * 2.399_963_229_728_653;
        let s = (1.0 - z * z).sqrt();
        Vector3::new(s * a.cos(), s * a.sin(), z)
    }

    #[test]
    fn noise_free_values_on_a_sphere_give_its_centre() {
        let b = Vector3::new(0.3, -0.2, 0.5);
        let mut e = HardIronState::new();
        let c = cfg();
        for i in 0..200 {
            e.offer(
                &c,
                &(direction(i, 200) + b),
                &turn(i),
                i as f64 * 0.1,
                Ok(()),
            );
        }
        // Without noise only the prior pulls: by its weight against the data's, the
        // posterior over the prior variance, times the offset.
        let pmax = e.offset_covariance().diagonal().max();
        let pull = b.norm() * pmax / (c.initial_std * c.initial_std);
        let err = (e.offset().unwrap() - b).norm();
        assert!(err < 3.0 * pull, "{err} vs prior pull {pull}");
        assert!((e.radius().unwrap() - 1.0).abs() < 3.0 * pull);
        assert!(e.converged(&c));
        assert_eq!(e.values, 200);
    }

    #[test]
    fn without_rotation_nothing_enters() {
        let c = cfg();
        let mut e = HardIronState::new();
        let m = Vector3::new(0.2, 0.5, -0.8);
        assert!(matches!(
            e.offer(&c, &m, &turn(0), 0.0, Ok(())),
            Some(FusionOutcome::Fused { .. })
        ));
        let before = e;
        for i in 1..100 {
            // Other values (noise, or a field change), the body not turned.
            let m = m + Vector3::new(0.3, -0.1, 0.2) * (i % 3) as f64;
            assert_eq!(e.offer(&c, &m, &turn(0), i as f64, Ok(())), None);
        }
        assert_eq!(e, before);
        assert!(!e.converged(&c));
    }

    #[test]
    fn non_finite_values_never_enter() {
        let c = cfg();
        let mut e = HardIronState::<f64>::new();
        e.offer(&c, &Vector3::new(0.0, 1.0, 0.0), &turn(0), 0.0, Ok(()));
        let before = e;
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let r = e.offer(&c, &Vector3::new(bad, 0.0, 0.0), &turn(1), 1.0, Ok(()));
            assert!(matches!(r, Some(FusionOutcome::Rejected { .. })));
            let r = e.offer(&c, &Vector3::new(0.0, -1.0, 0.0), &turn(1), bad, Ok(()));
            assert!(matches!(r, Some(FusionOutcome::Rejected { .. })));
        }
        assert_eq!(e, before);
        // Huge but finite values: nothing becomes NaN, nothing panics.
        for i in 0..50 {
            let _ = e.offer(
                &c,
                &(direction(i, 50) * 1e150),
                &turn(2 * i + 1),
                i as f64,
                Ok(()),
            );
            let _ = e.offer(
                &c,
                &(direction(i, 50) * 1e-150),
                &turn(2 * i + 2),
                i as f64,
                Ok(()),
            );
        }
        assert!(e.offset().unwrap().iter().all(|x| x.is_finite()));
    }

    #[test]
    fn an_offset_beyond_its_bound_is_not_applied() {
        // Values on a sphere of radius 1 about an offset of 3: beyond max_offset 1.
        let c = cfg();
        let mut e = HardIronState::new();
        let b = Vector3::new(3.0, 0.0, 0.0);
        for i in 0..300 {
            let _ = e.offer(
                &c,
                &(direction(i, 300) + b),
                &turn(i),
                i as f64 * 0.1,
                Ok(()),
            );
        }
        // Found, and known well, but not to be applied.
        assert!((e.offset().unwrap() - b).norm() < 1e-3, "{:?}", e.offset());
        assert!(e.offset_covariance().trace().sqrt() < c.converged_std);
        assert!(!e.converged(&c));
        // Within the bound it would be.
        let wide = HardIronConfig {
            max_offset: 3.5,
            ..c
        };
        assert!(e.converged(&wide));
    }

    #[test]
    fn a_disturbed_value_does_not_enter_once_applied() {
        let c = cfg();
        let mut e = HardIronState::new();
        e.applied = true;
        let r = e.offer(
            &c,
            &Vector3::new(0.0, 1.0, 0.0),
            &turn(0),
            0.0,
            Err(RejectReason::FieldNorm),
        );
        assert!(matches!(
            r,
            Some(FusionOutcome::Rejected {
                reason: RejectReason::FieldNorm,
                ..
            })
        ));
        assert!(e.offset().is_none());
    }

    #[test]
    fn an_outlier_is_gated_and_f32_works() {
        let c = HardIronConfig::<f32>::default();
        let mut e = HardIronState::<f32>::new();
        let b = Vector3::new(0.1f32, 0.2, -0.1);
        for i in 0..400 {
            let d = direction(i, 400).cast::<f32>();
            let _ = e.offer(&c, &(d + b), &turn(i), i as f64 * 0.1, Ok(()));
        }
        assert!((e.offset().unwrap() - b).norm() < 1e-3);
        assert!(e.converged(&c));
        let out = e.offer(
            &c,
            &Vector3::new(1.5f32, 0.2, -0.1),
            &turn(401),
            100.0,
            Ok(()),
        );
        assert!(matches!(
            out,
            Some(FusionOutcome::Rejected {
                reason: RejectReason::InnovationGate,
                ..
            })
        ));
    }

    #[test]
    fn rescaling_is_a_change_of_unit() {
        let c = cfg();
        let b = Vector3::new(0.3, -0.2, 0.5);
        let mut e = HardIronState::new();
        for i in 0..100 {
            e.offer(
                &c,
                &(direction(i, 100) * 2.0 + b),
                &turn(i),
                i as f64,
                Ok(()),
            );
        }
        let mut f = e;
        f.rescale(0.5);
        assert!((f.offset().unwrap() - e.offset().unwrap() * 0.5).norm() < 1e-12);
        assert!((f.radius().unwrap() - e.radius().unwrap() * 0.5).abs() < 1e-12);
        let (ee, fe) = (e.estimate(2.0).unwrap(), f.estimate(1.0).unwrap());
        assert!((ee.offset - fe.offset).norm() < 1e-12);
        assert!((ee.std - fe.std).norm() < 1e-12);
    }
}
