//! The magnetometer's hard- and soft-iron fit: an ellipsoid through a batch of raw samples.
//!
//! 1. **Checks:** every sample finite, at least [`MIN_MAG_SAMPLES`], not all equal, and not
//!    all in one plane (rotation about a single axis puts the field on a circle, which any
//!    number of ellipsoids pass through).
//! 2. **Algebraic fit:** the general quadric `yᵀ M y + 2 bᵀ y + c = 0` through the samples
//!    `y` (centred on their mean and scaled to unit rms radius, for conditioning) in the
//!    least-squares sense with `|(M, b, c)| = 1`: the eigenvector of the smallest eigenvalue of
//!    the 10 × 10 scatter of the quadric's monomials. Its centre is `h = -M⁻¹ b` and its
//!    shape `M / (hᵀ M h - c)`, which must be positive definite (an ellipsoid).
//! 3. **Refinement:** Levenberg-Marquardt on the residuals the user cares about,
//!    `|A (y - h)| - 1` over the centre `h` and the symmetric `A` (9 parameters), starting
//!    from the algebraic solution `A = (M / k)^½`. The algebraic fit weights samples unevenly
//!    and is biased by noise; this step is not.
//! 4. **Convention:** `A = α A₁` with `det A₁ = 1`: the soft iron is `A₁`, the hard iron `h`
//!    (back in the sensor's units), the field norm `1 / α` (the geometric mean of the
//!    ellipsoid's semi-axes), the residual the rms of `|calibrated| / norm - 1`.
//! 5. **Coverage:** how strongly the samples pin the weakest combination of the parameters
//!    (see [`Coverage`]); too little is an error that tells the user to rotate the sensor
//!    more, never a fit.

use nalgebra::{Matrix3, SMatrix, SVector, SymmetricEigen, Vector3};
use triaid_measurement::MagCalibration;

use super::CalibrationError;

/// Fewest magnetometer samples a fit accepts (nine parameters, and enough samples that a few
/// bad ones do not decide the shape).
pub const MIN_MAG_SAMPLES: usize = 100;

/// Largest relative rms residual of an accepted fit: 10 %. A calibrated sensor in an
/// undisturbed field fits to well under 1 %; a tenth means the samples do not lie on one
/// ellipsoid (the field changed while recording, or the samples are mostly noise, e.g. a still
/// sensor).
pub const MAX_RESIDUAL: f64 = 0.10;

/// [`Coverage::constraint`] below which the fit is refused: 0.02. The errors that a given
/// disturbance of the field causes in the weakest-constrained combination of the parameters
/// grow as `1 / sqrt(constraint)` (see [`Coverage::constraint`]); below 0.02 they are more
/// than seven times those of a full sphere. (On the public BROAD trials, whose fits leave
/// about 2 % of residual, the one undisturbed trial below 0.02, at 0.011, puts the hard iron
/// 3.8-4.8 µT from the three trials above 0.14, which agree with each other within 2.2 µT.)
pub const INSUFFICIENT_CONSTRAINT: f64 = 0.02;
/// [`Coverage::constraint`] below which the fit comes with a warning: 0.1 (errors more than
/// three times those of a full sphere).
pub const MARGINAL_CONSTRAINT: f64 = 0.1;

/// How well the calibrated directions cover the sphere.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum CoverageVerdict {
    /// The samples constrain every parameter of the fit.
    Good,
    /// The fit is usable but some directions are thinly covered: rotate more for a better
    /// one.
    Marginal,
    /// Too few orientations: the fit is refused.
    Insufficient,
}

impl core::fmt::Display for CoverageVerdict {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            CoverageVerdict::Good => "good",
            CoverageVerdict::Marginal => "marginal",
            CoverageVerdict::Insufficient => "insufficient",
        })
    }
}

