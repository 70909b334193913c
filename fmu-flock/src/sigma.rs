//! The scalar kernels of Olfati-Saber (2006), "Flocking for multi-agent dynamic systems:
//! algorithms and theory", IEEE TAC 51(3), §II–§IV, as used by the paper's flocking filter.
//!
//! Convention (docs/design.md §4 asks us to state it): the lattice distance and the interaction range
//! enter through their **sigma-norms**, exactly as Olfati-Saber does:
//! `d_alpha = ||d||_sigma`, `r_alpha = ||r||_sigma`. With the paper's `d = 7`, `r = 1.2 d`,
//! `eps = 0.1` this gives `d_alpha = 14.290`, `r_alpha = 18.383` (to 3 decimals). The raw distances `d` and `r`
//! are what a user sets; a pair interacts iff its Euclidean distance is below `r` (the sigma-norm
//! is strictly increasing, so `||z|| < r <=> ||z||_sigma < r_alpha`), and the equilibrium spacing
//! of a pair is exactly `d`.
//!
//! The interaction potential `psi_alpha` is the integral of `phi_alpha`. Olfati-Saber normalises
//! it to vanish at `d_alpha`; we normalise it to vanish at `r_alpha` (and beyond), i.e.
//! `psi_alpha(s) = -∫_s^{r_alpha} phi_alpha`. The two differ by the constant `psi(r_alpha)` per
//! pair, which changes no gradient and no energy difference, but ours makes `V(q)` a sum over the
//! links only (O(N + links) instead of a sum over all N(N-1)/2 pairs).

/// 8-point Gauss-Legendre nodes on [-1, 1] (positive half; the rule is symmetric).
const GL_NODES: [f64; 4] = [
    0.183_434_642_495_649_8,
    0.525_532_409_916_329,
    0.796_666_477_413_626_7,
    0.960_289_856_497_536_3,
];
const GL_WEIGHTS: [f64; 4] = [
    0.362_683_783_378_362,
    0.313_706_645_877_887_3,
    0.222_381_034_453_374_5,
    0.101_228_536_290_376_3,
];

/// Number of Gauss-Legendre panels over the bump region `[h r_alpha, r_alpha]`. The integrand is
/// analytic inside that interval and varies on the scale of `r_alpha`, so 32 panels of an
/// 8-point rule are exact to rounding (checked against the closed form and finite differences in
/// the tests).
const PSI_PANELS: usize = 32;

/// `||z||_sigma = (sqrt(1 + eps ||z||^2) - 1) / eps`, from `||z||^2`.
///
/// Written as `z2 / (1 + sqrt(1 + eps z2))` so that small distances do not cancel.
#[inline]
pub fn sigma_norm_sq(z2: f64, eps: f64) -> f64 {
    z2 / (1.0 + (1.0 + eps * z2).sqrt())
}

/// `||z||_sigma` of a raw (Euclidean) length.
#[inline]
pub fn sigma_norm(len: f64, eps: f64) -> f64 {
    sigma_norm_sq(len * len, eps)
}

/// The bump function `rho_h`: 1 on `[0, h)`, a half cosine down to 0 on `[h, 1]`, 0 beyond.
#[inline]
pub fn rho_h(z: f64, h: f64) -> f64 {
    if z < 0.0 {
        0.0
    } else if z < h {
        1.0
    } else if z <= 1.0 {
        0.5 * (1.0 + (std::f64::consts::PI * (z - h) / (1.0 - h)).cos())
    } else {
        0.0
    }
}

/// `sigma_1(z) = z / sqrt(1 + z^2)`.
#[inline]
pub fn sigma1(z: f64) -> f64 {
    z / (1.0 + z * z).sqrt()
}

/// The Olfati-Saber interaction kernels with every constant precomputed.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AlphaKernel {
    /// Sigma-norm parameter `eps`.
    pub eps: f64,
    /// Raw interaction range `r` (m); pairs closer than this are neighbours.
    pub r: f64,
    /// `||d||_sigma`.
    pub d_alpha: f64,
    /// `||r||_sigma`.
    pub r_alpha: f64,
    /// Bump parameter `h` of `rho_h`.
    pub h: f64,
    a: f64,
    b: f64,
    /// `c = |a - b| / sqrt(4ab)`, which makes `phi(0) = 0`.
    c_phi: f64,
    /// Cumulative integral of `phi_alpha` from `h r_alpha` to each panel boundary.
    cumulative: Vec<f64>,
    panel: f64,
}

