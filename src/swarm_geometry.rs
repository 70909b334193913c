//! The geometry of the swarm's positions that the summary, the digest and the plots share:
//! distances in the scenario's dimension, the closest pair, groups by nearest source, connected
//! components of the proximity graph and the convex hull of a group.

use serde::Serialize;

/// Distance in the scenario's dimension (x, y only when planar).
pub fn dist(a: &[f64; 3], b: &[f64; 3], dim: usize) -> f64 {
    (0..dim).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt()
}

/// Smallest pairwise distance of one set of positions.
pub fn min_pairwise(p: &[[f64; 3]], dim: usize) -> f64 {
    let mut m = f64::INFINITY;
    for i in 0..p.len() {
        for j in i + 1..p.len() {
            m = m.min(dist(&p[i], &p[j], dim));
        }
    }
    m
}

/// Groups agents by nearest source; returns (group sizes, centroid distance per source,
/// distance of each agent to its nearest source).
pub fn groups(
    positions: &[[f64; 3]],
    sources: &[[f64; 3]],
    dim: usize,
) -> (Vec<usize>, Vec<f64>, Vec<f64>) {
    let mut sums = vec![[0.0; 3]; sources.len()];
    let mut sizes = vec![0usize; sources.len()];
    let mut nearest = Vec::new();
    for p in positions {
        let (j, d) = sources
            .iter()
            .enumerate()
            .map(|(j, s)| (j, dist(p, s, dim)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap_or((0, f64::NAN));
        nearest.push(d);
        if !sources.is_empty() {
            sizes[j] += 1;
            for k in 0..3 {
                sums[j][k] += p[k];
            }
        }
    }
    let centroid = sources
        .iter()
        .enumerate()
        .map(|(j, s)| {
            if sizes[j] == 0 {
                f64::NAN
            } else {
                let c = [
                    sums[j][0] / sizes[j] as f64,
                    sums[j][1] / sizes[j] as f64,
                    sums[j][2] / sizes[j] as f64,
                ];
                dist(&c, s, dim)
            }
        })
        .collect();
    (sizes, centroid, nearest)
}

/// Convex hull (x, y) by Andrew's monotone chain, counter-clockwise.
pub fn hull(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut p = points.to_vec();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut h: Vec<[f64; 2]> = Vec::new();
    for pass in 0..2 {
        let start = h.len();
        let pts: Vec<[f64; 2]> = if pass == 0 {
            p.clone()
        } else {
            p.iter().rev().copied().collect()
        };
        for x in pts {
            while h.len() >= start + 2 && cross(h[h.len() - 2], h[h.len() - 1], x) <= 0.0 {
                h.pop();
            }
            h.push(x);
        }
        h.pop();
    }
    h
}

/// Signed distance of x inside the hull (negative: outside); -inf for fewer than 3 points.
pub fn hull_margin(h: &[[f64; 2]], x: [f64; 2]) -> f64 {
    if h.len() < 3 {
        return f64::NEG_INFINITY;
    }
    (0..h.len())
        .map(|i| {
            let (a, b) = (h[i], h[(i + 1) % h.len()]);
            let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
            ((b[0] - a[0]) * (x[1] - a[1]) - (b[1] - a[1]) * (x[0] - a[0])) / len
        })
        .fold(f64::INFINITY, f64::min)
}

/// The connected components of the graph of `p` with links shorter than r (0 without agents).
pub fn components(p: &[[f64; 3]], r: f64, dim: usize) -> usize {
    let mut label: Vec<usize> = (0..p.len()).collect();
    fn root(label: &mut [usize], mut i: usize) -> usize {
        while label[i] != i {
            label[i] = label[label[i]];
            i = label[i];
        }
        i
    }
    for i in 0..p.len() {
        for j in i + 1..p.len() {
            if dist(&p[i], &p[j], dim) < r {
                let (a, b) = (root(&mut label, i), root(&mut label, j));
                label[a] = b;
            }
        }
    }
    (0..p.len()).filter(|&i| root(&mut label, i) == i).count()
}

/// Whether the agents `members` form a connected graph with links shorter than r.
pub fn connected(p: &[[f64; 3]], members: &[usize], r: f64, dim: usize) -> bool {
    if members.is_empty() {
        return false;
    }
    let mut seen = vec![false; members.len()];
    let mut stack = vec![0];
    seen[0] = true;
    while let Some(i) = stack.pop() {
        for j in 0..members.len() {
            if !seen[j] && dist(&p[members[i]], &p[members[j]], dim) < r {
                seen[j] = true;
                stack.push(j);
            }
        }
    }
    seen.iter().all(|&s| s)
}

/// Per source group at the end: (source inside the group's hull by this margin, nearest
/// agent's distance, group connected).
#[derive(Debug, Clone, Serialize)]
pub struct GroupReport {
    /// Agents in the group.
    pub size: usize,
    /// Distance of the source inside (positive) or outside the group's convex hull (m).
    pub source_hull_margin: f64,
    /// Distance of the nearest agent to the source (m).
    pub nearest_agent_distance: f64,
    /// Whether the group's proximity graph is connected.
    pub connected: bool,
}

/// Groups agents by nearest source and reports each group (r: interaction range, m).
pub fn group_reports(p: &[[f64; 3]], sources: &[[f64; 3]], r: f64, dim: usize) -> Vec<GroupReport> {
    let nearest_source = |x: &[f64; 3]| {
        sources
            .iter()
            .enumerate()
            .map(|(j, s)| (j, dist(x, s, dim)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(j, _)| j)
    };
    sources
        .iter()
        .enumerate()
        .map(|(j, s)| {
            let members: Vec<usize> = (0..p.len())
                .filter(|&i| nearest_source(&p[i]) == Some(j))
                .collect();
            let pts: Vec<[f64; 2]> = members.iter().map(|&i| [p[i][0], p[i][1]]).collect();
            GroupReport {
                size: members.len(),
                source_hull_margin: hull_margin(&hull(&pts), [s[0], s[1]]),
                nearest_agent_distance: members
                    .iter()
                    .map(|&i| dist(&p[i], s, dim))
                    .fold(f64::INFINITY, f64::min),
                connected: connected(p, &members, r, dim),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_margin_inside_and_outside() {
        let h = hull(&[[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0], [2.0, 2.0]]);
        assert_eq!(h.len(), 4);
        assert!((hull_margin(&h, [2.0, 1.0]) - 1.0).abs() < 1e-12);
        assert!(hull_margin(&h, [5.0, 2.0]) < 0.0);
        assert_eq!(hull_margin(&h[..2], [0.0, 0.0]), f64::NEG_INFINITY);
    }

    #[test]
    fn groups_by_nearest_source() {
        let p = [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [10.0, 0.0, 0.0]];
        let s = [[1.0, 0.0, 0.0], [10.0, 1.0, 0.0]];
        let (sizes, centroid, nearest) = groups(&p, &s, 3);
        assert_eq!(sizes, vec![2, 1]);
        assert!(centroid[0].abs() < 1e-12 && (centroid[1] - 1.0).abs() < 1e-12);
        assert_eq!(nearest, vec![1.0, 1.0, 1.0]);
        assert!(connected(&p, &[0, 1], 2.5, 3) && !connected(&p, &[0, 1, 2], 2.5, 3));
        assert_eq!(components(&p, 2.5, 3), 2);
        assert_eq!(components(&p, 1e9, 3), 1);
        assert_eq!(components(&[], 2.5, 3), 0);
        // Planar distances ignore z.
        assert_eq!(dist(&[0.0, 0.0, 5.0], &[3.0, 4.0, -5.0], 2), 5.0);
        assert_eq!(min_pairwise(&p, 3), 2.0);
    }
}
