//! The nonlinear 6-DOF Hippocampus plant, paper eq. (6), in Fossen's (2011) matrix form
//!
//! ```text
//! eta' = J(eta) nu,                     J = blkdiag(R(phi,theta,psi), T(phi,theta))   (ZYX Euler)
//! M_RB nu' + C_RB(nu) nu + M_A nu_r' + C_A(nu_r) nu_r + D(nu_r) nu_r + g(eta) = tau
//! ```
//!
//! with `nu_r = nu - nu_c` the velocity relative to the water, `nu_c = [R^T v_c; 0]` the body-frame
//! ocean current for a current `v_c` given in NED. This is Fossen's relative-velocity formulation
//! (Fossen 2011, §10.3): rigid-body inertia and Coriolis act on the absolute velocity, added mass
//! and damping on the relative one. For a current that is constant in NED (the FMU holds its
//! input over a communication step) `v_c' = 0`, so `nu_c' = [-S(omega) R^T v_c; 0]` (from
//! R' = R S(omega)); that term appears as `+ M_A nu_c'` on the right-hand side. The state keeps the
//! absolute `nu` so that `eta' = J nu` carries the vehicle with the water.
//!
//! Coriolis uses the diagonal-M form of Fossen Thm 3.2 (docs/design.md §4),
//! `C(nu) = [[0, -S(M11 nu1)], [-S(M11 nu1), -S(M22 nu2)]]`, applied separately to M_RB with nu
//! and to M_A with nu_r.

use nalgebra::{Matrix3, Matrix4, Matrix6, SVector, Vector3, Vector4, Vector6};

use crate::params::HippoParams;

/// Wraps an angle to (-pi, pi].
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::PI;
    let w = a.rem_euclid(2.0 * PI);
    if w > PI { w - 2.0 * PI } else { w }
}

/// Plant state: eta = [N E D phi theta psi], nu = [u v w p q r] (absolute body velocity).
pub type State = SVector<f64, 12>;

/// Skew-symmetric cross-product matrix: S(a) b = a x b.
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// Body-to-NED rotation R(phi, theta, psi) = Rz(psi) Ry(theta) Rx(phi) (Fossen eq. 2.18).
pub fn rotation(phi: f64, theta: f64, psi: f64) -> Matrix3<f64> {
    Trig::of(phi, theta, psi).rotation()
}

/// Sines and cosines of the Euler angles, taken once for everything that needs them (the
/// rotation, the Euler-rate matrix and the restoring forces took eight trigonometric calls per
/// right-hand side, four right-hand sides per RK4 step).
#[derive(Debug, Clone, Copy)]
struct Trig {
    /// sin of (phi, theta, psi).
    s: [f64; 3],
    /// cos of (phi, theta, psi).
    c: [f64; 3],
}

impl Trig {
    fn of(phi: f64, theta: f64, psi: f64) -> Self {
        let [(sf, cf), (st, ct), (sp, cp)] = [phi, theta, psi].map(f64::sin_cos);
        Self {
            s: [sf, st, sp],
            c: [cf, ct, cp],
        }
    }

    fn rotation(&self) -> Matrix3<f64> {
        let ([sf, st, sp], [cf, ct, cp]) = (self.s, self.c);
        Matrix3::new(
            cp * ct,
            -sp * cf + cp * st * sf,
            sp * sf + cp * cf * st,
            sp * ct,
            cp * cf + sf * st * sp,
            -cp * sf + st * sp * cf,
            -st,
            ct * sf,
            ct * cf,
        )
    }

    fn euler_rate(&self) -> Matrix3<f64> {
        let ([sf, st, _], [cf, ct, _]) = (self.s, self.c);
        let tt = st / ct;
        Matrix3::new(1.0, sf * tt, cf * tt, 0.0, cf, -sf, 0.0, sf / ct, cf / ct)
    }

    fn restoring(&self, p: &HippoParams) -> Vector6<f64> {
        let k = p.z_g_weight();
        let ([sf, st, _], [_, ct, _]) = (self.s, self.c);
        Vector6::new(0.0, 0.0, 0.0, k * ct * sf, k * st, 0.0)
    }
}

