//! Quasi-LPV models of the two Hippocampus subsystems (paper §3.2), the plants of the LPV
//! synthesis (`lpv-synth`).
//!
//! Derivation: **the paper's Taylor form with split products**, not Jacobian linearisation.
//! Every trigonometric function is replaced by its two-term Taylor polynomial,
//! `cos x ~ 1 - x^2/2`, `sin x ~ x - x^3/6`, `tan x ~ x + x^3/3`, `sec x ~ 1 + x^2/2`, products are
//! multiplied out, and every monomial that multiplies a state by an input (or by another state)
//! is split between A(rho) and B(rho) as the paper does (`psi^2 u / 2 = psi^2/4 u + u psi/4 psi`).
//! Our split rule generalises the paper's example to every monomial `c theta^a psi^b s` (`s` a
//! velocity) by Euler's identity for homogeneous polynomials: half of it goes to A on `s`, the
//! other half to B on `theta` and `psi` in the proportions `a/(a+b)` and `b/(a+b)`. So
//! `A(rho) zeta + B(rho) tau` equals the Taylor polynomial *exactly* whenever rho is consistent
//! with (zeta, tau): the only model error is the Taylor truncation (the paper keeps the
//! higher-order terms undivided, Remark 3; dividing them too is exact, so we do).
//!
//! Two deviations from the printed paper, both typos there: `T33 = 1/cos(theta) ~ 1 + theta^2/2`
//! (printed `1 - theta^2/2`), and the pitch restoring moment `z_g W sin(theta) ~ z_g W (1 -
//! theta^2/6) theta` (printed `theta - theta^3/6` on the diagonal, which would be multiplied by
//! theta once more). Beyond the paper, G_in keeps the terms linear in phi whose co-factors are
//! scheduling variables (`phi' ~ p + tan(theta)(r + phi q)`, `theta' ~ q - phi r`,
//! `psi' ~ sec(theta)(r + phi q)`): the roll angle is what the reference controller loses, and
//! these are the couplings through which it acts.
//!
//! G_out assumes the inner loop has placed the attitude (phi = 0, omega = 0), so the position
//! subsystem sees theta and psi as inputs; G_in assumes nu_1 = 0 (the Munk moments
//! (m11 - m33) u w and (m22 - m11) u v are not modelled; they are disturbances to the inner loop).
//!
//! Grids (those of `reference/hippocampus-lpvtools-controllers.json`): [`INNER_GRID`] over
//! (theta, p, q, r) and [`OUTER_GRID`] over (theta, psi, u, v, w).
//!
//! Measured accuracy (tests/lpv_model.rs): see [`OUTER_ERROR_BOUND`] and [`INNER_ERROR_BOUND`]
//! for the figures and the set over which they hold; both tests also fail if a bound is more
//! than twice the measurement, so the stated figures stay honest.

use nalgebra::DMatrix;

use crate::params::HippoParams;

/// The continuous-time state-space model x' = A x + B u, y = C x + D u (lpv-file's, the one the
/// synthesis and the controller runtime share).
pub use lpv_file::StateSpace;

/// Scheduling names and grid of the inner (attitude) loop: theta [rad], p, q, r [rad/s].
pub const INNER_SCHEDULING: [&str; 4] = ["theta", "p", "q", "r"];
/// Breakpoints of the inner grid over [`INNER_SCHEDULING`]: -1 and 1 on every axis.
pub const INNER_GRID: [&[f64]; 4] = [&[-1.0, 1.0], &[-1.0, 1.0], &[-1.0, 1.0], &[-1.0, 1.0]];
/// Scheduling names and grid of the outer (position) loop: theta, psi [rad], u, v, w [m/s].
pub const OUTER_SCHEDULING: [&str; 5] = ["theta", "psi", "u", "v", "w"];
/// Breakpoints of the outer grid over [`OUTER_SCHEDULING`]: angles -2..2 [rad], speeds
/// -1..1 [m/s].
pub const OUTER_GRID: [&[f64]; 5] = [
    &[-2.0, -1.0, 0.0, 1.0, 2.0],
    &[-2.0, -1.0, 0.0, 1.0, 2.0],
    &[-1.0, 0.0, 1.0],
    &[-1.0, 0.0, 1.0],
    &[-1.0, 0.0, 1.0],
];

