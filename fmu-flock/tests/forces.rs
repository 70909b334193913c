//! The grid-based right-hand side equals an independent O(N^2) evaluation of eq. (9).

mod common;

use fmu_flock::neighbors::CellGrid;
use fmu_flock::network::hess_mul;
use fmu_flock::sigma::sigma_norm;
use fmu_flock::{Dynamics, Params};
use rand::Rng;

/// Eq. (9) written out pair by pair over all i != j, without the grid or the pair symmetry.
fn brute_force(
    dy: &Dynamics,
    x: &[[f64; 3]],
    v: &[[f64; 3]],
    g: &[[f64; 3]],
    h: &[[f64; 6]],
) -> Vec<[f64; 3]> {
    let p = &dy.params;
    let k = &dy.kernel;
    let planar = p.dim == 2;
    let dims = if planar { 2 } else { 3 };
    (0..x.len())
        .map(|i| {
            let mut f = [0.0; 3];
            for j in 0..x.len() {
                let dist = common::dist(&x[i], &x[j], planar);
                if j == i || dist >= p.r {
                    continue;
                }
                let s = sigma_norm(dist, p.epsilon);
                let root = (1.0 + p.epsilon * dist * dist).sqrt();
                for kk in 0..dims {
                    f[kk] += k.phi_alpha(s) * (x[j][kk] - x[i][kk]) / root
                        + k.adjacency(s) * (v[j][kk] - v[i][kk]);
                }
            }
            let hv = hess_mul(&h[i], &v[i]);
            for kk in 0..dims {
                f[kk] -= p.c * v[i][kk] + p.k1 * hv[kk] + p.k2 * g[i][kk];
            }
            f
        })
        .collect()
}

#[test]
fn grid_forces_equal_brute_force_at_n_500() {
    for (seed, dim) in [(1u64, 3usize), (2, 2), (3, 3)] {
        let mut rng = common::rng(seed);
        let n = 500;
        // Box sized for about 10 neighbours per agent, straddling the origin so negative cells occur.
        let side = if dim == 3 { 26.0 } else { 42.0 };
        let x = common::uniform_box(&mut rng, n, [-side; 3], [side; 3]);
        let v = common::uniform_box(&mut rng, n, [-2.0; 3], [2.0; 3]);
        let g = common::uniform_box(&mut rng, n, [-5.0; 3], [5.0; 3]);
        let h: Vec<[f64; 6]> = (0..n)
            .map(|_| std::array::from_fn(|_| rng.random_range(-3.0..3.0)))
            .collect();
        let dy = Dynamics::new(Params {
            dim,
            k1: 0.7,
            k2: 0.3,
            c: 1.5,
            ..Params::default()
        })
        .unwrap();
        let mut out = vec![[0.0; 3]; n];
        dy.accelerations(&mut CellGrid::new(), &x, &v, &g, &h, &mut out);
        let reference = brute_force(&dy, &x, &v, &g, &h);
        let links = common::edge_lengths(&x, dy.params.r, dim == 2).len();
        assert!(
            links > 5 * n / 2,
            "too few interactions to mean anything: {links}"
        );
        let mut worst = 0.0f64;
        for (a, b) in out.iter().zip(&reference) {
            for k in 0..3 {
                worst = worst.max((a[k] - b[k]).abs());
            }
        }
        eprintln!("dim {dim}: {links} links, max |grid - brute| = {worst:.2e}");
        assert!(worst <= 1e-12, "{worst}");
        if dim == 2 {
            assert!(
                out.iter().all(|f| f[2] == 0.0),
                "planar forces have no z component"
            );
        }
    }
}
