//! The flocking-filter network: parameters, state `(q, p)` and its integration.
//!
//! Per agent `i` (paper eqs. 2, 8, 9; docs/design.md §4):
//!
//! ```text
//! q_i' = p_i
//! p_i' = sum_j phi_alpha(||x_j - x_i||_sigma) n_ij  +  sum_j a_ij(x) (v_j - v_i)
//!        - c v_i  -  k1 hess F(x_i) v_i  -  k2 grad F(x_i)  [+ beta-agent terms]
//! ```
//!
//! i.e. `p' = -grad V(x) - (L(x) + cI) v - k1 hess F(x) v - k2 grad F(x)`: every force is evaluated
//! at the vehicles' *measured* positions `x` and velocities `v` (the inputs), the vehicles track
//! the reference `(q, p)` the filter integrates.
//!
//! Two ways to advance the filter:
//!
//! * [`Network::step_measured`] — what `flock.fmu` does in `fmi2DoStep`. The inputs
//!   `x, v, grad, hess` are zero-order held over the communication step, so the right-hand side is
//!   a *constant* acceleration `a` during the step and the filter is a double integrator. It is
//!   integrated exactly, `q += h p + h^2 a / 2`, `p += h a`, for any step `h`: sub-steps would
//!   reproduce the same numbers (RK4 is exact on this system), so none are taken.
//! * [`Network::step_closed_loop`] — the ideal flock of eq. (8) under perfect tracking
//!   (`x = q`, `v = p`, the field sampled at `q` by a caller-supplied function): classical RK4 with
//!   sub-steps of at most `substep`, the last one shortened so the step ends exactly at `t + h`.
//!   The library's scenario tests use it; it is also the reference a co-simulation with small
//!   communication steps converges to (tested).
//!
//! Speed limits (`v_max`, `vz_max`, both off by default, i.e. the paper's filter): a vehicle
//! has a top speed and, for the Hippocampus, a far smaller climb rate (it climbs only by
//! pitching against its restoring moment). Eq. (9) damps `p` only through the *measured* `v`,
//! so a reference the vehicles cannot follow is never slowed down and runs away from them. With
//! a limit, `p` is projected after every step onto `|p| <= v_max` and `|p_z| <= vz_max` (vertical
//! first, then the norm), and `q` advances by the trapezoid of the old and the new `p` (exact
//! whenever no limit acted: it is then `h p + h^2 a / 2`).
//!
//! Tethers (`tether_q`, `tether_p` [1/s], both off by default, i.e. the paper's filter): with
//! them the held step integrates
//!
//! ```text
//! q' = p - tether_q (q - x),    p' = a - tether_p (p - v)
//! ```
//!
//! exactly ([`HeldStep`]). The extra terms vanish whenever the vehicle is where its reference is
//! (perfect tracking: `x = q`, `v = p`), so the ideal flock is unchanged; they hold a reference
//! within reach of a vehicle that lags (a nonholonomic vehicle turning round). Without them
//! eq. (9) integrates the references open loop while a vehicle lags: a vehicle that does not
//! move at all under a constant force `a` sees `p = a t`; with them its reference settles at
//! `p = a / tether_p`, `q = x + a / (tether_q tether_p)` (tested).
//!
//! Coupling (`coupling`, [`Coupling`]): what the forces are evaluated on.
//!
//! * `measured` — eq. (9) as above, every force at the measured `x`, `v`.
//! * `reference` — the filter runs on its own state; the vehicles' measurements enter only
//!   through the gradient, carried from where it was measured to the reference with the
//!   Hessian the paper already assumes, and through a gated tether:
//!
//!   ```text
//!   g_i  = grad F(x_i) + hess F(x_i) (q_i - x_i)            (exact for a quadratic field)
//!   q_i' = p_i - tether_q dz(q_i - x_i)
//!   p_i' = -grad V(q) - (L(q) + cI) p - k1 hess F(x_i) p_i - k2 g_i - tether_p dz(p_i - v_i)
//!   ```
//!
//!   with the dead zone `dz(e) = 0` for `|e| <= delta`, `e - delta e/|e|` beyond ([`dead_zone`]):
//!   the tether does nothing while tracking is good and keeps a stalled or current-pushed
//!   vehicle's reference within reach. Obstacles (beta-agents) act on `q`, `p` too.
//!
//! Why `reference` exists: closing eq. (9) through a vehicle of bandwidth `wb` at the
//! communication step `h = 0.1 s` is unstable for `wb <= 1 rad/s` with the lattice stiffness of
//! the 3D gains (issue 11; the `stability` module predicts it), and the paper designs the outer
//! loop at 1 rad/s. On its own state the filter is the ideal flock, which the vehicles only
//! have to follow. Under perfect tracking (`x = q`, `v = p` at the communication points) both
//! couplings give the same bits (tested).
//!
//! Both are held-input steps: the accelerations (and in `reference` the tether terms) are
//! evaluated once, at the step start, from the held inputs and the filter's state there, and
//! integrated exactly over `h` ([`HeldStep`]); in `reference` the filter's own terms are thus
//! sampled at the communication step, as `measured` samples the vehicles.
//!
//! Planar mode (`dim = 2`): distances, forces and the field terms use x and y only; the z
//! components of `q` and `p` keep their start values.

use crate::error::FlockError;
use crate::neighbors::{CellGrid, diff};
use crate::safety::Repulsion;
use crate::sigma::{AlphaKernel, rho_h, sigma_norm, sigma_norm_sq, sigma1};
use nalgebra::{Matrix2, Matrix4};
use serde::{Deserialize, Serialize};