/// Euler-rate transformation T(phi, theta): [phi' theta' psi'] = T omega (Fossen eq. 2.28).
/// Singular at theta = +-pi/2, as any ZYX parametrisation.
pub fn euler_rate_matrix(phi: f64, theta: f64) -> Matrix3<f64> {
    Trig::of(phi, theta, 0.0).euler_rate()
}

/// The Coriolis-centripetal matrix of docs/design.md §4 for a diagonal inertia `m`. Skew-symmetric for
/// every nu, which is what makes the unforced vehicle dissipative.
pub fn coriolis_matrix(m: &[f64; 6], nu: &Vector6<f64>) -> Matrix6<f64> {
    let m1nu1 = Vector3::new(m[0] * nu[0], m[1] * nu[1], m[2] * nu[2]);
    let m2nu2 = Vector3::new(m[3] * nu[3], m[4] * nu[4], m[5] * nu[5]);
    let s1 = -skew(&m1nu1);
    let s2 = -skew(&m2nu2);
    let mut c = Matrix6::zeros();
    c.fixed_view_mut::<3, 3>(0, 3).copy_from(&s1);
    c.fixed_view_mut::<3, 3>(3, 0).copy_from(&s1);
    c.fixed_view_mut::<3, 3>(3, 3).copy_from(&s2);
    c
}

/// `coriolis_matrix(m, nu) * nu` without forming the matrix (the hot path):
/// top = omega x (M11 v), bottom = v x (M11 v) + omega x (M22 omega).
#[inline]
pub fn coriolis_times(m: &[f64; 6], nu: &Vector6<f64>) -> Vector6<f64> {
    let v = Vector3::new(nu[0], nu[1], nu[2]);
    let w = Vector3::new(nu[3], nu[4], nu[5]);
    let m1v = Vector3::new(m[0] * v.x, m[1] * v.y, m[2] * v.z);
    let m2w = Vector3::new(m[3] * w.x, m[4] * w.y, m[5] * w.z);
    let top = w.cross(&m1v);
    let bottom = v.cross(&m1v) + w.cross(&m2w);
    Vector6::new(top.x, top.y, top.z, bottom.x, bottom.y, bottom.z)
}

/// Restoring forces and moments g(eta) of docs/design.md §4 (W = B, buoyancy z_g above the CG).
#[inline]
pub fn restoring(p: &HippoParams, phi: f64, theta: f64) -> Vector6<f64> {
    Trig::of(phi, theta, 0.0).restoring(p)
}

/// Potential of g: V = z_g W (1 - cos(theta) cos(phi)). One checks g_2 = T^T dV/d(eta_2), so that
/// kinetic plus this potential is the mechanical energy whose rate is nu^T tau - nu^T D nu.
pub fn restoring_potential(p: &HippoParams, phi: f64, theta: f64) -> f64 {
    p.z_g_weight() * (1.0 - theta.cos() * phi.cos())
}

/// Four-rotor allocation u = Q w, u = [f tau_phi tau_theta tau_psi], w = rotor thrusts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Allocation {
    /// Q, rotor thrusts [N] to u: f is their sum, tau_phi their drag torques (Cd), tau_theta
    /// and tau_psi their lever arm (h).
    pub q: Matrix4<f64>,
    /// Q^-1, in closed form (see [`Allocation::new`]).
    pub q_inv: Matrix4<f64>,
    /// Thrust limit [N] of each rotor.
    pub rotor_max: f64,
}

/// Result of allocating a commanded generalised force to the rotors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Allocated {
    /// The generalised force actually applied, Q w_sat.
    pub applied: Vector4<f64>,
    /// The rotor thrusts after saturation.
    pub rotors: Vector4<f64>,
    /// Whether any rotor was clamped.
    pub saturated: bool,
}

