//! The covariance kernels of the ESKF on the covariance's plain column-major arrays, with
//! sizes known at compile time (`A`, the active leading states; `M`, the observation's
//! size): the gyro propagation `F P Fᵀ + Q`, the attitude rotation `B P Bᵀ`, the Joseph
//! update with an optional heading-projected gain, and the reset `G P Gᵀ`. The tests compare
//! each with the dense `nalgebra` formula.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use triaid_measurement::Real;

use super::state::{Cov, StateVec, ANCHOR, ATT, BIAS, FRAME, N, SCALE};
use crate::{FusionOutcome, RejectReason};

/// An observation Jacobian `H` (M x [`N`]) by its nonzero blocks: the columns of the
/// attitude error and of the bias error (M x 3 each), of the anchor's heading (M x 1) and of
/// the gyro scale error (M x 3, only read when [`SCALE`] is active); the frame error's
/// columns are always zero. `None` blocks are zero.
pub(crate) struct Jacobian<T: Real, const M: usize> {
    pub att: Option<SMatrix<T, M, 3>>,
    pub bias: Option<SMatrix<T, M, 3>>,
    pub anchor: Option<SVector<T, M>>,
    pub scale: Option<SMatrix<T, M, 3>>,
}

/// A restriction of the Kalman gain to part of the attitude (the Joseph form keeps the
/// covariance right for any gain).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum GainProjection<'a, T> {
    /// The optimal gain.
    None,
    /// Heading only, about the body-frame up direction given: the first component's gain
    /// keeps only its attitude part along `up`, no bias, frame or scale part, and the
    /// anchor's own.
    Heading(&'a Vector3<T>),
    /// Tilt only (a filter without heading information): every component's attitude gain
    /// loses its part along the body-frame `up` given; the rest of the gain is kept.
    Tilt(&'a Vector3<T>),
}

/// The kernels read and write the attitude and bias slices: they must be active.
const fn check_active<const A: usize>() {
    assert!(ATT.end() <= A && BIAS.end() <= A && A <= N);
}

/// The covariance part of a gyro propagation on the `A` leading states: `P <- F P Fᵀ + Q`
/// with `F` the identity except `phi` (the transition of the attitude error) at
/// ([`ATT`], [`ATT`]) and `-I dt` at ([`ATT`], [`BIAS`]), and `Q` zero except `q` (the
/// attitude noise added, rad²) at ([`ATT`], [`ATT`]). `dt` in s.
pub(crate) fn propagate_gyro<T: Real, const A: usize>(
    p: &mut [[T; N]; N],
    phi: &Matrix3<T>,
    dt: T,
    q: &Matrix3<T>,
) {
    const { check_active::<A>() };
    let (a0, b0) = (ATT.start, BIAS.start);
    // Only the ATT rows of F P differ from P, and only the ATT block of F P Fᵀ needs F again.
    // Column-major storage, `p[column][row]`, and P symmetric: plain array indexing with
    // sizes known at compile time (nalgebra's checked indexing and strided views cost
    // several times more here).
    let f = &phi.data.0;
    // rows[r][j] = sum_k phi[r][k] P[ATT + k][j] - dt P[BIAS + r][j], read down the columns
    // `p[ATT + k]` (P[k][j] = p[k][j] by symmetry), contiguous in j.
    let mut rows = [[T::zero(); A]; 3];
    for (r, row) in rows.iter_mut().enumerate() {
        for j in 0..A {
            row[j] = f[0][r] * p[a0][j] + f[1][r] * p[a0 + 1][j] + f[2][r] * p[a0 + 2][j]
                - p[b0 + r][j] * dt;
        }
    }
    let mut aa = [[T::zero(); 3]; 3];
    for (r, row) in rows.iter().enumerate() {
        for c in 0..3 {
            aa[r][c] = row[a0] * f[0][c] + row[a0 + 1] * f[1][c] + row[a0 + 2] * f[2][c]
                - row[b0 + c] * dt
                + q[(r, c)];
        }
    }
    for j in 0..A {
        if ATT.contains(j) {
            continue;
        }
        for r in 0..3 {
            p[j][a0 + r] = rows[r][j];
            p[a0 + r][j] = rows[r][j];
        }
    }
    let half = T::lit(0.5);
    for r in 0..3 {
        for c in 0..3 {
            p[a0 + c][a0 + r] = (aa[r][c] + aa[c][r]) * half;
        }
    }
}

/// [`propagate_gyro`] with the gyro scale states (all [`N`] states active): `F` has
/// `-diag(bias)` at ([`ATT`], [`BIAS`]) (s) and `-diag(scale)` at ([`ATT`], [`SCALE`])
/// (rad). (A kernel of its own, so that the step without the scale states runs exactly the
/// arithmetic it ran before they existed.)
pub(crate) fn propagate_gyro_scaled<T: Real>(
    p: &mut [[T; N]; N],
    phi: &Matrix3<T>,
    bias: &Vector3<T>,
    scale: &Vector3<T>,
    q: &Matrix3<T>,
) {
    let (a0, b0, s0) = (ATT.start, BIAS.start, SCALE.start);
    let f = &phi.data.0;
    // rows[r][j] = sum_k phi[r][k] P[ATT + k][j] - bias[r] P[BIAS + r][j] - scale[r]
    // P[SCALE + r][j], as in `propagate_gyro`.
    let mut rows = [[T::zero(); N]; 3];
    for (r, row) in rows.iter_mut().enumerate() {
        let (br, sr) = (bias[r], scale[r]);
        for j in 0..N {
            row[j] = f[0][r] * p[a0][j] + f[1][r] * p[a0 + 1][j] + f[2][r] * p[a0 + 2][j]
                - p[b0 + r][j] * br
                - p[s0 + r][j] * sr;
        }
    }
    let mut aa = [[T::zero(); 3]; 3];
    for (r, row) in rows.iter().enumerate() {
        for c in 0..3 {
            aa[r][c] = row[a0] * f[0][c] + row[a0 + 1] * f[1][c] + row[a0 + 2] * f[2][c]
                - row[b0 + c] * bias[c]
                - row[s0 + c] * scale[c]
                + q[(r, c)];
        }
    }
    for j in 0..N {
        if ATT.contains(j) {
            continue;
        }
        for r in 0..3 {
            p[j][a0 + r] = rows[r][j];
            p[a0 + r][j] = rows[r][j];
        }
    }
    let half = T::lit(0.5);
    for r in 0..3 {
        for c in 0..3 {
            p[a0 + c][a0 + r] = (aa[r][c] + aa[c][r]) * half;
        }
    }
}

/// Bounds each error state's variance: the attitude's and the heading anchor's at
/// [`MAX_ATTITUDE_VARIANCE`](crate::presets::MAX_ATTITUDE_VARIANCE), the bias's at
/// [`MAX_BIAS_VARIANCE`](crate::presets::MAX_BIAS_VARIANCE), the others' at
/// [`MAX_OTHER_VARIANCE`](crate::presets::MAX_OTHER_VARIANCE). A state beyond its bound has
/// its row and column of `P` scaled by `sqrt(max / P_ii)`, so that its variance is the bound
/// and its correlations with every state are kept (`D P D` with `D` diagonal and positive
/// stays positive semi-definite); one whose variance is not finite (a setting whose noise
/// overflows) starts again uncorrelated at the bound. One comparison per state when nothing
/// is beyond.
#[inline]
pub(crate) fn bound_variances<T: Real>(p: &mut [[T; N]; N]) {
    let mut within = true;
    for (i, column) in p.iter().enumerate() {
        within &= column[i] <= T::lit(VARIANCE_BOUNDS[i]);
    }
    if !within {
        bound_variances_beyond(p);
    }
}

/// Each state's variance bound (see [`bound_variances`]).
const VARIANCE_BOUNDS: [f64; N] = {
    use crate::presets::{MAX_ATTITUDE_VARIANCE, MAX_BIAS_VARIANCE, MAX_OTHER_VARIANCE};
    let mut b = [MAX_OTHER_VARIANCE; N];
    let mut i = 0;
    while i < N {
        if ATT.contains(i) || ANCHOR.contains(i) {
            b[i] = MAX_ATTITUDE_VARIANCE;
        } else if BIAS.contains(i) {
            b[i] = MAX_BIAS_VARIANCE;
        }
        i += 1;
    }
    b
};

/// [`bound_variances`] where a variance is beyond its bound (or not finite).
#[cold]
#[inline(never)]
fn bound_variances_beyond<T: Real>(p: &mut [[T; N]; N]) {
    for (i, &bound) in VARIANCE_BOUNDS.iter().enumerate() {
        let max = T::lit(bound);
        let v = p[i][i];
        if v <= max {
            continue;
        }
        // (Set, not scaled, when it overflowed: its covariances may be NaN.)
        let scale = |x: &mut T| {
            *x = if v.is_finite() {
                *x * (max / v).sqrt()
            } else {
                T::zero()
            }
        };
        for column in p.iter_mut() {
            scale(&mut column[i]);
        }
        for x in p[i].iter_mut() {
            scale(x);
        }
        // The diagonal was scaled twice: s² v = max.
        p[i][i] = max;
    }
}

/// `P <- B P Bᵀ` on the `A` leading states, where `B` is the identity except the 3x3 block
/// `m` at ([`ATT`], [`ATT`]); the new attitude block is made exactly symmetric.
pub(crate) fn rotate_attitude<T: Real, const A: usize>(p: &mut Cov<T>, m: &Matrix3<T>) {
    const { check_active::<A>() };
    let i = ATT.start;
    let rows = m * p.fixed_rows::<3>(i);
    let diag = rows.fixed_columns::<3>(i) * m.transpose();
    for j in 0..A {
        if ATT.contains(j) {
            continue;
        }
        for r in 0..3 {
            let v = rows[(r, j)];
            p[(i + r, j)] = v;
            p[(j, i + r)] = v;
        }
    }
    let half = T::lit(0.5);
    for r in 0..3 {
        for c in 0..3 {
            p[(i + r, i + c)] = (diag[(r, c)] + diag[(c, r)]) * half;
        }
    }
}

/// Whether the symmetric `s`, whose inverse is `s_inv`, is finite and positive definite. Up
/// to 3x3 by its leading principal minors (Sylvester's criterion) from what the inverse
/// already holds: `s_00 > 0`; for 3x3 the 2x2 minor; and the last diagonal entry of the
/// inverse, the minor before it over the determinant, positive. A finite diagonal bounds a
/// positive definite matrix's other entries. Larger by Cholesky.
fn positive_definite<T: Real, const M: usize>(
    s: &SMatrix<T, M, M>,
    s_inv: &SMatrix<T, M, M>,
) -> bool {
    let z = T::zero();
    if !(0..M).all(|i| s[(i, i)].is_finite()) {
        // An infinite noise (a setting beyond what the arithmetic carries) would fuse with a
        // zero gain and add `0 x inf`, NaN, to the covariance.
        return false;
    }
    match M {
        0 => true,
        1 | 2 => s[(0, 0)] > z && s_inv[(M - 1, M - 1)] > z,
        3 => {
            s[(0, 0)] > z && s[(0, 0)] * s[(1, 1)] - s[(0, 1)] * s[(1, 0)] > z && s_inv[(2, 2)] > z
        }
        _ => s.cholesky().is_some(),
    }
}

/// The Kalman update on the `A` leading states, in the Joseph form
/// `P <- (I - K H) P (I - K H)ᵀ + K R Kᵀ` (multiplied out), with innovation `y` (taken at
/// the nominal state; `H pending` is subtracted, so that it is the innovation at the state
/// corrected by the estimate fused so far), Jacobian `h`, noise `r` and an optional
/// chi-square `gate` on the squared Mahalanobis distance. With `projection` the gain is
/// restricted to heading or to tilt ([`GainProjection`]), with `hold_scale` the gain of the
/// gyro scale-factor states (where they are active) is zero, and the gain's bias rows are
/// scaled by `bias_gain` (1 for the optimal gain): 0 corrects everything but the bias (a gyro
/// fault: the attitude error the faulted increments left is not the bias's, see
/// `Eskf::fuse`), a share between the two learns the bias more slowly (see
/// `GravityConfig::acceleration_weighted_bias`). The Joseph form keeps the covariance right
/// for such gains. The error
/// estimate `K (y - H pending)` is added to `pending`. On a rejection nothing changes.
// Index loops over fixed sizes are the clearest form of this kernel (several arrays
// indexed together).
#[allow(clippy::needless_range_loop)]
// The kernel's inputs are the update's own terms (P, the pending estimate, y, H, R, the gate
// and the gain restrictions), each a plain value or array; a struct for them would only be
// unpacked here.
#[allow(clippy::too_many_arguments)]
pub(crate) fn joseph_update<T: Real, const A: usize, const M: usize>(
    p: &mut [[T; N]; N],
    pending: &mut StateVec<T>,
    y: &SVector<T, M>,
    h: &Jacobian<T, M>,
    r: &SMatrix<T, M, M>,
    gate: Option<T>,
    projection: GainProjection<'_, T>,
    hold_scale: bool,
    bias_gain: T,
) -> FusionOutcome<T> {
    const { check_active::<A>() };
    let anchor_active = ANCHOR.end() <= A;
    // The scale columns are read only when the scale states are among the active ones (with
    // TRIAID propagation the same components are the frame error's, whose columns are zero).
    let scale = if SCALE.end() <= A { &h.scale } else { &None };
    // Column-major storage, `p[column][row]`; the factors below are kept as M rows of A
    // entries, so that every inner loop runs over contiguous state indices.
    // The innovation against the nominal state corrected by the pending estimate, and
    // U = P Hᵀ (M x A) and S = H U + R, from the nonzero columns of H. Every loop has
    // bounds known at compile time, so that they unroll and vectorise.
    let mut ye = *y;
    let mut u = [[T::zero(); A]; M];
    {
        let p = &*p;
        let mut column = |j: usize, hj: &SVector<T, M>| {
            for m in 0..M {
                ye[m] -= hj[m] * pending[j];
                for i in 0..A {
                    u[m][i] += p[j][i] * hj[m];
                }
            }
        };
        for (first, block) in [
            (ATT.start, &h.att),
            (BIAS.start, &h.bias),
            (SCALE.start, scale),
        ] {
            if let Some(b) = block {
                for k in 0..3 {
                    column(first + k, &b.column(k).into_owned());
                }
            }
        }
        if let (Some(a), true) = (&h.anchor, anchor_active) {
            column(ANCHOR.start, a);
        }
    }
    let mut s = *r;
    for m in 0..M {
        for l in 0..M {
            let mut acc = T::zero();
            for (first, block) in [(ATT.start, &h.att), (BIAS.start, &h.bias)] {
                if let Some(b) = block {
                    for k in 0..3 {
                        acc += b[(m, k)] * u[l][first + k];
                    }
                }
            }
            if let Some(b) = scale {
                for k in 0..3 {
                    acc += b[(m, k)] * u[l][(SCALE.start + k).min(A - 1)];
                }
            }
            if let (Some(a), true) = (&h.anchor, anchor_active) {
                acc += a[m] * u[l][ANCHOR.start.min(A - 1)];
            }
            s[(m, l)] += acc;
        }
    }
    let mut pad = Vector3::zeros();
    let mut var = Vector3::zeros();
    for i in 0..M.min(3) {
        pad[i] = ye[i];
        var[i] = s[(i, i)];
    }
    // S must be finite and positive definite: an indefinite one (a covariance that rounding
    // has taken apart) would pass any gate with a negative distance and shrink P by a
    // negative gain.
    let Some(s_inv) = s.try_inverse().filter(|i| positive_definite(&s, i)) else {
        return FusionOutcome::Rejected {
            reason: RejectReason::Degenerate,
            test_ratio: None,
        };
    };
    let w = s_inv * ye;
    let d2 = ye.dot(&w);
    let ratio = gate.map_or(T::zero(), |g| d2 / g);
    if !(ratio <= T::one()) {
        return FusionOutcome::Rejected {
            reason: RejectReason::InnovationGate,
            test_ratio: Some(ratio),
        };
    }
    // K = U S⁻¹ (kept as Kᵀ, M x A).
    let mut k = [[T::zero(); A]; M];
    for (m, km) in k.iter_mut().enumerate() {
        for (l, ul) in u.iter().enumerate() {
            let c = s_inv[(l, m)];
            for (kmi, uli) in km.iter_mut().zip(ul.iter()) {
                *kmi += *uli * c;
            }
        }
    }
    if let GainProjection::Tilt(up) = projection {
        let a0 = ATT.start;
        for km in k.iter_mut() {
            let along = up.x * km[a0] + up.y * km[a0 + 1] + up.z * km[a0 + 2];
            for i in 0..3 {
                km[a0 + i] -= up[i] * along;
            }
        }
    }
    if let GainProjection::Heading(up) = projection {
        let k0 = &mut k[0];
        let (a0, b0) = (ATT.start, BIAS.start);
        let along = up.x * k0[a0] + up.y * k0[a0 + 1] + up.z * k0[a0 + 2];
        for i in 0..3 {
            k0[a0 + i] = up[i] * along;
            // The bias is left alone: a heading correction moving the bias, even only
            // along the current vertical, would turn into tilt once the body rotates.
            k0[b0 + i] = T::zero();
        }
        // So is the scale error, for the same reason (its components are the frame
        // error's, which a heading correction leaves alone too).
        for i in FRAME.range() {
            if let Some(v) = k0.get_mut(i) {
                *v = T::zero();
            }
        }
    }
    if hold_scale && SCALE.end() <= A {
        // The gyro scale-factor states are held (while the gyro is faulted): no gain.
        for km in k.iter_mut() {
            for i in SCALE.range() {
                km[i.min(A - 1)] = T::zero();
            }
        }
    }
    if bias_gain != T::one() {
        for km in k.iter_mut() {
            for i in BIAS.range() {
                km[i] *= bias_gain;
            }
        }
    }
    // dx = K (y - H dx_pending); with the optimal gain that is U S⁻¹ (...) = U w.
    for (km, ym) in k.iter().zip(ye.iter()) {
        for (d, kmi) in pending.iter_mut().zip(km.iter()) {
            *d += *kmi * *ym;
        }
    }
    // Joseph form, (I - K H) P (I - K H)ᵀ + K R Kᵀ, multiplied out:
    //   P - K Uᵀ - U Kᵀ + K S Kᵀ = P + V Kᵀ - K Uᵀ,  V = K S - U,
    // the same expression for any gain (V = 0 for the optimal one; not for the projected
    // heading gain). Each term is an outer product of A x M factors, so the update costs
    // O(A² M) instead of the O(A³) of forming I - K H; it is computed on the upper
    // triangle and mirrored, so P stays exactly symmetric.
    let mut v = [[T::zero(); A]; M];
    for (m, vm) in v.iter_mut().enumerate() {
        for (vmi, umi) in vm.iter_mut().zip(u[m].iter()) {
            *vmi = -*umi;
        }
        for (l, kl) in k.iter().enumerate() {
            let c = s[(l, m)];
            for (vmi, kli) in vm.iter_mut().zip(kl.iter()) {
                *vmi += *kli * c;
            }
        }
    }
    // The upper triangle, mirrored so that P stays exactly symmetric (the loops have
    // fixed bounds, so that they unroll; the test `i <= j` is then resolved at compile
    // time).
    for j in 0..A {
        for i in 0..A {
            if i <= j {
                let mut d = T::zero();
                for m in 0..M {
                    d += v[m][i] * k[m][j] - k[m][i] * u[m][j];
                }
                let e = p[j][i] + d;
                p[j][i] = e;
                p[i][j] = e;
            }
        }
    }
    if (0..A).any(|i| p[i][i] < T::zero()) {
        // The rounding of an ill-conditioned P (variances over many decades, in f32 above
        // all) took a variance just below zero: it is set to the rounding of the largest.
        let largest = (0..A).fold(T::zero(), |m, i| m.max(p[i][i]));
        for i in 0..A {
            if p[i][i] < T::zero() {
                p[i][i] = largest * T::default_epsilon();
            }
        }
    }
    FusionOutcome::Fused {
        innovation: pad,
        innovation_variance: var,
        test_ratio: ratio,
    }
}

/// The covariance reset after an injection of the attitude correction `2 a` (rad), on the
/// `A` leading states: `P <- G P Gᵀ` with `G` the identity except `I - [a]x` at
/// ([`ATT`], [`ATT`]): `G v = v - a x v` for each column of the attitude rows, then for each
/// row of the new diagonal block (without forming the matrix product), whose symmetric part
/// is kept.
// Index loops over fixed sizes are the clearest form of this kernel (several arrays
// indexed together).
#[allow(clippy::needless_range_loop)]
pub(crate) fn reset_attitude<T: Real, const A: usize>(p: &mut [[T; N]; N], a: &Vector3<T>) {
    const { check_active::<A>() };
    let a0 = ATT.start;
    let turn = |v: [T; 3]| {
        [
            v[0] - (a.y * v[2] - a.z * v[1]),
            v[1] - (a.z * v[0] - a.x * v[2]),
            v[2] - (a.x * v[1] - a.y * v[0]),
        ]
    };
    for j in 0..A {
        if ATT.contains(j) {
            continue;
        }
        let v = turn([p[j][a0], p[j][a0 + 1], p[j][a0 + 2]]);
        for r in 0..3 {
            p[j][a0 + r] = v[r];
            p[a0 + r][j] = v[r];
        }
    }
    // The diagonal block: G Pₐₐ Gᵀ, columns then rows, then its symmetric part.
    let mut d = [[T::zero(); 3]; 3];
    for c in 0..3 {
        let col = &p[a0 + c];
        d[c] = turn([col[a0], col[a0 + 1], col[a0 + 2]]);
    }
    // d[c][r] now holds (G P)[r][c]; turn its rows.
    for r in 0..3 {
        let v = turn([d[0][r], d[1][r], d[2][r]]);
        for c in 0..3 {
            d[c][r] = v[c];
        }
    }
    let half = T::lit(0.5);
    for r in 0..3 {
        for c in 0..3 {
            p[a0 + c][a0 + r] = (d[c][r] + d[r][c]) * half;
        }
    }
}

/// Each kernel against the dense `nalgebra` formula it multiplies out, on random inputs.
///
/// Tolerances come from f64 rounding (Higham's bounds): a sum of `k` products, computed in
/// any order, is within `γ_k Σ|terms|` of the exact value (`γ_k = k u / (1 - k u)`, `u` the
/// unit roundoff), so a product `A B C` of matrices with inner size at most `N` is within
/// `γ_{2N} |A| |B| |C|` entrywise. Kernel and formula each carry such an error, so their
/// difference is bounded by twice it, with a few more roundings for the additions and the
/// symmetrisations. An inverse `S⁻¹` adds its relative error, about `κ(S) γ_M`.
#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, Matrix3, SMatrix, SVector, UnitQuaternion};
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    type P = SMatrix<f64, N, N>;

    /// `γ_k` for f64.
    fn gamma(k: usize) -> f64 {
        let ku = k as f64 * f64::EPSILON / 2.0;
        ku / (1.0 - ku)
    }

    /// A random symmetric positive definite covariance on the first `a` states, zero beyond;
    /// the components' scales spread over four decades (rad and rad/s differ).
    fn random_cov(rng: &mut StdRng, a: usize) -> P {
        let l = DMatrix::<f64>::from_fn(a, a, |_, _| rng.gen_range(-1.0..1.0));
        let scale: Vec<f64> = (0..a)
            .map(|_| 10f64.powf(rng.gen_range(-2.0..0.0)))
            .collect();
        let dense = &l * l.transpose() + DMatrix::<f64>::identity(a, a) * 0.1;
        let mut p = P::zeros();
        for i in 0..a {
            for j in 0..a {
                p[(i, j)] = dense[(i, j)] * scale[i] * scale[j];
            }
        }
        p
    }

    fn random_vector<const D: usize>(rng: &mut StdRng, scale: f64) -> SVector<f64, D> {
        SVector::from_fn(|_, _| rng.gen_range(-scale..scale))
    }

    fn random_rotation(rng: &mut StdRng) -> Matrix3<f64> {
        UnitQuaternion::from_scaled_axis(random_vector::<3>(rng, 2.0))
            .to_rotation_matrix()
            .into_inner()
    }

    /// Asserts `|got - want| <= bound` entrywise; returns the largest ratio of difference to
    /// bound (to see that the bound is not loose by orders of magnitude).
    fn assert_within<const R: usize, const C: usize>(
        got: &SMatrix<f64, R, C>,
        want: &SMatrix<f64, R, C>,
        bound: &SMatrix<f64, R, C>,
        what: &str,
    ) -> f64 {
        let mut worst: f64 = 0.0;
        for i in 0..R {
            for j in 0..C {
                let d = (got[(i, j)] - want[(i, j)]).abs();
                assert!(
                    d <= bound[(i, j)],
                    "{what} ({i}, {j}): {} vs {} (difference {d:e}, bound {:e})",
                    got[(i, j)],
                    want[(i, j)],
                    bound[(i, j)]
                );
                if bound[(i, j)] > 0.0 {
                    worst = worst.max(d / bound[(i, j)]);
                }
            }
        }
        worst
    }

    /// The dense matrix `I` with `m` at (`ATT`, `ATT`) and `c` at (`ATT`, `BIAS`).
    fn attitude_transition(m: &Matrix3<f64>, c: &Matrix3<f64>) -> P {
        let mut f = P::identity();
        f.fixed_view_mut::<3, 3>(ATT.start, ATT.start).copy_from(m);
        f.fixed_view_mut::<3, 3>(ATT.start, BIAS.start).copy_from(c);
        f
    }

    fn propagate_case<const A: usize>(rng: &mut StdRng, with_scale: bool) -> f64 {
        let p0 = random_cov(rng, A);
        let phi = random_rotation(rng);
        let dt = rng.gen_range(1e-3..0.1);
        let q = {
            let l = random_vector::<3>(rng, 1e-3);
            l * l.transpose() + Matrix3::identity() * 1e-7
        };
        // A plain gyro step (`-I dt`), or, with the scale states, per-axis bias and scale
        // columns.
        let (bias, scale) = if with_scale {
            let b = Vector3::from_fn(|_, _| dt * rng.gen_range(0.98..1.02));
            (b, Some(random_vector::<3>(rng, 0.05)))
        } else {
            (Vector3::repeat(dt), None)
        };
        let mut got = p0;
        match &scale {
            Some(c) => propagate_gyro_scaled(&mut got.data.0, &phi, &bias, c, &q),
            None => propagate_gyro::<f64, A>(&mut got.data.0, &phi, dt, &q),
        }
        let mut f = attitude_transition(&phi, &(-Matrix3::from_diagonal(&bias)));
        if let Some(c) = &scale {
            f.fixed_view_mut::<3, 3>(ATT.start, SCALE.start)
                .copy_from(&(-Matrix3::from_diagonal(c)));
        }
        let mut qn = P::zeros();
        qn.fixed_view_mut::<3, 3>(ATT.start, ATT.start)
            .copy_from(&q);
        let want = f * p0 * f.transpose() + qn;
        let bound =
            (f.abs() * p0.abs() * f.abs().transpose() + qn.abs()) * (2.0 * gamma(2 * N + 2));
        assert_within(&got, &want, &bound, "F P Fᵀ + Q")
    }

    #[test]
    fn gyro_propagation_is_f_p_ft_plus_q() {
        let mut rng = StdRng::seed_from_u64(1);
        let mut worst: f64 = 0.0;
        for _ in 0..200 {
            worst = worst.max(propagate_case::<6>(&mut rng, false));
            worst = worst.max(propagate_case::<7>(&mut rng, false));
            worst = worst.max(propagate_case::<N>(&mut rng, false));
            worst = worst.max(propagate_case::<N>(&mut rng, true));
        }
        assert!(worst > 0.0, "the comparison saw no rounding at all");
    }

    fn rotate_case<const A: usize>(rng: &mut StdRng) {
        let p0 = random_cov(rng, A);
        let m = random_rotation(rng);
        let mut got = p0;
        rotate_attitude::<f64, A>(&mut got, &m);
        let b = attitude_transition(&m, &Matrix3::zeros());
        let want = b * p0 * b.transpose();
        let bound = b.abs() * p0.abs() * b.abs().transpose() * (2.0 * gamma(2 * N + 2));
        assert_within(&got, &want, &bound, "B P Bᵀ");
    }

    #[test]
    fn attitude_rotation_is_b_p_bt() {
        let mut rng = StdRng::seed_from_u64(2);
        for _ in 0..200 {
            rotate_case::<6>(&mut rng);
            rotate_case::<7>(&mut rng);
            rotate_case::<N>(&mut rng);
        }
    }

    fn reset_case<const A: usize>(rng: &mut StdRng) {
        let p0 = random_cov(rng, A);
        let a = random_vector::<3>(rng, 0.05);
        let mut got = p0;
        reset_attitude::<f64, A>(&mut got.data.0, &a);
        let g = attitude_transition(&(Matrix3::identity() - a.cross_matrix()), &Matrix3::zeros());
        let want = g * p0 * g.transpose();
        let bound = g.abs() * p0.abs() * g.abs().transpose() * (2.0 * gamma(2 * N + 2));
        assert_within(&got, &want, &bound, "G P Gᵀ");
    }

    #[test]
    fn reset_is_g_p_gt() {
        let mut rng = StdRng::seed_from_u64(3);
        for _ in 0..200 {
            reset_case::<6>(&mut rng);
            reset_case::<7>(&mut rng);
            reset_case::<N>(&mut rng);
        }
    }

    /// The dense `H` of a [`Jacobian`] on `A` active states.
    fn dense_h<const M: usize>(h: &Jacobian<f64, M>, a: usize) -> SMatrix<f64, M, N> {
        let mut d = SMatrix::<f64, M, N>::zeros();
        if let Some(b) = &h.att {
            d.fixed_view_mut::<M, 3>(0, ATT.start).copy_from(b);
        }
        if let Some(b) = &h.bias {
            d.fixed_view_mut::<M, 3>(0, BIAS.start).copy_from(b);
        }
        if let (Some(c), true) = (&h.anchor, ANCHOR.end() <= a) {
            d.fixed_view_mut::<M, 1>(0, ANCHOR.start).copy_from(c);
        }
        if let (Some(b), true) = (&h.scale, SCALE.end() <= a) {
            d.fixed_view_mut::<M, 3>(0, SCALE.start).copy_from(b);
        }
        d
    }

    /// The condition number of a symmetric positive definite matrix.
    fn condition<const M: usize>(s: &SMatrix<f64, M, M>) -> f64 {
        let e = DMatrix::from_iterator(M, M, s.iter().copied()).symmetric_eigenvalues();
        e.max() / e.min()
    }

    /// One random update, kernel against `K = P Hᵀ S⁻¹` (projected with `up`), `dx += K (y -
    /// H dx)` and `(I - K H) P (I - K H)ᵀ + K R Kᵀ`.
    fn joseph_case<const A: usize, const M: usize>(rng: &mut StdRng, kind: usize) -> f64 {
        let p0 = random_cov(rng, A);
        let mut pending0 = StateVec::<f64>::zeros();
        for i in 0..A {
            pending0[i] = rng.gen_range(-1e-3..1e-3);
        }
        let h = Jacobian::<f64, M> {
            att: Some(
                random_vector::<M>(rng, 1.0) * random_vector::<3>(rng, 1.0).transpose()
                    + SMatrix::<f64, M, 3>::from_fn(|_, _| rng.gen_range(-1.0..1.0)),
            ),
            bias: rng
                .gen_bool(0.5)
                .then(|| SMatrix::<f64, M, 3>::from_fn(|_, _| rng.gen_range(-1.0..1.0))),
            anchor: rng.gen_bool(0.5).then(|| random_vector::<M>(rng, 1.0)),
            // Read only when the scale states are active (A = N).
            scale: rng
                .gen_bool(0.5)
                .then(|| SMatrix::<f64, M, 3>::from_fn(|_, _| rng.gen_range(-1.0..1.0))),
        };
        let hd = dense_h(&h, A);
        let l = SMatrix::<f64, M, M>::from_fn(|_, _| rng.gen_range(-1.0..1.0));
        let r = (l * l.transpose() + SMatrix::<f64, M, M>::identity()) * 1e-3;
        let y = random_vector::<M>(rng, 0.05);
        // 0: optimal gain; 1: heading-projected; 2: tilt-projected.
        let v = random_vector::<3>(rng, 1.0).normalize();
        let up = (kind == 1).then_some(v);
        let tilt_up = (kind == 2).then_some(v);
        let projection = match kind {
            1 => GainProjection::Heading(&v),
            2 => GainProjection::Tilt(&v),
            _ => GainProjection::None,
        };

        // The bias rows of the gain kept (0), optimal (1) or scaled by a share between.
        let bias_gain = match rng.gen_range(0..3) {
            0 => 0.0,
            1 => 1.0,
            _ => rng.gen_range(0.0..1.0),
        };

        // The dense formulas.
        let s = hd * p0 * hd.transpose() + r;
        let s_inv = s.try_inverse().expect("S is positive definite");
        let ye = y - hd * pending0;
        let d2 = (ye.transpose() * s_inv * ye)[(0, 0)];

        // The scale states held (their gain zeroed): only meaningful where they are active.
        let hold = rng.gen_bool(0.5);
        let held = hold && SCALE.end() <= A;

        let (mut p, mut pending) = (p0, pending0);
        let outcome = joseph_update::<f64, A, M>(
            &mut p.data.0,
            &mut pending,
            &y,
            &h,
            &r,
            None,
            projection,
            hold,
            bias_gain,
        );

        let mut k = p0 * hd.transpose() * s_inv;
        if let Some(up) = &up {
            let along = up.dot(&k.fixed_view::<3, 1>(ATT.start, 0));
            k.fixed_view_mut::<3, 1>(ATT.start, 0)
                .copy_from(&(up * along));
            k.fixed_view_mut::<3, 1>(BIAS.start, 0).fill(0.0);
            k.fixed_view_mut::<3, 1>(FRAME.start, 0).fill(0.0);
        }
        if let Some(up) = &tilt_up {
            let ka = k.fixed_view::<3, M>(ATT.start, 0).into_owned();
            let along = up.transpose() * ka;
            k.fixed_view_mut::<3, M>(ATT.start, 0)
                .copy_from(&(ka - up * along));
        }
        if held {
            k.fixed_view_mut::<3, M>(SCALE.start, 0).fill(0.0);
        }
        let kb = k.fixed_view::<3, M>(BIAS.start, 0) * bias_gain;
        k.fixed_view_mut::<3, M>(BIAS.start, 0).copy_from(&kb);
        let want_pending = pending0 + k * ye;
        let ikh = P::identity() - k * hd;
        let want = ikh * p0 * ikh.transpose() + k * r * k.transpose();

        // Rounding: the products (inner sizes up to N), and the gain's relative error from
        // the inverse of S.
        let e = 2.0 * gamma(4 * N) + 2.0 * condition(&s) * gamma(4 * M + 4);
        // The gain's magnitude: |P| |H|ᵀ |S⁻¹| (the products of the gain, not its value,
        // which may cancel), projected as the gain is.
        let ha = hd.abs();
        let mut ka = p0.abs() * ha.transpose() * s_inv.abs();
        if let Some(up) = &up {
            let up = up.abs();
            let along = up.dot(&ka.fixed_view::<3, 1>(ATT.start, 0));
            ka.fixed_view_mut::<3, 1>(ATT.start, 0)
                .copy_from(&(up * along));
            ka.fixed_view_mut::<3, 1>(BIAS.start, 0).fill(0.0);
            ka.fixed_view_mut::<3, 1>(FRAME.start, 0).fill(0.0);
        }
        if let Some(up) = &tilt_up {
            // |K - up upᵀ K| <= |K| + |up| |up|ᵀ |K| entrywise.
            let k3 = ka.fixed_view::<3, M>(ATT.start, 0).into_owned();
            let up = up.abs();
            ka.fixed_view_mut::<3, M>(ATT.start, 0)
                .copy_from(&(k3 + up * (up.transpose() * k3)));
        }
        if held {
            ka.fixed_view_mut::<3, M>(SCALE.start, 0).fill(0.0);
        }
        let kb = ka.fixed_view::<3, M>(BIAS.start, 0) * bias_gain;
        ka.fixed_view_mut::<3, M>(BIAS.start, 0).copy_from(&kb);
        let u = p0.abs() * ha.transpose();
        let magnitude = p0.abs()
            + ikh.abs() * p0.abs() * ikh.abs().transpose()
            + ka * r.abs() * ka.transpose()
            + ka * s.abs() * ka.transpose()
            + ka * u.transpose()
            + u * ka.transpose();
        let worst = assert_within(&p, &want, &(magnitude * e), "Joseph update");
        let pending_bound = (pending0.abs() + ka * (y.abs() + ha * pending0.abs())) * e;
        assert_within(&pending, &want_pending, &pending_bound, "pending estimate");
        // What the update reports: the innovation at the corrected state, its variance and
        // the test ratio (no gate: 0).
        let FusionOutcome::Fused {
            innovation,
            innovation_variance,
            test_ratio,
        } = outcome
        else {
            panic!("rejected without a gate: {outcome:?}");
        };
        for i in 0..M.min(3) {
            assert!((innovation[i] - ye[i]).abs() <= e * (y[i].abs() + (ha * pending0.abs())[i]));
            assert!(
                (innovation_variance[i] - s[(i, i)]).abs()
                    <= e * (s.abs()[(i, i)] + (ha * u)[(i, i)])
            );
        }
        assert_eq!(test_ratio, 0.0);
        // The same update with a gate the innovation exceeds changes nothing.
        let (mut p2, mut pending2) = (p0, pending0);
        let gated = joseph_update::<f64, A, M>(
            &mut p2.data.0,
            &mut pending2,
            &y,
            &h,
            &r,
            Some(d2 * 0.5),
            projection,
            hold,
            bias_gain,
        );
        let gated_ratio = match gated {
            FusionOutcome::Rejected {
                reason: RejectReason::InnovationGate,
                test_ratio: Some(t),
            } => t,
            other => panic!("not gated: {other:?}"),
        };
        assert!((gated_ratio - 2.0).abs() < 1e-6, "{gated_ratio}");
        assert_eq!((p2, pending2), (p0, pending0));
        worst
    }

    #[test]
    fn joseph_update_is_the_dense_formula_with_the_projected_gains() {
        let mut rng = StdRng::seed_from_u64(4);
        let mut worst: f64 = 0.0;
        for case in 0..300 {
            let projected = case % 3;
            worst = worst.max(joseph_case::<6, 1>(&mut rng, projected));
            worst = worst.max(joseph_case::<7, 1>(&mut rng, projected));
            worst = worst.max(joseph_case::<N, 1>(&mut rng, projected));
            worst = worst.max(joseph_case::<6, 2>(&mut rng, projected));
            worst = worst.max(joseph_case::<7, 3>(&mut rng, projected));
            worst = worst.max(joseph_case::<N, 3>(&mut rng, projected));
        }
        assert!(worst > 0.0, "the comparison saw no rounding at all");
    }

    #[test]
    fn an_indefinite_innovation_covariance_is_refused_and_changes_nothing() {
        let mut rng = StdRng::seed_from_u64(3);
        let p0 = random_cov(&mut rng, N);
        let pending0 = StateVec::<f64>::zeros();
        let h = Jacobian::<f64, 3> {
            att: Some(SMatrix::<f64, 3, 3>::identity()),
            bias: None,
            anchor: None,
            scale: None,
        };
        let y = SVector::<f64, 3>::new(0.01, -0.02, 0.005);
        // R taken apart by rounding: S = P_att + R is indefinite (and P_att's largest
        // eigenvalue is below 10), so it must not be inverted and fused.
        for r in [
            SMatrix::<f64, 3, 3>::from_diagonal(&Vector3::new(-20.0, 1.0, 1.0)),
            SMatrix::<f64, 3, 3>::from_diagonal(&Vector3::new(1.0, 1.0, -20.0)),
        ] {
            let (mut p, mut pending) = (p0, pending0);
            let outcome = joseph_update::<f64, N, 3>(
                &mut p.data.0,
                &mut pending,
                &y,
                &h,
                &r,
                None,
                GainProjection::None,
                false,
                1.0,
            );
            assert!(
                matches!(
                    outcome,
                    FusionOutcome::Rejected {
                        reason: RejectReason::Degenerate,
                        ..
                    }
                ),
                "{outcome:?}"
            );
            assert_eq!((p, pending), (p0, pending0));
        }
        // One dimension: a negative variance likewise.
        let h1 = Jacobian::<f64, 1> {
            att: Some(SMatrix::<f64, 1, 3>::new(0.0, 0.0, 1.0)),
            bias: None,
            anchor: None,
            scale: None,
        };
        let (mut p, mut pending) = (p0, pending0);
        let outcome = joseph_update::<f64, N, 1>(
            &mut p.data.0,
            &mut pending,
            &SVector::<f64, 1>::new(0.1),
            &h1,
            &SMatrix::<f64, 1, 1>::new(-100.0),
            Some(10.0),
            GainProjection::None,
            false,
            1.0,
        );
        assert!(matches!(outcome, FusionOutcome::Rejected { .. }));
        assert_eq!((p, pending), (p0, pending0));
    }

    #[test]
    fn the_variances_are_bounded_keeping_correlations() {
        use crate::presets::{MAX_ATTITUDE_VARIANCE, MAX_BIAS_VARIANCE, MAX_OTHER_VARIANCE};
        let bound = |i: usize| {
            if ATT.contains(i) || ANCHOR.contains(i) {
                MAX_ATTITUDE_VARIANCE
            } else if BIAS.contains(i) {
                MAX_BIAS_VARIANCE
            } else {
                MAX_OTHER_VARIANCE
            }
        };
        let mut rng = StdRng::seed_from_u64(4);
        for case in 0..40 {
            let mut p0 = random_cov(&mut rng, N);
            // Inflate some states' rows and columns far beyond their bounds.
            let inflated: Vec<usize> = (0..N).filter(|i| (case + i) % 3 == 0).collect();
            for &i in &inflated {
                let k: f64 = rng.gen_range(1e2..1e8);
                for j in 0..N {
                    p0[(i, j)] *= k.sqrt();
                    p0[(j, i)] *= k.sqrt();
                }
            }
            let mut p = p0;
            bound_variances(&mut p.data.0);
            let corr = |m: &P, i: usize, j: usize| m[(i, j)] / (m[(i, i)] * m[(j, j)]).sqrt();
            for i in 0..N {
                let want = p0[(i, i)].min(bound(i));
                assert!(
                    (p[(i, i)] - want).abs() <= 1e-12 * want,
                    "{i}: {}",
                    p[(i, i)]
                );
                for j in 0..N {
                    // (`random_cov` is symmetric to rounding.)
                    assert!((p[(i, j)] - p[(j, i)]).abs() <= 1e-14 * p[(i, j)].abs());
                    if i != j {
                        assert!((corr(&p, i, j) - corr(&p0, i, j)).abs() < 1e-9);
                    }
                }
            }
            let eig = DMatrix::from_fn(N, N, |i, j| p[(i, j)]).symmetric_eigenvalues();
            assert!(
                eig.min() > -1e-12 * MAX_BIAS_VARIANCE,
                "not positive semi-definite: {eig}"
            );
        }
        // A variance that overflowed: that state starts again at its bound, uncorrelated.
        let mut p = random_cov(&mut rng, N);
        let a = ANCHOR.start;
        p[(a, a)] = f64::INFINITY;
        p[(a, 0)] = f64::NAN;
        p[(0, a)] = f64::NAN;
        bound_variances(&mut p.data.0);
        assert!(p.iter().all(|x| x.is_finite()));
        assert_eq!(p[(a, a)], MAX_ATTITUDE_VARIANCE);
        assert!((0..N)
            .filter(|&j| j != a)
            .all(|j| p[(a, j)] == 0.0 && p[(j, a)] == 0.0));
        // Within the bound nothing changes.
        let p0 = random_cov(&mut rng, N);
        let mut p = p0;
        bound_variances(&mut p.data.0);
        assert_eq!(p, p0);
    }
}
