//! Free flocking, energy decay, the zero-order-hold integrator, planar mode and obstacles.

mod common;

use common::{edge_lengths, minmax, quadratic_3d, two_gaussians};
use fmu_flock::energy::energy;
use fmu_flock::graph::Graph;
use fmu_flock::neighbors::CellGrid;
use fmu_flock::neighbors::diff;
use fmu_flock::network::{
    Coupling, Dynamics, HeldStep, carried_gradient, carried_value, dead_zone,
};
use fmu_flock::{FieldSample, Measured, Network, Obstacle, Params};
use rand::Rng;

fn field_values(q: &[[f64; 3]], f: fn(&[f64; 3]) -> FieldSample) -> Vec<f64> {
    q.iter().map(|x| f(x).f).collect()
}

/// Random connected start: each agent placed `lo .. hi` (in units of d) from a random earlier
/// one, in a random direction, never closer than `lo d` to any other agent.
fn connected_start(
    rng: &mut rand::rngs::StdRng,
    n: usize,
    d: f64,
    lo: f64,
    hi: f64,
) -> Vec<[f64; 3]> {
    let mut q0 = vec![[0.0; 3]];
    while q0.len() < n {
        let anchor = q0[rng.random_range(0..q0.len())];
        let dir = common::uniform_box(rng, 1, [-1.0; 3], [1.0; 3])[0];
        let len = common::dist(&dir, &[0.0; 3], false);
        if !(0.1..=1.0).contains(&len) {
            continue;
        }
        let r = rng.random_range(lo * d..hi * d);
        let x: [f64; 3] = std::array::from_fn(|k| anchor[k] + r * dir[k] / len);
        if q0.iter().all(|y| common::dist(&x, y, false) > lo * d) {
            q0.push(x);
        }
    }
    q0
}

/// Run free flocking for 100 s and return (edge range / d, velocity spread, mean velocity, connected).
fn free_flock(
    params: &Params,
    q0: Vec<[f64; 3]>,
    p0: Vec<[f64; 3]>,
) -> ((f64, f64), f64, [f64; 3], bool) {
    let kernel = params.kernel();
    assert!(Graph::proximity(&kernel, &mut CellGrid::new(), &q0, false, false).is_connected());
    let mut net = Network::new(params.clone(), q0, p0).unwrap();
    net.step_closed_loop(100.0, &mut |_| FieldSample::default());
    let (lo, hi) = minmax(&edge_lengths(net.q(), params.r, false));
    let mean = common::centroid(net.p());
    let spread = net
        .p()
        .iter()
        .map(|v| common::dist(v, &mean, false))
        .fold(0.0, f64::max);
    let connected =
        Graph::proximity(&kernel, &mut CellGrid::new(), net.q(), false, false).is_connected();
    ((lo / params.d, hi / params.d), spread, mean, connected)
}

#[test]
fn free_flocking_converges_to_a_quasi_alpha_lattice() {
    // No gamma-agent (k1 = k2 = 0), the default friction c = 2: from a random connected start
    // with near-collisions (0.6 d) and random velocities the flock must settle into one lattice.
    let params = Params {
        k1: 0.0,
        k2: 0.0,
        ..Params::default()
    };
    for seed in 1..=5u64 {
        let mut rng = common::rng(200 + seed);
        let q0 = connected_start(&mut rng, 20, params.d, 0.6, 1.15);
        let p0 = common::uniform_box(&mut rng, 20, [-0.5; 3], [0.5; 3]);
        let ((lo, hi), spread, _, connected) = free_flock(&params, q0, p0);
        eprintln!(
            "c = 2, seed {seed}: edges [{lo:.3} d, {hi:.3} d], max |p_i - mean| {spread:.2e} m/s, connected {connected}"
        );
        assert!(lo >= 0.8 && hi <= 1.2, "seed {seed}: edges [{lo}, {hi}] d");
        assert!(
            spread < 1e-3,
            "seed {seed}: velocities not aligned ({spread})"
        );
        assert!(connected, "seed {seed}: fragmented");
    }
}

