//! Shared by the scenario tests: the paper's fields (same formulas as field.fmu) computed here,
//! independently of the crate, and small geometric helpers.
#![allow(dead_code)]

use fmu_flock::FieldSample;
use fmu_flock::graph::Graph;
use rand::{Rng, SeedableRng, rngs::StdRng};

/// Source of the paper's 3D quadratic field.
pub const SOURCE_3D: [f64; 3] = [1.0, 8.0, 5.0];

/// `F = (x-1)^2 + 2(y-8)^2 + 0.5(z-5)^2`.
pub fn quadratic_3d(x: &[f64; 3]) -> FieldSample {
    let d = [x[0] - 1.0, x[1] - 8.0, x[2] - 5.0];
    FieldSample {
        f: d[0] * d[0] + 2.0 * d[1] * d[1] + 0.5 * d[2] * d[2],
        grad: [2.0 * d[0], 4.0 * d[1], d[2]],
        hess: [2.0, 0.0, 0.0, 4.0, 0.0, 1.0],
    }
}

/// The sources of the planar field.
pub const SOURCES_2D: [[f64; 2]; 2] = [[-3.0, 12.0], [17.0, 5.0]];

/// `F = -exp(-0.01((x+3)^2 + (y-12)^2)) - exp(-0.02((x-17)^2 + (y-5)^2))` (z ignored).
pub fn two_gaussians(x: &[f64; 3]) -> FieldSample {
    let mut s = FieldSample::default();
    for (c, w) in [(SOURCES_2D[0], 0.01), (SOURCES_2D[1], 0.02)] {
        let (dx, dy) = (x[0] - c[0], x[1] - c[1]);
        let e = (-w * (dx * dx + dy * dy)).exp();
        s.f -= e;
        s.grad[0] += 2.0 * w * dx * e;
        s.grad[1] += 2.0 * w * dy * e;
        s.hess[0] += e * (2.0 * w - 4.0 * w * w * dx * dx);
        s.hess[1] -= e * 4.0 * w * w * dx * dy;
        s.hess[3] += e * (2.0 * w - 4.0 * w * w * dy * dy);
    }
    s
}

pub fn rng(seed: u64) -> StdRng {
    StdRng::seed_from_u64(seed)
}

pub fn uniform_box(rng: &mut StdRng, n: usize, lo: [f64; 3], hi: [f64; 3]) -> Vec<[f64; 3]> {
    (0..n)
        .map(|_| {
            let mut x = [0.0; 3];
            for k in 0..3 {
                x[k] = if hi[k] > lo[k] {
                    rng.random_range(lo[k]..hi[k])
                } else {
                    lo[k]
                };
            }
            x
        })
        .collect()
}

pub fn dist(a: &[f64; 3], b: &[f64; 3], planar: bool) -> f64 {
    let dz = if planar { 0.0 } else { a[2] - b[2] };
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + dz * dz).sqrt()
}

/// Lengths of all pairs closer than `r` (brute force, independent of the crate's grid).
pub fn edge_lengths(q: &[[f64; 3]], r: f64, planar: bool) -> Vec<f64> {
    let mut out = Vec::new();
    for i in 0..q.len() {
        for j in i + 1..q.len() {
            let d = dist(&q[i], &q[j], planar);
            if d < r {
                out.push(d);
            }
        }
    }
    out
}

pub fn min_pair(q: &[[f64; 3]], planar: bool) -> f64 {
    let mut m = f64::INFINITY;
    for i in 0..q.len() {
        for j in i + 1..q.len() {
            m = m.min(dist(&q[i], &q[j], planar));
        }
    }
    m
}

pub fn centroid(q: &[[f64; 3]]) -> [f64; 3] {
    let mut c = [0.0; 3];
    for x in q {
        for k in 0..3 {
            c[k] += x[k] / q.len() as f64;
        }
    }
    c
}

/// Unweighted proximity graph of the agents `idx` (brute force).
pub fn subgraph(q: &[[f64; 3]], idx: &[usize], r: f64, planar: bool) -> Graph {
    let mut edges = Vec::new();
    for (a, &i) in idx.iter().enumerate() {
        for (b, &j) in idx.iter().enumerate().skip(a + 1) {
            if dist(&q[i], &q[j], planar) < r {
                edges.push((a as u32, b as u32, 1.0));
            }
        }
    }
    Graph::from_edges(idx.len(), edges)
}

pub fn minmax(v: &[f64]) -> (f64, f64) {
    v.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
            (lo.min(*x), hi.max(*x))
        })
}
