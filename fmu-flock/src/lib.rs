//! # fmu-flock — the flocking-filter network of the paper (§2 eq. 2, §4 eqs. 8–10, Theorem 2)
//!
//! Olfati-Saber's (2006) alpha-lattice flocking with the paper's Newton-type gamma-agent, for N
//! agents in 2 or 3 dimensions; as the paper writes it (eq. 9, `coupling = measured`),
//! evaluated at the vehicles' measured states:
//!
//! ```text
//! q' = p,   p' = -grad V(x) - (L(x) + cI) v - k1 hess F(x) v - k2 grad F(x)   [+ beta-agents]
//! ```
//!
//! Modules:
//! * [`sigma`] — sigma-norm, bump `rho_h`, `phi`, `phi_alpha`, the potential `psi_alpha` (exact
//!   integral) — and the sigma-norm convention (`d_alpha = ||d||_sigma`, `r_alpha = ||r||_sigma`).
//! * [`neighbors`] — O(N) cell-grid neighbour search (hashed cells of size r).
//! * [`network`] — parameters, dynamics, the filter state and its two integrators.
//! * [`graph`] — proximity graph, `links`, `lambda2` (dense / Lanczos).
//! * [`energy`] — `E = V(q) + k2 sum F(q_i) + p'p/2`.
//! * [`estimator`] — grad F and hess F fitted to concentration samples.
//! * [`sensing`] — `sensing = exact | estimated`: the samples an agent has, its memory of its path.
//! * [`theorem2`] — the margin of Theorem 2, reported also when it fails.
//! * [`stability`] — the sampled closed loop of flock and vehicles, linearised: its spectral radius.
//! * [`fmu`] — flock.fmu on fmu-core's `Model` (docs/design.md §3 interface).
//!
//! ## Gains: why the defaults are `c = 2`, `k1 = 0`, `k2 = 0.1`
//!
//! The gamma-agent pulls every agent towards the minimiser of F, the alpha-lattice holds them
//! `d` apart. The equilibrium of a lattice around the source balances `k2 grad F` against the
//! bounded lattice forces, so the gain `k2` sets a trade-off:
//! * too large for the field and the pull overwhelms the repulsion near the source: with the
//!   paper's 3D quadratic field and `k2 = 1` the flock collapses onto the source (pairs at
//!   distance ~0) — no lattice, and vehicles would collide;
//! * too small and the flock drifts slowly: the centroid obeys (internal forces cancel)
//!   `qbar'' = -(c + k1 H) qbar' - k2 H (qbar - q_s)` for a quadratic field, whose slowest pole
//!   for `c = 2, k1 = 0, k2 = 0.1` and the z curvature `H = 1` is -0.051 1/s: from 25 m away the
//!   centroid is within 0.5 m after about 80 s, well inside the 150 s the scenario allows.
//!
//! `k1` (the Newton term) adds damping `k1 H` along the field's curvature, which slows that
//! slowest overdamped mode (pole -0.034 at `k1 = 1`); it is therefore 0 by default. `c = 2`
//! damps the lattice oscillations (natural frequencies of a few rad/s) without making the
//! approach sluggish. These are the gains for perfect tracking (this crate's scenario tests).
//! The flat planar two-Gaussian field (gradients 0.02–0.2) needs `k2 ≈ 30`; above about 50 the
//! lattice compresses and at 100 agents coincide. Gains are parameters per scenario.
//!
//! ## Coupling: why the default is `reference`
//!
//! The paper's eq. (9) evaluates every force at the vehicles' *measured* `x`, `v` (`coupling =
//! measured`). Closed through a vehicle that answers its reference at the paper's 1 rad/s outer
//! bandwidth and sampled at the 0.1 s communication step, that loop is unstable with the
//! lattice stiffness of these gains (issue 11: stable only from about 2 rad/s); with 20
//! Hippocampus AUVs their references sat at the 0.3 m/s speed limit 63-85 % of the last 300 s,
//! and no gain setting inside eq. (9) cured it. `coupling = reference` runs the same filter on
//! its own `(q, p)` and takes from the vehicles only the gradient, carried to `q` with the
//! Hessian, and a tether gated by a dead zone ([`network`]). Measured:
//! * under perfect tracking both couplings give the same bits (tests/dynamics.rs), so the
//!   default changes nothing for whoever reproduces the paper's ideal flock;
//! * with 20 Hippocampus AUVs and the paper's filter gains (examples/scenarios/
//!   source-seeking-3d.toml, seeds 1-5), the references of `reference` settle: median RMS
//!   |p_ref| over t >= 300 s 0.002-0.012 m/s, vehicle speed 0.003-0.021 m/s; with `measured`
//!   (seed 1) the references run at 2.7 m/s RMS and the centroid never stays within 0.5 m;
//! * the sampled-loop check ([`stability`]) agrees: spectral radius 1.11 for `measured` and
//!   0.9993 for `reference` at the paper's 1 rad/s outer loop, and 1.07 and 0.9993 with the
//!   loops shoal identifies from auv.fmu (0.61, 0.13, 0.19 rad/s forward, lateral, vertical).
//!
//! So `reference` is the default; `measured` stays one parameter away for the paper's exact
//! eq. (9). shoal's own scenarios (`examples/scenarios`) state their coupling.
//!
//! Everything here is safe Rust; the FMI ABI lives in `fmu-core`.

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod energy;
pub mod error;
pub mod estimator;
pub mod fmu;

/// This crate's name, for shoal's registry of models (which builds and finds its FMU binary by it).
pub const CRATE: &str = env!("CARGO_PKG_NAME");
pub mod graph;
pub mod neighbors;
pub mod network;
pub mod safety;
pub mod sensing;
pub mod sigma;
pub mod stability;
pub mod theorem2;

pub use error::FlockError;
pub use fmu::{FlockConfig, FlockFmu};
pub use network::{
    BetaParams, Coupling, Dynamics, FieldSample, Measured, Network, Obstacle, Params,
};

#[cfg(feature = "export")]
fmu_core::export_fmu!(crate::fmu::FlockFmu);