impl AlphaKernel {
    /// Kernels for lattice distance `d`, range `r` (both raw, metres), sigma-norm `eps`,
    /// action-function constants `0 < a <= b` and bump `h` in `(0, 1)`. The caller validates.
    pub fn new(d: f64, r: f64, eps: f64, a: f64, b: f64, h: f64) -> Self {
        let d_alpha = sigma_norm(d, eps);
        let r_alpha = sigma_norm(r, eps);
        let c_phi = (a - b).abs() / (4.0 * a * b).sqrt();
        let mut k = AlphaKernel {
            eps,
            r,
            d_alpha,
            r_alpha,
            h,
            a,
            b,
            c_phi,
            cumulative: Vec::with_capacity(PSI_PANELS + 1),
            panel: (1.0 - h) * r_alpha / PSI_PANELS as f64,
        };
        let s0 = h * r_alpha;
        let mut acc = 0.0;
        k.cumulative.push(0.0);
        for i in 0..PSI_PANELS {
            let lo = s0 + i as f64 * k.panel;
            acc += k.gauss_legendre(lo, lo + k.panel);
            k.cumulative.push(acc);
        }
        k
    }

    /// The action function `phi(z) = ((a+b) sigma_1(z + c) + (a - b)) / 2`.
    #[inline]
    pub fn phi(&self, z: f64) -> f64 {
        0.5 * ((self.a + self.b) * sigma1(z + self.c_phi) + (self.a - self.b))
    }

    /// `phi_alpha(s) = rho_h(s / r_alpha) phi(s - d_alpha)`, `s` a sigma-norm.
    #[inline]
    pub fn phi_alpha(&self, s: f64) -> f64 {
        rho_h(s / self.r_alpha, self.h) * self.phi(s - self.d_alpha)
    }

    /// Adjacency weight `a_ij = rho_h(s / r_alpha)` of a pair at sigma-distance `s`.
    #[inline]
    pub fn adjacency(&self, s: f64) -> f64 {
        rho_h(s / self.r_alpha, self.h)
    }

    /// Antiderivative of `phi(s - d_alpha)` (closed form), valid where `rho_h = 1`.
    fn phi_antiderivative(&self, s: f64) -> f64 {
        let u = s - self.d_alpha + self.c_phi;
        0.5 * ((self.a + self.b) * (1.0 + u * u).sqrt() + (self.a - self.b) * s)
    }

    fn gauss_legendre(&self, lo: f64, hi: f64) -> f64 {
        let mid = 0.5 * (lo + hi);
        let half = 0.5 * (hi - lo);
        let mut sum = 0.0;
        for (x, w) in GL_NODES.iter().zip(GL_WEIGHTS) {
            sum += w * (self.phi_alpha(mid - half * x) + self.phi_alpha(mid + half * x));
        }
        sum * half
    }

    /// Pair potential `psi_alpha(s) = -∫_s^{r_alpha} phi_alpha(t) dt` (zero for `s >= r_alpha`).
    ///
    /// Closed form where the bump is 1 (`s < h r_alpha`); in the bump region, tabulated panel
    /// integrals plus one Gauss-Legendre rule over the partial panel.
    pub fn psi_alpha(&self, s: f64) -> f64 {
        let s0 = self.h * self.r_alpha;
        let total = self.cumulative[PSI_PANELS];
        if s >= self.r_alpha {
            0.0
        } else if s <= s0 {
            // ∫_s^{s0} phi + ∫_{s0}^{r_alpha} phi_alpha, with a minus sign.
            -(self.phi_antiderivative(s0) - self.phi_antiderivative(s) + total)
        } else {
            let k = (((s - s0) / self.panel) as usize).min(PSI_PANELS - 1);
            let lo = s0 + k as f64 * self.panel;
            let upto = self.cumulative[k] + self.gauss_legendre(lo, s);
            -(total - upto)
        }
    }

    /// Force magnitude and direction on agent i from a neighbour at `z = x_j - x_i`
    /// (`z2 = ||z||^2 < r^2`): returns `(phi_alpha(s), a_ij, 1/sqrt(1 + eps z2))` so that
    /// `phi_alpha n_ij = phi_alpha * z / sqrt(1 + eps z2)`.
    ///
    /// The hot path of every force evaluation. Same formulas as [`AlphaKernel::phi_alpha`] and
    /// [`AlphaKernel::adjacency`]; the bump's cosine is evaluated by [`bump_cos2`] (within a few
    /// ulp of `0.5 (1 + cos)`, tested), which is several times cheaper than the libm call.
    #[inline]
    pub fn pair_terms(&self, z2: f64) -> (f64, f64, f64) {
        let root = (1.0 + self.eps * z2).sqrt();
        let s = z2 / (1.0 + root);
        let t = s / self.r_alpha;
        let aij = if t < self.h {
            1.0
        } else if t <= 1.0 {
            bump_cos2(std::f64::consts::FRAC_PI_2 * (t - self.h) / (1.0 - self.h))
        } else {
            0.0
        };
        (aij * self.phi(s - self.d_alpha), aij, 1.0 / root)
    }
}

