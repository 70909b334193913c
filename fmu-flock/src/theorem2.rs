//! The stability condition of the paper's Theorem 2, evaluated honestly.
//!
//! Theorem 2 asks `c > (K1 + K2) gamma_out` with `K1 = c_V + c_F` and `K2 = ||L|| + c_F + c`
//! (the paper calls these k1, k2; we write K to keep them apart from the gamma-agent gains). The
//! proof bounds the disturbance `d = grad W(q) - grad W(q - e_q) + H(x) e_p` with
//! `W = V + F` and `H = L + cI + hess F`, i.e. gains 1. With the gamma-agent gains of eq. (2),
//! `W = V + k2 F` and `H = L + cI + k1 hess F`, so the same argument gives
//! `K1 = c_V + k2 c_F`, `K2 = ||L|| + k1 c_F + c`. Both forms are reported.
//!
//! Constants:
//! * `c_V`, the Lipschitz constant of `grad V` on R^{Nm}: `2 deg_max L_pair`, where `L_pair` is
//!   the largest norm of the Jacobian of one pair force `g(z) = phi_alpha(||z||_sigma) z /
//!   sqrt(1 + eps ||z||^2)` (sampled densely over `0 <= ||z|| <= r`, radial and tangential
//!   directions) and the factor `2 deg_max` is the Gershgorin bound on the block-Laplacian-
//!   structured Jacobian of `grad V`.
//! * `||L|| <= 2 deg_max` (weights `a_ij <= 1`), Remark 4, with `deg_max = 6` in the plane and
//!   12 in space (kissing numbers: the densest neighbourhoods an alpha-lattice admits).
//! * `c_F`, the Lipschitz constant of `grad F` (the largest Hessian norm), supplied by the user:
//!   the flock does not know the field.
//!
//! Since `K2 > c`, the condition can never hold for `gamma_out >= 1`; the report also gives the
//! largest `gamma_out` for which it would hold, `c / (K1 + K2)`.
//!
//! And `gamma_out >= 1` for every physical vehicle: for a strictly proper loop the sensitivity
//! `S` tends to 1 at high frequency, so `sup |S| >= 1`. The theorem is therefore vacuous here;
//! [`crate::stability`] checks the sampled closed loop itself.

use crate::sigma::AlphaKernel;
use serde::Serialize;

/// The evaluated condition.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Theorem2 {
    /// Largest neighbour count assumed (Remark 4).
    pub deg_max: f64,
    /// Lipschitz constant of one pair force.
    pub l_pair: f64,
    /// Lipschitz constant of `grad V`.
    pub c_v: f64,
    /// Lipschitz constant of `grad F` (given).
    pub c_f: f64,
    /// Bound on `||L||`.
    pub l_norm: f64,
    /// Friction.
    pub c: f64,
    /// Tracking performance of the local loops.
    pub gamma_out: f64,
    /// Paper form: `c - ((c_V + c_F) + (||L|| + c_F + c)) gamma_out`.
    pub margin_paper: f64,
    /// With the gains: `c - ((c_V + k2 c_F) + (||L|| + k1 c_F + c)) gamma_out`.
    pub margin_gains: f64,
    /// Largest `gamma_out` satisfying the gain form of the condition.
    pub gamma_out_max: f64,
}

impl Theorem2 {
    /// True when the (gain form of the) sufficient condition holds.
    pub fn holds(&self) -> bool {
        self.margin_gains > 0.0
    }

    /// One-line human-readable summary, for the FMU log.
    pub fn summary(&self) -> String {
        format!(
            "Theorem 2: c = {:.4} vs (K1 + K2) gamma_out with c_V = {:.4}, c_F = {:.4}, ||L|| <= {:.1}, \
             gamma_out = {:.4}: margin {:.4} (paper form {:.4}) -> {}; it would hold for gamma_out < {:.4}",
            self.c,
            self.c_v,
            self.c_f,
            self.l_norm,
            self.gamma_out,
            self.margin_gains,
            self.margin_paper,
            if self.holds() {
                "holds"
            } else {
                "FAILS (boundedness not guaranteed by the theorem)"
            },
            self.gamma_out_max
        )
    }
}