/// Measured maximum error of G_out against the nonlinear plant (phi = 0, omega = 0), as
/// (angle bound [rad], error bound): the largest row error of `A zeta + B tau - f(zeta, tau)`
/// divided by the speed `|u|+|v|+|w|`, over all points with `max(|theta|,|psi|) <= angle bound`,
/// angles on a 0.25 rad lattice over [-2, 2], speeds on a 0.5 m/s lattice over [-1, 1], thrust 0 and
/// 3 N. Only the kinematic rows carry error (the surge/sway/heave rows are exact), so this is the
/// Taylor truncation of R; it grows as angle^4 (checked: halving the angles divides it by ~15.7).
/// At the grid edge (2 rad) the two-term Taylor forms are poor (cos 2 = -0.42 vs 1 - 2 = -1):
/// a synthesis over the full outer grid designs against a model that is 80 % off there.
pub const OUTER_ERROR_BOUND: [(f64, f64); 3] = [(0.5, 5.0e-3), (1.0, 4.5e-2), (2.0, 0.85)];

/// Measured maximum error of G_in against the nonlinear plant over the inner grid box
/// (|theta| <= bound, |p|,|q|,|r| <= 1 rad/s, |phi| <= 0.2 rad, nu_1 = 0):
/// (theta bound [rad], absolute error of the Euler-rate rows [rad/s], error of the
/// angular-acceleration rows relative to their largest magnitude). The acceleration rows err
/// through sin(phi) ~ phi in the roll restoring moment and the Taylor forms of cos/sin(theta);
/// the Euler-rate rows through tan/sec(theta) and the dropped phi^2 terms.
pub const INNER_ERROR_BOUND: [(f64, f64, f64); 2] = [(0.5, 0.022, 0.011), (1.0, 0.39, 0.05)];

/// A polynomial in (theta, psi): sum of c * theta^a * psi^b.
type Poly = Vec<(f64, u32, u32)>;

fn mul(p: &Poly, q: &Poly) -> Poly {
    let mut out = Vec::with_capacity(p.len() * q.len());
    for &(c1, a1, b1) in p {
        for &(c2, a2, b2) in q {
            out.push((c1 * c2, a1 + a2, b1 + b2));
        }
    }
    out
}

fn neg(p: &Poly) -> Poly {
    p.iter().map(|&(c, a, b)| (-c, a, b)).collect()
}

/// Two-term Taylor polynomials in theta (var 0) or psi (var 1).
fn cos_t(var: usize) -> Poly {
    vec![(1.0, 0, 0), (-0.5, e(var, 0, 2), e(var, 1, 2))]
}
fn sin_t(var: usize) -> Poly {
    vec![
        (1.0, e(var, 0, 1), e(var, 1, 1)),
        (-1.0 / 6.0, e(var, 0, 3), e(var, 1, 3)),
    ]
}
fn e(var: usize, which: usize, pow: u32) -> u32 {
    if var == which { pow } else { 0 }
}

/// Taylor form of R(0, theta, psi) (phi = 0: the outer loop assumes the roll is regulated).
fn rotation_taylor() -> [[Poly; 3]; 3] {
    let (ct, st, cp, sp) = (cos_t(0), sin_t(0), cos_t(1), sin_t(1));
    [
        [mul(&cp, &ct), neg(&sp), mul(&cp, &st)],
        [mul(&sp, &ct), cp.clone(), mul(&sp, &st)],
        [neg(&st), Vec::new(), ct],
    ]
}

fn powi(x: f64, n: u32) -> f64 {
    x.powi(n as i32)
}

/// G_out with the default (Table 1) parameters. rho = [theta, psi, u, v, w].
pub fn outer_plant(rho: &[f64; 5]) -> StateSpace {
    outer_plant_with(&HippoParams::default(), rho)
}

/// G_out: states [N E D u v w], inputs [f theta psi], outputs [N E D], scheduling
/// rho = [theta, psi, u, v, w].
pub fn outer_plant_with(p: &HippoParams, rho: &[f64; 5]) -> StateSpace {
    let (theta, psi) = (rho[0], rho[1]);
    let vel = [rho[2], rho[3], rho[4]];
    let mt = p.m_total();
    let damp = p.damping();
    let mut a = DMatrix::zeros(6, 6);
    let mut b = DMatrix::zeros(6, 3);
    let r = rotation_taylor();
    for (i, row) in r.iter().enumerate() {
        for (j, poly) in row.iter().enumerate() {
            for &(c, pa, pb) in poly {
                let mono = c * powi(theta, pa) * powi(psi, pb);
                if pa + pb == 0 {
                    a[(i, 3 + j)] += mono;
                    continue;
                }
                let deg = f64::from(pa + pb);
                a[(i, 3 + j)] += 0.5 * mono;
                if pa > 0 {
                    let rest = c * powi(theta, pa - 1) * powi(psi, pb);
                    b[(i, 1)] += 0.5 * f64::from(pa) / deg * rest * vel[j];
                }
                if pb > 0 {
                    let rest = c * powi(theta, pa) * powi(psi, pb - 1);
                    b[(i, 2)] += 0.5 * f64::from(pb) / deg * rest * vel[j];
                }
            }
        }
    }
    // Surge, sway, heave: m_ii s' = -d_i |s| s (+ f on surge); |s| is the scheduled speed.
    for j in 0..3 {
        a[(3 + j, 3 + j)] = -damp[j] * vel[j].abs() / mt[j];
    }
    b[(3, 0)] = 1.0 / mt[0];
    StateSpace {
        a,
        b,
        c: position_output(),
        d: DMatrix::zeros(3, 3),
    }
}