/// The exact discretisation of one axis of the held step,
/// `q' = p - tq (q - x)`, `p' = a - tp (p - v)` with `x`, `v`, `a` constant over `h`:
/// `[q; p] <- phi [q; p] + gamma [tq x; a + tp v]`, `phi = e^{A h}`, `gamma = int_0^h e^{A s} ds`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeldStep {
    tq: f64,
    tp: f64,
    phi: Matrix2<f64>,
    gamma: Matrix2<f64>,
}

impl HeldStep {
    /// The step of length `h` with tethers `tq`, `tp` [1/s].
    pub fn new(h: f64, tq: f64, tp: f64) -> Self {
        let (phi, gamma) = if tq == 0.0 && tp == 0.0 {
            // The paper's double integrator, in closed form.
            (
                Matrix2::new(1.0, h, 0.0, 1.0),
                Matrix2::new(h, 0.5 * h * h, 0.0, h),
            )
        } else {
            // exp([[A, I], [0, 0]] h) = [[e^{A h}, int_0^h e^{A s} ds], [0, I]].
            let mut m = Matrix4::zeros();
            m[(0, 0)] = -tq * h;
            m[(0, 1)] = h;
            m[(1, 1)] = -tp * h;
            m[(0, 2)] = h;
            m[(1, 3)] = h;
            let e = m.exp();
            (
                e.fixed_view::<2, 2>(0, 0).into_owned(),
                e.fixed_view::<2, 2>(0, 2).into_owned(),
            )
        };
        Self { tq, tp, phi, gamma }
    }

    /// `(q, p)` after the step from `(q, p)` with measured `(x, v)` and acceleration `a`.
    pub fn advance(&self, q: f64, p: f64, x: f64, v: f64, a: f64) -> (f64, f64) {
        self.advance_inputs(q, p, self.tq * x, a + self.tp * v)
    }

    /// `(q, p)` after the step from `(q, p)` under the constant inputs `q' = ... + uq`,
    /// `p' = ... + up` (the `reference` coupling's gated tether enters here as `uq`, `up`, on a
    /// step built with both tethers 0: the double integrator).
    pub fn advance_inputs(&self, q: f64, p: f64, uq: f64, up: f64) -> (f64, f64) {
        let (f, g) = (&self.phi, &self.gamma);
        (
            f[(0, 0)] * q + f[(0, 1)] * p + g[(0, 0)] * uq + g[(0, 1)] * up,
            f[(1, 1)] * p + g[(1, 1)] * up,
        )
    }
}

/// What the filter's forces are evaluated on (flock.fmu's `coupling` enumeration).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Coupling {
    /// The paper's eq. (9): every force at the vehicles' measured `x`, `v`.
    Measured,
    /// The filter on its own `(q, p)`; the gradient carried from `x` to `q` with the Hessian
    /// (module docs). The default: the same bits as `measured` under perfect tracking, and
    /// stable with vehicles slower than the filter, where `measured` is not (crate docs).
    #[default]
    Reference,
}

impl Coupling {
    /// The enumeration items (name, description), numbered from 1 in this order: the one place
    /// their names are spelled.
    pub const ITEMS: [(&'static str, &'static str); 2] = [
        (
            "measured",
            "the paper's eq. (9): lattice, consensus, friction and field terms at the vehicles' measured x, v",
        ),
        (
            "reference",
            "the filter on its own q, p, the gradient carried to q with the Hessian: grad F(x) + hess F(x) (q - x); x, v serve that, the gated tether, the vehicles' repulsion (d_safe) and the references' wait (reach)",
        ),
    ];

    /// The coupling of an FMU enumeration value (1-based), if it is one.
    pub fn from_item(value: i32) -> Option<Self> {
        match value {
            1 => Some(Coupling::Measured),
            2 => Some(Coupling::Reference),
            _ => None,
        }
    }

    /// The FMU enumeration value (1-based).
    pub fn item(self) -> i32 {
        match self {
            Coupling::Measured => 1,
            Coupling::Reference => 2,
        }
    }

    /// The item name.
    pub fn name(self) -> &'static str {
        Self::ITEMS[self.item() as usize - 1].0
    }
}

/// The progress `sigma` of a reference that lags its vehicle by `lag` [m]: 1 up to `reach`,
/// falling linearly to 0 at `2 reach` (`reach = 0`: always 1, the paper's filter). The part of
/// the reference velocity that leads away from the vehicle is scaled by it at the end of every
/// step ([`finish_agent`]): a virtual target that slows while its vehicle lags, as in
/// coordinated path following.
pub fn progress(lag: f64, reach: f64) -> f64 {
    if reach > 0.0 && lag > reach {
        (2.0 - lag / reach).max(0.0)
    } else {
        1.0
    }
}

/// The dead zone of the `reference` coupling's tether: 0 inside the ball `|e| <= delta`,
/// `e - delta e / |e|` outside (continuous, and the identity for `delta = 0`). Only the
/// x, y components count in planar mode.
pub fn dead_zone(e: [f64; 3], delta: f64, planar: bool) -> [f64; 3] {
    let dims = if planar { 2 } else { 3 };
    let norm = e[..dims].iter().map(|c| c * c).sum::<f64>().sqrt();
    if norm <= delta {
        return [0.0; 3];
    }
    let keep = 1.0 - delta / norm;
    let mut out = [0.0; 3];
    for k in 0..dims {
        out[k] = e[k] * keep;
    }
    out
}