/// How well the samples constrain the fit, from their calibrated values `z` (on the unit
/// sphere when the fit is right).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coverage {
    /// How strongly the samples pin the weakest combination of the nine parameters (centre
    /// and shape), relative to samples spread evenly over the whole sphere: the smallest
    /// eigenvalue of the information matrix `Σ g gᵀ` of the residuals `|A (z - h)| - 1` at
    /// `h = 0, A = I`, divided by its value `2/15` per sample for an even sphere. 1 for the
    /// whole sphere, 0 when some combination is not constrained at all (rotation about one
    /// axis, or about two axes only). A systematic error of the field of rms `ε` (relative)
    /// moves the parameters (in units of the field norm) by up to
    /// `ε / sqrt(constraint · 2/15)`, since `|(JᵀJ)⁻¹ Jᵀ δr| <= |δr| / sqrt(λ_min)`: the fit's
    /// sensitivity to a disturbance grows as `1 / sqrt(constraint)`. Unitless.
    pub constraint: f64,
    /// Fraction of the [`COVERAGE_BINS`] equal-angle bins of the sphere in which the
    /// calibrated directions fall (a bin counts when it holds at least a tenth of an even
    /// share of the samples): a guide to which orientations are missing; the verdict is from
    /// `constraint`.
    pub bins: f64,
    /// The verdict: [`CoverageVerdict::Insufficient`] below [`INSUFFICIENT_CONSTRAINT`],
    /// [`CoverageVerdict::Marginal`] below [`MARGINAL_CONSTRAINT`].
    pub verdict: CoverageVerdict,
}

/// Bins of the coverage count: the six faces of a cube, each cut 3 × 3 in angle (54 bins of
/// 0.23 sr on average, a cone of about 16° half-angle each).
pub const COVERAGE_BINS: usize = 54;

/// Information per sample of the weakest parameter combination for an even sphere: `2/15`
/// (the shape's `diag(1, -1, 0)` direction; `E[e_x⁴] - E[e_x² e_y²] = 1/5 - 1/15`).
const SPHERE_INFORMATION: f64 = 2.0 / 15.0;

impl Coverage {
    /// The coverage of calibrated values `z` (unit radius when calibrated right).
    pub fn of(z: &[Vector3<f64>]) -> Self {
        let n = z.len().max(1) as f64;
        let mut counts = [0usize; COVERAGE_BINS];
        let mut info = Mat9::zeros();
        let (h0, a0) = (Vector3::zeros(), Matrix3::identity());
        for v in z {
            counts[bin(v)] += 1;
            let (_, g) = residual_and_gradient(v, &h0, &a0);
            info += g * g.transpose();
        }
        let constraint =
            (SymmetricEigen::new(info).eigenvalues.min() / (n * SPHERE_INFORMATION)).max(0.0);
        let share = n / COVERAGE_BINS as f64;
        let filled = counts
            .iter()
            .filter(|&&c| c > 0 && c as f64 >= 0.1 * share)
            .count();
        let bins = filled as f64 / COVERAGE_BINS as f64;
        let verdict = if !(constraint >= INSUFFICIENT_CONSTRAINT) {
            CoverageVerdict::Insufficient
        } else if constraint < MARGINAL_CONSTRAINT {
            CoverageVerdict::Marginal
        } else {
            CoverageVerdict::Good
        };
        Self {
            constraint,
            bins,
            verdict,
        }
    }
}

/// The bin of a unit direction: the cube face of its largest component, then 3 × 3 cells
/// equal in angle on that face.
fn bin(d: &Vector3<f64>) -> usize {
    let a = d.abs();
    let (axis, u, v) = if a.x >= a.y && a.x >= a.z {
        (0, d.y, d.z)
    } else if a.y >= a.z {
        (1, d.z, d.x)
    } else {
        (2, d.x, d.y)
    };
    let m = d[axis].abs().max(f64::MIN_POSITIVE);
    let face = 2 * axis + usize::from(d[axis] < 0.0);
    // Angles on the face, -45°..45°, cut in three.
    let cell = |w: f64| {
        let t = (w / m).atan() / core::f64::consts::FRAC_PI_4; // -1..1
        (((t + 1.0) * 1.5).floor() as usize).min(2)
    };
    face * 9 + cell(u) * 3 + cell(v)
}