/// G_in with the default (Table 1) parameters. rho = [theta, p, q, r].
pub fn inner_plant(rho: &[f64; 4]) -> StateSpace {
    inner_plant_with(&HippoParams::default(), rho)
}

/// G_in: states [phi theta psi p q r], inputs [tau_phi tau_theta tau_psi], outputs
/// [phi theta psi], scheduling rho = [theta, p, q, r].
pub fn inner_plant_with(p: &HippoParams, rho: &[f64; 4]) -> StateSpace {
    let (theta, pr, qr, rr) = (rho[0], rho[1], rho[2], rho[3]);
    let m = p.m_total();
    let damp = p.damping();
    let k = p.z_g_weight();
    let tan_t = theta + theta.powi(3) / 3.0;
    let sec_t = 1.0 + theta * theta / 2.0;
    let mut a = DMatrix::zeros(6, 6);
    // Kinematics, linear in phi with scheduled co-factors.
    a[(0, 0)] = tan_t * qr; // phi' += sin(phi) tan(theta) q ~ phi (tan theta q)
    a[(0, 3)] = 1.0;
    a[(0, 5)] = tan_t;
    a[(1, 0)] = -rr; // theta' += -sin(phi) r
    a[(1, 4)] = 1.0;
    a[(2, 0)] = sec_t * qr; // psi' += sin(phi) q / cos(theta)
    a[(2, 5)] = sec_t;
    // Restoring: K = -z_g W cos(theta) sin(phi) ~ -z_g W (1 - theta^2/2) phi,
    //            M = -z_g W sin(theta)          ~ -z_g W (1 - theta^2/6) theta.
    a[(3, 0)] = -k * (1.0 - theta * theta / 2.0) / m[3];
    a[(4, 1)] = -k * (1.0 - theta * theta / 6.0) / m[4];
    // Quadratic damping with the scheduled rate magnitude.
    a[(3, 3)] = -damp[3] * pr.abs() / m[3];
    a[(4, 4)] = -damp[4] * qr.abs() / m[4];
    a[(5, 5)] = -damp[5] * rr.abs() / m[5];
    // Coriolis: M22 omega' = -omega x (M22 omega) gives Euler's equations
    // m_p p' = (m_q - m_r) q r, m_q q' = (m_r - m_p) r p, m_r r' = (m_p - m_q) p q (the first is
    // zero for the symmetric Hippocampus, kept for other parameters); each product of two
    // scheduled states is split equally between them.
    let (mp, mq, mr) = (m[3], m[4], m[5]);
    a[(3, 4)] += 0.5 * (mq - mr) * rr / mp;
    a[(3, 5)] += 0.5 * (mq - mr) * qr / mp;
    a[(4, 3)] += 0.5 * (mr - mp) * rr / mq;
    a[(4, 5)] += 0.5 * (mr - mp) * pr / mq;
    a[(5, 3)] += 0.5 * (mp - mq) * qr / mr;
    a[(5, 4)] += 0.5 * (mp - mq) * pr / mr;
    let mut b = DMatrix::zeros(6, 3);
    for i in 0..3 {
        b[(3 + i, i)] = 1.0 / m[3 + i];
    }
    StateSpace {
        a,
        b,
        c: position_output(),
        d: DMatrix::zeros(3, 3),
    }
}

/// Scheduling of shoal's own outer loop, [`body_plant_with`]: the surge speed u [m/s].
pub const BODY_SCHEDULING: [&str; 1] = ["u"];

/// Design constants of the body-frame outer loop (shoal's own, not the paper's G_out).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodyLoopModel {
    /// Distance of the tracked point ahead of the centre of gravity along the body x axis [m].
    pub handle: f64,
    /// Speed [m/s] at which the quadratic sway and heave drag is linearised when the scheduled
    /// speed is below it: at zero speed the quadratic drag has zero slope, which would leave an
    /// undamped sway mode that no input reaches at u = 0 (and no stabilising controller).
    pub drag_speed_floor: f64,
    /// Decay rate [1/s] given to the path-relative attitude (see [`body_plant_with`]).
    pub leak: f64,
}

impl Default for BodyLoopModel {
    fn default() -> Self {
        Self {
            handle: 0.2,
            drag_speed_floor: 0.05,
            leak: 0.05,
        }
    }
}

