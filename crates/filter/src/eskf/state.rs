//! The error state's layout (named slices that carry their start and length, the active
//! leading states), the nominal state, the coefficients derived once from the configuration,
//! and the evolving state of the filter with its one reset.

use core::ops::Range;

use nalgebra::{
    Const, Matrix3, MatrixView, MatrixViewMut, Rotation3, SMatrix, SVector, UnitQuaternion,
    Vector3, U1,
};
use triaid_measurement::Real;

use super::carried_field::CarriedFieldState;
use super::config::{EskfConfig, Propagation, TriaidFusionConfig};
use super::frame::FrameState;
use super::gravity::GravityState;
use super::gyro_drift::DriftTest;
use super::gyro_fault::GyroMonitor;
use super::gyro_scale::ScaleState;
use super::hard_iron::HardIronState;
use super::heading::HeadingState;
use super::zero_rate::RestState;
use crate::common::Gap;

/// A named slice of the error state: `LEN` components from `start`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Slice<const LEN: usize> {
    /// Index of the first component.
    pub start: usize,
}

impl<const LEN: usize> Slice<LEN> {
    /// Number of components.
    pub const LEN: usize = LEN;

    /// One past the last component.
    pub const fn end(self) -> usize {
        self.start + LEN
    }

    /// The indices of the slice.
    pub const fn range(self) -> Range<usize> {
        self.start..self.end()
    }

    /// Whether index `i` belongs to the slice.
    pub const fn contains(self, i: usize) -> bool {
        i >= self.start && i < self.end()
    }

    /// The slice that follows this one, of `L` components.
    const fn next<const L: usize>(self) -> Slice<L> {
        Slice { start: self.end() }
    }

    /// The slice's components of an error-state vector.
    pub fn of<T: Real>(self, x: &SVector<T, N>) -> SVector<T, LEN> {
        x.fixed_rows::<LEN>(self.start).into_owned()
    }
}

/// Body-frame attitude error, rad (three components).
pub const ATT: Slice<3> = Slice { start: 0 };
/// Gyro bias error, rad/s, body frame (three components).
pub const BIAS: Slice<3> = ATT.next();
/// Anchor (TRIAD reference frame) heading error, rad, about the nav vertical (one component).
pub const ANCHOR: Slice<1> = BIAS.next();
/// Error of the last TRIAD frame used for propagation, rad, body frame at that frame (three
/// components; only with TRIAID propagation).
pub const FRAME: Slice<3> = ANCHOR.next();
/// Gyro scale-factor error, unitless, per body axis (three components; only with gyro
/// propagation and [`EskfConfig::gyro_scale`]). It shares its components with [`FRAME`]:
/// the frame error is only carried with TRIAID propagation, which uses no gyro, and the
/// scale error only with gyro propagation, so a configuration uses one or the other (or
/// neither), and the state keeps its size whichever it uses.
pub const SCALE: Slice<3> = Slice { start: FRAME.start };
/// Number of error-state components.
pub const N: usize = FRAME.end();

const _: () = assert!(SCALE.end() == N && FRAME.end() == N);

/// The error-state covariance.
pub(crate) type Cov<T> = SMatrix<T, N, N>;
/// An error-state vector.
pub(crate) type StateVec<T> = SVector<T, N>;

/// The block of a covariance `p` (such as [`Eskf::covariance`](super::Eskf::covariance)) at
/// the rows of `rows` and the columns of `cols`.
pub fn block<T: Real, const R: usize, const C: usize>(
    p: &SMatrix<T, N, N>,
    rows: Slice<R>,
    cols: Slice<C>,
) -> MatrixView<'_, T, Const<R>, Const<C>, U1, Const<N>> {
    p.fixed_view::<R, C>(rows.start, cols.start)
}

/// [`block`], mutable.
pub(crate) fn block_mut<T: Real, const R: usize, const C: usize>(
    p: &mut Cov<T>,
    rows: Slice<R>,
    cols: Slice<C>,
) -> MatrixViewMut<'_, T, Const<R>, Const<C>, U1, Const<N>> {
    p.fixed_view_mut::<R, C>(rows.start, cols.start)
}

/// The leading error-state components that the configuration uses: [`ATT`] and [`BIAS`];
/// [`ANCHOR`] as well with TRIAD frames; [`FRAME`] with TRIAID propagation, or [`SCALE`] with
/// the gyro scale-factor states. The rows and columns beyond stay zero, so the covariance
/// arithmetic skips them. (With [`SCALE`] but no frames the [`ANCHOR`] component lies within
/// the active ones; it stays zero, unused.)
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Active {
    /// [`ATT`] and [`BIAS`].
    AttitudeBias,
    /// Up to [`ANCHOR`].
    Anchor,
    /// Every component, [`FRAME`] among them (TRIAID propagation).
    All,
    /// [`ATT`], [`BIAS`] and [`SCALE`] (gyro propagation without frames).
    Scale,
    /// [`ATT`], [`BIAS`], [`ANCHOR`] and [`SCALE`] (gyro propagation with frames).
    AnchorScale,
}