/// An obstacle represented by beta-agents (Olfati-Saber 2006, §VII).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Obstacle {
    /// A solid sphere.
    Sphere {
        /// Centre (m).
        centre: [f64; 3],
        /// Radius (m), > 0.
        radius: f64,
    },
    /// A plane wall, e.g. the seafloor; agents are kept on the side they start (either side).
    Plane {
        /// A point of the plane (m).
        point: [f64; 3],
        /// Normal (any length > 0; normalised on validation).
        normal: [f64; 3],
    },
}

/// Constants of the obstacle-avoidance (beta-agent) terms.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BetaParams {
    /// Distance kept from obstacles `d'` (m); Olfati-Saber uses 0.6 d.
    pub d_beta: f64,
    /// Obstacle sensing range `r'` (m); Olfati-Saber uses 1.2 d'.
    pub r_beta: f64,
    /// Bump parameter of the beta adjacency (Olfati-Saber uses 0.9).
    pub h_beta: f64,
    /// Gain of the repulsive gradient term.
    pub c1: f64,
    /// Gain of the velocity-matching term (damps the approach).
    pub c2: f64,
}

impl Default for BetaParams {
    fn default() -> Self {
        BetaParams {
            d_beta: 0.6 * 7.0,
            r_beta: 1.2 * 0.6 * 7.0,
            h_beta: 0.9,
            c1: 10.0,
            c2: 2.0 * 10f64.sqrt(),
        }
    }
}

/// Parameters of the flocking filter. Defaults: the paper's lattice constants and the gains of
/// the 3D source-seeking scenario (see the crate docs for why `k2 = 0.1`, not 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Params {
    /// Lattice (desired inter-agent) distance `d` (m).
    pub d: f64,
    /// Interaction range `r` (m), > d.
    pub r: f64,
    /// Sigma-norm parameter.
    pub epsilon: f64,
    /// Action-function constant `a` (0 < a <= b).
    pub a: f64,
    /// Action-function constant `b`.
    pub b: f64,
    /// Bump parameter of `rho_h`, in (0, 1).
    pub h: f64,
    /// Friction `c` (1/s), >= 0.
    pub c: f64,
    /// Newton (Hessian) gain of the gamma-agent, >= 0.
    pub k1: f64,
    /// Gradient gain of the gamma-agent, >= 0.
    pub k2: f64,
    /// Largest RK4 sub-step of the closed-loop integration (s).
    pub substep: f64,
    /// Speed limit of the reference |p| (m/s); 0 = none (the paper's filter).
    pub v_max: f64,
    /// Limit of the vertical reference speed |p_z| (m/s), 3D only; 0 = none.
    pub vz_max: f64,
    /// Tether of the reference position to the measured one (1/s); 0 = none (the paper).
    #[serde(default)]
    pub tether_q: f64,
    /// Tether of the reference velocity to the measured one (1/s); 0 = none (the paper).
    #[serde(default)]
    pub tether_p: f64,
    /// What the forces are evaluated on (module docs).
    #[serde(default)]
    pub coupling: Coupling,
    /// Radius (m) of the dead zone of the `reference` coupling's tethers: they act only on the
    /// part of `q - x` (`p - v`, in m/s) beyond it. Unused by `measured`.
    #[serde(default)]
    pub delta: f64,
    /// 2 (planar) or 3.
    pub dim: usize,
    /// Safety distance d_safe [m] the vehicles' short-range repulsion keeps ([`crate::safety`]);
    /// 0 = none (the paper's filter). The default 1 m is 2.5 Hippocampus lengths (0.4 m): two
    /// hulls touch at 0.4 m between centres, the rest is the vehicles' tracking error.
    #[serde(default)]
    pub d_safe: f64,
    /// Stiffness k [1/s^2] of that repulsion: an outside force of up to k d_safe per agent
    /// cannot push a pair closer than d_safe.
    #[serde(default)]
    pub k_safe: f64,
    /// Lag |q - x| [m] beyond which a reference slows down to wait for its vehicle, standing
    /// still from twice it on (`progress`); 0 = never (the paper's filter).
    #[serde(default)]
    pub reach: f64,
    /// Beta-agent obstacles; none by default.
    pub obstacles: Vec<Obstacle>,
    /// Constants of the obstacle terms (unused when there are none).
    pub beta: BetaParams,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            d: 7.0,
            r: 1.2 * 7.0,
            epsilon: 0.1,
            a: 5.0,
            b: 5.0,
            h: 0.2,
            c: 2.0,
            k1: 0.0,
            k2: 0.1,
            substep: 0.01,
            v_max: 0.0,
            vz_max: 0.0,
            tether_q: 0.0,
            tether_p: 0.0,
            coupling: Coupling::default(),
            delta: 0.0,
            d_safe: 1.0,
            k_safe: 1.0,
            reach: 1.0,
            dim: 3,
            obstacles: Vec::new(),
            beta: BetaParams::default(),
        }
    }
}

fn check(name: &'static str, value: f64, ok: bool, reason: &'static str) -> Result<(), FlockError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(FlockError::InvalidParameter {
            name,
            value,
            reason,
        })
    }
}

impl Params {
    /// Projects a reference velocity onto the speed limits; true when a limit acted.
    pub fn limit_speed(&self, p: &mut [f64; 3]) -> bool {
        let mut acted = false;
        if self.vz_max > 0.0 && !self.planar() && p[2].abs() > self.vz_max {
            p[2] = self.vz_max.copysign(p[2]);
            acted = true;
        }
        if self.v_max > 0.0 {
            let dims = if self.planar() { 2 } else { 3 };
            let speed = p[..dims].iter().map(|c| c * c).sum::<f64>().sqrt();
            if speed > self.v_max {
                let scale = self.v_max / speed;
                p[..dims].iter_mut().for_each(|c| *c *= scale);
                acted = true;
            }
        }
        acted
    }

