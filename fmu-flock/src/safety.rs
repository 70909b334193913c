//! The vehicles' short-range repulsion: a safety distance the filter keeps between the
//! *vehicles*, whatever its lattice does (issue 20; docs/design.md §7).
//!
//! The alpha-lattice cannot keep vehicles apart on its own: its force is
//! `phi_alpha(||z||_sigma) z / sqrt(1 + eps |z|^2)`, which vanishes as two agents coincide, so two
//! references that merged (the time-varying scenario, seeds 8 and 10) stay merged; and in the
//! `reference` coupling it acts on the references, which can be safely apart while the vehicles
//! lagging them are not. This term acts on the vehicles' measured positions `x` and velocities
//! `v` in both couplings, and under perfect tracking on `q`, `p` (which are then `x`, `v`).
//!
//! For a pair `i`, `j` at `z = x_j - x_i`, `s = |z|`, within the range `2 d_safe`, agent `i` gets
//!
//! ```text
//! a_i = w^2 (k d_safe + 2 sqrt(k) max(0, -(v_i - v_j) . n)) n,   w = (2 d_safe - s) / d_safe
//! ```
//!
//! and agent `j` its negative (so the pair's momentum is kept and the consensus untouched):
//! - a potential push, `k d_safe w^2`: `k d_safe` at `s = d_safe`, growing to `4 k d_safe` at
//!   coincidence, and 0 with a zero slope at the range, so it is continuous (C1) and bounded.
//!   An outside force below `k d_safe` per agent pushing a pair together cannot hold it closer
//!   than `d_safe`;
//! - a damping of the approach only, `2 sqrt(k) w^2` times the closing speed (critical damping
//!   of the stiffness `k` at `w = 1`): a head-on approach is braked from the range on, and a
//!   pair that separates is not held back;
//! - the direction `n` is `y / max(|y|, epsilon)` with `y = -z + epsilon s_ij e`, a unit vector
//!   away from the other vehicle except within `epsilon = 1e-3 d_safe` of one point. `e` is a
//!   fixed horizontal unit vector and `s_ij = +1` for the lower index, -1 for the higher: two
//!   vehicles at the same point are pushed apart along `e` (horizontally, the way the
//!   Hippocampus moves best), each the other way. A repulsion that is continuous and points
//!   away from the other agent for every `z != 0` must vanish at `z = 0` (it could not change
//!   direction continuously there), which is exactly the lattice's flaw; this one vanishes only
//!   at `z = epsilon s_ij e`, an unstable point of the pair (the push grows away from it), and
//!   is continuous everywhere.
//!
//! `d_safe = 0` switches the term off: the filter is then the paper's, bit for bit.

use crate::neighbors::{CellGrid, diff};

/// Direction along which coincident vehicles are separated: horizontal (planar-safe), and off
/// the axes so that it is not parallel to a grid line of the scenarios' start lattices.
const TIE_BREAK: [f64; 3] = [0.6, 0.8, 0.0];
/// Radius [share of d_safe] of the ball within which the direction is not a unit vector.
const TIE_RADIUS: f64 = 1e-3;

/// The repulsion's constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Repulsion {
    /// Safety distance d_safe [m] (> 0).
    pub d_safe: f64,
    /// Stiffness k [1/s^2] (>= 0).
    pub gain: f64,
}

impl Repulsion {
    /// The distance [m] within which the repulsion acts: 2 d_safe.
    pub fn range(&self) -> f64 {
        2.0 * self.d_safe
    }

    /// The acceleration of agent `i` from agent `j` at `z = x_j - x_i` with relative velocity
    /// `dv = v_i - v_j`; `lower` when `i < j` (agent `j` gets the negative). Zero beyond the
    /// range.
    pub fn pair(&self, z: &[f64; 3], dv: &[f64; 3], lower: bool) -> [f64; 3] {
        let s = (z[0] * z[0] + z[1] * z[1] + z[2] * z[2]).sqrt();
        let range = self.range();
        // A NaN distance (a NaN position) pushes nothing either.
        if s.is_nan() || s >= range {
            return [0.0; 3];
        }
        let eps = TIE_RADIUS * self.d_safe;
        let side = if lower { eps } else { -eps };
        let y: [f64; 3] = std::array::from_fn(|k| side * TIE_BREAK[k] - z[k]);
        let len = (y[0] * y[0] + y[1] * y[1] + y[2] * y[2]).sqrt().max(eps);
        let n = y.map(|c| c / len);
        let w = (range - s) / self.d_safe;
        let closing = -(dv[0] * n[0] + dv[1] * n[1] + dv[2] * n[2]);
        let push = self.gain * self.d_safe + 2.0 * self.gain.sqrt() * closing.max(0.0);
        n.map(|c| w * w * push * c)
    }

    /// Adds the repulsion of every pair of `x` (velocities `v`) closer than the range to
    /// `out`, x and y only when `planar`.
    pub fn add(
        &self,
        grid: &mut CellGrid,
        x: &[[f64; 3]],
        v: &[[f64; 3]],
        planar: bool,
        out: &mut [[f64; 3]],
    ) {
        grid.build(x, self.range(), planar);
        grid.for_each_pair(|i, j, z, _| {
            let dv = diff(&v[j], &v[i], planar);
            let a = self.pair(&z, &dv, i < j);
            for k in 0..3 {
                out[i][k] += a[k];
                out[j][k] -= a[k];
            }
        });
    }
}