/// The result of the magnetometer fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MagFit {
    /// Hard and soft iron; the soft iron is symmetric with unit determinant.
    pub calibration: MagCalibration<f64>,
    /// Norm of the calibrated field, magnetometer units (µT): the geometric mean of the raw
    /// ellipsoid's semi-axes.
    pub field_norm: f64,
    /// Rms of `|calibrated| / field_norm - 1` over the samples, unitless (0.01 = 1 %).
    pub residual: f64,
    /// Standard deviation of each hard-iron component from the residuals, magnetometer
    /// units, assuming independent errors from sample to sample (a lower bound when the field
    /// drifts or the noise is correlated).
    pub hard_iron_std: Vector3<f64>,
    /// Semi-axes of the raw ellipsoid, magnetometer units, in increasing order.
    pub semi_axes: Vector3<f64>,
    /// Samples fitted.
    pub samples: usize,
    /// Coverage of the sphere (never [`CoverageVerdict::Insufficient`] in a returned fit).
    pub coverage: Coverage,
}

type Vec9 = SVector<f64, 9>;
type Mat9 = SMatrix<f64, 9, 9>;
type Vec10 = SVector<f64, 10>;
type Mat10 = SMatrix<f64, 10, 10>;

/// Symmetric 3 × 3 from its six entries `[xx, yy, zz, xy, xz, yz]`.
fn sym(p: &[f64]) -> Matrix3<f64> {
    Matrix3::new(p[0], p[3], p[4], p[3], p[1], p[5], p[4], p[5], p[2])
}

/// The symmetric square root of a positive definite matrix, `None` if it is not.
fn sqrt_pd(m: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let e = SymmetricEigen::new(0.5 * (m + m.transpose()));
    if !(e.eigenvalues.min() > 0.0) {
        return None;
    }
    let d = Matrix3::from_diagonal(&e.eigenvalues.map(f64::sqrt));
    Some(e.eigenvectors * d * e.eigenvectors.transpose())
}