    /// Check every range; normalises plane normals.
    pub fn validate(&mut self) -> Result<(), FlockError> {
        check("d", self.d, self.d > 0.0, "must be > 0")?;
        check(
            "r",
            self.r,
            self.r > self.d,
            "must exceed d (r = 1.2 d in the paper)",
        )?;
        check("epsilon", self.epsilon, self.epsilon > 0.0, "must be > 0")?;
        check(
            "a",
            self.a,
            self.a > 0.0 && self.a <= self.b,
            "need 0 < a <= b",
        )?;
        check("b", self.b, self.b > 0.0, "must be > 0")?;
        check(
            "h",
            self.h,
            self.h > 0.0 && self.h < 1.0,
            "must lie in (0, 1)",
        )?;
        check("c", self.c, self.c >= 0.0, "must be >= 0")?;
        check("k1", self.k1, self.k1 >= 0.0, "must be >= 0")?;
        check("k2", self.k2, self.k2 >= 0.0, "must be >= 0")?;
        check("substep", self.substep, self.substep > 0.0, "must be > 0")?;
        check(
            "v_max",
            self.v_max,
            self.v_max >= 0.0,
            "must be >= 0 (0 = no limit)",
        )?;
        check(
            "vz_max",
            self.vz_max,
            self.vz_max >= 0.0,
            "must be >= 0 (0 = no limit)",
        )?;
        for (name, value) in [("tether_q", self.tether_q), ("tether_p", self.tether_p)] {
            check(name, value, value >= 0.0, "must be >= 0 (0 = no tether)")?;
        }
        check(
            "delta",
            self.delta,
            self.delta >= 0.0,
            "must be >= 0 m (0 = the tethers act on every offset)",
        )?;
        check(
            "d_safe",
            self.d_safe,
            self.d_safe >= 0.0,
            "must be >= 0 m (0 = no repulsion)",
        )?;
        check("k_safe", self.k_safe, self.k_safe >= 0.0, "must be >= 0")?;
        check(
            "reach",
            self.reach,
            self.reach >= 0.0,
            "must be >= 0 m (0 = the references never wait)",
        )?;
        check(
            "dim",
            self.dim as f64,
            self.dim == 2 || self.dim == 3,
            "must be 2 or 3",
        )?;
        if !self.obstacles.is_empty() {
            let bp = &self.beta;
            check("d_beta", bp.d_beta, bp.d_beta > 0.0, "must be > 0")?;
            check(
                "r_beta",
                bp.r_beta,
                bp.r_beta >= bp.d_beta,
                "must be >= d_beta",
            )?;
            check(
                "h_beta",
                bp.h_beta,
                bp.h_beta > 0.0 && bp.h_beta < 1.0,
                "must lie in (0, 1)",
            )?;
            check("c1_beta", bp.c1, bp.c1 >= 0.0, "must be >= 0")?;
            check("c2_beta", bp.c2, bp.c2 >= 0.0, "must be >= 0")?;
        }
        for (index, o) in self.obstacles.iter_mut().enumerate() {
            match o {
                Obstacle::Sphere { centre, radius } => {
                    if !(*radius > 0.0
                        && radius.is_finite()
                        && centre.iter().all(|v| v.is_finite()))
                    {
                        return Err(FlockError::InvalidObstacle {
                            index,
                            reason: "sphere needs a finite centre and radius > 0",
                        });
                    }
                }
                Obstacle::Plane { point, normal } => {
                    let n = (normal[0] * normal[0] + normal[1] * normal[1] + normal[2] * normal[2])
                        .sqrt();
                    if !(n > 0.0 && n.is_finite() && point.iter().all(|v| v.is_finite())) {
                        return Err(FlockError::InvalidObstacle {
                            index,
                            reason: "plane needs a finite point and a non-zero normal",
                        });
                    }
                    normal.iter_mut().for_each(|v| *v /= n);
                }
            }
        }
        Ok(())
    }

    /// The interaction kernels for these parameters.
    pub fn kernel(&self) -> AlphaKernel {
        AlphaKernel::new(self.d, self.r, self.epsilon, self.a, self.b, self.h)
    }

    /// True in planar mode.
    pub fn planar(&self) -> bool {
        self.dim == 2
    }
}

/// The field sampled at one point: value, gradient, Hessian (xx, xy, xz, yy, yz, zz).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FieldSample {
    /// `F(x)`.
    pub f: f64,
    /// `grad F(x)`.
    pub grad: [f64; 3],
    /// `hess F(x)` in the docs/design.md §3 order xx, xy, xz, yy, yz, zz.
    pub hess: [f64; 6],
}

/// The inputs of one communication step (one entry per agent).
#[derive(Debug, Clone, Copy)]
pub struct Measured<'a> {
    /// Measured vehicle positions.
    pub x: &'a [[f64; 3]],
    /// Measured vehicle velocities.
    pub v: &'a [[f64; 3]],
    /// Field gradient at `x`.
    pub grad: &'a [[f64; 3]],
    /// Field Hessian at `x` (xx, xy, xz, yy, yz, zz).
    pub hess: &'a [[f64; 6]],
}

