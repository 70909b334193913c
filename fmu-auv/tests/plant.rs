//! Invariants of the 6-DOF plant (issue 3, "plant invariants").

use fmu_auv::params::HippoParams;
use fmu_auv::plant::{
    Hippocampus, coriolis_matrix, coriolis_times, euler_rate_matrix, rotation, skew, state,
};
use fmu_auv::vehicle::{ControlMode, ControllerSet, Inputs, Vehicle, VehicleConfig};
use nalgebra::{Matrix3, Vector3, Vector4, Vector6};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn plant() -> Hippocampus {
    Hippocampus::new(HippoParams::default()).unwrap()
}

const ZERO6: Vector6<f64> = Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
const ZERO3: Vector3<f64> = Vector3::new(0.0, 0.0, 0.0);

fn external(euler0: [f64; 3]) -> Vehicle {
    let cfg = VehicleConfig {
        control: ControlMode::External,
        euler0,
        ..Default::default()
    };
    Vehicle::new(cfg, &ControllerSet::default(), 0.0).unwrap()
}

#[test]
fn rest_stays_at_rest() {
    let p = plant();
    for (pos, psi) in [
        ([0.0, 0.0, 0.0], 0.0),
        ([3.0, -2.0, 5.0], 1.3),
        ([-7.0, 1.0, 0.5], -2.9),
    ] {
        let x0 = state(pos, [0.0, 0.0, psi], [0.0; 6]);
        let x = p.integrate(&x0, 60.0, 1e-3, &ZERO6, &ZERO3);
        // At rest every force term is exactly zero (sin 0 = 0), so not even rounding may move it.
        assert_eq!(x, x0, "vehicle at rest at {pos:?}, psi = {psi} moved");
    }
}

#[test]
fn coriolis_is_skew_symmetric_and_matches_fast_path() {
    let mut rng = StdRng::seed_from_u64(1);
    let m = plant().m_total();
    for _ in 0..200 {
        let nu = Vector6::from_fn(|_, _| rng.random_range(-2.0..2.0));
        let c = coriolis_matrix(&m, &nu);
        assert_eq!(c + c.transpose(), nalgebra::Matrix6::zeros());
        // Skew symmetry means C does no work: nu^T C nu = 0.
        assert!(nu.dot(&(c * nu)).abs() < 1e-12);
        let fast = coriolis_times(&m, &nu);
        assert!((c * nu - fast).norm() < 1e-12 * (1.0 + fast.norm()));
    }
}

#[test]
fn rotation_is_orthonormal_zyx_and_consistent_with_t() {
    let mut rng = StdRng::seed_from_u64(2);
    let rx = |a: f64| Matrix3::new(1.0, 0.0, 0.0, 0.0, a.cos(), -a.sin(), 0.0, a.sin(), a.cos());
    let ry = |a: f64| Matrix3::new(a.cos(), 0.0, a.sin(), 0.0, 1.0, 0.0, -a.sin(), 0.0, a.cos());
    let rz = |a: f64| Matrix3::new(a.cos(), -a.sin(), 0.0, a.sin(), a.cos(), 0.0, 0.0, 0.0, 1.0);
    let mut worst_orth: f64 = 0.0;
    for _ in 0..500 {
        let (f, t, s) = (
            rng.random_range(-3.0..3.0),
            rng.random_range(-1.4..1.4),
            rng.random_range(-3.0..3.0),
        );
        let r = rotation(f, t, s);
        worst_orth = worst_orth.max((r.transpose() * r - Matrix3::identity()).norm());
        assert!((r.determinant() - 1.0).abs() < 1e-13);
        assert!((r - rz(s) * ry(t) * rx(f)).norm() < 1e-14);
        // Kinematic consistency of T with R: if eta2' = T omega then R' = R S(omega).
        let w = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let rate = euler_rate_matrix(f, t) * w;
        let h = 1e-6;
        let rp = rotation(f + h * rate.x, t + h * rate.y, s + h * rate.z);
        let rm = rotation(f - h * rate.x, t - h * rate.y, s - h * rate.z);
        let r_dot = (rp - rm) / (2.0 * h);
        assert!((r_dot - r * skew(&w)).norm() < 1e-7 * (1.0 + rate.norm()));
    }
    assert!(worst_orth < 1e-14, "R^T R - I = {worst_orth}");
}

