//! The paper's §5.2 scenario under perfect tracking: 20 agents, F = (x-1)^2 + 2(y-8)^2 +
//! 0.5(z-5)^2, starts at rest in a 40 m cube whose centre is 25 m from the source.

mod common;

use common::{SOURCE_3D, centroid, dist, edge_lengths, min_pair, minmax, quadratic_3d};
use fmu_flock::graph::Graph;
use fmu_flock::neighbors::CellGrid;
use fmu_flock::{Network, Params};
use rand::Rng;

fn start(seed: u64) -> Vec<[f64; 3]> {
    let mut rng = common::rng(seed);
    // Random direction for the cube centre, 25 m from the source.
    let u = loop {
        let u: [f64; 3] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
        let n = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
        if n > 0.1 && n <= 1.0 {
            break u.map(|c| c / n);
        }
    };
    let centre: [f64; 3] = std::array::from_fn(|k| SOURCE_3D[k] + 25.0 * u[k]);
    common::uniform_box(
        &mut rng,
        20,
        centre.map(|c| c - 20.0),
        centre.map(|c| c + 20.0),
    )
}

#[test]
fn field_formulas_match_finite_differences() {
    for (f, x) in [
        (quadratic_3d as fn(&[f64; 3]) -> _, [3.0, -2.0, 7.5]),
        (common::two_gaussians, [4.0, 9.0, 0.0]),
    ] {
        let s = f(&x);
        let e = 1e-5;
        for k in 0..3 {
            let mut a = x;
            let mut b = x;
            a[k] += e;
            b[k] -= e;
            let (fa, fb) = (f(&a), f(&b));
            assert!(((fa.f - fb.f) / (2.0 * e) - s.grad[k]).abs() < 1e-7);
            // Hessian column k (packed xx, xy, xz, yy, yz, zz).
            let idx = [[0, 1, 2], [1, 3, 4], [2, 4, 5]][k];
            for (m, &packed) in idx.iter().enumerate() {
                assert!(((fa.grad[m] - fb.grad[m]) / (2.0 * e) - s.hess[packed]).abs() < 1e-7);
            }
        }
    }
}

#[test]
fn twenty_agents_find_the_source_and_form_a_lattice() {
    let params = Params::default();
    let d = params.d;
    for seed in 1..=5u64 {
        let q0 = start(seed);
        let mut net = Network::new(params.clone(), q0.clone(), vec![[0.0; 3]; 20]).unwrap();
        let start_err = dist(&centroid(&q0), &SOURCE_3D, false);
        let dt = 0.1;
        let mut min_after_20 = f64::INFINITY;
        let mut worst_centroid_after_150 = 0.0f64;
        for step in 1..=2000 {
            net.step_closed_loop(dt, &mut quadratic_3d);
            let t = step as f64 * dt;
            if t >= 20.0 - 1e-9 {
                min_after_20 = min_after_20.min(min_pair(net.q(), false));
            }
            if t >= 150.0 - 1e-9 {
                worst_centroid_after_150 =
                    worst_centroid_after_150.max(dist(&centroid(net.q()), &SOURCE_3D, false));
            }
        }
        let q = net.q();
        let edges = edge_lengths(q, params.r, false);
        let (lo, hi) = minmax(&edges);
        let g = Graph::proximity(&net.dynamics().kernel, &mut CellGrid::new(), q, false, true);
        let l2 = g.lambda2();
        eprintln!(
            "seed {seed}: start centroid {start_err:.1} m off; centroid error (t>=150 s, max) {worst_centroid_after_150:.2e} m; \
             min distance after 20 s {:.3} d; at 200 s: {} links, edges [{:.3} d, {:.3} d], lambda2 {:.4}, connected {}",
            min_after_20 / d,
            edges.len(),
            lo / d,
            hi / d,
            l2.value,
            g.is_connected()
        );
        assert!(
            worst_centroid_after_150 < 0.5,
            "seed {seed}: centroid {worst_centroid_after_150}"
        );
        assert!(
            min_after_20 > 0.7 * d,
            "seed {seed}: min distance {min_after_20}"
        );
        assert!(
            g.is_connected() && l2.value > 0.0,
            "seed {seed}: disconnected at 200 s"
        );
        assert!(
            lo >= 0.8 * d && hi <= 1.2 * d,
            "seed {seed}: edges in [{lo}, {hi}]"
        );
    }
}
