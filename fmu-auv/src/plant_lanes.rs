//! The Hippocampus plant of [`crate::plant`] for [`LANES`] vehicles at once, laid out
//! structure-of-arrays (row `k` = state component `k`, column `l` = vehicle lane `l`), so that
//! one vector instruction advances the same quantity of every vehicle.
//!
//! Each lane gives exactly the bits of [`Hippocampus::integrate`] for that lane's state, forces
//! and current: every arithmetic operation below is the scalar path's, in the scalar path's order
//! (including the order in which nalgebra 0.35 forms a matrix-vector product,
//! `y_i = (a_i0 x_0 + a_i1 x_1) + a_i2 x_2`, and its cross product), applied lane by lane. IEEE
//! addition, multiplication and division of one lane do not depend on the other lanes, and the
//! compiler may neither reassociate nor contract them (no fast-math in Rust), so vectorising
//! them keeps the bits. Sines and cosines stay one scalar `f64::sin_cos` call per lane, the
//! function the scalar path calls. A NaN in one lane stays in that lane.
//!
//! The hot loop is compiled for the x86-64 baseline and for AVX, picked at run time by
//! `multiversion` as in `crate::blend`; AVX holds one 4-lane row in one register. No FMA (a
//! fused multiply-add rounds once instead of twice and would change the bits).

use std::ops::{Add, Div, Mul, Neg, Sub};

use multiversion::multiversion;

use crate::plant::{Hippocampus, substeps};

/// Vehicles per call of [`integrate_lanes`]: four f64 fill one AVX register.
pub const LANES: usize = 4;

/// One quantity of every lane (the state is `[[f64; LANES]; 12]`, forces `[[f64; LANES]; 6]`,
/// currents `[[f64; LANES]; 3]`).
pub type Row = [f64; LANES];

/// Lane `l` of a structure-of-arrays block: component `k` of the result is `soa[k][l]`.
pub fn lane<const N: usize>(soa: &[Row; N], l: usize) -> [f64; N] {
    std::array::from_fn(|k| soa[k][l])
}

/// Writes `values` into lane `l` of a structure-of-arrays block (the inverse of [`lane`]).
pub fn set_lane<const N: usize>(soa: &mut [Row; N], l: usize, values: &[f64; N]) {
    for (row, v) in soa.iter_mut().zip(values) {
        row[l] = *v;
    }
}

/// A lane-wise value: its operators apply the scalar operation to each lane, nothing else (no
/// horizontal operation), which is what keeps every lane's bits those of the scalar code.
#[derive(Debug, Clone, Copy)]
struct L(Row);

impl L {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        Self([v; LANES])
    }

    #[inline(always)]
    fn abs(self) -> Self {
        Self(self.0.map(f64::abs))
    }

    /// `(sin, cos)` of every lane, by the scalar path's `f64::sin_cos`, one lane at a time.
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        let sc = self.0.map(f64::sin_cos);
        (Self(sc.map(|p| p.0)), Self(sc.map(|p| p.1)))
    }
}

macro_rules! lane_op {
    ($tr:ident, $f:ident, $op:tt, $assign:tt) => {
        impl $tr for L {
            type Output = L;
            #[inline(always)]
            fn $f(self, o: L) -> L {
                let mut r = self.0;
                for (r, o) in r.iter_mut().zip(o.0) {
                    *r $assign o;
                }
                L(r)
            }
        }
        impl $tr<f64> for L {
            type Output = L;
            #[inline(always)]
            fn $f(self, o: f64) -> L {
                let mut r = self.0;
                for r in r.iter_mut() {
                    *r $assign o;
                }
                L(r)
            }
        }
        impl $tr<L> for f64 {
            type Output = L;
            // The scalar stays the left operand, as in the scalar code (`-` and `/` need it).
            #[allow(clippy::assign_op_pattern)]
            #[inline(always)]
            fn $f(self, o: L) -> L {
                let mut r = o.0;
                for r in r.iter_mut() {
                    *r = self $op *r;
                }
                L(r)
            }
        }
    };
}
lane_op!(Add, add, +, +=);
lane_op!(Sub, sub, -, -=);
lane_op!(Mul, mul, *, *=);
lane_op!(Div, div, /, /=);

impl Neg for L {
    type Output = L;
    #[inline(always)]
    fn neg(self) -> L {
        L(self.0.map(|v| -v))
    }
}

type V3 = [L; 3];
type M3 = [[L; 3]; 3];