/// `H v` for the packed symmetric Hessian.
#[inline]
pub fn hess_mul(hs: &[f64; 6], v: &[f64; 3]) -> [f64; 3] {
    [
        hs[0] * v[0] + hs[1] * v[1] + hs[2] * v[2],
        hs[1] * v[0] + hs[3] * v[1] + hs[4] * v[2],
        hs[2] * v[0] + hs[4] * v[1] + hs[5] * v[2],
    ]
}

/// The gradient measured at `x` carried to the reference `q = x + e` with the Hessian at `x`:
/// `grad F(x) + hess F(x) e`, exact for a quadratic field. A zero offset gives the measured
/// gradient bit for bit, so that under perfect tracking `reference` is eq. (9) exactly.
#[inline]
pub fn carried_gradient(grad: &[f64; 3], hess: &[f64; 6], e: &[f64; 3]) -> [f64; 3] {
    if *e == [0.0; 3] {
        return *grad;
    }
    let he = hess_mul(hess, e);
    [grad[0] + he[0], grad[1] + he[1], grad[2] + he[2]]
}

/// `F` measured at `x` carried to `q = x + e` to second order, `F + grad' e + e' H e / 2`
/// (exact for a quadratic field; the energy output's field term in the `reference` coupling).
#[inline]
pub fn carried_value(f: f64, grad: &[f64; 3], hess: &[f64; 6], e: &[f64; 3]) -> f64 {
    let he = hess_mul(hess, e);
    (0..3).fold(f, |acc, k| acc + e[k] * (grad[k] + 0.5 * he[k]))
}

fn norm(z: &[f64; 3]) -> f64 {
    (z[0] * z[0] + z[1] * z[1] + z[2] * z[2]).sqrt()
}

/// The end of an agent's held step: `q` is advanced already, `next` is the new `p` before the
/// limits, `lag` is `q - x` at the step start. The part of `next` leading away from the vehicle
/// is scaled by the [`progress`] of the lag, then the speed limits act; a cut velocity enters
/// `q` by the trapezoid rule (with no tether, q advances by h (p + next) / 2).
fn finish_agent(
    params: &Params,
    h: f64,
    q: &mut [f64; 3],
    p: &mut [f64; 3],
    mut next: [f64; 3],
    lag: &[f64; 3],
) {
    let dims = if params.planar() { 2 } else { 3 };
    let free = next;
    let mut cut = false;
    let len = norm(lag);
    let sigma = progress(len, params.reach);
    if sigma < 1.0 {
        let u = lag.map(|c| c / len);
        let away = next[0] * u[0] + next[1] * u[1] + next[2] * u[2];
        if away > 0.0 {
            for k in 0..dims {
                next[k] -= (1.0 - sigma) * away * u[k];
            }
            cut = true;
        }
    }
    cut |= params.limit_speed(&mut next);
    if cut {
        for k in 0..dims {
            q[k] += 0.5 * h * (next[k] - free[k]);
        }
    }
    p[..dims].copy_from_slice(&next[..dims]);
}

/// The pure right-hand side: kernels plus gains, no state. Shared by both integrators and by
/// the energy and graph figures so that all of them use the very same formulas.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Dynamics {
    /// Validated parameters.
    pub params: Params,
    /// Precomputed alpha kernels.
    pub kernel: AlphaKernel,
    d_beta_sigma: f64,
}

impl Dynamics {
    /// Validate the parameters and precompute the kernels.
    pub fn new(mut params: Params) -> Result<Self, FlockError> {
        params.validate()?;
        let kernel = params.kernel();
        let d_beta_sigma = sigma_norm(params.beta.d_beta, params.epsilon);
        Ok(Dynamics {
            params,
            kernel,
            d_beta_sigma,
        })
    }

    /// The vehicles' short-range repulsion ([`crate::safety`]), if it is on.
    pub fn repulsion(&self) -> Option<Repulsion> {
        let p = &self.params;
        (p.d_safe > 0.0 && p.k_safe > 0.0).then_some(Repulsion {
            d_safe: p.d_safe,
            gain: p.k_safe,
        })
    }

