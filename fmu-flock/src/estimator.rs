//! The gradient and Hessian of F at an agent, estimated from concentration samples alone.
//!
//! A vehicle measures F at one point; what it knows of the field's shape are samples: its own
//! along its recent path and those its neighbours sent, each a point `y_k`, a value `F_k` and a
//! weight `w_k` (the caller's: older samples weigh less). Around the agent's position `x` the
//! estimator fits, by weighted least squares, the quadratic model
//!
//! ```text
//! F(y) ~ c + g'(y - x) + (y - x)' H (y - x) / 2
//! ```
//!
//! and reports `g` and `H` (10 unknowns in 3D, 6 in the plane, where z is ignored). The fit
//! is exact for a quadratic field without noise; on any other field it is the curvature of
//! the samples' neighbourhood, biased by the field's third derivatives times the spread.
//!
//! **When the samples do not determine the model** (fewer samples than unknowns, or samples on
//! a line or a plane, or so close to one that the fit would amplify their noise more than
//! [`RCOND`] allows), the estimator falls back one model at a time, and says which it used
//! ([`Fit`]):
//! 1. [`Fit::Quadratic`]: the model above;
//! 2. [`Fit::Linear`]: `F(y) ~ c + g'(y - x)` with `H = 0`. Where even that is not
//!    determined (samples on a line), the gradient is the least-squares solution of least
//!    norm: its component along the directions the samples span, 0 across them;
//! 3. [`Fit::None`]: one sample or none (an agent alone at the start of a run): `g = 0`,
//!    `H = 0`. The agent then feels no pull of the field and only flocks, until it has
//!    moved or met neighbours.
//!
//! Solved by a singular value decomposition of the weighted design matrix, with the offsets
//! scaled by their RMS spread so that the singular values compare constants, slopes and
//! curvatures on one scale.

use nalgebra::{DMatrix, DVector};

/// The smallest singular value of the scaled design matrix, relative to its largest, that a
/// fit accepts: below it the samples' noise would reach the estimate amplified more than
/// 1 / RCOND, and the estimator falls back to the next smaller model.
pub const RCOND: f64 = 1e-3;

/// One concentration sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Where it was taken (m, NED).
    pub at: [f64; 3],
    /// The measured F there.
    pub value: f64,
    /// Its weight in the fit (> 0; 0 leaves it out).
    pub weight: f64,
}

/// Which model the samples determined.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fit {
    /// Constant, gradient and Hessian.
    Quadratic,
    /// Constant and gradient, Hessian 0.
    Linear,
    /// Too few samples: gradient and Hessian 0.
    None,
}

/// The estimate at one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// grad F (1/m).
    pub grad: [f64; 3],
    /// hess F: xx, xy, xz, yy, yz, zz (1/m2).
    pub hess: [f64; 6],
    /// The model used.
    pub fit: Fit,
}

impl Estimate {
    /// No gradient, no Hessian: what an agent without samples gets.
    pub const NONE: Estimate = Estimate {
        grad: [0.0; 3],
        hess: [0.0; 6],
        fit: Fit::None,
    };
}

/// The axes a fit uses: x, y (planar) or x, y, z.
fn axes(planar: bool) -> usize {
    if planar { 2 } else { 3 }
}

/// The pairs (r, c), r <= c, of the Hessian's entries in a model of `dim` axes, with their
/// place in the xx, xy, xz, yy, yz, zz order.
fn hessian_entries(dim: usize) -> impl Iterator<Item = (usize, usize, usize)> {
    const PLACE: [[usize; 3]; 3] = [[0, 1, 2], [1, 3, 4], [2, 4, 5]];
    (0..dim).flat_map(move |r| (r..dim).map(move |c| (r, c, PLACE[r][c])))
}

/// grad F and hess F at `x` from `samples` (see the module docs).
pub fn estimate(x: [f64; 3], samples: &[Sample], planar: bool) -> Estimate {
    let dim = axes(planar);
    let used: Vec<&Sample> = samples
        .iter()
        .filter(|s| s.weight > 0.0 && s.value.is_finite() && s.at.iter().all(|a| a.is_finite()))
        .collect();
    let offset =
        |s: &Sample| -> [f64; 3] { [0, 1, 2].map(|k| if k < dim { s.at[k] - x[k] } else { 0.0 }) };
    // The RMS spread of the samples about x: the length the offsets are measured in.
    let total: f64 = used.iter().map(|s| s.weight).sum();
    let spread2 = used
        .iter()
        .map(|s| s.weight * offset(s).iter().map(|e| e * e).sum::<f64>())
        .sum::<f64>()
        / total;
    // Not normal: 0 (every sample at x), or not finite.
    if used.len() < 2 || !spread2.is_normal() {
        return Estimate::NONE;
    }
    let scale = spread2.sqrt();
    let hess_count = dim * (dim + 1) / 2;
    for fit in [Fit::Quadratic, Fit::Linear] {
        let unknowns = 1 + dim + if fit == Fit::Quadratic { hess_count } else { 0 };
        if fit == Fit::Quadratic && used.len() < unknowns {
            continue;
        }
        let mut a = DMatrix::<f64>::zeros(used.len(), unknowns);
        let mut b = DVector::<f64>::zeros(used.len());
        for (row, s) in used.iter().enumerate() {
            let w = s.weight.sqrt();
            let e = offset(s).map(|e| e / scale);
            a[(row, 0)] = w;
            for k in 0..dim {
                a[(row, 1 + k)] = w * e[k];
            }
            if fit == Fit::Quadratic {
                for (col, (r, c, _)) in hessian_entries(dim).enumerate() {
                    // A diagonal entry appears once in e' H e / 2, an off-diagonal one twice.
                    let factor = if r == c { 0.5 } else { 1.0 };
                    a[(row, 1 + dim + col)] = w * factor * e[r] * e[c];
                }
            }
            b[row] = w * s.value;
        }
        let svd = a.svd(true, true);
        let largest = svd.singular_values.max();
        let smallest = svd.singular_values.min();
        let determined = largest > 0.0 && smallest >= RCOND * largest;
        if fit == Fit::Quadratic && !determined {
            continue;
        }
        // The linear model, determined or not: the least-norm solution of the directions the
        // singular values above RCOND span.
        let Ok(theta) = svd.solve(&b, RCOND * largest) else {
            return Estimate::NONE;
        };
        let mut out = Estimate {
            fit,
            ..Estimate::NONE
        };
        for k in 0..dim {
            out.grad[k] = theta[1 + k] / scale;
        }
        if fit == Fit::Quadratic {
            for (col, (_, _, place)) in hessian_entries(dim).enumerate() {
                out.hess[place] = theta[1 + dim + col] / (scale * scale);
            }
        }
        if out.grad.iter().chain(&out.hess).all(|v| v.is_finite()) {
            return out;
        }
        return Estimate::NONE;
    }
    Estimate::NONE
}