impl Allocation {
    /// The allocation of rotor arm `h` [m] and torque coefficient `Cd` [m] of `p`.
    pub fn new(p: &HippoParams) -> Self {
        let (h, cd) = (p.arm, p.c_d);
        #[rustfmt::skip]
        let q = Matrix4::new(
            1.0, 1.0, 1.0, 1.0,
            -cd, cd, -cd, cd,
            -h, -h, h, h,
            h, -h, -h, h,
        );
        // Rows of the sign pattern are orthogonal with norm^2 = 4, so Q^-1 = S^T / 4 diag(1, 1/Cd,
        // 1/h, 1/h) in closed form: no numerical inversion, exact to rounding for any h, Cd > 0.
        #[rustfmt::skip]
        let s_t = Matrix4::new(
            1.0, -1.0, -1.0, 1.0,
            1.0, 1.0, -1.0, -1.0,
            1.0, -1.0, 1.0, -1.0,
            1.0, 1.0, 1.0, 1.0,
        );
        let q_inv =
            s_t * Matrix4::from_diagonal(&Vector4::new(0.25, 0.25 / cd, 0.25 / h, 0.25 / h));
        Self {
            q,
            q_inv,
            rotor_max: p.rotor_max,
        }
    }

    /// w = Q^-1 u, clamp every rotor to [-rotor_max, rotor_max], recompute u = Q w. Clamping per
    /// rotor (not scaling the whole vector) is what the hardware does: each ESC saturates alone.
    pub fn allocate(&self, u: &Vector4<f64>) -> Allocated {
        let w = self.q_inv * u;
        let lim = self.rotor_max;
        let rotors = w.map(|x| x.clamp(-lim, lim));
        let saturated = rotors != w;
        Allocated {
            applied: if saturated { self.q * rotors } else { *u },
            rotors,
            saturated,
        }
    }
}

/// The plant with its parameters and the derived diagonals of the hot path.
#[derive(Debug, Clone, PartialEq)]
pub struct Hippocampus {
    /// The parameters (Table 1), validated.
    pub params: HippoParams,
    // pub(crate): crate::plant_lanes steps several vehicles with the same diagonals.
    pub(crate) m_rb: [f64; 6],
    pub(crate) m_a: [f64; 6],
    pub(crate) m_inv: [f64; 6],
    pub(crate) damping: [f64; 6],
    /// The rotor allocation of these parameters.
    pub allocation: Allocation,
}

impl Hippocampus {
    /// Validates `params` and precomputes the inertia, inverse-inertia and damping diagonals.
    pub fn new(params: HippoParams) -> Result<Self, crate::AuvError> {
        params.validate()?;
        let m = params.m_total();
        Ok(Self {
            params,
            m_rb: params.m_rb(),
            m_a: params.m_a(),
            m_inv: std::array::from_fn(|i| 1.0 / m[i]),
            damping: params.damping(),
            allocation: Allocation::new(&params),
        })
    }

    /// Diagonal of M = M_RB + M_A.
    pub fn m_total(&self) -> [f64; 6] {
        std::array::from_fn(|i| self.m_rb[i] + self.m_a[i])
    }

    /// State derivative for generalised force `tau` = [X Y Z K M N] (body) and NED current `v_c`.
    #[inline]
    pub fn derivative(&self, x: &State, tau: &Vector6<f64>, v_c: &Vector3<f64>) -> State {
        let trig = Trig::of(x[3], x[4], x[5]);
        let r = trig.rotation();
        let t = trig.euler_rate();
        let nu = Vector6::new(x[6], x[7], x[8], x[9], x[10], x[11]);
        let v = Vector3::new(x[6], x[7], x[8]);
        let w = Vector3::new(x[9], x[10], x[11]);

        let vc_b = r.transpose() * v_c;
        let nu_r = Vector6::new(
            nu[0] - vc_b.x,
            nu[1] - vc_b.y,
            nu[2] - vc_b.z,
            nu[3],
            nu[4],
            nu[5],
        );
        // nu_c' = -S(omega) R^T v_c for a current constant in NED.
        let vc_dot = -w.cross(&vc_b);

        let c_rb = coriolis_times(&self.m_rb, &nu);
        let c_a = coriolis_times(&self.m_a, &nu_r);
        let g = trig.restoring(&self.params);

        let mut x_dot = State::zeros();
        let pos_dot = r * v;
        let ang_dot = t * w;
        x_dot[0] = pos_dot.x;
        x_dot[1] = pos_dot.y;
        x_dot[2] = pos_dot.z;
        x_dot[3] = ang_dot.x;
        x_dot[4] = ang_dot.y;
        x_dot[5] = ang_dot.z;
        for i in 0..6 {
            let d = self.damping[i] * nu_r[i].abs() * nu_r[i];
            let ma_ncdot = if i < 3 { self.m_a[i] * vc_dot[i] } else { 0.0 };
            x_dot[6 + i] = (tau[i] - c_rb[i] - c_a[i] - d - g[i] + ma_ncdot) * self.m_inv[i];
        }
        x_dot
    }

