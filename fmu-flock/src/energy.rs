//! The energy of the flock, the paper's eq. (21) generalised to the gains:
//!
//! ```text
//! E = V(q) + k2 sum_i F(q_i) + p'p / 2,      V(q) = sum_{links} psi_alpha(||q_j - q_i||_sigma)
//! ```
//!
//! Along the ideal closed loop (`x = q`, `v = p`, no obstacles)
//! `E' = -p'(L(q) + cI + k1 hess F(q)) p <= 0` whenever F is convex, so E is a Lyapunov function;
//! the paper's `W + p'p/2` (gains 1) is not one once `k2 != 1`.
//! `psi_alpha` is normalised to vanish beyond the range (see [`crate::sigma`]), so V is a sum over
//! the links only and `E` differs from Olfati-Saber's normalisation by a constant.
//!
//! The flock FMU does not receive F itself (docs/design.md §3 inputs are x, v, grad, hess), so the field
//! values are an argument here: the caller passes `F` at the agents (the FMU's optional input
//! `agent[i].F`, which field.fmu provides) or `None`, which leaves the field term out and says so.
//! In planar mode only the x, y components of p count (z is frozen).

use crate::neighbors::CellGrid;
use crate::sigma::{AlphaKernel, sigma_norm_sq};

/// The terms of `E`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Energy {
    /// `V(q)`, the interaction potential.
    pub interaction: f64,
    /// `k2 sum F(q_i)` (0 when no field values were given).
    pub field: f64,
    /// `p'p / 2`.
    pub kinetic: f64,
    /// Sum of the three.
    pub total: f64,
}

/// `E` of the state `(q, p)`; `field_values[i] = F(q_i)` if known.
pub fn energy(
    kernel: &AlphaKernel,
    grid: &mut CellGrid,
    q: &[[f64; 3]],
    p: &[[f64; 3]],
    field_values: Option<&[f64]>,
    k2: f64,
    planar: bool,
) -> Energy {
    grid.build(q, kernel.r, planar);
    let mut interaction = 0.0;
    grid.for_each_pair(|_, _, _, z2| {
        interaction += kernel.psi_alpha(sigma_norm_sq(z2, kernel.eps))
    });
    let field = field_values.map_or(0.0, |f| k2 * f.iter().sum::<f64>());
    let dims = if planar { 2 } else { 3 };
    let kinetic = 0.5
        * p.iter()
            .map(|v| v[..dims].iter().map(|c| c * c).sum::<f64>())
            .sum::<f64>();
    Energy {
        interaction,
        field,
        kinetic,
        total: interaction + field + kinetic,
    }
}
