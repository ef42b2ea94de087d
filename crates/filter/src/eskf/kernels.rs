//! The covariance kernels of the ESKF on the covariance's plain column-major arrays, with
//! sizes known at compile time (`A`, the active leading states; `M`, the observation's
//! size): the gyro propagation `F P Fᵀ + Q`, the attitude rotation `B P Bᵀ`, the Joseph
//! update with an optional heading-projected gain, and the reset `G P Gᵀ`. The tests compare
//! each with the dense `nalgebra` formula.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use triaid_measurement::Real;

use super::state::{Cov, StateVec, ANCHOR, ATT, BIAS, FRAME, N};
use crate::{FusionOutcome, RejectReason};

/// An observation Jacobian `H` (M x [`N`]) by its nonzero blocks: the columns of the
/// attitude error and of the bias error (M x 3 each) and of the anchor's heading (M x 1);
/// the frame error's columns are always zero. `None` blocks are zero.
pub(crate) struct Jacobian<T: Real, const M: usize> {
    pub att: Option<SMatrix<T, M, 3>>,
    pub bias: Option<SMatrix<T, M, 3>>,
    pub anchor: Option<SVector<T, M>>,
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

/// The Kalman update on the `A` leading states, in the Joseph form
/// `P <- (I - K H) P (I - K H)ᵀ + K R Kᵀ` (multiplied out), with innovation `y` (taken at
/// the nominal state; `H pending` is subtracted, so that it is the innovation at the state
/// corrected by the estimate fused so far), Jacobian `h`, noise `r` and an optional
/// chi-square `gate` on the squared Mahalanobis distance. With `heading_up` (the body-frame
/// up direction) the gain of the first component is restricted to heading: its attitude
/// part keeps only its component along `up`, the bias and frame parts nothing, the anchor
/// heading its own (the Joseph form keeps the covariance right for such a gain). The error
/// estimate `K (y - H pending)` is added to `pending`. On a rejection nothing changes.
// Index loops over fixed sizes are the clearest form of this kernel (several arrays
// indexed together).
#[allow(clippy::needless_range_loop)]
pub(crate) fn joseph_update<T: Real, const A: usize, const M: usize>(
    p: &mut [[T; N]; N],
    pending: &mut StateVec<T>,
    y: &SVector<T, M>,
    h: &Jacobian<T, M>,
    r: &SMatrix<T, M, M>,
    gate: Option<T>,
    heading_up: Option<&Vector3<T>>,
) -> FusionOutcome<T> {
    const { check_active::<A>() };
    let anchor_active = ANCHOR.end() <= A;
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
        for (first, block) in [(ATT.start, &h.att), (BIAS.start, &h.bias)] {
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
    let Some(s_inv) = s.try_inverse() else {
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
    if let Some(up) = heading_up {
        let k0 = &mut k[0];
        let (a0, b0) = (ATT.start, BIAS.start);
        let along = up.x * k0[a0] + up.y * k0[a0 + 1] + up.z * k0[a0 + 2];
        for i in 0..3 {
            k0[a0 + i] = up[i] * along;
            // The bias is left alone: a heading correction moving the bias, even only
            // along the current vertical, would turn into tilt once the body rotates.
            k0[b0 + i] = T::zero();
        }
        for i in FRAME.range() {
            if let Some(v) = k0.get_mut(i) {
                *v = T::zero();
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