impl AlphaKernel {
    /// [`AlphaKernel::pair_terms`] over a batch: `g[k] = phi_alpha(s_k) / sqrt(1 + eps z2_k)`
    /// (the factor of `z` in the gradient force) and `aij[k] = a_ij`, for the squared distances
    /// `z2[k] < r^2`. Branch-free (the bump's flat part is the clamp of its argument to 0, where
    /// [`bump_cos2`] is exactly 1), so the loop vectorises.
    pub fn pair_terms_batch(&self, z2: &[f64], g: &mut [f64], aij: &mut [f64]) {
        let (eps, r_alpha, h, d_alpha, c_phi) =
            (self.eps, self.r_alpha, self.h, self.d_alpha, self.c_phi);
        let (apb, amb) = (self.a + self.b, self.a - self.b);
        let half_pi = std::f64::consts::FRAC_PI_2;
        // u = pi/2 (s / r_alpha - h) / (1 - h) with the constant divisions hoisted (with the
        // common denominator below, 2 divisions per pair instead of 5; the difference is a
        // rounding, tested against the reference).
        let u_scale = half_pi / ((1.0 - h) * r_alpha);
        let u_shift = half_pi * h / (1.0 - h);
        let (half_apb, half_amb) = (0.5 * apb, 0.5 * amb);
        for ((&z2, g), aij) in z2.iter().zip(g.iter_mut()).zip(aij.iter_mut()) {
            let root = (1.0 + eps * z2).sqrt();
            let s = z2 / (1.0 + root);
            let u = (s * u_scale - u_shift).max(0.0).min(half_pi);
            let a = bump_cos2(u);
            let w = s - d_alpha + c_phi;
            let q = (1.0 + w * w).sqrt();
            // phi / root = ((a+b)/2 w/q + (a-b)/2) / root over one denominator: the divider
            // (square roots and divisions) bounds this loop.
            *g = a * (half_apb * w + half_amb * q) / (q * root);
            *aij = a;
        }
    }
}