#[test]
fn zero_input_energy_never_increases() {
    let p = plant();
    let mut rng = StdRng::seed_from_u64(3);
    for trial in 0..5 {
        let mut x = state(
            [0.0; 3],
            [
                rng.random_range(-0.8..0.8),
                rng.random_range(-0.8..0.8),
                rng.random_range(-3.0..3.0),
            ],
            std::array::from_fn(|i| rng.random_range(-1.0..1.0) * if i < 3 { 0.8 } else { 3.0 }),
        );
        let e0 = p.energy(&x);
        let mut e_prev = e0;
        for k in 0..20_000 {
            x = p.rk4(&x, 1e-3, &ZERO6, &ZERO3);
            let e = p.energy(&x);
            assert!(
                e <= e_prev + 1e-13 * e0,
                "trial {trial}: energy rose from {e_prev} to {e} at step {k}"
            );
            e_prev = e;
        }
        // Dissipation is real, not just "non-increase": at least 90 % gone after 20 s.
        assert!(
            e_prev < 0.1 * e0,
            "trial {trial}: E(20 s) = {e_prev}, E(0) = {e0}"
        );
    }
}

#[test]
fn roll_offset_decays_like_quadratic_damping_predicts() {
    let p = plant();
    let hp = HippoParams::default();
    let m = p.m_total();
    let a0 = 0.3;
    let mut x = state([0.0; 3], [a0, 0.0, 0.0], [0.0; 6]);
    // Envelope of a lightly, quadratically damped oscillator by energy averaging:
    // dA/dt = -(4 / 3 pi) (d/m) omega_n A^2, so A(t) = A0 / (1 + kappa A0 t).
    let omega_n = (hp.z_g_weight() / m[3]).sqrt();
    let kappa = 4.0 / (3.0 * std::f64::consts::PI) * hp.damping()[3] / m[3] * omega_n;
    let dt = 1e-3;
    let mut peak_in_window: f64 = 0.0;
    let mut envelope = Vec::new();
    for k in 1..=60_000 {
        x = p.rk4(&x, dt, &ZERO6, &ZERO3);
        peak_in_window = peak_in_window.max(x[3].abs());
        if k % 5000 == 0 {
            envelope.push((k as f64 * dt, peak_in_window));
            peak_in_window = 0.0;
        }
        // Pure roll is an invariant subspace of the symmetric vehicle.
        assert!(x[4].abs() < 1e-12 && x[5].abs() < 1e-12);
    }
    for w in envelope.windows(2) {
        assert!(w[1].1 < w[0].1, "envelope not decreasing: {envelope:?}");
    }
    let (t_end, a_end) = *envelope.last().unwrap();
    let predicted = a0 / (1.0 + kappa * a0 * (t_end - 2.5));
    assert!(a_end < 0.01, "roll amplitude after 60 s: {a_end}");
    assert!(
        (a_end / predicted - 1.0).abs() < 0.1,
        "amplitude {a_end} vs averaged prediction {predicted}"
    );
    eprintln!("roll envelope {envelope:?}, predicted final {predicted}");
}

#[test]
fn constant_thrust_gives_terminal_surge_speed() {
    let hp = HippoParams::default();
    let m11 = hp.m - hp.x_udot;
    for f in [0.5, 2.0, 6.0] {
        let mut v = external([0.0; 3]);
        let inp = Inputs {
            f_cmd: f,
            ..Default::default()
        };
        let big_u = (f / 4.56f64).sqrt();
        // Closed form of m u' = f - d u^2 from rest: u = U tanh(t sqrt(f d) / m).
        let tc = m11 / (f * 4.56f64).sqrt();
        for k in 1..=30 {
            v.step(0.5, &inp);
            let t = 0.5 * k as f64;
            let u = v.outputs().nu[0];
            assert!(
                (u - big_u * (t / tc).tanh()).abs() < 1e-9,
                "f = {f}, t = {t}: u = {u}"
            );
        }
        let out = v.outputs();
        assert!(
            (out.nu[0] - big_u).abs() < 1e-6,
            "terminal surge {} vs {big_u}",
            out.nu[0]
        );
        assert!(
            (out.f - f).abs() < 1e-15,
            "below the limit the thrust is applied unchanged"
        );
    }
}