/// Largest Jacobian norm of the pair force over `0 <= ||z|| <= r`.
pub fn pair_lipschitz(kernel: &AlphaKernel) -> f64 {
    let eps = kernel.eps;
    let samples = 20_000;
    let mut best = 0.0f64;
    // Along the radial direction g has magnitude G(t) = phi_alpha(s(t)) t / sqrt(1 + eps t^2) and
    // slope G'(t); across it the Jacobian is G(t) / t. G' is taken by central differences.
    let mag = |t: f64| {
        let s = crate::sigma::sigma_norm(t, eps);
        kernel.phi_alpha(s) * t / (1.0 + eps * t * t).sqrt()
    };
    let dt = kernel.r / samples as f64;
    for i in 0..=samples {
        let t = i as f64 * dt;
        let radial = (mag(t + 0.5 * dt) - mag((t - 0.5 * dt).max(0.0)))
            / (t + 0.5 * dt - (t - 0.5 * dt).max(0.0));
        let tangential = if t > 0.0 { mag(t) / t } else { radial };
        best = best.max(radial.abs()).max(tangential.abs());
    }
    best
}

/// Evaluate the condition for the kernels, friction `c`, gains `k1`, `k2`, field constant `c_f`,
/// tracking performance `gamma_out`, in `dim` = 2 or 3 dimensions.
pub fn theorem2(
    kernel: &AlphaKernel,
    c: f64,
    k1: f64,
    k2: f64,
    c_f: f64,
    gamma_out: f64,
    dim: usize,
) -> Theorem2 {
    let deg_max = if dim == 2 { 6.0 } else { 12.0 };
    let l_pair = pair_lipschitz(kernel);
    let c_v = 2.0 * deg_max * l_pair;
    let l_norm = 2.0 * deg_max;
    let paper = (c_v + c_f) + (l_norm + c_f + c);
    let gains = (c_v + k2 * c_f) + (l_norm + k1 * c_f + c);
    Theorem2 {
        deg_max,
        l_pair,
        c_v,
        c_f,
        l_norm,
        c,
        gamma_out,
        margin_paper: c - paper * gamma_out,
        margin_gains: c - gains * gamma_out,
        gamma_out_max: c / gains,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pair_lipschitz_bounds_the_force_difference() {
        let k = AlphaKernel::new(7.0, 8.4, 0.1, 5.0, 5.0, 0.2);
        let l = pair_lipschitz(&k);
        let g = |z: [f64; 3]| {
            let z2 = z[0] * z[0] + z[1] * z[1] + z[2] * z[2];
            if z2 >= k.r * k.r {
                return [0.0; 3];
            }
            let (phi, _, inv) = k.pair_terms(z2);
            [phi * inv * z[0], phi * inv * z[1], phi * inv * z[2]]
        };
        // Random pairs of nearby points: |g(a) - g(b)| <= L |a - b|, and the bound is nearly tight.
        let mut worst = 0.0f64;
        let mut state = 12345u64;
        let mut rnd = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..20000 {
            let a = [10.0 * rnd() - 5.0, 10.0 * rnd() - 5.0, 10.0 * rnd() - 5.0];
            let b = [
                a[0] + 0.01 * (rnd() - 0.5),
                a[1] + 0.01 * (rnd() - 0.5),
                a[2] + 0.01 * (rnd() - 0.5),
            ];
            let (ga, gb) = (g(a), g(b));
            let num = ((ga[0] - gb[0]).powi(2) + (ga[1] - gb[1]).powi(2) + (ga[2] - gb[2]).powi(2))
                .sqrt();
            let den =
                ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
            worst = worst.max(num / den);
        }
        assert!(worst <= l * 1.001, "{worst} > {l}");
        assert!(worst >= 0.8 * l, "bound far from tight: {worst} vs {l}");
    }

    #[test]
    fn paper_gains_fail_the_condition_and_it_is_reported() {
        let k = AlphaKernel::new(7.0, 8.4, 0.1, 5.0, 5.0, 0.2);
        let t = theorem2(&k, 2.0, 0.0, 0.1, 4.0, 4.06, 3);
        assert!(!t.holds());
        assert!(t.margin_paper < t.margin_gains);
        assert!(t.gamma_out_max < 1.0 && t.gamma_out_max > 0.0);
        // Just below gamma_out_max the condition holds.
        let ok = theorem2(&k, 2.0, 0.0, 0.1, 4.0, 0.99 * t.gamma_out_max, 3);
        assert!(ok.holds());
        assert!(t.summary().contains("FAILS"));
    }
}