#[test]
fn frictionless_free_flocking_aligns_to_the_conserved_mean_velocity() {
    // Olfati-Saber's Algorithm 1 proper (c = 0): the consensus term alone must align the
    // velocities to the mean, which is conserved. The alpha-lattice binds a pair by only
    // psi(r_alpha) - psi(d_alpha) = 0.74 (escape at a relative speed of 1.7 m/s) while a pair at
    // 0.85 d stores about 10, so Algorithm 1 fragments from rough starts (as Olfati-Saber
    // reports); this start is near-lattice with a common drift and small perturbations.
    let params = Params {
        c: 0.0,
        k1: 0.0,
        k2: 0.0,
        ..Params::default()
    };
    for seed in 1..=5u64 {
        let mut rng = common::rng(300 + seed);
        let q0 = connected_start(&mut rng, 20, params.d, 0.95, 1.05);
        let p0: Vec<[f64; 3]> = common::uniform_box(&mut rng, 20, [-0.05; 3], [0.05; 3])
            .into_iter()
            .map(|v| [v[0] + 1.0, v[1] + 0.5, v[2]])
            .collect();
        let mean0 = common::centroid(&p0);
        let ((lo, hi), spread, mean, connected) = free_flock(&params, q0, p0);
        let drift = common::dist(&mean, &mean0, false);
        eprintln!(
            "c = 0, seed {seed}: edges [{lo:.3} d, {hi:.3} d], max |p_i - mean| {spread:.2e} m/s, mean drift {drift:.1e}, connected {connected}"
        );
        assert!(drift < 1e-10, "momentum is conserved without friction");
        assert!(lo >= 0.8 && hi <= 1.2, "seed {seed}: edges [{lo}, {hi}] d");
        // Without friction alignment is slower (weights a_ij ~ 0.18 at d): within 1 % of the
        // mean speed after 100 s, from 5 % at the start.
        let speed = common::dist(&mean, &[0.0; 3], false);
        assert!(
            spread < 0.01 * speed,
            "seed {seed}: velocities not aligned ({spread})"
        );
        assert!(connected, "seed {seed}: fragmented");
    }
}

/// 20 agents at rest, uniform in a 30 m cube beside the 3D field's source (1, 8, 5).
fn convex_field_start(params: &Params) -> Network {
    let mut rng = common::rng(7);
    let q0 = common::uniform_box(&mut rng, 20, [5.0, 10.0, 0.0], [35.0, 40.0, 30.0]);
    Network::new(params.clone(), q0, vec![[0.0; 3]; 20]).unwrap()
}

/// The flock's energy E = V + k2 sum F + p'p/2 in the 3D quadratic field.
fn convex_field_energy(net: &Network, grid: &mut CellGrid) -> fmu_flock::energy::Energy {
    let f = field_values(net.q(), quadratic_3d);
    let kernel = &net.dynamics().kernel;
    let k2 = net.dynamics().params.k2;
    energy(kernel, grid, net.q(), net.p(), Some(&f), k2, false)
}

#[test]
fn energy_never_increases_with_perfect_tracking_in_the_convex_field() {
    for k1 in [0.0, 1.0] {
        let params = Params {
            k1,
            ..Params::default()
        };
        let mut net = convex_field_start(&params);
        let mut grid = CellGrid::new();
        let e = convex_field_energy;
        let e0 = e(&net, &mut grid);
        let mut prev = e0.total;
        let mut worst_rise = f64::NEG_INFINITY;
        let mut saw_interaction = false;
        for _ in 0..20_000 {
            net.step_closed_loop(0.01, &mut quadratic_3d);
            let now = e(&net, &mut grid);
            saw_interaction |= now.interaction != 0.0;
            worst_rise = worst_rise.max(now.total - prev);
            prev = now.total;
        }
        eprintln!(
            "k1 = {k1}: E(0) = {:.3}, E(200 s) = {prev:.4}, largest one-step rise {worst_rise:.2e}",
            e0.total
        );
        assert!(saw_interaction, "the lattice potential must take part");
        assert!(worst_rise <= 1e-9 * e0.total, "energy rose by {worst_rise}");
        assert!(prev < 0.2 * e0.total, "and it really decreases");
    }
}