#[test]
fn rotor_saturation_clamps_each_rotor_and_recomputes_u() {
    let p = plant();
    let hp = HippoParams::default();
    // Thrust beyond 4 x 2.35 N: every rotor clamps, f = 9.4 N.
    let (u, a) = p.actuate(12.0, &[0.0; 3]);
    assert!(a.saturated);
    assert!((u[0] - 4.0 * hp.rotor_max).abs() < 1e-12);
    // A yaw torque with thrust: rotors 1, 4 push harder; clamping changes f and tau_psi together.
    let (u, a) = p.actuate(8.0, &[0.0, 0.0, 0.1]);
    assert!(a.saturated);
    let w = a.rotors;
    assert!(w.iter().all(|x| x.abs() <= hp.rotor_max));
    assert_eq!(Vector4::new(u[0], u[3], u[4], u[5]), p.allocation.q * w);
    assert!(u[0] < 8.0 && u[5] < 0.1);
    // Q^-1 is the inverse of Q.
    assert!((p.allocation.q * p.allocation.q_inv - nalgebra::Matrix4::identity()).norm() < 1e-12);
    // Terminal speed with a saturated thrust command.
    let mut v = external([0.0; 3]);
    let inp = Inputs {
        f_cmd: 20.0,
        ..Default::default()
    };
    for _ in 0..30 {
        v.step(1.0, &inp);
    }
    assert!((v.outputs().nu[0] - (9.4f64 / 4.56).sqrt()).abs() < 1e-6);
}

#[test]
fn current_carries_an_uncontrolled_vehicle() {
    let hp = HippoParams::default();
    let m11 = hp.m - hp.x_udot;
    let d = 4.56;
    let c = 0.2;
    let mut v = external([0.0; 3]);
    let inp = Inputs {
        current: [c, 0.0, 0.0],
        ..Default::default()
    };
    // Relative surge u_r = u - c obeys m u_r' = -d |u_r| u_r from u_r(0) = -c:
    // u_r = -c / (1 + k t), k = d c / m, and N(t) = c t - (m / d) ln(1 + k t).
    let k = d * c / m11;
    for step in 1..=300 {
        v.step(1.0, &inp);
        let t = step as f64;
        let o = v.outputs();
        let u_expect = c - c / (1.0 + k * t);
        let n_expect = c * t - m11 / d * (1.0 + k * t).ln();
        assert!((o.v[0] - u_expect).abs() < 1e-9, "t = {t}: vN = {}", o.v[0]);
        assert!((o.x[0] - n_expect).abs() < 1e-8, "t = {t}: N = {}", o.x[0]);
        assert!(o.x[1].abs() < 1e-15 && o.x[2].abs() < 1e-15);
    }
    let vn = v.outputs().v[0];
    assert!(
        (vn - c).abs() < 2e-3,
        "after 300 s the vehicle moves at {vn} m/s"
    );

    // Oblique to the body axes, with unequal surge/sway damping and a Munk moment, the vehicle
    // still ends up moving with the water.
    let mut v = external([0.0, 0.0, 0.7]);
    for _ in 0..600 {
        v.step(1.0, &inp);
    }
    let o = v.outputs();
    let dv = ((o.v[0] - c).powi(2) + o.v[1].powi(2) + o.v[2].powi(2)).sqrt();
    assert!(dv < 5e-3, "oblique: inertial velocity {:?}", o.v);
}

#[test]
fn communication_step_does_not_change_the_trajectory() {
    // Sub-steps end exactly on communication points, so a path sampled at 1 ms and at odd steps
    // (0.37 s, not a multiple of the sub-step) agrees to rounding.
    let inp = Inputs {
        f_cmd: 1.5,
        tau_cmd: [0.002, -0.01, 0.004],
        current: [0.05, -0.1, 0.0],
        ..Default::default()
    };
    let mut a = external([0.1, -0.2, 0.3]);
    let mut b = external([0.1, -0.2, 0.3]);
    for _ in 0..3700 {
        a.step(1e-3, &inp);
    }
    for _ in 0..10 {
        b.step(0.37, &inp);
    }
    let (oa, ob) = (a.outputs(), b.outputs());
    assert!((a.time() - b.time()).abs() < 1e-12);
    for i in 0..3 {
        assert!(
            (oa.x[i] - ob.x[i]).abs() < 1e-10,
            "{:?} vs {:?}",
            oa.x,
            ob.x
        );
        assert!((oa.euler[i] - ob.euler[i]).abs() < 1e-10);
    }
}

#[test]
fn invalid_parameters_are_refused_by_name() {
    let bad = HippoParams {
        ix: -0.00241,
        ..Default::default()
    };
    let err = Hippocampus::new(bad).unwrap_err().to_string();
    assert!(err.contains("Ix"), "{err}");
    let bad = HippoParams {
        x_uu: 4.56,
        ..Default::default()
    };
    let err = Hippocampus::new(bad).unwrap_err().to_string();
    assert!(err.contains("X_uu"), "{err}");
}