impl Active {
    /// The states a configuration uses.
    pub fn of<T: Real>(config: &EskfConfig<T>) -> Self {
        // Frames that only bridge a faulted gyro observe nothing, their anchor included.
        let fused = config.triaid.filter(TriaidFusionConfig::fused);
        match (config.propagation, fused, config.gyro_scale) {
            (Propagation::Triaid, _, _) => Active::All,
            (Propagation::Gyro, Some(_), None) => Active::Anchor,
            (Propagation::Gyro, None, None) => Active::AttitudeBias,
            (Propagation::Gyro, Some(_), Some(_)) => Active::AnchorScale,
            (Propagation::Gyro, None, Some(_)) => Active::Scale,
        }
    }

    /// Number of active leading components.
    pub const fn len(self) -> usize {
        match self {
            Active::AttitudeBias => BIAS.end(),
            Active::Anchor => ANCHOR.end(),
            Active::All => N,
            Active::Scale | Active::AnchorScale => SCALE.end(),
        }
    }

    /// Whether [`ANCHOR`] is in use.
    pub const fn anchor(self) -> bool {
        matches!(self, Active::Anchor | Active::All | Active::AnchorScale)
    }

    /// Whether [`SCALE`] is in use.
    pub const fn scale(self) -> bool {
        matches!(self, Active::Scale | Active::AnchorScale)
    }
}

/// Evaluates `$body` with the constant `$a` set to the number of active states of `$active`
/// (an [`Active`]), so that the covariance kernels run on sizes known at compile time.
macro_rules! with_active {
    ($active:expr, $a:ident => $body:expr) => {
        match $active {
            $crate::eskf::state::Active::AttitudeBias => {
                const $a: usize = $crate::eskf::state::Active::AttitudeBias.len();
                $body
            }
            $crate::eskf::state::Active::Anchor => {
                const $a: usize = $crate::eskf::state::Active::Anchor.len();
                $body
            }
            $crate::eskf::state::Active::All => {
                const $a: usize = $crate::eskf::state::Active::All.len();
                $body
            }
            $crate::eskf::state::Active::Scale | $crate::eskf::state::Active::AnchorScale => {
                const $a: usize = $crate::eskf::state::Active::Scale.len();
                $body
            }
        }
    };
}
pub(crate) use with_active;

/// The nominal state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Nominal<T: Real> {
    /// Orientation, body to nav.
    pub nav_from_body: UnitQuaternion<T>,
    /// Gyro bias, rad/s, body frame.
    pub bias: Vector3<T>,
    /// The anchor: orientation of the TRIAD reference frame in the nav frame.
    pub nav_from_triad: Rotation3<T>,
}

/// What depends only on the configuration, evaluated once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Coefficients<T: Real> {
    /// The error-state components the configuration uses.
    pub active: Active,
    /// `sin²` of the TRIAD frames' smallest angle between the vectors.
    pub frame_min_sin2: T,
    /// Magnetic north in the nav frame, horizontal unit vector `(sin d, cos d)` for the
    /// declination `d`.
    pub north: (T, T),
    /// The negated magnetometer delay each fresh value is turned by, s
    /// ([`EskfConfig::mag_delay`]; zero where the gyro does not propagate).
    pub mag_turn: T,
}

impl<T: Real> Coefficients<T> {
    pub fn new(config: &EskfConfig<T>) -> Self {
        Self {
            active: Active::of(config),
            frame_min_sin2: config.triaid.map_or(T::zero(), |c| c.triad.min_sin2()),
            north: config.declination.sin_cos(),
            mag_turn: match config.propagation {
                Propagation::Gyro => T::lit(-config.mag_delay),
                Propagation::Triaid => T::zero(),
            },
        }
    }
}

