//! Free flocking, energy decay, the zero-order-hold integrator, planar mode and obstacles.

mod common;

use common::{edge_lengths, minmax, quadratic_3d};
use fmu_flock::energy::energy;
use fmu_flock::graph::Graph;
use fmu_flock::neighbors::CellGrid;
use fmu_flock::network::HeldStep;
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
    let params = Params::default();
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