/// Fits the hard and soft iron to raw magnetometer samples (body frame, any unit; only fresh
/// values, each once), see the [module documentation](self).
///
/// Errors: a non-finite sample, fewer than [`MIN_MAG_SAMPLES`], samples (nearly) all equal,
/// samples that do not constrain an ellipsoid ([`CalibrationError::InsufficientCoverage`],
/// which says to rotate the sensor more), or samples that do not lie on one
/// ([`CalibrationError::PoorFit`]). Never panics.
pub fn fit_magnetometer(samples: &[Vector3<f64>]) -> Result<MagFit, CalibrationError> {
    if let Some(index) = samples
        .iter()
        .position(|s| !s.iter().all(|x| x.is_finite()))
    {
        return Err(CalibrationError::NonFinite { index });
    }
    if samples.len() < MIN_MAG_SAMPLES {
        return Err(CalibrationError::TooFewSamples {
            found: samples.len(),
            needed: MIN_MAG_SAMPLES,
        });
    }
    let n = samples.len() as f64;
    // Sums of values divided by the largest component, so that no unit overflows or
    // underflows.
    let size = samples.iter().map(|s| s.amax()).fold(0.0, f64::max);
    if !(size > 0.0) {
        return Err(CalibrationError::NoSpread);
    }
    let centre0 = samples.iter().map(|s| s / size).sum::<Vector3<f64>>() / n * size;
    let mut cov0 = Matrix3::zeros();
    for s in samples {
        let d = (s - centre0) / size;
        cov0 += d * d.transpose();
    }
    cov0 /= n;
    let scale0 = cov0.trace().sqrt() * size;
    // All equal, or differing only in the last bits.
    if !(scale0 > 1e-9 * size) {
        return Err(CalibrationError::NoSpread);
    }
    let ys: Vec<Vector3<f64>> = samples.iter().map(|s| (s - centre0) / scale0).collect();
    // Flat: the samples lie in a plane (a circle of directions), whatever the iron.
    let flatness = 3.0 * SymmetricEigen::new(cov0).eigenvalues.min().max(0.0) / cov0.trace();
    if !(flatness >= 1e-3) {
        return Err(insufficient());
    }

    // 2. Algebraic quadric fit.
    let mut scatter = Mat10::zeros();
    for y in &ys {
        let (a, b, c) = (y.x, y.y, y.z);
        let d = Vec10::from_column_slice(&[
            a * a,
            b * b,
            c * c,
            2.0 * a * b,
            2.0 * a * c,
            2.0 * b * c,
            2.0 * a,
            2.0 * b,
            2.0 * c,
            1.0,
        ]);
        scatter += d * d.transpose();
    }
    let eig = SymmetricEigen::new(scatter);
    let mut order: Vec<usize> = (0..10).collect();
    order.sort_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]));
    let (l0, l1) = (eig.eigenvalues[order[0]], eig.eigenvalues[order[1]]);
    // The best quadric's rms algebraic residual, about the relative radial residual for a
    // near-sphere (`(|y|² - 1) / 2` with the unit-norm coefficients): far above the fit's
    // limit, the samples do not lie on one surface at all (a changing field).
    let algebraic = (l0.max(0.0) / n).sqrt();
    if !(algebraic <= MAX_RESIDUAL) {
        return Err(CalibrationError::PoorFit {
            residual: algebraic,
        });
    }
    // A second quadric fitting (almost) as well: the samples do not single one out.
    if !(l1 > 4.0 * l0.max(0.0) && l1 > 1e-12 * scatter.trace()) {
        return Err(insufficient());
    }
    let v = eig.eigenvectors.column(order[0]);
    let m = sym(&[v[0], v[1], v[2], v[3], v[4], v[5]]);
    let b = Vector3::new(v[6], v[7], v[8]);
    let Some(m_inv) = m.try_inverse() else {
        return Err(insufficient());
    };
    let h = -(m_inv * b);
    let k = h.dot(&(m * h)) - v[9];
    // The samples fit a quadric well, but not an ellipsoid (a hyperboloid or a cylinder
    // through a small patch of directions): too few orientations.
    let Some(a) = (k != 0.0).then(|| m / k).and_then(|s| sqrt_pd(&s)) else {
        return Err(insufficient());
    };

    // 3. Levenberg-Marquardt on |A (y - h)| - 1.
    let (h, a) = refine(&ys, h, a).ok_or_else(insufficient)?;
    // |A u| does not change when an eigenvalue of A changes sign: take the positive definite
    // factor (AᵀA)^½, the same residuals.
    let a = sqrt_pd(&(a.transpose() * a)).ok_or(CalibrationError::NotAnEllipsoid)?;

    // 4. Back to sensor units, unit-determinant convention.
    let det = a.determinant();
    if !(det > 0.0) {
        return Err(CalibrationError::NotAnEllipsoid);
    }
    let alpha = det.cbrt();
    // Symmetric to the last bit (the products above round each triangle differently).
    let soft = (a + a.transpose()) / (2.0 * alpha);
    let hard = centre0 + h * scale0;
    let field_norm = scale0 / alpha;
    let calibration =
        MagCalibration::new(hard, soft).map_err(|_| CalibrationError::NotAnEllipsoid)?;
    let mut sum_sq = 0.0;
    let mut unit = Vec::with_capacity(samples.len());
    for s in samples {
        let c = calibration.apply(s) / field_norm;
        let r = c.norm() - 1.0;
        sum_sq += r * r;
        unit.push(c);
    }
    let residual = (sum_sq / n).sqrt();
    // 5. Coverage.
    let coverage = Coverage::of(&unit);
    if coverage.verdict == CoverageVerdict::Insufficient {
        return Err(CalibrationError::InsufficientCoverage {
            constraint: coverage.constraint,
            bins: Some(coverage.bins),
        });
    }
    if !(residual <= MAX_RESIDUAL) {
        return Err(CalibrationError::PoorFit { residual });
    }
    let hard_iron_std = hard_iron_std(&ys, &h, &a, residual, n) * scale0;
    let mut semi_axes = SymmetricEigen::new(a.transpose() * a)
        .eigenvalues
        .map(|l| scale0 / l.sqrt());
    semi_axes.as_mut_slice().sort_by(f64::total_cmp);
    Ok(MagFit {
        calibration,
        field_norm,
        residual,
        hard_iron_std,
        semi_axes,
        samples: samples.len(),
        coverage,
    })
}

/// The coverage error before a fit exists: no parameter combination is constrained.
fn insufficient() -> CalibrationError {
    CalibrationError::InsufficientCoverage {
        constraint: 0.0,
        bins: None,
    }
}

