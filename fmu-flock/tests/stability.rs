//! The sampled-loop check: its Jacobians against the analytic consensus and friction terms, its
//! linear map against a nonlinear co-simulation of a small perturbation, and its verdicts
//! against what the runs show (issue 11).

mod common;

use common::quadratic_3d;
use fmu_flock::network::Coupling;
use fmu_flock::stability::{VehicleLoop, equilibrium, jacobians, loop_matrix, sampled_loop};
use fmu_flock::{Dynamics, FieldSample, Measured, Network, Params};

fn start(seed: u64) -> Vec<[f64; 3]> {
    let mut rng = common::rng(seed);
    common::uniform_box(&mut rng, 20, [-20.0, -20.0, -10.0], [20.0, 20.0, 10.0])
}

fn field(x: &[f64; 3]) -> FieldSample {
    quadratic_3d(x)
}

/// The shipped 3D scenario's flock: the paper's filter with tethers beyond a 1 m dead zone.
fn scenario_3d() -> Params {
    Params {
        coupling: Coupling::Reference,
        tether_q: 0.2,
        tether_p: 2.0,
        delta: 1.0,
        ..Params::default()
    }
}

const PAPER_LOOP: VehicleLoop = VehicleLoop { wb: 1.0, zeta: 0.7 };

#[test]
fn the_verdicts_match_the_runs() {
    // The paper's 1 rad/s outer loop: eq. (9) is unstable (its references boiled at the speed
    // limit), the reference coupling stable (the runs settle), with either ordering.
    for gs in [false, true] {
        let s = sampled_loop(&scenario_3d(), &start(1), &field, 0.1, [PAPER_LOOP; 3], gs).unwrap();
        eprintln!(
            "3D scenario, wb = 1 rad/s, {}: measured rho {:.4}, reference rho {:.4} (equilibrium |p| {:.1e} m/s)",
            s.ordering,
            s.measured.spectral_radius,
            s.reference.spectral_radius,
            s.equilibrium_speed
        );
        assert!(s.equilibrium_speed < 1e-4, "{}", s.equilibrium_speed);
        assert!(s.measured.margin < -0.1, "{s:?}");
        assert!(s.reference.margin > 0.0, "{s:?}");
    }
    // Not a check that always says "measured fails": with the weaker lattice shoal used before
    // (a = b = 0.5, c = 0.3, k2 = 0.05) eq. (9) is unstable at 1 rad/s and stable from 4 rad/s,
    // as issue 11's analysis found; and with a vehicle that follows at once (50 rad/s, the
    // references of the step it has just been given) eq. (9) is the ideal sampled flock.
    let weak = Params {
        a: 0.5,
        b: 0.5,
        c: 0.3,
        k2: 0.05,
        coupling: Coupling::Measured,
        ..Params::default()
    };
    let at = |params: &Params, wb: f64, gs: bool| {
        sampled_loop(
            params,
            &start(1),
            &field,
            0.1,
            [VehicleLoop { wb, zeta: 0.7 }; 3],
            gs,
        )
        .unwrap()
    };
    let (slow, fast) = (at(&weak, 1.0, false), at(&weak, 4.0, false));
    eprintln!(
        "a = b = 0.5, c = 0.3: measured rho {:.4} at 1 rad/s, {:.4} at 4 rad/s",
        slow.measured.spectral_radius, fast.measured.spectral_radius
    );
    assert!(slow.measured.margin < 0.0 && fast.measured.margin > 0.0);
    let ideal = at(&Params::default(), 50.0, true);
    assert!(ideal.measured.margin > 0.0, "{ideal:?}");
    assert!((ideal.measured.spectral_radius - ideal.reference.spectral_radius).abs() < 1e-3);
}