    /// One classical RK4 step of length `dt` with `tau` and `v_c` held (zero-order hold).
    #[inline]
    pub fn rk4(&self, x: &State, dt: f64, tau: &Vector6<f64>, v_c: &Vector3<f64>) -> State {
        let k1 = self.derivative(x, tau, v_c);
        let k2 = self.derivative(&(x + k1 * (0.5 * dt)), tau, v_c);
        let k3 = self.derivative(&(x + k2 * (0.5 * dt)), tau, v_c);
        let k4 = self.derivative(&(x + k3 * dt), tau, v_c);
        x + (k1 + (k2 + k3) * 2.0 + k4) * (dt / 6.0)
    }

    /// Integrates over `[0, h]` in RK4 sub-steps of at most `max_sub`; the last one is shortened so
    /// that the interval ends exactly on `h` (any communication step works).
    pub fn integrate(
        &self,
        x: &State,
        h: f64,
        max_sub: f64,
        tau: &Vector6<f64>,
        v_c: &Vector3<f64>,
    ) -> State {
        let mut x = *x;
        for dt in substeps(h, max_sub) {
            x = self.rk4(&x, dt, tau, v_c);
        }
        x
    }

    /// Mechanical energy: kinetic 1/2 nu^T M nu (absolute velocity; meaningful without current)
    /// plus the restoring potential.
    pub fn energy(&self, x: &State) -> f64 {
        let m = self.m_total();
        let kin: f64 = (0..6).map(|i| 0.5 * m[i] * x[6 + i] * x[6 + i]).sum();
        kin + restoring_potential(&self.params, x[3], x[4])
    }

    /// Generalised force [f 0 0 tau_phi tau_theta tau_psi] actually applied for the commanded
    /// [f tau_phi tau_theta tau_psi], after allocation and rotor saturation.
    pub fn actuate(&self, f: f64, tau: &[f64; 3]) -> (Vector6<f64>, Allocated) {
        let a = self
            .allocation
            .allocate(&Vector4::new(f, tau[0], tau[1], tau[2]));
        let u = a.applied;
        (Vector6::new(u[0], 0.0, 0.0, u[1], u[2], u[3]), a)
    }
}

/// Splits `[0, h]` into sub-steps of at most `max_sub`, the last one shortened. A remainder below
/// 1e-9 of a sub-step (rounding of h / max_sub) is folded into the previous sub-step instead of
/// producing a uselessly tiny RK4 step.
pub fn substeps(h: f64, max_sub: f64) -> impl Iterator<Item = f64> {
    debug_assert!(max_sub > 0.0);
    let mut left = h.max(0.0);
    std::iter::from_fn(move || {
        if left <= 0.0 {
            return None;
        }
        let dt = if left <= max_sub * (1.0 + 1e-9) {
            left
        } else {
            max_sub
        };
        left = if dt == left { 0.0 } else { left - dt };
        Some(dt)
    })
}

/// Builds a state from position, Euler angles and body velocity.
pub fn state(pos: [f64; 3], euler: [f64; 3], nu: [f64; 6]) -> State {
    let mut x = State::zeros();
    for i in 0..3 {
        x[i] = pos[i];
        x[3 + i] = euler[i];
    }
    for i in 0..6 {
        x[6 + i] = nu[i];
    }
    x
}