/// `a x`, summed as nalgebra's gemv does: column by column, `(a_i0 x_0 + a_i1 x_1) + a_i2 x_2`.
#[inline(always)]
fn mat_vec(a: &M3, x: &V3) -> V3 {
    let row = |i: usize| a[i][0] * x[0] + a[i][1] * x[1] + a[i][2] * x[2];
    [row(0), row(1), row(2)]
}

/// `a^T x`: nalgebra forms the transpose and then multiplies as [`mat_vec`].
#[inline(always)]
fn mat_t_vec(a: &M3, x: &V3) -> V3 {
    let col = |i: usize| a[0][i] * x[0] + a[1][i] * x[1] + a[2][i] * x[2];
    [col(0), col(1), col(2)]
}

/// `a x b` with nalgebra's `Vector3::cross` operation order.
#[inline(always)]
fn cross(a: &V3, b: &V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// [`crate::plant::coriolis_times`] of the diagonal `m` and `nu = [v; w]`.
#[inline(always)]
fn coriolis_times(m: &[f64; 6], v: &V3, w: &V3) -> [L; 6] {
    let m1v = [m[0] * v[0], m[1] * v[1], m[2] * v[2]];
    let m2w = [m[3] * w[0], m[4] * w[1], m[5] * w[2]];
    let top = cross(w, &m1v);
    let (b1, b2) = (cross(v, &m1v), cross(w, &m2w));
    [
        top[0],
        top[1],
        top[2],
        b1[0] + b2[0],
        b1[1] + b2[1],
        b1[2] + b2[2],
    ]
}

/// The plant's constants, taken from [`Hippocampus`] once per call.
struct Consts {
    m_a: [f64; 6],
    m_rb: [f64; 6],
    m_inv: [f64; 6],
    damping: [f64; 6],
    /// z_g W, as `Trig::restoring` computes it.
    z_g_weight: f64,
}

/// [`Hippocampus::derivative`] lane by lane.
#[inline(always)]
fn derivative(c: &Consts, x: &[L; 12], tau: &[L; 6], v_c: &V3) -> [L; 12] {
    let (sf, cf) = x[3].sin_cos();
    let (st, ct) = x[4].sin_cos();
    let (sp, cp) = x[5].sin_cos();
    // Trig::rotation, row by row.
    let r: M3 = [
        [cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
        [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
        [-st, ct * sf, ct * cf],
    ];
    // Trig::euler_rate. Its constant 0 entries stay multiplications: 0 * w is -0 for w < 0 and
    // NaN for an infinite w, and the scalar product computes it.
    let tt = st / ct;
    let (one, zero) = (L::splat(1.0), L::splat(0.0));
    let t: M3 = [
        [one, sf * tt, cf * tt],
        [zero, cf, -sf],
        [zero, sf / ct, cf / ct],
    ];
    let v = [x[6], x[7], x[8]];
    let w = [x[9], x[10], x[11]];

    let vc_b = mat_t_vec(&r, v_c);
    let nu_r = [
        x[6] - vc_b[0],
        x[7] - vc_b[1],
        x[8] - vc_b[2],
        x[9],
        x[10],
        x[11],
    ];
    let wxvc = cross(&w, &vc_b);
    let vc_dot = [-wxvc[0], -wxvc[1], -wxvc[2]];

    let c_rb = coriolis_times(&c.m_rb, &v, &w);
    let c_a = coriolis_times(&c.m_a, &[nu_r[0], nu_r[1], nu_r[2]], &w);
    let g = [
        zero,
        zero,
        zero,
        c.z_g_weight * ct * sf,
        c.z_g_weight * st,
        zero,
    ];

    let pos_dot = mat_vec(&r, &v);
    let ang_dot = mat_vec(&t, &w);
    let mut x_dot = [zero; 12];
    x_dot[..3].copy_from_slice(&pos_dot);
    x_dot[3..6].copy_from_slice(&ang_dot);
    for i in 0..6 {
        let d = c.damping[i] * nu_r[i].abs() * nu_r[i];
        // `+ 0.0` for the rotational rows, as the scalar path: it turns a -0 into +0.
        let ma_ncdot = if i < 3 { c.m_a[i] * vc_dot[i] } else { zero };
        x_dot[6 + i] = (tau[i] - c_rb[i] - c_a[i] - d - g[i] + ma_ncdot) * c.m_inv[i];
    }
    x_dot
}

/// `x + k s` for every component (nalgebra's `x + k * s`). A loop, not `array::from_fn`, which
/// LLVM left as a call to a function compiled for the baseline, not for AVX.
#[inline(always)]
fn axpy(x: &[L; 12], k: &[L; 12], s: f64) -> [L; 12] {
    let mut out = *x;
    for (o, k) in out.iter_mut().zip(k) {
        *o = *o + *k * s;
    }
    out
}

/// [`Hippocampus::rk4`] lane by lane.
#[inline(always)]
fn rk4(c: &Consts, x: &[L; 12], dt: f64, tau: &[L; 6], v_c: &V3) -> [L; 12] {
    let k1 = derivative(c, x, tau, v_c);
    let k2 = derivative(c, &axpy(x, &k1, 0.5 * dt), tau, v_c);
    let k3 = derivative(c, &axpy(x, &k2, 0.5 * dt), tau, v_c);
    let k4 = derivative(c, &axpy(x, &k3, dt), tau, v_c);
    let mut out = *x;
    for (i, o) in out.iter_mut().enumerate() {
        *o = *o + (k1[i] + (k2[i] + k3[i]) * 2.0 + k4[i]) * (dt / 6.0);
    }
    out
}

/// Integrates [`LANES`] vehicles of the plant `hippo` over `[0, h]` in RK4 sub-steps of at most
/// `max_sub` ([`substeps`], the same for every lane): `x[k][l]` is state component `k` (the
/// order of [`crate::plant::State`]) of vehicle `l`, `tau[k][l]` its generalised force
/// `[X Y Z K M N]` (body), `vc[k][l]` its NED current. Lane `l` of the result has the bits of
/// `hippo.integrate(&lane(x, l), h, max_sub, &lane(tau, l), &lane(vc, l))` (module docs).
#[multiversion(targets("x86_64+avx"))]
pub fn integrate_lanes(
    hippo: &Hippocampus,
    x: &mut [Row; 12],
    h: f64,
    max_sub: f64,
    tau: &[Row; 6],
    vc: &[Row; 3],
) {
    integrate_lanes_baseline(hippo, x, h, max_sub, tau, vc);
}

/// The body of [`integrate_lanes`], inlined into each version that it compiles.
#[inline(always)]
fn integrate_lanes_baseline(
    hippo: &Hippocampus,
    x: &mut [Row; 12],
    h: f64,
    max_sub: f64,
    tau: &[Row; 6],
    vc: &[Row; 3],
) {
    let c = Consts {
        m_a: hippo.m_a,
        m_rb: hippo.m_rb,
        m_inv: hippo.m_inv,
        damping: hippo.damping,
        z_g_weight: hippo.params.z_g_weight(),
    };
    let mut t = [L::splat(0.0); 6];
    for (t, tau) in t.iter_mut().zip(tau) {
        *t = L(*tau);
    }
    let tau = t;
    let vc = [L(vc[0]), L(vc[1]), L(vc[2])];
    let mut s = [L::splat(0.0); 12];
    for (s, x) in s.iter_mut().zip(x.iter()) {
        *s = L(*x);
    }
    for dt in substeps(h, max_sub) {
        s = rk4(&c, &s, dt, &tau, &vc);
    }
    for (x, s) in x.iter_mut().zip(s) {
        *x = s.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::HippoParams;
    use crate::plant::State;
    use nalgebra::{Vector3, Vector6};
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    type Integrator = fn(&Hippocampus, &mut [Row; 12], f64, f64, &[Row; 6], &[Row; 3]);

    /// The dispatched version (AVX on a CPU that has it) and the body compiled for the baseline.
    const VERSIONS: [(&str, Integrator); 2] = [
        ("dispatched", integrate_lanes),
        ("baseline", integrate_lanes_baseline),
    ];

    /// One lane through the scalar plant.
    fn scalar(
        p: &Hippocampus,
        x: &[Row; 12],
        h: f64,
        sub: f64,
        tau: &[Row; 6],
        vc: &[Row; 3],
        l: usize,
    ) -> [f64; 12] {
        let out = p.integrate(
            &State::from(lane(x, l)),
            h,
            sub,
            &Vector6::from(lane(tau, l)),
            &Vector3::from(lane(vc, l)),
        );
        std::array::from_fn(|k| out[k])
    }

    fn bits<const N: usize>(v: &[f64; N]) -> [u64; N] {
        v.map(f64::to_bits)
    }

    /// A random physical vehicle: anywhere within 50 m, any attitude (angles beyond +-pi, pitch
    /// anywhere but within 0.05 rad of +-pi/2, where the Euler rates blow up), speeds up to
    /// 3 m/s, rates up to 4 rad/s, thrust up to 6 N, torques up to 0.4 N m, currents up to
    /// 0.6 m/s.
    fn random_lanes(rng: &mut StdRng) -> ([Row; 12], [Row; 6], [Row; 3]) {
        let mut x = [[0.0; LANES]; 12];
        let mut tau = [[0.0; LANES]; 6];
        let mut vc = [[0.0; LANES]; 3];
        for l in 0..LANES {
            let theta = loop {
                let t: f64 = rng.random_range(-3.6..3.6);
                if (t.abs() - std::f64::consts::FRAC_PI_2).abs() > 0.05 {
                    break t;
                }
            };
            let s: [f64; 12] = [
                rng.random_range(-50.0..50.0),
                rng.random_range(-50.0..50.0),
                rng.random_range(-5.0..50.0),
                rng.random_range(-4.5..4.5),
                theta,
                rng.random_range(-7.0..7.0),
                rng.random_range(-3.0..3.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-4.0..4.0),
                rng.random_range(-4.0..4.0),
                rng.random_range(-4.0..4.0),
            ];
            set_lane(&mut x, l, &s);
            let f = [
                rng.random_range(-6.0..6.0),
                rng.random_range(-0.5..0.5),
                rng.random_range(-0.5..0.5),
                rng.random_range(-0.4..0.4),
                rng.random_range(-0.4..0.4),
                rng.random_range(-0.4..0.4),
            ];
            set_lane(&mut tau, l, &f);
            let c = [
                rng.random_range(-0.6..0.6),
                rng.random_range(-0.6..0.6),
                rng.random_range(-0.2..0.2),
            ];
            set_lane(&mut vc, l, &c);
        }
        (x, tau, vc)
    }

    fn plants() -> [Hippocampus; 2] {
        let heavy = HippoParams {
            m: 2.1,
            z_g: 0.03,
            ..HippoParams::default()
        };
        [HippoParams::default(), heavy].map(|p| Hippocampus::new(p).unwrap())
    }

    /// 0.0337 s and 0.0105 s are not multiples of the 1 ms sub-step (shortened last step),
    /// 0.0004 s is shorter than one, 0 s takes none.
    const STEPS: [f64; 6] = [0.01, 0.001, 0.0337, 0.0105, 0.0004, 0.0];

    #[test]
    fn every_lane_has_the_bits_of_the_scalar_plant() {
        let mut rng = StdRng::seed_from_u64(24);
        let mut compared = 0;
        for p in plants() {
            for _ in 0..150 {
                let (x0, tau, vc) = random_lanes(&mut rng);
                for h in STEPS {
                    let want: [[u64; 12]; LANES] = std::array::from_fn(|l| {
                        let s = scalar(&p, &x0, h, 1e-3, &tau, &vc, l);
                        assert!(s.iter().all(|v| v.is_finite()), "{s:?}");
                        bits(&s)
                    });
                    for (name, f) in VERSIONS {
                        let mut x = x0;
                        f(&p, &mut x, h, 1e-3, &tau, &vc);
                        for (l, want) in want.iter().enumerate() {
                            assert_eq!(
                                &bits(&lane(&x, l)),
                                want,
                                "{name}, h = {h} s, lane {l}: from {:?}, tau {:?}, v_c {:?}",
                                lane(&x0, l),
                                lane(&tau, l),
                                lane(&vc, l)
                            );
                        }
                        compared += 1;
                    }
                }
            }
        }
        assert_eq!(compared, 2 * 150 * STEPS.len() * VERSIONS.len());
        #[cfg(target_arch = "x86_64")]
        if !std::arch::is_x86_feature_detected!("avx") {
            eprintln!("this CPU has no AVX: the dispatched version is the baseline one");
        }
    }

    /// The lanes are independent: the same state in every lane gives the same result in every
    /// lane, and a lane moved elsewhere keeps its result.
    #[test]
    fn lanes_do_not_see_each_other() {
        let p = &plants()[0];
        let mut rng = StdRng::seed_from_u64(7);
        let (x0, tau, vc) = random_lanes(&mut rng);
        let mut x = x0;
        integrate_lanes(p, &mut x, 0.02, 1e-3, &tau, &vc);
        // Rotate the lanes by one: each vehicle's result moves with it.
        let rot = |a: Row| -> Row { std::array::from_fn(|l| a[(l + 1) % LANES]) };
        let mut y = x0.map(rot);
        integrate_lanes(p, &mut y, 0.02, 1e-3, &tau.map(rot), &vc.map(rot));
        for k in 0..12 {
            assert_eq!(bits(&y[k]), bits(&rot(x[k])), "component {k}");
        }
        // The lanes differ from each other, or this test would compare nothing.
        assert_ne!(bits(&lane(&x, 0)), bits(&lane(&x, 1)));
    }

    #[test]
    fn a_nan_lane_leaves_the_others_alone() {
        let p = &plants()[0];
        let mut rng = StdRng::seed_from_u64(11);
        for (what, k) in [("state", 4), ("state", 10), ("force", 3), ("current", 1)] {
            for bad in 0..LANES {
                let (mut x0, mut tau, mut vc) = random_lanes(&mut rng);
                match what {
                    "state" => x0[k][bad] = f64::NAN,
                    "force" => tau[k][bad] = f64::NAN,
                    _ => vc[k][bad] = f64::INFINITY,
                }
                for (name, f) in VERSIONS {
                    let mut x = x0;
                    f(p, &mut x, 0.0105, 1e-3, &tau, &vc);
                    for l in 0..LANES {
                        let got = lane(&x, l);
                        if l == bad {
                            assert!(!got.iter().all(|v| v.is_finite()), "{name}: {got:?}");
                        } else {
                            let want = scalar(p, &x0, 0.0105, 1e-3, &tau, &vc, l);
                            assert_eq!(bits(&got), bits(&want), "{name}, {what} {k}, lane {l}");
                        }
                    }
                }
            }
        }
    }

    /// Edge lanes: at rest (every force term an exact zero), with negative zeros (0 * -0 and
    /// -0 + 0 decide the sign of zero), upside down (theta = pi, phi = -pi) and at angles of
    /// hundreds of radians (another argument reduction in the sine).
    #[test]
    fn edge_lanes_have_the_bits_of_the_scalar_plant() {
        let p = &plants()[0];
        let lanes: [[f64; 12]; 8] = [
            [0.0; 12],
            [-0.0; 12],
            [
                1.0, -0.0, 2.0, -0.0, 0.0, -0.0, -0.0, 0.0, -0.0, 0.0, -0.0, -0.0,
            ],
            [
                0.0,
                0.0,
                0.0,
                -std::f64::consts::PI,
                std::f64::consts::PI,
                0.0,
                0.2,
                0.0,
                0.0,
                0.0,
                0.0,
                0.3,
            ],
            [
                0.0, 0.0, 0.0, 300.0, -250.5, 1234.5, 1.0, -0.5, 0.2, 2.0, -3.0, 1.5,
            ],
            [0.0, 0.0, 0.0, 0.0, 1.5, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0],
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -3.0, 0.0, 0.0, -4.0, 0.0, 0.0],
            [
                -1.0, 1.0, 0.0, 0.1, -0.1, 3.1, 0.0, -0.0, 0.0, 0.0, -0.0, 0.0,
            ],
        ];
        let forces = [[0.0; 6], [-0.0; 6], [2.0, 0.0, 0.0, -0.0, 0.01, 0.0]];
        let currents = [[0.0; 3], [-0.0; 3], [0.3, -0.0, 0.0]];
        let mut compared = 0;
        for group in lanes.chunks_exact(LANES) {
            for fi in 0..forces.len() {
                for ci in 0..currents.len() {
                    let mut x0 = [[0.0; LANES]; 12];
                    let (mut tau, mut vc) = ([[0.0; LANES]; 6], [[0.0; LANES]; 3]);
                    for (l, s) in group.iter().enumerate() {
                        set_lane(&mut x0, l, s);
                        // Each lane its own force and current of the lists.
                        set_lane(&mut tau, l, &forces[(fi + l) % forces.len()]);
                        set_lane(&mut vc, l, &currents[(ci + l) % currents.len()]);
                    }
                    for h in STEPS {
                        for (name, integrate) in VERSIONS {
                            let mut x = x0;
                            integrate(p, &mut x, h, 1e-3, &tau, &vc);
                            for l in 0..LANES {
                                let want = scalar(p, &x0, h, 1e-3, &tau, &vc, l);
                                assert_eq!(
                                    bits(&lane(&x, l)),
                                    bits(&want),
                                    "{name}, h = {h} s, lane {l} from {:?}",
                                    lane(&x0, l)
                                );
                                compared += 1;
                            }
                        }
                    }
                }
            }
        }
        assert_eq!(compared, 2 * 9 * STEPS.len() * VERSIONS.len() * LANES);
    }

    #[test]
    fn lane_and_set_lane_are_inverse() {
        let mut soa = [[0.0; LANES]; 3];
        set_lane(&mut soa, 2, &[1.0, 2.0, 3.0]);
        assert_eq!(
            soa,
            [
                [0.0, 0.0, 1.0, 0.0],
                [0.0, 0.0, 2.0, 0.0],
                [0.0, 0.0, 3.0, 0.0]
            ]
        );
        assert_eq!(lane(&soa, 2), [1.0, 2.0, 3.0]);
        assert_eq!(lane(&soa, 0), [0.0; 3]);
    }
}