/// shoal's outer (position) model in body axes, the plant of its own outer controller.
///
/// Why not G_out: the paper's G_out is written in the world frame with the heading psi as an
/// input and a scheduling variable. A vehicle that turns (the helix turns it through 2 pi every
/// 200 s) leaves any psi grid on which a two-term Taylor rotation and one Lyapunov pair are
/// usable (lpv-synth BENCH_NOTES: gamma 118 over psi in [-2, 2]). Here the loop regulates the
/// error of a *handle point* H = x + l R e1 (a distance l ahead of the centre of gravity) in
/// body axes, e_b = R^T (H_ref - H), with the body rates as inputs, and psi leaves the
/// scheduling. Its derivative is `e_b' = -omega x e_b + R^T H_ref' - (nu_1 + omega x l e1)`
/// with `omega x l e1 = (0, l r, -l q)`. Linearised around e_b = 0 on a path flown at surge
/// speed u0 along the reference velocity, `R^T H_ref' = (u0, 0, 0) - delta x (u0, 0, 0)` where
/// delta = (0, dtheta, dpsi) is the attitude of the body relative to the path; so
///
/// ```text
/// y' = (u, v + l r + u0 dpsi, w - l q - u0 dtheta)     y = -e_b (the handle relative to its ref)
/// m11 u' = f - d_u |u0| u
/// m22 v' = -m11 u0 r - d_v max(|v|, floor) v         (Coriolis of the turn, drag)
/// m33 w' =  m11 u0 q - d_w max(|w|, floor) w
/// dpsi' = r - leak dpsi,  dtheta' = q - leak dtheta
/// ```
///
/// States `[y_x y_y y_z u v w dpsi dtheta]`, inputs `[f q r]` (thrust [N], body pitch and yaw
/// rates [rad/s]), outputs `[y_x y_y y_z]`, scheduling rho = [u0] (the measured surge speed).
/// Both ways a turn moves the handle sideways are in the model: at once through the handle
/// (l r), and over time through the heading relative to the path (u0 dpsi), against the skid
/// of the Coriolis sway (m11/m22 = 0.6 of it). At u0 = 0 the path-relative attitude does not
/// reach the error (the modes dpsi, dtheta are then unobservable integrators, for which no
/// output-feedback controller exists): the small `leak` makes them stable there, and the
/// handle (l > 0) keeps every error direction actuated. The cross terms `m22 v r`, `m33 w q`
/// of the surge equation are second order and dropped; the attitude loop is assumed to realise
/// the commanded rates (its bandwidth is 100 times the outer one) with phi = 0.
pub fn body_plant_with(p: &HippoParams, model: &BodyLoopModel, u0: f64) -> StateSpace {
    let m = p.m_total();
    let damp = p.damping();
    let l = model.handle;
    let floor = model.drag_speed_floor;
    let mut a = DMatrix::zeros(8, 8);
    let mut b = DMatrix::zeros(8, 3);
    for i in 0..3 {
        a[(i, 3 + i)] = 1.0;
    }
    a[(1, 6)] = u0;
    a[(2, 7)] = -u0;
    b[(1, 2)] = l;
    b[(2, 1)] = -l;
    a[(3, 3)] = -damp[0] * u0.abs() / m[0];
    b[(3, 0)] = 1.0 / m[0];
    a[(4, 4)] = -damp[1] * floor / m[1];
    b[(4, 2)] = -m[0] * u0 / m[1];
    a[(5, 5)] = -damp[2] * floor / m[2];
    b[(5, 1)] = m[0] * u0 / m[2];
    a[(6, 6)] = -model.leak;
    b[(6, 2)] = 1.0;
    a[(7, 7)] = -model.leak;
    b[(7, 1)] = 1.0;
    let mut c = DMatrix::zeros(3, 8);
    for i in 0..3 {
        c[(i, i)] = 1.0;
    }
    StateSpace {
        a,
        b,
        c,
        d: DMatrix::zeros(3, 3),
    }
}

/// Both subsystems output their first three states (position, resp. Euler angles), the
/// quantities whose errors feed the controllers.
fn position_output() -> DMatrix<f64> {
    let mut c = DMatrix::zeros(3, 6);
    for i in 0..3 {
        c[(i, i)] = 1.0;
    }
    c
}

/// All grid points of a grid in row-major order (last axis fastest), the order of the
/// controller JSON's `points`.
pub fn grid_points(axes: &[&[f64]]) -> Vec<Vec<f64>> {
    let mut out = vec![Vec::new()];
    for axis in axes {
        let mut next = Vec::with_capacity(out.len() * axis.len());
        for prefix in &out {
            for &v in *axis {
                let mut p = prefix.clone();
                p.push(v);
                next.push(p);
            }
        }
        out = next;
    }
    out
}