    /// `out_i = p_i'` for measured `x, v` and the field terms at `x` (eq. 9).
    pub fn accelerations(
        &self,
        grid: &mut CellGrid,
        x: &[[f64; 3]],
        v: &[[f64; 3]],
        grad: &[[f64; 3]],
        hess: &[[f64; 6]],
        out: &mut [[f64; 3]],
    ) {
        let planar = self.params.planar();
        let kernel = &self.kernel;
        grid.build(x, kernel.r, planar);
        // Work in the grid's spatially sorted slot order (gather v, scatter the forces) so the
        // pair loop touches memory locally even when agent numbering is random.
        let (mut vs, mut fs) = grid.take_scratch();
        vs.clear();
        vs.extend(grid.slot_agents().iter().map(|&a| v[a as usize]));
        fs.clear();
        fs.resize(vs.len(), [0.0; 3]);
        // Plain slices, so that the pair loop keeps their pointers in registers (through the
        // vectors it would reload them after every store).
        let (slot_v, slot_f) = (&vs[..], &mut fs[..]);
        // Pairs come in chunks (structure of arrays): the kernels run over a whole chunk, which
        // vectorises, then the forces are accumulated pair by pair.
        // Captured by value (`move`): through a reference `planar` is reloaded per pair.
        grid.for_each_pair_chunk(move |xs, b| {
            let n = b.len;
            kernel.pair_terms_batch(&b.z2[..n], &mut b.g[..n], &mut b.a[..n]);
            let mut k0 = 0;
            for &(i, end) in &b.seg {
                let (i, end) = (i as usize, end as usize);
                let (xi, vi) = (xs[i], slot_v[i]);
                let mut fi = [0.0; 3];
                let pairs = b.slot[k0..end].iter().zip(&b.g[k0..end]).zip(&b.a[k0..end]);
                for ((&j, &g), &aij) in pairs {
                    let j = j as usize;
                    let z = diff(&xi, &xs[j], planar);
                    let vj = &slot_v[j];
                    // Force on i; the force on j is its negative (n_ji = -n_ij,
                    // v_i - v_j = -(v_j - v_i)).
                    let t = [
                        g * z[0] + aij * (vj[0] - vi[0]),
                        g * z[1] + aij * (vj[1] - vi[1]),
                        g * z[2] + aij * (vj[2] - vi[2]),
                    ];
                    for c in 0..3 {
                        fi[c] += t[c];
                        slot_f[j][c] -= t[c];
                    }
                }
                for c in 0..3 {
                    slot_f[i][c] += fi[c];
                }
                k0 = end;
            }
        });
        // The agents' own terms, added while the forces go back to agent order (one pass).
        let (c, k1, k2) = (self.params.c, self.params.k1, self.params.k2);
        let obstacles = !self.params.obstacles.is_empty();
        for (f, &a) in fs.iter().zip(grid.slot_agents()) {
            let a = a as usize;
            let (vi, gi) = (&v[a], &grad[a]);
            let hv = hess_mul(&hess[a], vi);
            let mut o: [f64; 3] =
                std::array::from_fn(|k| f[k] - (c * vi[k] + k1 * hv[k] + k2 * gi[k]));
            if obstacles {
                let b = self.beta_force(&x[a], vi);
                for k in 0..3 {
                    o[k] += b[k];
                }
            }
            if planar {
                o[2] = 0.0;
            }
            out[a] = o;
        }
        grid.put_scratch((vs, fs));
    }

    /// Beta-agent terms (Olfati-Saber 2006, eqs. 57–60) for one agent at `x` with velocity `v`.
    fn beta_force(&self, x: &[f64; 3], v: &[f64; 3]) -> [f64; 3] {
        let bp = &self.params.beta;
        let planar = self.params.planar();
        let eps = self.params.epsilon;
        let mut acc = [0.0; 3];
        for o in &self.params.obstacles {
            // Position and velocity of the beta-agent: the projection onto the obstacle.
            let (qb, pb) = match o {
                Obstacle::Sphere { centre, radius } => {
                    let dvec = diff(centre, x, planar);
                    let dist = (dvec[0] * dvec[0] + dvec[1] * dvec[1] + dvec[2] * dvec[2]).sqrt();
                    if dist == 0.0 {
                        continue; // at the centre the projection is undefined
                    }
                    let mu = radius / dist;
                    let a = [dvec[0] / dist, dvec[1] / dist, dvec[2] / dist];
                    let av = a[0] * v[0] + a[1] * v[1] + a[2] * v[2];
                    let qb = [
                        x[0] - (1.0 - mu) * dvec[0],
                        x[1] - (1.0 - mu) * dvec[1],
                        x[2] - (1.0 - mu) * dvec[2],
                    ];
                    let pb = [
                        mu * (v[0] - av * a[0]),
                        mu * (v[1] - av * a[1]),
                        mu * (v[2] - av * a[2]),
                    ];
                    (qb, pb)
                }
                Obstacle::Plane { point, normal } => {
                    let dvec = diff(point, x, planar);
                    let off = dvec[0] * normal[0] + dvec[1] * normal[1] + dvec[2] * normal[2];
                    let vn = v[0] * normal[0] + v[1] * normal[1] + v[2] * normal[2];
                    let qb = [
                        x[0] - off * normal[0],
                        x[1] - off * normal[1],
                        x[2] - off * normal[2],
                    ];
                    let pb = [
                        v[0] - vn * normal[0],
                        v[1] - vn * normal[1],
                        v[2] - vn * normal[2],
                    ];
                    (qb, pb)
                }
            };
            let z = diff(x, &qb, planar);
            let z2 = z[0] * z[0] + z[1] * z[1] + z[2] * z[2];
            if z2 >= bp.r_beta * bp.r_beta {
                continue;
            }
            let s = sigma_norm_sq(z2, eps);
            let bik = rho_h(s / self.d_beta_sigma, bp.h_beta);
            let phi_beta = bik * (sigma1(s - self.d_beta_sigma) - 1.0);
            let g = bp.c1 * phi_beta / (1.0 + eps * z2).sqrt();
            for k in 0..3 {
                acc[k] += g * z[k] + bp.c2 * bik * (pb[k] - v[k]);
            }
        }
        acc
    }
}

/// Scratch buffers of the closed-loop RK4 (kept so a step allocates nothing).
#[derive(Debug, Clone, Default)]
struct Rk4Scratch {
    qs: Vec<[f64; 3]>,
    ps: Vec<[f64; 3]>,
    kq: [Vec<[f64; 3]>; 4],
    kp: [Vec<[f64; 3]>; 4],
    grad: Vec<[f64; 3]>,
    hess: Vec<[f64; 6]>,
}