#[test]
fn the_velocity_jacobian_is_the_consensus_laplacian_plus_friction_and_newton_terms() {
    let params = Params {
        k1: 0.5,
        ..Params::default()
    };
    let (eq, _) = equilibrium(&params, &start(2), &field, 0.1, 1000.0).unwrap();
    let dynamics = Dynamics::new(params.clone()).unwrap();
    let (ax, av) = jacobians(&dynamics, &eq, &field);
    let hess = [2.0, 4.0, 1.0]; // the diagonal Hessian of the paper's field
    let mut worst = 0.0f64;
    let mut links = 0;
    for i in 0..20 {
        for j in 0..20 {
            let z2: f64 = (0..3).map(|k| (eq[i][k] - eq[j][k]).powi(2)).sum();
            let aij = if i != j && z2 < dynamics.kernel.r * dynamics.kernel.r {
                links += 1;
                dynamics.kernel.pair_terms(z2).1
            } else {
                0.0
            };
            for k in 0..3 {
                for l in 0..3 {
                    let truth = if k != l {
                        0.0
                    } else if i == j {
                        let degree: f64 = (0..20)
                            .filter(|&m| m != i)
                            .map(|m| {
                                let z2: f64 = (0..3).map(|c| (eq[i][c] - eq[m][c]).powi(2)).sum();
                                if z2 < dynamics.kernel.r * dynamics.kernel.r {
                                    dynamics.kernel.pair_terms(z2).1
                                } else {
                                    0.0
                                }
                            })
                            .sum();
                        -(degree + params.c + params.k1 * hess[k])
                    } else {
                        aij
                    };
                    worst = worst.max((av[(3 * i + k, 3 * j + l)] - truth).abs());
                }
            }
        }
    }
    eprintln!("velocity Jacobian vs L + cI + k1 H: {worst:.1e} ({links} directed links)");
    assert!(links > 40 && worst < 1e-8, "{worst}");
    // The position Jacobian of a potential force is symmetric, and negative definite at a
    // stable equilibrium.
    let asym = (&ax - ax.transpose()).abs().max();
    let top = nalgebra::SymmetricEigen::new((&ax + ax.transpose()) * 0.5)
        .eigenvalues
        .max();
    assert!(asym < 1e-6 && top < 0.0, "{asym} {top}");
}

/// One axis of the vehicle loop integrated by RK4 with 1000 sub-steps: `e = x - r`,
/// `e'' = -wb^2 e - 2 zeta wb e'` with the ramp `r = q + p t`.
fn vehicle_rk4(vl: VehicleLoop, h: f64, (x, v): (f64, f64), (q, p): (f64, f64)) -> (f64, f64) {
    let f = |e: f64, de: f64| (de, -vl.wb * vl.wb * e - 2.0 * vl.zeta * vl.wb * de);
    let (mut e, mut de, n) = (x - q, v - p, 1000);
    let dt = h / n as f64;
    for _ in 0..n {
        let k1 = f(e, de);
        let k2 = f(e + 0.5 * dt * k1.0, de + 0.5 * dt * k1.1);
        let k3 = f(e + 0.5 * dt * k2.0, de + 0.5 * dt * k2.1);
        let k4 = f(e + dt * k3.0, de + dt * k3.1);
        e += dt / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
        de += dt / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
    }
    (q + p * h + e, p + de)
}

/// Different loops per axis, so that the check's per-axis assembly is tested too.
const AXES: [VehicleLoop; 3] = [
    VehicleLoop { wb: 1.0, zeta: 0.7 },
    VehicleLoop { wb: 0.4, zeta: 1.3 },
    VehicleLoop { wb: 2.0, zeta: 0.5 },
];

#[test]
fn the_step_fit_recovers_a_known_loop_from_an_independent_simulation() {
    // The truth: RK4 (1000 sub-steps per 0.1 s) of e'' = -wb^2 e - 2 zeta wb e' for a held
    // reference step, not the exact discretisation the fit's model uses.
    for truth in AXES.iter().chain(&[VehicleLoop {
        wb: 0.15,
        zeta: 2.5,
    }]) {
        let (h, amplitude) = (0.1, 0.5);
        let (mut x, mut v) = (0.0, 0.0);
        let samples: Vec<f64> = (0..400)
            .map(|_| {
                (x, v) = vehicle_rk4(*truth, h, (x, v), (amplitude, 0.0));
                x
            })
            .collect();
        let (fit, rms) = VehicleLoop::fit_step(h, amplitude, &samples);
        eprintln!("truth {truth:?}: fit {fit:?}, rms {rms:.1e} m");
        assert!(
            (fit.wb / truth.wb - 1.0).abs() < 1e-3,
            "{fit:?} vs {truth:?}"
        );
        assert!(
            (fit.zeta / truth.zeta - 1.0).abs() < 1e-3,
            "{fit:?} vs {truth:?}"
        );
        assert!(rms < 1e-5 * amplitude, "{rms}");
    }
}