/// One sample's residual `|A (y - h)| - 1` and its gradient over `(h, A_xx, A_yy, A_zz,
/// A_xy, A_xz, A_yz)`.
fn residual_and_gradient(y: &Vector3<f64>, h: &Vector3<f64>, a: &Matrix3<f64>) -> (f64, Vec9) {
    let u = y - h;
    let w = a * u;
    let len = w.norm().max(f64::MIN_POSITIVE);
    let e = w / len;
    let dh = -(a * e); // A symmetric: eᵀ A = (A e)ᵀ
    let g = Vec9::from_column_slice(&[
        dh.x,
        dh.y,
        dh.z,
        e.x * u.x,
        e.y * u.y,
        e.z * u.z,
        e.x * u.y + e.y * u.x,
        e.x * u.z + e.z * u.x,
        e.y * u.z + e.z * u.y,
    ]);
    (len - 1.0, g)
}

fn cost(ys: &[Vector3<f64>], h: &Vector3<f64>, a: &Matrix3<f64>) -> f64 {
    ys.iter()
        .map(|y| {
            let r = (a * (y - h)).norm() - 1.0;
            r * r
        })
        .sum()
}

fn normal_equations(ys: &[Vector3<f64>], h: &Vector3<f64>, a: &Matrix3<f64>) -> (Mat9, Vec9) {
    let mut jtj = Mat9::zeros();
    let mut jtr = Vec9::zeros();
    for y in ys {
        let (r, g) = residual_and_gradient(y, h, a);
        jtj += g * g.transpose();
        jtr += g * r;
    }
    (jtj, jtr)
}

/// Levenberg-Marquardt from `(h, a)`; `None` when the normal equations are singular (the
/// samples do not constrain all nine parameters).
fn refine(
    ys: &[Vector3<f64>],
    mut h: Vector3<f64>,
    mut a: Matrix3<f64>,
) -> Option<(Vector3<f64>, Matrix3<f64>)> {
    let mut c = cost(ys, &h, &a);
    let mut mu = 1e-3;
    for _ in 0..100 {
        let (jtj, jtr) = normal_equations(ys, &h, &a);
        let e = SymmetricEigen::new(jtj).eigenvalues;
        if !(e.min() > 1e-12 * e.max()) {
            return None;
        }
        let mut accepted = false;
        for _ in 0..30 {
            let mut damped = jtj;
            for i in 0..9 {
                damped[(i, i)] *= 1.0 + mu;
            }
            let step = damped.cholesky()?.solve(&(-jtr));
            let h1 = h + Vector3::new(step[0], step[1], step[2]);
            let a1 = a + sym(&step.as_slice()[3..9]);
            let c1 = cost(ys, &h1, &a1);
            if c1 <= c {
                let small = step.norm() < 1e-12 * (1.0 + h.norm() + a.norm());
                h = h1;
                a = a1;
                let gain = c - c1;
                c = c1;
                mu = (mu / 3.0).max(1e-12);
                accepted = true;
                if small || gain <= 1e-15 * c.max(f64::MIN_POSITIVE) {
                    return Some((h, a));
                }
                break;
            }
            mu *= 4.0;
        }
        if !accepted {
            // No step lowers the cost: at the minimum (to rounding).
            return Some((h, a));
        }
    }
    Some((h, a))
}

/// Standard deviation of the centre in the normalised coordinates, from the normal equations
/// and the residual variance.
fn hard_iron_std(
    ys: &[Vector3<f64>],
    h: &Vector3<f64>,
    a: &Matrix3<f64>,
    relative_residual: f64,
    n: f64,
) -> Vector3<f64> {
    let (jtj, _) = normal_equations(ys, h, a);
    let Some(inv) = jtj.try_inverse() else {
        return Vector3::repeat(f64::INFINITY);
    };
    // Residuals of `|A(y-h)| - 1` are relative ones; their variance with 9 parameters fitted.
    let var = relative_residual * relative_residual * n / (n - 9.0).max(1.0);
    Vector3::new(inv[(0, 0)], inv[(1, 1)], inv[(2, 2)]).map(|d| (d.max(0.0) * var).sqrt())
}