/// The filter network: dynamics plus the reference state `(q, p)` of every agent.
///
/// Serialises to its parameters and state only (the FMU state); the neighbour grid and the
/// integrator buffers are scratch and rebuilt on use.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Network {
    dynamics: Dynamics,
    q: Vec<[f64; 3]>,
    p: Vec<[f64; 3]>,
    time: f64,
    /// The held `x`, `v` of the last `measured` step ([`Network::flocking_states`]).
    #[serde(default)]
    flocked_x: Vec<[f64; 3]>,
    #[serde(default)]
    flocked_v: Vec<[f64; 3]>,
    #[serde(skip)]
    grid: CellGrid,
    /// The repulsion's neighbour grid, over the measured positions at its shorter range.
    #[serde(skip)]
    safety_grid: CellGrid,
    #[serde(skip)]
    acc: Vec<[f64; 3]>,
    #[serde(skip)]
    scratch: Rk4Scratch,
}

impl Network {
    /// A network with initial reference states `q0`, `p0` (one entry per agent).
    pub fn new(params: Params, q0: Vec<[f64; 3]>, p0: Vec<[f64; 3]>) -> Result<Self, FlockError> {
        if p0.len() != q0.len() {
            return Err(FlockError::LengthMismatch {
                what: "p0",
                expected: q0.len(),
                got: p0.len(),
            });
        }
        let n = q0.len();
        Ok(Network {
            dynamics: Dynamics::new(params)?,
            q: q0,
            p: p0,
            time: 0.0,
            flocked_x: Vec::new(),
            flocked_v: Vec::new(),
            grid: CellGrid::new(),
            safety_grid: CellGrid::new(),
            acc: vec![[0.0; 3]; n],
            scratch: Rk4Scratch::default(),
        })
    }

    /// Number of agents.
    pub fn len(&self) -> usize {
        self.q.len()
    }

    /// True without agents.
    pub fn is_empty(&self) -> bool {
        self.q.is_empty()
    }

    /// Reference positions.
    pub fn q(&self) -> &[[f64; 3]] {
        &self.q
    }

    /// Reference velocities.
    pub fn p(&self) -> &[[f64; 3]] {
        &self.p
    }

    /// Filter time (s) since construction or the last [`Network::set_state`].
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Replace the state (e.g. restoring an FMU state).
    pub fn set_state(
        &mut self,
        q: Vec<[f64; 3]>,
        p: Vec<[f64; 3]>,
        time: f64,
    ) -> Result<(), FlockError> {
        for (what, got) in [("q", q.len()), ("p", p.len())] {
            if got != self.len() {
                return Err(FlockError::LengthMismatch {
                    what,
                    expected: self.len(),
                    got,
                });
            }
        }
        self.q = q;
        self.p = p;
        self.time = time;
        // The held measurements belonged to the replaced state.
        self.flocked_x.clear();
        self.flocked_v.clear();
        Ok(())
    }

    /// Parameters and kernels.
    pub fn dynamics(&self) -> &Dynamics {
        &self.dynamics
    }

    /// Accelerations of the last step (the held right-hand side of `step_measured`).
    pub fn last_accelerations(&self) -> &[[f64; 3]] {
        &self.acc
    }

    fn check_inputs(&self, m: &Measured) -> Result<(), FlockError> {
        let n = self.len();
        for (what, got) in [
            ("x", m.x.len()),
            ("v", m.v.len()),
            ("grad", m.grad.len()),
            ("hess", m.hess.len()),
        ] {
            if got != n {
                return Err(FlockError::LengthMismatch {
                    what,
                    expected: n,
                    got,
                });
            }
        }
        Ok(())
    }

    /// One communication step of length `h` with the inputs zero-order held (see module docs):
    /// the accelerations of the coupling mode at the step start, integrated exactly (with the
    /// tethers), then the speed limits.
    pub fn step_measured(&mut self, h: f64, m: &Measured) -> Result<(), FlockError> {
        self.check_inputs(m)?;
        // The buffers are scratch, not state: empty after deserialisation.
        self.acc.resize(self.q.len(), [0.0; 3]);
        let params = &self.dynamics.params;
        let planar = params.planar();
        let dims = if planar { 2 } else { 3 };
        match params.coupling {
            Coupling::Measured => {
                self.dynamics.accelerations(
                    &mut self.grid,
                    m.x,
                    m.v,
                    m.grad,
                    m.hess,
                    &mut self.acc,
                );
                self.flocked_x.clear();
                self.flocked_x.extend_from_slice(m.x);
                self.flocked_v.clear();
                self.flocked_v.extend_from_slice(m.v);
                if let Some(r) = self.dynamics.repulsion() {
                    r.add(&mut self.safety_grid, m.x, m.v, planar, &mut self.acc);
                }
                let held = HeldStep::new(h, params.tether_q, params.tether_p);
                let agents = self.q.iter_mut().zip(self.p.iter_mut()).zip(&self.acc);
                for (((q, p), a), (x, v)) in agents.zip(m.x.iter().zip(m.v)) {
                    let lag = diff(x, q, planar);
                    let mut next = [0.0; 3];
                    for k in 0..dims {
                        (q[k], next[k]) = held.advance(q[k], p[k], x[k], v[k], a[k]);
                    }
                    finish_agent(params, h, q, p, next, &lag);
                }
            }
            Coupling::Reference => {
                let carried = &mut self.scratch.grad;
                carried.clear();
                carried.extend(
                    (m.grad.iter().zip(m.hess))
                        .zip(self.q.iter().zip(m.x))
                        .map(|((g, hs), (q, x))| carried_gradient(g, hs, &diff(x, q, planar))),
                );
                self.dynamics.accelerations(
                    &mut self.grid,
                    &self.q,
                    &self.p,
                    carried,
                    m.hess,
                    &mut self.acc,
                );
                // The repulsion sees the vehicles, not the references: references apart do
                // not keep lagging vehicles apart.
                if let Some(r) = self.dynamics.repulsion() {
                    r.add(&mut self.safety_grid, m.x, m.v, planar, &mut self.acc);
                }
                // The tether terms are held too (evaluated at the step start), so the step is
                // the double integrator's under constant inputs.
                let held = HeldStep::new(h, 0.0, 0.0);
                let (tq, tp, delta) = (params.tether_q, params.tether_p, params.delta);
                let agents = self.q.iter_mut().zip(self.p.iter_mut()).zip(&self.acc);
                for (((q, p), a), (x, v)) in agents.zip(m.x.iter().zip(m.v)) {
                    let lag = diff(x, q, planar);
                    let eq = dead_zone(lag, delta, planar);
                    let ep = dead_zone(diff(v, p, planar), delta, planar);
                    let mut next = [0.0; 3];
                    for k in 0..dims {
                        (q[k], next[k]) =
                            held.advance_inputs(q[k], p[k], -tq * eq[k], a[k] - tp * ep[k]);
                    }
                    finish_agent(params, h, q, p, next, &lag);
                }
            }
        }
        self.time += h;
        Ok(())
    }

