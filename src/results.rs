//! Results of a run: `results.csv` (streamed, flushed at the end whatever the outcome), the
//! rows kept in memory for the summary and the plots, the progress bar, and `summary.json`.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use crate::master::Observer;

/// Writes every row to CSV (time first, then the columns, fmpy-style `component.variable`
/// names) and keeps them for the summary.
pub struct Recorder {
    csv: Option<BufWriter<File>>,
    pub columns: Vec<String>,
    pub times: Vec<f64>,
    pub rows: Vec<Vec<f64>>,
    bar: Option<ProgressBar>,
    stop: f64,
}

impl Recorder {
    /// `csv`: where to write (None: memory only); `progress`: show a bar up to `stop`.
    pub fn new(csv: Option<&Path>, progress: bool, stop: f64) -> std::io::Result<Self> {
        let csv = match csv {
            Some(p) => Some(BufWriter::new(File::create(p)?)),
            None => None,
        };
        let bar = progress.then(|| {
            let b = ProgressBar::new(1000);
            b.set_style(
                ProgressStyle::with_template("{bar:40} {msg}").expect("the template is valid"),
            );
            b
        });
        Ok(Recorder {
            csv,
            columns: Vec::new(),
            times: Vec::new(),
            rows: Vec::new(),
            bar,
            stop,
        })
    }

    pub fn column(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }

    /// The series of one column.
    pub fn series(&self, name: &str) -> Option<Vec<f64>> {
        let c = self.column(name)?;
        Some(self.rows.iter().map(|r| r[c]).collect())
    }

    /// Flushes the CSV and closes the bar.
    pub fn finish(&mut self) -> std::io::Result<()> {
        if let Some(b) = self.bar.take() {
            // Cleared: the summary printed next says where the run ended.
            b.finish_and_clear();
        }
        if let Some(w) = self.csv.as_mut() {
            w.flush()?;
        }
        Ok(())
    }
}

impl Observer for Recorder {
    fn columns(&mut self, names: &[String]) {
        self.columns = names.to_vec();
    }

    fn sample(&mut self, time: f64, values: &[f64]) -> std::io::Result<()> {
        if let Some(w) = self.csv.as_mut() {
            if self.times.is_empty() {
                write!(w, "time")?;
                for c in &self.columns {
                    write!(w, ",{c}")?;
                }
                writeln!(w)?;
            }
            // Shortest round-trip formatting: the CSV holds the exact doubles. (zmij, about
            // three times faster than std's; with std's, writing the rows cost a quarter of a
            // perfect-tracking run.)
            let mut buf = zmij::Buffer::new();
            w.write_all(buf.format(time).as_bytes())?;
            for &v in values {
                w.write_all(b",")?;
                w.write_all(buf.format(v).as_bytes())?;
            }
            w.write_all(b"\n")?;
        }
        self.times.push(time);
        self.rows.push(values.to_vec());
        Ok(())
    }

    fn progress(&mut self, time: f64, wall_s: f64) {
        if let Some(b) = &self.bar {
            let frac = (time / self.stop).clamp(0.0, 1.0);
            b.set_position((frac * 1000.0) as u64);
            let rtf = if wall_s > 0.0 { time / wall_s } else { 0.0 };
            b.set_message(format!(
                "t = {time:.1} / {:.1} s, {rtf:.1}x real time",
                self.stop
            ));
        }
    }
}

/// `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub scenario: String,
    pub description: String,
    pub agents: usize,
    pub status: String,
    /// Set when the run failed: instance, function, time and the FMU's last log lines.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub failure: Option<String>,
    pub coupling: String,
    pub initial_inputs: String,
    pub threads: usize,
    pub vehicles: String,
    pub final_positions: Vec<[f64; 3]>,
    pub sources: Vec<[f64; 3]>,
    pub distance_to_nearest_source: Vec<f64>,
    /// Per source: the distance from the centroid of the agents nearest to it.
    pub centroid_distance_to_source: Vec<f64>,
    /// Per source: the largest centroid distance over the second half of the run (the moving
    /// source of the time-varying scenario: after the flock has caught up).
    pub centroid_distance_max_second_half: Vec<f64>,
    /// Agents per source group (nearest source).
    pub group_sizes: Vec<usize>,
    pub min_pairwise_distance: f64,
    /// The same after the first 20 s (the planar criterion).
    pub min_pairwise_distance_after_20s: f64,
    /// Per source: the group of agents nearest to it at the end.
    pub groups: Vec<GroupReport>,
    pub lambda2_final: Option<f64>,
    pub lambda2_min: Option<f64>,
    pub links_final: Option<f64>,
    pub theorem2_margin: Option<f64>,
    pub theorem2: Option<serde_json::Value>,
    /// The sampled closed loop's spectral radius for both couplings (crate::stability).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sampled_loop: Option<serde_json::Value>,
    /// Helix: RMS tracking error after the first 10 s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rms_tracking_error_after_10s: Option<f64>,
    /// Macro steps completed.
    pub steps: u64,
    pub simulated_time_s: f64,
    pub wall_time_s: f64,
    /// Part of the wall time spent loading, instantiating and initialising the FMUs.
    pub setup_time_s: f64,
    pub real_time_factor: f64,
}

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
    pub size: usize,
    pub source_hull_margin: f64,
    pub nearest_agent_distance: f64,
    pub connected: bool,
}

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
        // Planar distances ignore z.
        assert_eq!(dist(&[0.0, 0.0, 5.0], &[3.0, 4.0, -5.0], 2), 5.0);
        assert_eq!(min_pairwise(&p, 3), 2.0);
    }
}