#[test]
fn the_linear_loop_predicts_a_small_perturbation_of_the_nonlinear_cosimulation() {
    // Linear tethers (delta = 0) so that every term of both couplings takes part.
    for coupling in [Coupling::Measured, Coupling::Reference] {
        for gs in [false, true] {
            let params = Params {
                coupling,
                tether_q: 0.2,
                tether_p: 2.0,
                ..Params::default()
            };
            let (eq, _) = equilibrium(&params, &start(3), &field, 0.1, 3000.0).unwrap();
            let dynamics = Dynamics::new(params.clone()).unwrap();
            let (ax, av) = jacobians(&dynamics, &eq, &field);
            let h = 0.1;
            let m = loop_matrix(&params, &ax, &av, h, &AXES, gs);
            // z = (q, p, x, v) - equilibrium, `size` m (m/s) at random.
            let run = |size: f64| -> (f64, f64, f64) {
                let mut rng = common::rng(9);
                let dz = common::uniform_box(&mut rng, 80, [-size; 3], [size; 3]);
                let mut z = nalgebra::DVector::from_iterator(240, dz.iter().flatten().copied());
                let z0 = z.norm();
                let part = |z: &nalgebra::DVector<f64>, b: usize| -> Vec<[f64; 3]> {
                    (0..20)
                        .map(|i| std::array::from_fn(|k| z[b * 60 + 3 * i + k]))
                        .collect()
                };
                let plus = |a: &[[f64; 3]], b: Vec<[f64; 3]>| -> Vec<[f64; 3]> {
                    a.iter()
                        .zip(b)
                        .map(|(a, b)| std::array::from_fn(|k| a[k] + b[k]))
                        .collect()
                };
                let mut net =
                    Network::new(params.clone(), plus(&eq, part(&z, 0)), part(&z, 1)).unwrap();
                let (mut x, mut v) = (plus(&eq, part(&z, 2)), part(&z, 3));
                let mut worst = 0.0f64;
                for _ in 0..20 {
                    let (q, p) = (net.q().to_vec(), net.p().to_vec());
                    let (grad, hess): (Vec<_>, Vec<_>) =
                        x.iter().map(|x| (field(x).grad, field(x).hess)).unzip();
                    net.step_measured(
                        h,
                        &Measured {
                            x: &x,
                            v: &v,
                            grad: &grad,
                            hess: &hess,
                        },
                    )
                    .unwrap();
                    let (rq, rp) = if gs {
                        (net.q().to_vec(), net.p().to_vec())
                    } else {
                        (q, p)
                    };
                    for i in 0..20 {
                        for k in 0..3 {
                            (x[i][k], v[i][k]) =
                                vehicle_rk4(AXES[k], h, (x[i][k], v[i][k]), (rq[i][k], rp[i][k]));
                        }
                    }
                    z = &m * z;
                    for (b, actual) in [(0, net.q()), (1, net.p()), (2, &x[..]), (3, &v[..])] {
                        for i in 0..20 {
                            for k in 0..3 {
                                let base = if b % 2 == 0 { eq[i][k] } else { 0.0 };
                                worst =
                                    worst.max((actual[i][k] - base - z[b * 60 + 3 * i + k]).abs());
                            }
                        }
                    }
                }
                (z0, z.norm(), worst)
            };
            let ((z0, z1, worst), (_, _, half)) = (run(1e-4), run(5e-5));

            eprintln!(
                "{coupling:?}, gauss-seidel {gs}: perturbation {z0:.1e} -> {z1:.1e} after 2 s, \
                 linear vs nonlinear {worst:.1e} ({half:.1e} at half the size)"
            );
            // What the linear map misses is of second order: small, and a quarter at half size.
            assert!(worst < 1e-2 * z1.max(z0), "{worst}");
            assert!((3.0..5.0).contains(&(worst / half)), "{worst} vs {half}");
        }
    }
}