    /// The field values `f` measured at `m.x`, at the positions the filter flocks with: as
    /// measured in the `measured` coupling, carried to `q` ([`carried_value`]) in `reference`.
    pub fn flocking_field_values(&self, m: &Measured, f: &[f64]) -> Vec<f64> {
        let planar = self.dynamics.params.planar();
        match self.dynamics.params.coupling {
            Coupling::Measured => f.to_vec(),
            Coupling::Reference => (f.iter().zip(m.grad).zip(m.hess))
                .zip(self.q.iter().zip(m.x))
                .map(|(((f, g), hs), (q, x))| carried_value(*f, g, hs, &diff(x, q, planar)))
                .collect(),
        }
    }

    /// The positions and velocities the filter flocked with over the last step: the held
    /// measurements `x`, `v` in the `measured` coupling, `(q, p)` in `reference` (and before
    /// the first step). The FMU's graph and energy outputs are computed on them.
    pub fn flocking_states(&self) -> (&[[f64; 3]], &[[f64; 3]]) {
        match self.dynamics.params.coupling {
            Coupling::Measured if self.flocked_x.len() == self.len() => {
                (&self.flocked_x, &self.flocked_v)
            }
            _ => (&self.q, &self.p),
        }
    }

    /// Advance the ideal closed loop (perfect tracking, `x = q`, `v = p`) by `h` with RK4
    /// sub-steps of at most `substep`; `field` samples F, its gradient and Hessian at a point.
    pub fn step_closed_loop(&mut self, h: f64, field: &mut dyn FnMut(&[f64; 3]) -> FieldSample) {
        let max = self.dynamics.params.substep;
        let mut left = h;
        while left > 0.0 {
            // The last sub-step is shortened to land on t + h; a rounding remainder (below 1e-9
            // of a sub-step) is merged into the last step instead of becoming a degenerate one.
            let dt = if left <= max * (1.0 + 1e-9) {
                left
            } else {
                max
            };
            self.rk4(dt, field);
            left -= dt;
        }
        self.time += h;
    }

    fn rk4(&mut self, dt: f64, field: &mut dyn FnMut(&[f64; 3]) -> FieldSample) {
        let n = self.len();
        let dims = if self.dynamics.params.planar() { 2 } else { 3 };
        let s = &mut self.scratch;
        for v in [&mut s.qs, &mut s.ps, &mut s.grad]
            .into_iter()
            .chain(s.kq.iter_mut())
            .chain(s.kp.iter_mut())
        {
            v.resize(n, [0.0; 3]);
        }
        s.hess.resize(n, [0.0; 6]);
        // Stage offsets of classical RK4.
        let weights = [0.0, 0.5, 0.5, 1.0];
        for (stage, w) in weights.iter().enumerate() {
            if stage == 0 {
                s.qs.copy_from_slice(&self.q);
                s.ps.copy_from_slice(&self.p);
            } else {
                let w = w * dt;
                for i in 0..n {
                    for k in 0..dims {
                        s.qs[i][k] = self.q[i][k] + w * s.kq[stage - 1][i][k];
                        s.ps[i][k] = self.p[i][k] + w * s.kp[stage - 1][i][k];
                    }
                }
            }
            s.kq[stage].copy_from_slice(&s.ps);
            // Perfect tracking: the field is sampled at the reference position itself.
            for i in 0..n {
                let f = field(&s.qs[i]);
                s.grad[i] = f.grad;
                s.hess[i] = f.hess;
            }
            self.dynamics.accelerations(
                &mut self.grid,
                &s.qs,
                &s.ps,
                &s.grad,
                &s.hess,
                &mut s.kp[stage],
            );
            if let Some(r) = self.dynamics.repulsion() {
                let planar = self.dynamics.params.planar();
                r.add(
                    &mut self.safety_grid,
                    &s.qs,
                    &s.ps,
                    planar,
                    &mut s.kp[stage],
                );
            }
        }
        for i in 0..n {
            for k in 0..dims {
                self.q[i][k] += dt / 6.0
                    * (s.kq[0][i][k] + 2.0 * s.kq[1][i][k] + 2.0 * s.kq[2][i][k] + s.kq[3][i][k]);
                self.p[i][k] += dt / 6.0
                    * (s.kp[0][i][k] + 2.0 * s.kp[1][i][k] + 2.0 * s.kp[2][i][k] + s.kp[3][i][k]);
            }
            self.dynamics.params.limit_speed(&mut self.p[i]);
        }
    }
}