#[test]
fn zero_order_hold_step_is_exact_and_converges_to_the_closed_loop() {
    // Eq. (9): with every force at the held inputs, one step of h equals ten of h/10.
    // The held x lie anywhere in the box, metres from their references: waiting references
    // (`reach`), a projection at each step end like the speed limits, are off here.
    let params = Params {
        coupling: Coupling::Measured,
        reach: 0.0,
        ..Params::default()
    };
    let mut rng = common::rng(11);
    let q0 = common::uniform_box(&mut rng, 20, [0.0; 3], [20.0; 3]);
    let p0 = common::uniform_box(&mut rng, 20, [-1.0; 3], [1.0; 3]);
    // 1. With the inputs held, one step of h equals ten steps of h/10 (exact integration).
    let x = common::uniform_box(&mut rng, 20, [0.0; 3], [20.0; 3]);
    let v = common::uniform_box(&mut rng, 20, [-1.0; 3], [1.0; 3]);
    let s: Vec<FieldSample> = x.iter().map(quadratic_3d).collect();
    let grad: Vec<[f64; 3]> = s.iter().map(|s| s.grad).collect();
    let hess: Vec<[f64; 6]> = s.iter().map(|s| s.hess).collect();
    let m = Measured {
        x: &x,
        v: &v,
        grad: &grad,
        hess: &hess,
    };
    let mut one = Network::new(params.clone(), q0.clone(), p0.clone()).unwrap();
    let mut ten = one.clone();
    one.step_measured(0.7, &m).unwrap();
    for _ in 0..10 {
        ten.step_measured(0.07, &m).unwrap();
    }
    for (a, b) in one
        .q()
        .iter()
        .chain(one.p())
        .zip(ten.q().iter().chain(ten.p()))
    {
        for k in 0..3 {
            assert!((a[k] - b[k]).abs() < 1e-12, "{a:?} vs {b:?}");
        }
    }
    // 2. A co-simulation feeding x = q, v = p back every h converges to the RK4 closed loop
    //    at first order in h.
    let mut reference = Network::new(params.clone(), q0.clone(), p0.clone()).unwrap();
    reference.step_closed_loop(10.0, &mut quadratic_3d);
    let mut errors = Vec::new();
    for h in [0.02f64, 0.01, 0.005] {
        let mut net = Network::new(params.clone(), q0.clone(), p0.clone()).unwrap();
        for _ in 0..(10.0 / h).round() as usize {
            let (x, v) = (net.q().to_vec(), net.p().to_vec());
            let s: Vec<FieldSample> = x.iter().map(quadratic_3d).collect();
            let grad: Vec<[f64; 3]> = s.iter().map(|s| s.grad).collect();
            let hess: Vec<[f64; 6]> = s.iter().map(|s| s.hess).collect();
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
        }
        let err = net
            .q()
            .iter()
            .zip(reference.q())
            .map(|(a, b)| common::dist(a, b, false))
            .fold(0.0, f64::max);
        errors.push(err);
    }
    eprintln!("co-simulation vs RK4 after 10 s, h = 0.02/0.01/0.005: {errors:?}");
    assert!(errors[2] < 0.05);
    for w in errors.windows(2) {
        let ratio = w[0] / w[1];
        assert!(
            ratio > 1.6 && ratio < 2.5,
            "first order expected: {errors:?}"
        );
    }
    // 3. Step-size independence of the closed-loop integrator: 0.1 s at once vs 0.03 + 0.07.
    let mut a = Network::new(params.clone(), q0.clone(), p0.clone()).unwrap();
    let mut b = a.clone();
    a.step_closed_loop(0.1, &mut quadratic_3d);
    b.step_closed_loop(0.03, &mut quadratic_3d);
    b.step_closed_loop(0.07, &mut quadratic_3d);
    assert!((a.time() - b.time()).abs() < 1e-15);
    let diff = a
        .q()
        .iter()
        .zip(b.q())
        .map(|(x, y)| common::dist(x, y, false))
        .fold(0.0, f64::max);
    assert!(diff < 1e-8, "{diff}");
}

#[test]
fn planar_mode_keeps_z_at_its_start_values() {
    let params = Params {
        dim: 2,
        k2: 30.0,
        ..Params::default()
    };
    let mut rng = common::rng(3);
    let mut q0 = common::uniform_box(&mut rng, 10, [-10.0, 0.0, 0.0], [10.0, 20.0, 0.0]);
    let mut p0 = vec![[0.0; 3]; 10];
    for (i, (q, p)) in q0.iter_mut().zip(p0.iter_mut()).enumerate() {
        q[2] = i as f64; // different depths must not create or break links in the plane
        p[2] = 0.3;
    }
    let mut net = Network::new(params, q0.clone(), p0.clone()).unwrap();
    // A field with a z gradient, which planar mode ignores.
    net.step_closed_loop(30.0, &mut |x| {
        let mut s = common::two_gaussians(x);
        s.grad[2] = 5.0;
        s.hess[5] = 1.0;
        s
    });
    for i in 0..10 {
        assert_eq!(net.q()[i][2], q0[i][2]);
        assert_eq!(net.p()[i][2], p0[i][2]);
    }
    assert!(
        net.q()
            .iter()
            .zip(&q0)
            .any(|(a, b)| common::dist(a, b, true) > 1.0),
        "x, y moved"
    );
}

