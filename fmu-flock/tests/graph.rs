//! lambda2 against closed forms, weighted vs unweighted Laplacians, Lanczos vs dense.

mod common;

use fmu_flock::Params;
use fmu_flock::graph::{Graph, Lambda2Method};
use fmu_flock::neighbors::CellGrid;
use std::f64::consts::PI;

fn path(n: usize) -> Graph {
    Graph::from_edges(
        n,
        (0..n - 1).map(|i| (i as u32, i as u32 + 1, 1.0)).collect(),
    )
}
fn ring(n: usize) -> Graph {
    Graph::from_edges(
        n,
        (0..n)
            .map(|i| (i as u32, ((i + 1) % n) as u32, 1.0))
            .collect(),
    )
}
fn star(n: usize) -> Graph {
    Graph::from_edges(n, (1..n).map(|i| (0, i as u32, 1.0)).collect())
}
fn complete(n: usize) -> Graph {
    let mut e = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            e.push((i as u32, j as u32, 1.0));
        }
    }
    Graph::from_edges(n, e)
}
/// Cartesian grid graph with the given side lengths (1, 2 or 3 dimensions).
fn lattice(sides: &[usize]) -> Graph {
    let n: usize = sides.iter().product();
    let mut e = Vec::new();
    let mut stride = 1;
    for &s in sides {
        for i in 0..n {
            if (i / stride) % s + 1 < s {
                e.push((i as u32, (i + stride) as u32, 1.0));
            }
        }
        stride *= s;
    }
    Graph::from_edges(n, e)
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs().max(1e-300)
}

#[test]
fn closed_forms_dense_and_lanczos() {
    for n in 2..=40 {
        let cases = [
            ("path", path(n), 2.0 * (1.0 - (PI / n as f64).cos())),
            ("star", star(n), if n == 2 { 2.0 } else { 1.0 }),
            ("complete", complete(n), n as f64),
        ];
        for (name, g, expected) in cases
            .into_iter()
            .chain((n >= 3).then(|| ("ring", ring(n), 2.0 * (1.0 - (2.0 * PI / n as f64).cos()))))
        {
            let dense = g.lambda2();
            assert_eq!(dense.method, Lambda2Method::Dense);
            assert!(
                close(dense.value, expected, 1e-10),
                "{name}({n}): dense {} vs {expected}",
                dense.value
            );
            let lz = g.lambda2_lanczos(1e-12, 20);
            assert!(
                lz.converged && close(lz.value, expected, 1e-8),
                "{name}({n}): lanczos {lz:?} vs {expected}"
            );
        }
    }
}

#[test]
fn lanczos_on_large_graphs_matches_closed_forms() {
    let cases = [
        ("star 2000", star(2000), 1.0),
        ("complete 400", complete(400), 400.0),
        (
            "grid 30x30",
            lattice(&[30, 30]),
            2.0 * (1.0 - (PI / 30.0).cos()),
        ),
        (
            "grid 12x12x12",
            lattice(&[12, 12, 12]),
            2.0 * (1.0 - (PI / 12.0).cos()),
        ),
        (
            "grid 40x20",
            lattice(&[40, 20]),
            2.0 * (1.0 - (PI / 40.0).cos()),
        ),
    ];
    for (name, g, expected) in cases {
        let l = g.lambda2();
        assert_eq!(l.method, Lambda2Method::Lanczos, "{name}");
        eprintln!(
            "{name}: lambda2 {} (exact {expected}), residual {:.2e}, {} matvecs",
            l.value, l.residual, l.matvecs
        );
        assert!(l.converged, "{name}: {l:?}");
        assert!(
            close(l.value, expected, 1e-7),
            "{name}: {} vs {expected}",
            l.value
        );
    }
}

#[test]
fn lanczos_matches_dense_on_random_flocks() {
    let params = Params::default();
    let kernel = params.kernel();
    let mut grid = CellGrid::new();
    for seed in 0..3 {
        let mut rng = common::rng(seed);
        // About 10 neighbours each; retried until connected so lambda2 > 0 is nontrivial.
        let g = loop {
            let pos = common::uniform_box(&mut rng, 400, [0.0; 3], [42.0, 42.0, 42.0]);
            let g = Graph::proximity(&kernel, &mut grid, &pos, false, true);
            if g.is_connected() {
                break g;
            }
        };
        let dense = g.lambda2_dense();
        let lz = g.lambda2_lanczos(1e-10, 40);
        eprintln!(
            "random flock {seed}: dense {dense:.6e}, lanczos {:.6e} ({} matvecs)",
            lz.value, lz.matvecs
        );
        assert!(
            lz.converged && close(lz.value, dense, 1e-6),
            "{lz:?} vs {dense}"
        );
    }
}

#[test]
fn disconnected_graphs_have_zero_lambda2() {
    let mut e = path(10).edges;
    e.extend(path(10).edges.iter().map(|&(i, j, w)| (i + 10, j + 10, w)));
    let g = Graph::from_edges(20, e);
    assert_eq!(g.components(), 2);
    assert_eq!(g.lambda2().value, 0.0);
    assert!(g.lambda2_dense().abs() < 1e-12);
}

#[test]
fn weighted_equals_unweighted_where_all_weights_are_one() {
    // h = 0.9 makes rho_h = 1 up to 7.76 m: lattices of spacing d = 7 (diagonals 9.9 m > r)
    // have every a_ij = 1, so the weighted Laplacian is the unweighted one.
    let params = Params {
        h: 0.9,
        ..Params::default()
    };
    let kernel = params.kernel();
    let mut grid = CellGrid::new();
    let line: Vec<[f64; 3]> = (0..12).map(|i| [7.0 * i as f64, 0.0, 0.0]).collect();
    let sheet: Vec<[f64; 3]> = (0..30)
        .map(|i| [7.0 * (i % 6) as f64, 7.0 * (i / 6) as f64, 0.0])
        .collect();
    for (pos, expected) in [
        (line, 2.0 * (1.0 - (PI / 12.0).cos())),
        (sheet, 2.0 * (1.0 - (PI / 6.0).cos())),
    ] {
        let w = Graph::proximity(&kernel, &mut grid, &pos, false, true);
        let u = Graph::proximity(&kernel, &mut grid, &pos, false, false);
        assert!(w.edges.iter().all(|e| e.2 == 1.0));
        assert_eq!(w.laplacian_dense(), u.laplacian_dense());
        assert!(close(w.lambda2().value, expected, 1e-10));
        assert!(close(u.lambda2().value, expected, 1e-10));
        // With the paper's h = 0.2 every link of the uniform lattice has the same weight
        // a = rho_0.2(d_alpha / r_alpha) < 1, and lambda2 scales by exactly that weight.
        let k = Params::default().kernel();
        let a = k.adjacency(k.d_alpha);
        let w2 = Graph::proximity(&k, &mut grid, &pos, false, true);
        assert!(a < 0.2 && a > 0.15, "{a}");
        assert!(close(w2.lambda2().value, a * expected, 1e-9));
    }
}

#[test]
fn links_match_brute_force() {
    let params = Params::default();
    let kernel = params.kernel();
    let mut grid = CellGrid::new();
    let mut rng = common::rng(9);
    for planar in [false, true] {
        let pos = common::uniform_box(&mut rng, 600, [-60.0; 3], [60.0, 60.0, 60.0]);
        let g = Graph::proximity(&kernel, &mut grid, &pos, planar, true);
        assert_eq!(
            g.links(),
            common::edge_lengths(&pos, params.r, planar).len()
        );
        assert!(g.links() > 100);
    }
}
