//! The paper's §5.3 scenario under perfect tracking: 27 planar agents, two Gaussian sources.

mod common;

use common::{SOURCES_2D, dist, edge_lengths, min_pair, minmax, subgraph, two_gaussians};
use fmu_flock::graph::Graph;
use fmu_flock::neighbors::CellGrid;
use fmu_flock::{Network, Params};

/// Planar gains: the field is flat (gradients 0.02–0.2), so k2 is 300x the 3D value.
fn planar_params() -> Params {
    Params {
        dim: 2,
        c: 2.0,
        k1: 0.0,
        k2: 30.0,
        ..Params::default()
    }
}

/// Convex hull (Andrew's monotone chain), counter-clockwise.
fn hull(pts: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut p = pts.to_vec();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut h: Vec<[f64; 2]> = Vec::new();
    for pass in 0..2 {
        let start = h.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &x in iter {
            while h.len() >= start + 2 && cross(h[h.len() - 2], h[h.len() - 1], x) <= 0.0 {
                h.pop();
            }
            h.push(x);
        }
        h.pop();
    }
    h
}

/// Smallest signed distance from `x` to the hull edges (positive inside).
fn inside_margin(h: &[[f64; 2]], x: [f64; 2]) -> f64 {
    (0..h.len())
        .map(|i| {
            let (a, b) = (h[i], h[(i + 1) % h.len()]);
            let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
            ((b[0] - a[0]) * (x[1] - a[1]) - (b[1] - a[1]) * (x[0] - a[0])) / len
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn hull_helper_is_right() {
    let sq = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0], [1.0, 1.0]];
    let h = hull(&sq);
    assert_eq!(h.len(), 4);
    assert!((inside_margin(&h, [1.0, 1.0]) - 1.0).abs() < 1e-12);
    assert!(inside_margin(&h, [3.0, 1.0]) < 0.0);
}

#[test]
fn twenty_seven_agents_split_between_two_sources() {
    let params = planar_params();
    let d = params.d;
    for seed in 1..=5u64 {
        let mut rng = common::rng(100 + seed);
        let q0 = common::uniform_box(&mut rng, 27, [-15.0, -5.0, 0.0], [30.0, 25.0, 0.0]);
        let mut net = Network::new(params.clone(), q0, vec![[0.0; 3]; 27]).unwrap();
        let dt = 0.1;
        let mut min_after_20 = f64::INFINITY;
        for step in 1..=6000 {
            net.step_closed_loop(dt, &mut two_gaussians);
            if step as f64 * dt >= 20.0 - 1e-9 {
                min_after_20 = min_after_20.min(min_pair(net.q(), true));
            }
        }
        let q = net.q();
        let groups: Vec<Vec<usize>> = (0..2)
            .map(|s| {
                (0..q.len())
                    .filter(|&i| {
                        let d0 = dist(&q[i], &[SOURCES_2D[0][0], SOURCES_2D[0][1], q[i][2]], true);
                        let d1 = dist(&q[i], &[SOURCES_2D[1][0], SOURCES_2D[1][1], q[i][2]], true);
                        (d0 <= d1) == (s == 0)
                    })
                    .collect()
            })
            .collect();
        let edges = edge_lengths(q, params.r, true);
        let (lo, _) = minmax(&edges);
        let g = Graph::proximity(&net.dynamics().kernel, &mut CellGrid::new(), q, true, true);
        let mut report = format!("seed {seed}: split {}/{}", groups[0].len(), groups[1].len());
        for (s, grp) in groups.iter().enumerate() {
            let src = SOURCES_2D[s];
            let pts: Vec<[f64; 2]> = grp.iter().map(|&i| [q[i][0], q[i][1]]).collect();
            let margin = if pts.len() >= 3 {
                inside_margin(&hull(&pts), src)
            } else {
                f64::NEG_INFINITY
            };
            let nearest = grp
                .iter()
                .map(|&i| dist(&q[i], &[src[0], src[1], q[i][2]], true))
                .fold(f64::INFINITY, f64::min);
            let c = grp.iter().fold([0.0; 2], |c, &i| {
                [
                    c[0] + q[i][0] / grp.len() as f64,
                    c[1] + q[i][1] / grp.len() as f64,
                ]
            });
            let cerr = ((c[0] - src[0]).powi(2) + (c[1] - src[1]).powi(2)).sqrt();
            let connected = subgraph(q, grp, params.r, true).is_connected();
            report += &format!(
                "; source {s}: hull margin {margin:.2} m, nearest {:.3} d, centroid error {cerr:.2} m, connected {connected}",
                nearest / d
            );
            assert!(
                grp.len() >= 8,
                "seed {seed}: group {s} has {} agents",
                grp.len()
            );
            assert!(connected, "seed {seed}: group {s} disconnected");
            assert!(
                margin > 0.0,
                "seed {seed}: source {s} outside its group's hull"
            );
            assert!(
                nearest < 0.6 * d,
                "seed {seed}: nearest agent to source {s} at {nearest}"
            );
            if s == 0 {
                assert!(cerr < 2.5, "seed {seed}: centroid of group 0 off by {cerr}");
            }
        }
        eprintln!(
            "{report}; min distance after 20 s {:.3} d; shortest edge at 600 s {:.3} d; lambda2 {:.4}; connected {}",
            min_after_20 / d,
            lo / d,
            g.lambda2().value,
            g.is_connected()
        );
        assert!(
            min_after_20 > 0.75 * d,
            "seed {seed}: min distance {min_after_20}"
        );
        assert!(lo > 0.85 * d, "seed {seed}: shortest edge {lo}");
        assert!(g.is_connected(), "seed {seed}: flock disconnected");
        // Planar mode: z stays at its start value.
        assert!(q.iter().all(|x| x[2] == 0.0) && net.p().iter().all(|v| v[2] == 0.0));
    }
}