/// The evolving state of the filter, around its increment source `S`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct State<T: Real, S> {
    /// The increment source that propagates.
    pub source: S,
    /// The nominal state, once initialised.
    pub x: Option<Nominal<T>>,
    /// The error-state covariance (slices [`ATT`], [`BIAS`], [`ANCHOR`], [`FRAME`] or
    /// [`SCALE`]).
    pub p: Cov<T>,
    /// Error estimate fused in this sample and not yet injected (zero between samples).
    pub pending: StateVec<T>,
    /// The accelerometer low-pass and the gravity observation's timers.
    pub gravity: GravityState<T>,
    /// The magnetometer's disturbance test and gathered heading innovations.
    pub heading: HeadingState<T>,
    /// Gathered TRIAD frame heading innovations.
    pub frame: FrameState<T>,
    /// Rest detection and the rates gathered at rest.
    pub rest: RestState<T>,
    /// The gyro fault monitor and the TRIAID rate that bridges a faulted gyro.
    pub gyro: GyroMonitor<T>,
    /// The gyro drift test.
    pub drift: DriftTest<T>,
    /// Time of the last accepted sample, s.
    pub last_t: Option<f64>,
    /// A time jump not yet resolved (see [`Gap`]).
    pub gap: Gap,
    /// Whether the heading is unanchored (6-axis: started without a magnetometer, none
    /// since).
    pub six_axis: bool,
    /// While the heading is kept apart (`Eskf::heading_apart`): the heading variance kept
    /// out of `p`, rad².
    pub heading_var: T,
    /// Time of the first sample refused for want of a magnetometer value, s (see
    /// [`EskfConfig::mag_wait`]).
    pub waiting_since: Option<f64>,
    /// The magnetometer's unit inside the filter: `1 / norm` of the first fresh value used
    /// (at a TRIAD start or a re-anchoring), 1 / magnetometer units. Every value is
    /// multiplied by it before use, so that the magnetometer noise figures are fractions of
    /// the field norm and µT, gauss or a sensor's raw counts give the same estimate.
    pub mag_scale: Option<T>,
    /// The online hard-iron estimate, in the filter's magnetometer unit.
    pub hard_iron: HardIronState<T>,
    /// The carried-field tracker, in the filter's magnetometer unit.
    pub carried: CarriedFieldState<T>,
    /// The variance per axis of the carried field subtracted from this sample's value, in the
    /// filter's magnetometer unit squared (zero when none is).
    pub carried_var: T,
    /// Whether the disturbance test's reference has been learnt again since the start, from
    /// values less what the start's values carried: at the carried field's first subtraction
    /// (`Eskf::relearn_reference_at_first_subtraction`) or at the online hard-iron
    /// estimate's re-anchoring.
    pub reference_relearnt: bool,
    /// The gyro scale-factor estimate and what depends on it (zero without the scale
    /// states). Kept out of [`Nominal`], which is copied at every step.
    pub scale: ScaleState<T>,
    /// The last healthy bias-corrected gyro rate, rad/s, body frame (zero while the gyro is
    /// faulted): what carries the reported attitude over the gyro's delay
    /// ([`EskfConfig::gyro_delay`]).
    pub output_rate: Vector3<T>,
}

impl<T: Real, S> State<T, S> {
    /// The state before the first sample, around the increment source `source` (as given:
    /// reset it first for a fresh start).
    pub fn new(source: S) -> Self {
        Self {
            source,
            x: None,
            p: Cov::zeros(),
            pending: StateVec::zeros(),
            gravity: GravityState::new(),
            heading: HeadingState::new(),
            frame: FrameState::new(),
            rest: RestState::new(),
            gyro: GyroMonitor::new(),
            drift: DriftTest::new(),
            last_t: None,
            gap: Gap::default(),
            six_axis: false,
            heading_var: T::zero(),
            waiting_since: None,
            mag_scale: None,
            hard_iron: HardIronState::new(),
            carried: CarriedFieldState::new(),
            carried_var: T::zero(),
            reference_relearnt: false,
            scale: ScaleState::new(),
            output_rate: Vector3::zeros(),
        }
    }

    /// The body-frame up direction of the nominal attitude (`z` before initialisation).
    pub fn predicted_up(&self) -> Vector3<T> {
        self.x
            .as_ref()
            .map_or(Vector3::z(), |x| up_in_body(&x.nav_from_body))
    }

    /// The attitude variance off the body-frame `up` axis (the two tilt axes together),
    /// rad²: the trace of the attitude block minus its up-up part.
    pub fn tilt_variance(&self, up: &Vector3<T>) -> T {
        // trace(P) - uᵀ P u, written out over the symmetric block.
        let a = ATT.start;
        let p = |i: usize, j: usize| self.p[(a + i, a + j)];
        let two = T::lit(2.0);
        let (u0, u1, u2) = (up.x, up.y, up.z);
        p(0, 0) * (T::one() - u0 * u0)
            + p(1, 1) * (T::one() - u1 * u1)
            + p(2, 2) * (T::one() - u2 * u2)
            - two * (u0 * u1 * p(0, 1) + u0 * u2 * p(0, 2) + u1 * u2 * p(1, 2))
    }
}

/// The navigation frame's up axis in the body frame, `Rᵀ e_z` for `nav_from_body = R`: the
/// third row of `R`, written out from the quaternion `(w, x, y, z)` as
/// `(2 (xz - wy), 2 (yz + wx), 1 - 2 (x² + y²))` (a third of the general rotation's
/// arithmetic; it runs several times per sample).
#[inline]
pub(crate) fn up_in_body<T: Real>(nav_from_body: &UnitQuaternion<T>) -> Vector3<T> {
    let q = nav_from_body.as_ref();
    let (w, x, y, z) = (q.w, q.i, q.j, q.k);
    let two = T::lit(2.0);
    Vector3::new(
        two * (x * z - w * y),
        two * (y * z + w * x),
        T::one() - two * (x * x + y * y),
    )
}

/// The rotation matrix of a unit quaternion.
pub(crate) fn rot<T: Real>(q: &UnitQuaternion<T>) -> Matrix3<T> {
    q.to_rotation_matrix().into_inner()
}