/// `cos(u)^2 = (1 + cos 2u) / 2` for `u` in `[0, pi/2]` (the half-cosine of `rho_h` with
/// `2u = pi (z - h) / (1 - h)`): Taylor series of `cos` to degree 20, whose truncation error on
/// this interval is below `(pi/2)^22 / 22! = 1.9e-17`, evaluated by Horner in `u^2`.
#[inline]
pub fn bump_cos2(u: f64) -> f64 {
    // (-1)^k / (2k)!, k = 0..=10.
    const C: [f64; 11] = [
        1.0,
        -0.5,
        0.041666666666666664,
        -0.001388888888888889,
        2.48015873015873e-05,
        -2.755731922398589e-07,
        2.08767569878681e-09,
        -1.1470745597729725e-11,
        4.779477332387385e-14,
        -1.5619206968586225e-16,
        4.110317623312165e-19,
    ];
    let w = u * u;
    let mut c = C[10];
    for k in (0..10).rev() {
        c = c * w + C[k];
    }
    c * c
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> AlphaKernel {
        AlphaKernel::new(7.0, 8.4, 0.1, 5.0, 5.0, 0.2)
    }

    #[test]
    fn sigma_norm_matches_definition_and_paper_values() {
        let eps: f64 = 0.1;
        for &z in &[0.3, 7.0, 8.4, 100.0] {
            let direct = ((1.0 + eps * z * z).sqrt() - 1.0) / eps;
            assert!((sigma_norm(z, eps) - direct).abs() <= 1e-12 * direct);
        }
        // Where the textbook form cancels, the series z^2/2 - eps z^4/8 is the reference.
        for z in [1e-8f64, 1e-4] {
            let series = z * z / 2.0 - eps * z.powi(4) / 8.0;
            assert!((sigma_norm(z, eps) - series).abs() <= 1e-15 * series);
        }
        assert_eq!(sigma_norm(0.0, eps), 0.0);
        let k = paper();
        assert!((k.d_alpha - 14.289_916).abs() < 1e-6, "{}", k.d_alpha);
        assert!((k.r_alpha - 18.383_094).abs() < 1e-6, "{}", k.r_alpha);
    }

    #[test]
    fn polynomial_bump_matches_the_libm_cosine() {
        let mut worst = 0.0f64;
        for i in 0..=100_000 {
            let u = std::f64::consts::FRAC_PI_2 * i as f64 / 100_000.0;
            let exact = 0.5 * (1.0 + (2.0 * u).cos());
            worst = worst.max((bump_cos2(u) - exact).abs());
        }
        assert!(worst <= 1e-15, "{worst:e}");
        // And the pair terms equal the reference kernels.
        let k = paper();
        for i in 1..2000 {
            let z2 = (k.r * i as f64 / 2000.0).powi(2);
            let s = sigma_norm_sq(z2, k.eps);
            let (phi, aij, inv_root) = k.pair_terms(z2);
            assert!((aij - k.adjacency(s)).abs() <= 1e-15);
            assert!((phi - k.phi_alpha(s)).abs() <= 1e-14);
            assert!((inv_root - 1.0 / (1.0 + k.eps * z2).sqrt()).abs() <= 1e-16);
            let (mut g, mut a) = ([0.0], [0.0]);
            k.pair_terms_batch(&[z2], &mut g, &mut a);
            assert!((a[0] - k.adjacency(s)).abs() <= 1e-15);
            assert!((g[0] - k.phi_alpha(s) / (1.0 + k.eps * z2).sqrt()).abs() <= 1e-14);
        }
    }

    #[test]
    fn bump_is_one_then_smoothly_zero() {
        assert_eq!(rho_h(0.1, 0.2), 1.0);
        assert!((rho_h(0.6, 0.2) - 0.5).abs() < 1e-15);
        assert!(rho_h(1.0, 0.2).abs() < 1e-15);
        assert_eq!(rho_h(1.01, 0.2), 0.0);
    }

    #[test]
    fn phi_alpha_vanishes_at_lattice_distance_and_range() {
        let k = paper();
        assert!(k.phi_alpha(k.d_alpha).abs() < 1e-15);
        assert!(k.phi_alpha(k.r_alpha).abs() < 1e-12);
        assert!(k.phi_alpha(0.5 * k.d_alpha) < 0.0, "repulsive below d");
        assert!(
            k.phi_alpha(0.5 * (k.d_alpha + k.r_alpha)) > 0.0,
            "attractive above d"
        );
        // a != b shifts the action function so that phi(0) = 0 still holds.
        let k2 = AlphaKernel::new(7.0, 8.4, 0.1, 3.0, 7.0, 0.2);
        assert!(k2.phi(0.0).abs() < 1e-14);
    }

    #[test]
    fn psi_alpha_is_the_integral_of_phi_alpha() {
        for k in [paper(), AlphaKernel::new(5.0, 6.5, 0.3, 2.0, 6.0, 0.4)] {
            // Derivative by central differences equals phi_alpha everywhere.
            let step = 1e-5;
            let mut s = 0.05;
            while s < k.r_alpha * 1.05 {
                let fd = (k.psi_alpha(s + step) - k.psi_alpha(s - step)) / (2.0 * step);
                assert!(
                    (fd - k.phi_alpha(s)).abs() < 1e-6,
                    "s={s}: {fd} vs {}",
                    k.phi_alpha(s)
                );
                s += 0.137;
            }
            // Integral against a fine composite Simpson rule from 0 to r_alpha.
            let n = 200_000;
            let hh = k.r_alpha / n as f64;
            let mut simpson = k.phi_alpha(0.0) + k.phi_alpha(k.r_alpha);
            for i in 1..n {
                let w = if i % 2 == 1 { 4.0 } else { 2.0 };
                simpson += w * k.phi_alpha(i as f64 * hh);
            }
            simpson *= hh / 3.0;
            assert!(
                (-k.psi_alpha(0.0) - simpson).abs() < 1e-9,
                "{} {}",
                -k.psi_alpha(0.0),
                simpson
            );
            // Minimum at the lattice distance.
            assert!(k.psi_alpha(k.d_alpha) < k.psi_alpha(k.d_alpha * 0.99));
            assert!(k.psi_alpha(k.d_alpha) < k.psi_alpha(k.d_alpha * 1.01));
            assert_eq!(k.psi_alpha(k.r_alpha), 0.0);
        }
    }
}