#[test]
fn beta_agents_keep_the_flock_off_a_plane_and_out_of_a_sphere() {
    // A plane (seafloor at z = 0, agents above) with the source 20 m below it.
    let plane = Params {
        obstacles: vec![Obstacle::Plane {
            point: [0.0; 3],
            normal: [0.0, 0.0, 2.0],
        }],
        ..Params::default()
    };
    let q0: Vec<[f64; 3]> = (0..4).map(|i| [7.0 * i as f64, 0.0, 10.0]).collect();
    let mut net = Network::new(plane.clone(), q0.clone(), vec![[0.0; 3]; 4]).unwrap();
    let pull_down = |x: &[f64; 3]| FieldSample {
        f: 0.0,
        grad: [0.0, 0.0, x[2] + 20.0],
        hess: [0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
    };
    let mut lowest = f64::INFINITY;
    for _ in 0..600 {
        net.step_closed_loop(0.1, &mut |x| pull_down(x));
        lowest = lowest.min(net.q().iter().map(|x| x[2]).fold(f64::INFINITY, f64::min));
    }
    eprintln!("plane: lowest altitude {lowest:.3} m");
    assert!(lowest > 0.0, "crossed the seafloor: {lowest}");
    // Without the obstacle the same flock goes through it.
    let mut free = Network::new(Params::default(), q0, vec![[0.0; 3]; 4]).unwrap();
    free.step_closed_loop(60.0, &mut |x| pull_down(x));
    assert!(free.q().iter().all(|x| x[2] < -5.0));

    // A sphere of radius 5 around the source: one agent stops outside it.
    let sphere = Params {
        obstacles: vec![Obstacle::Sphere {
            centre: [0.0; 3],
            radius: 5.0,
        }],
        ..Params::default()
    };
    let mut one = Network::new(sphere, vec![[15.0, 0.5, 0.0]], vec![[0.0; 3]]).unwrap();
    let mut closest = f64::INFINITY;
    for _ in 0..600 {
        one.step_closed_loop(0.1, &mut |x| FieldSample {
            f: 0.0,
            grad: *x,
            hess: [1.0, 0.0, 0.0, 1.0, 0.0, 1.0],
        });
        closest = closest.min(common::dist(&one.q()[0], &[0.0; 3], false));
    }
    eprintln!("sphere: closest approach to the centre {closest:.3} m (radius 5)");
    assert!(closest > 5.0, "entered the sphere: {closest}");
}

#[test]
fn invalid_parameters_are_rejected() {
    for p in [
        Params {
            r: 6.0,
            ..Params::default()
        },
        Params {
            h: 1.0,
            ..Params::default()
        },
        Params {
            dim: 4,
            ..Params::default()
        },
        Params {
            k2: f64::NAN,
            ..Params::default()
        },
        Params {
            v_max: -0.1,
            ..Params::default()
        },
        Params {
            vz_max: f64::INFINITY,
            ..Params::default()
        },
        Params {
            tether_q: -0.2,
            ..Params::default()
        },
        Params {
            tether_p: f64::NAN,
            ..Params::default()
        },
        Params {
            obstacles: vec![Obstacle::Plane {
                point: [0.0; 3],
                normal: [0.0; 3],
            }],
            ..Params::default()
        },
    ] {
        assert!(Network::new(p, vec![[0.0; 3]], vec![[0.0; 3]]).is_err());
    }
    assert!(Network::new(Params::default(), vec![[0.0; 3]; 2], vec![[0.0; 3]]).is_err());
}

#[test]
fn speed_limits_bound_the_reference_and_keep_the_energy_non_increasing() {
    let params = Params {
        v_max: 0.5,
        vz_max: 0.1,
        ..Params::default()
    };
    let mut net = convex_field_start(&params);
    let mut grid = CellGrid::new();
    let e = |net: &Network, grid: &mut CellGrid| convex_field_energy(net, grid).total;
    let e0 = e(&net, &mut grid);
    let (mut prev, mut worst_rise, mut top, mut top_z) = (e0, f64::NEG_INFINITY, 0.0f64, 0.0f64);
    for _ in 0..60_000 {
        net.step_closed_loop(0.01, &mut quadratic_3d);
        for p in net.p() {
            top = top.max((p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt());
            top_z = top_z.max(p[2].abs());
        }
        let now = e(&net, &mut grid);
        worst_rise = worst_rise.max(now - prev);
        prev = now;
    }
    let centroid = common::centroid(net.q());
    let off = common::dist(&centroid, &[1.0, 8.0, 5.0], false);
    eprintln!(
        "limits 0.5 / 0.1 m/s: top speed {top:.6}, top |p_z| {top_z:.6}, largest energy rise \
         {worst_rise:.2e} (E0 {e0:.1}), centroid {off:.3} m from the source after 600 s"
    );
    assert!(top <= 0.5 * (1.0 + 1e-12) && top > 0.49, "{top}");
    assert!(top_z <= 0.1 * (1.0 + 1e-12) && top_z > 0.09, "{top_z}");
    assert!(worst_rise <= 1e-9 * e0, "energy rose by {worst_rise}");
    assert!(off < 0.5, "the limited flock still finds the source: {off}");

    // The held-input step: a huge acceleration gives |p| = v_max and q by the trapezoid rule.
    let one = Params {
        v_max: 0.5,
        coupling: Coupling::Measured,
        ..Params::default()
    };
    let mut net = Network::new(one, vec![[0.0; 3]], vec![[0.3, 0.0, 0.0]]).unwrap();
    let m = Measured {
        x: &[[0.0; 3]],
        v: &[[0.0; 3]],
        grad: &[[-100.0, 0.0, 0.0]],
        hess: &[[0.0; 6]],
    };
    net.step_measured(0.5, &m).unwrap();
    assert!((net.p()[0][0] - 0.5).abs() < 1e-15, "{:?}", net.p());
    assert!(
        (net.q()[0][0] - 0.5 * 0.5 * (0.3 + 0.5)).abs() < 1e-15,
        "{:?}",
        net.q()
    );
}

/// RK4 with 10 000 sub-steps of the held tethered axis: the independent truth for `HeldStep`.
fn tethered_rk4(
    h: f64,
    (tq, tp): (f64, f64),
    (q, p): (f64, f64),
    (x, v, a): (f64, f64, f64),
) -> (f64, f64) {
    let f = |q: f64, p: f64| (p - tq * (q - x), a - tp * (p - v));
    let (mut q, mut p, n) = (q, p, 10_000);
    let dt = h / n as f64;
    for _ in 0..n {
        let k1 = f(q, p);
        let k2 = f(q + 0.5 * dt * k1.0, p + 0.5 * dt * k1.1);
        let k3 = f(q + 0.5 * dt * k2.0, p + 0.5 * dt * k2.1);
        let k4 = f(q + dt * k3.0, p + dt * k3.1);
        q += dt / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
        p += dt / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
    }
    (q, p)
}

#[test]
fn the_tethered_held_step_is_exact() {
    // Equal gains and a single zero gain are the closed forms' degenerate cases.
    let mut worst = 0.0f64;
    for gains in [
        (0.0, 0.0),
        (0.2, 2.0),
        (1.5, 1.5),
        (0.0, 2.0),
        (3.0, 0.0),
        (40.0, 0.01),
    ] {
        for h in [0.01, 0.1, 0.7] {
            let (start, held) = ((0.3, -0.4), (1.1, 0.2, -0.7));
            let exact = HeldStep::new(h, gains.0, gains.1)
                .advance(start.0, start.1, held.0, held.1, held.2);
            let truth = tethered_rk4(h, gains, start, held);
            worst = worst
                .max((exact.0 - truth.0).abs())
                .max((exact.1 - truth.1).abs());
        }
    }
    eprintln!("HeldStep against RK4 with 10 000 sub-steps: worst difference {worst:.1e}");
    assert!(worst < 1e-12, "{worst}");
}

#[test]
fn the_tethers_hold_the_reference_of_a_vehicle_that_does_not_move() {
    // A vehicle stuck at the origin under the constant pull k2 grad F = (-0.5, 0, 0) m/s^2.
    // Without tethers its reference runs away (p = a t); with them it settles at
    // p = a / tether_p, q = x + a / (tether_q tether_p), and never leaves the vehicle's reach.
    let m = Measured {
        x: &[[0.0; 3]],
        v: &[[0.0; 3]],
        grad: &[[-0.5, 0.0, 0.0]],
        hess: &[[0.0; 6]],
    };
    let run = |tether_q: f64, tether_p: f64| {
        let params = Params {
            k2: 1.0,
            c: 0.0,
            tether_q,
            tether_p,
            coupling: Coupling::Measured,
            // The tethers alone (the references' waiting is tests/safety.rs's).
            reach: 0.0,
            ..Params::default()
        };
        let mut net = Network::new(params, vec![[0.0; 3]], vec![[0.0; 3]]).unwrap();
        for _ in 0..1000 {
            net.step_measured(0.1, &m).unwrap();
        }
        (net.q()[0], net.p()[0])
    };
    let (q, p) = run(0.0, 0.0);
    assert!(
        (p[0] - 50.0).abs() < 1e-9 && (q[0] - 2500.0).abs() < 1e-6,
        "{q:?} {p:?}"
    );
    let (q, p) = run(0.2, 2.0);
    eprintln!(
        "stuck vehicle, tethers 0.2 / 2 1/s: q_ref {:.9} m, p_ref {:.9} m/s after 100 s",
        q[0], p[0]
    );
    assert!(
        (p[0] - 0.25).abs() < 1e-9 && (q[0] - 1.25).abs() < 1e-6,
        "{q:?} {p:?}"
    );
    assert!(q[1..].iter().chain(&p[1..]).all(|c| *c == 0.0));
}

// ---- The `reference` coupling (issue 11 item 1) ----

/// The field samples at the given points.
fn samples(x: &[[f64; 3]], f: fn(&[f64; 3]) -> FieldSample) -> (Vec<[f64; 3]>, Vec<[f64; 6]>) {
    x.iter().map(|x| (f(x).grad, f(x).hess)).unzip()
}

fn norm(e: &[f64; 3]) -> f64 {
    (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt()
}

/// The dead zone written out independently of the crate's.
fn dz_truth(e: [f64; 3], delta: f64) -> [f64; 3] {
    let n = (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt();
    if n <= delta {
        [0.0; 3]
    } else {
        [
            e[0] * (n - delta) / n,
            e[1] * (n - delta) / n,
            e[2] * (n - delta) / n,
        ]
    }
}

#[test]
fn the_dead_zone_is_zero_inside_the_ball_and_shifts_by_delta_outside() {
    let delta = 0.3;
    // Inside and on the sphere: exactly zero.
    for e in [
        [0.0; 3],
        [0.1, -0.1, 0.2],
        [0.3, 0.0, 0.0],
        [0.0, -0.18, 0.24],
    ] {
        assert_eq!(dead_zone(e, delta, false), [0.0; 3], "{e:?}");
    }
    // Outside: same direction, |e| - delta long.
    for e in [[0.31, 0.0, 0.0], [1.0, -2.0, 0.5], [-0.2, 0.25, -0.1]] {
        let out = dead_zone(e, delta, false);
        let (n, m) = (norm(&e), norm(&out));
        assert!((m - (n - delta)).abs() < 1e-15, "{e:?}: {out:?}");
        let cos = (0..3).map(|k| e[k] * out[k]).sum::<f64>() / (n * m);
        assert!((cos - 1.0).abs() < 1e-14, "{e:?}: {out:?}");
    }
    // Continuous across the sphere, the identity for delta = 0, x, y only in the plane.
    let u = [0.6, -0.8, 0.0];
    let just = dead_zone([u[0] * 0.300001, u[1] * 0.300001, 0.0], delta, false);
    assert!(norm(&just) < 2e-6, "{just:?}");
    assert_eq!(dead_zone([1.0, -2.0, 0.5], 0.0, false), [1.0, -2.0, 0.5]);
    assert_eq!(dead_zone([0.1, 0.2, 5.0], delta, true), [0.0; 3]);
    let planar = dead_zone([0.6, 0.8, 5.0], 0.5, true);
    assert!((planar[0] - 0.3).abs() < 1e-15 && (planar[1] - 0.4).abs() < 1e-15);
    assert_eq!(planar[2], 0.0);
}

#[test]
fn the_carried_gradient_is_the_gradient_at_the_reference_in_a_quadratic_field() {
    // A quadratic field with couplings, so that the Hessian's off-diagonal entries count; the
    // truth is a central difference of F at q (exact for a quadratic, up to rounding).
    let (s, pm) = (
        [1.0, 8.0, 5.0],
        [[1.0, 0.3, -0.2], [0.3, 2.0, 0.4], [-0.2, 0.4, 0.5]],
    );
    let f = |x: &[f64; 3]| {
        let d = [x[0] - s[0], x[1] - s[1], x[2] - s[2]];
        (0..3)
            .map(|r| (0..3).map(|c| d[r] * pm[r][c] * d[c]).sum::<f64>())
            .sum::<f64>()
    };
    let grad = |x: &[f64; 3]| -> [f64; 3] {
        std::array::from_fn(|r| 2.0 * (0..3).map(|c| pm[r][c] * (x[c] - s[c])).sum::<f64>())
    };
    let hess = [
        2.0 * pm[0][0],
        2.0 * pm[0][1],
        2.0 * pm[0][2],
        2.0 * pm[1][1],
        2.0 * pm[1][2],
        2.0 * pm[2][2],
    ];
    let mut rng = common::rng(5);
    let xs = common::uniform_box(&mut rng, 50, [-10.0; 3], [10.0; 3]);
    let es = common::uniform_box(&mut rng, 50, [-2.0; 3], [2.0; 3]);
    let mut worst = (0.0f64, 0.0f64);
    for (x, e) in xs.iter().zip(&es) {
        let q = [x[0] + e[0], x[1] + e[1], x[2] + e[2]];
        let carried = carried_gradient(&grad(x), &hess, e);
        let step = 1e-3;
        for k in 0..3 {
            let (mut a, mut b) = (q, q);
            a[k] += step;
            b[k] -= step;
            let fd = (f(&a) - f(&b)) / (2.0 * step);
            worst.0 = worst.0.max((carried[k] - fd).abs());
        }
        worst.1 = worst
            .1
            .max((carried_value(f(x), &grad(x), &hess, e) - f(&q)).abs());
    }
    eprintln!(
        "carried gradient vs central differences at q: {:.1e}; carried F vs F(q): {:.1e}",
        worst.0, worst.1
    );
    assert!(worst.0 < 1e-8 && worst.1 < 1e-10, "{worst:?}");
    // A zero offset returns the measured gradient bit for bit.
    let g = [-0.0, 1.5, -2.25];
    assert_eq!(
        carried_gradient(&g, &hess, &[0.0; 3]).map(f64::to_bits),
        g.map(f64::to_bits)
    );
}

/// RK4 with 10 000 sub-steps of one agent's held `reference` system: constant acceleration
/// `a`, constant tether terms `cq`, `cp` (evaluated at the step start).
fn held_reference_rk4(h: f64, q: f64, p: f64, a: f64, cq: f64, cp: f64) -> (f64, f64) {
    let f = |_q: f64, p: f64| (p + cq, a + cp);
    let (mut q, mut p, n) = (q, p, 10_000);
    let dt = h / n as f64;
    for _ in 0..n {
        let k1 = f(q, p);
        let k2 = f(q + 0.5 * dt * k1.0, p + 0.5 * dt * k1.1);
        let k3 = f(q + 0.5 * dt * k2.0, p + 0.5 * dt * k2.1);
        let k4 = f(q + dt * k3.0, p + dt * k3.1);
        q += dt / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
        p += dt / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
    }
    (q, p)
}

#[test]
fn the_reference_held_step_is_exact_and_flocks_on_its_own_state() {
    let params = Params {
        coupling: Coupling::Reference,
        tether_q: 0.2,
        tether_p: 2.0,
        delta: 0.3,
        ..Params::default()
    };
    let mut rng = common::rng(17);
    let q0 = common::uniform_box(&mut rng, 20, [0.0; 3], [20.0; 3]);
    let p0 = common::uniform_box(&mut rng, 20, [-1.0; 3], [1.0; 3]);
    // Vehicles near their references (some inside the dead zone, some outside).
    let offsets = common::uniform_box(&mut rng, 20, [-0.5; 3], [0.5; 3]);
    let x: Vec<[f64; 3]> = q0
        .iter()
        .zip(&offsets)
        .map(|(q, e)| [q[0] + e[0], q[1] + e[1], q[2] + e[2]])
        .collect();
    let v = common::uniform_box(&mut rng, 20, [-1.0; 3], [1.0; 3]);
    let (grad, hess) = samples(&x, quadratic_3d);
    // The truth for the accelerations: eq. (8) on (q, p) with the gradient *at q* (the carried
    // gradient is exact in this quadratic field).
    let dynamics = Dynamics::new(params.clone()).unwrap();
    let (grad_q, hess_q) = samples(&q0, quadratic_3d);
    let mut a = vec![[0.0; 3]; 20];
    dynamics.accelerations(&mut CellGrid::new(), &q0, &p0, &grad_q, &hess_q, &mut a);
    let mut net = Network::new(params, q0.clone(), p0.clone()).unwrap();
    let h = 0.7;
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
    let (mut worst_a, mut worst) = (0.0f64, 0.0f64);
    let (mut inside, mut outside) = (0, 0);
    for i in 0..20 {
        let eq = dz_truth(diff(&x[i], &q0[i], false), 0.3);
        let ep = dz_truth(diff(&v[i], &p0[i], false), 0.3);
        if eq == [0.0; 3] {
            inside += 1;
        } else {
            outside += 1;
        }
        for k in 0..3 {
            worst_a = worst_a.max((net.last_accelerations()[i][k] - a[i][k]).abs());
            let (q, p) =
                held_reference_rk4(h, q0[i][k], p0[i][k], a[i][k], -0.2 * eq[k], -2.0 * ep[k]);
            worst = worst
                .max((net.q()[i][k] - q).abs())
                .max((net.p()[i][k] - p).abs());
        }
    }
    eprintln!(
        "reference step: accelerations vs eq. (8) at q {worst_a:.1e}, state vs RK4 (10 000 \
         sub-steps) {worst:.1e}; {inside} offsets inside the dead zone, {outside} outside"
    );
    assert!(inside > 0 && outside > 0, "both sides of the dead zone");
    assert!(worst_a < 1e-12, "{worst_a}");
    // 10 000 RK4 sub-steps accumulate a few 1e-12 of rounding.
    assert!(worst < 1e-10, "{worst}");
    // The measurements of x and v do not enter the lattice: moving the vehicles (inside the
    // dead zone, in this quadratic field) changes nothing.
    let mut other = Network::new(
        Params {
            coupling: Coupling::Reference,
            delta: 10.0,
            ..Params::default()
        },
        q0.clone(),
        p0.clone(),
    )
    .unwrap();
    let mut twin = other.clone();
    let x2: Vec<[f64; 3]> = x.iter().map(|x| [x[0] - 0.4, x[1], x[2] + 0.2]).collect();
    let (grad2, hess2) = samples(&x2, quadratic_3d);
    for (net, x, g, hs) in [
        (&mut other, &x, &grad, &hess),
        (&mut twin, &x2, &grad2, &hess2),
    ] {
        net.step_measured(
            0.1,
            &Measured {
                x,
                v: &v,
                grad: g,
                hess: hs,
            },
        )
        .unwrap();
    }
    let gap = other
        .q()
        .iter()
        .zip(twin.q())
        .map(|(a, b)| common::dist(a, b, false))
        .fold(0.0, f64::max);
    assert!(gap < 1e-12, "{gap}");
}

/// Runs both couplings under perfect tracking (x = q, v = p, the field sampled at q at every
/// communication point) and asserts identical bits at every step.
fn assert_identical_under_perfect_tracking(
    measured: Params,
    reference: Params,
    q0: Vec<[f64; 3]>,
    p0: Vec<[f64; 3]>,
    field: fn(&[f64; 3]) -> FieldSample,
    steps: usize,
) {
    let mut a = Network::new(measured, q0.clone(), p0.clone()).unwrap();
    let mut b = Network::new(reference, q0, p0).unwrap();
    for step in 0..steps {
        for net in [&mut a, &mut b] {
            let (x, v) = (net.q().to_vec(), net.p().to_vec());
            let (grad, hess) = samples(&x, field);
            net.step_measured(
                0.1,
                &Measured {
                    x: &x,
                    v: &v,
                    grad: &grad,
                    hess: &hess,
                },
            )
            .unwrap();
        }
        let bits = |n: &Network| -> Vec<u64> {
            n.q()
                .iter()
                .chain(n.p())
                .flatten()
                .map(|c| c.to_bits())
                .collect()
        };
        assert_eq!(bits(&a), bits(&b), "step {step}");
    }
}

#[test]
fn both_couplings_give_identical_bits_under_perfect_tracking() {
    let mut rng = common::rng(23);
    let q0 = common::uniform_box(&mut rng, 20, [-20.0, -20.0, -10.0], [20.0, 20.0, 10.0]);
    let p0 = common::uniform_box(&mut rng, 20, [-0.5; 3], [0.5; 3]);
    // The paper's filter, and the scenario-style one with speed limits; the reference side
    // with tethers and a dead zone, which vanish when tracking is perfect.
    for (limits, (v_max, vz_max)) in [(false, (0.0, 0.0)), (true, (0.3, 0.1))] {
        let measured = Params {
            v_max,
            vz_max,
            coupling: Coupling::Measured,
            ..Params::default()
        };
        let reference = Params {
            coupling: Coupling::Reference,
            tether_q: 0.2,
            tether_p: 2.0,
            delta: 0.1,
            ..measured.clone()
        };
        assert_identical_under_perfect_tracking(
            measured,
            reference,
            q0.clone(),
            p0.clone(),
            quadratic_3d,
            3000,
        );
        eprintln!("3D, speed limits {limits}: 3000 steps of 0.1 s bit-identical");
    }
    // Planar, in the two-Gaussian field.
    let q0 = common::uniform_box(&mut rng, 27, [-10.0, 0.0, 0.0], [20.0, 20.0, 0.0]);
    let p0 = vec![[0.0; 3]; 27];
    let measured = Params {
        dim: 2,
        k2: 30.0,
        coupling: Coupling::Measured,
        ..Params::default()
    };
    let reference = Params {
        coupling: Coupling::Reference,
        ..measured.clone()
    };
    assert_identical_under_perfect_tracking(measured, reference, q0, p0, two_gaussians, 3000);
}

#[test]
fn the_measured_coupling_reports_the_graph_of_the_held_measurements() {
    let q0 = vec![[0.0; 3], [7.0, 0.0, 0.0]];
    let measured = Params {
        coupling: Coupling::Measured,
        ..Params::default()
    };
    let mut net = Network::new(measured, q0.clone(), vec![[0.0; 3]; 2]).unwrap();
    assert_eq!(net.flocking_states().0, &q0[..], "before the first step: q");
    let x = vec![[0.5, 0.0, 0.0], [6.0, 1.0, 0.0]];
    let v = vec![[0.1, 0.0, 0.0], [0.0, 0.2, 0.0]];
    let (grad, hess) = samples(&x, quadratic_3d);
    let m = Measured {
        x: &x,
        v: &v,
        grad: &grad,
        hess: &hess,
    };
    net.step_measured(0.1, &m).unwrap();
    assert_eq!(net.flocking_states(), (&x[..], &v[..]));
    let mut reference = Network::new(
        Params {
            coupling: Coupling::Reference,
            ..Params::default()
        },
        q0,
        vec![[0.0; 3]; 2],
    )
    .unwrap();
    reference.step_measured(0.1, &m).unwrap();
    let (q, p) = reference.flocking_states();
    assert_eq!((q, p), (reference.q(), reference.p()));
}

#[test]
fn bad_coupling_parameters_are_refused_with_their_name() {
    for (delta, needle) in [(-0.1, "-0.1"), (f64::NAN, "NaN"), (f64::INFINITY, "inf")] {
        let err = Network::new(
            Params {
                coupling: Coupling::Reference,
                delta,
                ..Params::default()
            },
            vec![[0.0; 3]],
            vec![[0.0; 3]],
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("`delta`") && err.contains(needle) && err.contains(" m"),
            "{err}"
        );
    }
    assert_eq!(Coupling::from_item(3), None);
    assert_eq!(Coupling::from_item(0), None);
    for c in [Coupling::Measured, Coupling::Reference] {
        assert_eq!(Coupling::from_item(c.item()), Some(c));
        assert_eq!(Coupling::ITEMS[c.item() as usize - 1].0, c.name());
    }
}
