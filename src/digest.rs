//! What the summary and the plots of a scenario need from its rows, gathered row by row while
//! the master steps, in memory that does not grow with the length of the run: running minima,
//! maxima and sums for the summary, and a thinned history (every k-th row, k doubling as the
//! run grows) for the plots.

use crate::models::FLOCK_ID;
use crate::scenario::Loaded;
use crate::scenario::VehicleModel;
use crate::swarm_geometry::{dist, groups, min_pairwise};

/// Distance [m] of a group's centroid from its source within which `time_to_0_5m` counts.
const NEAR: f64 = 0.5;

/// A reference counts as at its speed limit within this relative margin of it: the limit is a
/// projection, so |p_ref| equals v_max there up to rounding.
const AT_LIMIT_REL: f64 = 1e-9;

/// Values (f64) the plot history may hold: 16 MiB. The 20-agent scenarios keep every row of
/// a 600 s run at 0.1 s (6001 rows of 62 values); 100,000 agents keep a few rows.
const HISTORY_VALUES: usize = 1 << 21;

/// One row as the plots see it.
#[derive(Debug, Clone)]
pub struct Sample {
    pub t: f64,
    pub positions: Vec<[f64; 3]>,
    /// flock.lambda2 (NaN without the column).
    pub lambda2: f64,
    /// The first vehicle's track_error (NaN without the column).
    pub track_error: f64,
}

/// Every k-th row (k a power of two) and the last row, at most `cap` rows kept.
#[derive(Debug, Clone)]
pub struct History {
    kept: Vec<Sample>,
    /// The last row, when it is not the last kept one.
    last: Option<Sample>,
    stride: u64,
    seen: u64,
    cap: usize,
}

impl History {
    pub fn new(cap: usize) -> Self {
        History {
            kept: Vec::new(),
            last: None,
            stride: 1,
            seen: 0,
            cap: cap.max(2),
        }
    }

    pub fn push(&mut self, s: Sample) {
        if self.seen.is_multiple_of(self.stride) && self.kept.len() == self.cap {
            // Keep rows 0, 2k, 4k, ...: the same spacing throughout.
            let mut i = 0;
            self.kept.retain(|_| {
                i += 1;
                i % 2 == 1
            });
            self.stride *= 2;
        }
        if self.seen.is_multiple_of(self.stride) {
            self.kept.push(s);
            self.last = None;
        } else {
            self.last = Some(s);
        }
        self.seen += 1;
    }

    /// The rows kept, in time order, ending with the last row taken.
    pub fn samples(&self) -> impl Iterator<Item = &Sample> + Clone {
        self.kept.iter().chain(self.last.as_ref())
    }

    pub fn is_empty(&self) -> bool {
        self.kept.is_empty()
    }
}

/// The summary's quantities of a scenario run so far.
#[derive(Debug, Clone)]
pub struct Digest {
    loaded: Loaded,
    /// From this time on the second-half maxima are taken (s).
    t_half: f64,
    pos_cols: Vec<[Option<usize>; 3]>,
    lambda2_col: Option<usize>,
    links_col: Option<usize>,
    track_col: Option<usize>,
    /// Per agent: its reference position, its reference velocity, its vehicle's velocity.
    ref_cols: Vec<[Option<usize>; 3]>,
    p_ref_cols: Vec<[Option<usize>; 3]>,
    velocity_cols: Vec<[Option<usize>; 3]>,
    /// The flock's safety distance d_safe [m].
    d_safe: f64,
    /// The flock's reference speed limits v_max and vz_max [m/s] (0: none).
    v_max: f64,
    vz_max: f64,
    /// Reference samples (agent and row) at a speed limit, and all reference samples.
    at_limit: u64,
    limit_samples: u64,
    /// The previous row's time (s).
    t_prev: Option<f64>,
    /// Positions at the last row.
    pub last: Vec<[f64; 3]>,
    pub min_pair: f64,
    pub min_pair_after_5s: f64,
    pub min_pair_after_20s: f64,
    /// Time [s] some vehicle pair spent closer than d_safe.
    pub below_d_safe_s: f64,
    /// Largest distance [m] of a vehicle from its reference after the first 20 s.
    pub max_lag_after_20s: f64,
    /// The time [s] from which every group's centroid stayed within `NEAR` of its source,
    /// up to the last row (None while it is not).
    pub near_since: Option<f64>,
    /// Per agent, from `t_half` on: sums of |p_ref|^2 and of the vehicle's |v|^2, and the rows.
    ref_speed_sq: Vec<f64>,
    speed_sq: Vec<f64>,
    late_rows: u64,
    pub lambda2_last: Option<f64>,
    pub lambda2_min: Option<f64>,
    pub links_last: Option<f64>,
    track_sq: f64,
    track_n: u64,
    /// Per source: the largest centroid distance from `t_half` on.
    pub worst_second_half: Vec<f64>,
    pub history: History,
}

impl Digest {
    /// For a run of `loaded` from `start` to `stop` (s).
    pub fn new(loaded: &Loaded, start: f64, stop: f64) -> Self {
        let per_row = 3 * loaded.scenario.agents + 2;
        Digest {
            loaded: loaded.clone(),
            t_half: (start + stop) / 2.0,
            pos_cols: Vec::new(),
            lambda2_col: None,
            links_col: None,
            track_col: None,
            ref_cols: Vec::new(),
            p_ref_cols: Vec::new(),
            velocity_cols: Vec::new(),
            d_safe: loaded.flock_value("d_safe", |f| f.d_safe, |p| p.d_safe),
            v_max: loaded.flock_value("v_max", |f| f.v_max, |p| p.v_max),
            vz_max: loaded.flock_value("vz_max", |f| f.vz_max, |p| p.vz_max),
            at_limit: 0,
            limit_samples: 0,
            t_prev: None,
            last: Vec::new(),
            min_pair: f64::INFINITY,
            min_pair_after_5s: f64::INFINITY,
            min_pair_after_20s: f64::INFINITY,
            below_d_safe_s: 0.0,
            max_lag_after_20s: 0.0,
            near_since: None,
            ref_speed_sq: vec![0.0; loaded.scenario.agents],
            speed_sq: vec![0.0; loaded.scenario.agents],
            late_rows: 0,
            lambda2_last: None,
            lambda2_min: None,
            links_last: None,
            track_sq: 0.0,
            track_n: 0,
            worst_second_half: vec![0.0; loaded.sources_at(start).len()],
            history: History::new(HISTORY_VALUES / per_row),
        }
    }

    pub fn columns(&mut self, names: &[String]) {
        let col = |n: &str| names.iter().position(|c| c == n);
        self.pos_cols = self
            .loaded
            .position_columns()
            .iter()
            .map(|c| [col(&c[0]), col(&c[1]), col(&c[2])])
            .collect();
        let triples = |name: &dyn Fn(usize, usize) -> String| -> Vec<[Option<usize>; 3]> {
            (0..self.loaded.scenario.agents)
                .map(|i| [1, 2, 3].map(|k| col(&name(i, k))))
                .collect()
        };
        let q = fmu_flock::fmu::VarNames::declared();
        let v = fmu_auv::fmu::VarNames::declared();
        let flock = |name: String| format!("{FLOCK_ID}.{name}");
        self.ref_cols = triples(&|i, k| flock(q.q_ref.at(&[i + 1, k])));
        self.p_ref_cols = triples(&|i, k| flock(q.p_ref.at(&[i + 1, k])));
        self.velocity_cols = if self.loaded.scenario.vehicles.model == VehicleModel::Perfect {
            self.p_ref_cols.clone()
        } else {
            triples(&|i, k| self.loaded.vehicle_column(i, v.v, &[k]))
        };
        self.lambda2_col = col(&flock(q.lambda2.scalar().into()));
        self.links_col = col(&flock(q.links.scalar().into()));
        self.track_col = self.loaded.scenario.helix.as_ref().and_then(|_| {
            (self.loaded.scenario.agents > 0)
                .then(|| col(&self.loaded.vehicle_column(0, v.track_error, &[])))
                .flatten()
        });
    }

    pub fn row(&mut self, t: f64, values: &[f64]) {
        let pos: Vec<[f64; 3]> = self
            .pos_cols
            .iter()
            .map(|c| {
                let g = |k: usize| c[k].map_or(f64::NAN, |i| values[i]);
                [g(0), g(1), g(2)]
            })
            .collect();
        let s = &self.loaded.scenario;
        let dim = s.dim;
        let pair = min_pairwise(&pos, dim);
        self.min_pair = self.min_pair.min(pair);
        let since = t - s.experiment.start;
        if since >= 5.0 {
            self.min_pair_after_5s = self.min_pair_after_5s.min(pair);
        }
        if pair < self.d_safe
            && let Some(prev) = self.t_prev
        {
            self.below_d_safe_s += t - prev;
        }
        self.t_prev = Some(t);
        let triple = |c: &[Option<usize>; 3]| c.map(|i| i.map_or(f64::NAN, |i| values[i]));
        if since >= 20.0 {
            self.min_pair_after_20s = self.min_pair_after_20s.min(pair);
            for (x, c) in pos.iter().zip(&self.ref_cols) {
                let lag = dist(x, &triple(c), dim);
                // NaN (no reference column: no flock) never counts.
                self.max_lag_after_20s = self.max_lag_after_20s.max(lag);
            }
        }
        let sources = self.loaded.sources_at(t);
        let (_, centroids, _) = groups(&pos, &sources, dim);
        if !sources.is_empty() && centroids.iter().all(|c| *c <= NEAR) {
            self.near_since.get_or_insert(t);
        } else {
            self.near_since = None;
        }
        let vz_limited = self.vz_max > 0.0 && dim == 3;
        if self.v_max > 0.0 || vz_limited {
            for c in self
                .p_ref_cols
                .iter()
                .filter(|c| c.iter().all(Option::is_some))
            {
                let p = triple(c);
                let speed = (0..dim).map(|k| p[k] * p[k]).sum::<f64>().sqrt();
                let at = (self.v_max > 0.0 && speed >= self.v_max * (1.0 - AT_LIMIT_REL))
                    || (vz_limited && p[2].abs() >= self.vz_max * (1.0 - AT_LIMIT_REL));
                self.at_limit += u64::from(at);
                self.limit_samples += 1;
            }
        }
        if t >= self.t_half {
            self.late_rows += 1;
            let speed_sq = |c: &[Option<usize>; 3]| {
                let v = triple(c);
                (0..dim).map(|k| v[k] * v[k]).sum::<f64>()
            };
            for (sum, c) in self.ref_speed_sq.iter_mut().zip(&self.p_ref_cols) {
                *sum += speed_sq(c);
            }
            for (sum, c) in self.speed_sq.iter_mut().zip(&self.velocity_cols) {
                *sum += speed_sq(c);
            }
        }
        let lambda2 = self.lambda2_col.map(|i| values[i]);
        if let Some(l) = lambda2 {
            self.lambda2_last = Some(l);
            self.lambda2_min = Some(self.lambda2_min.map_or(l, |m| m.min(l)));
        }
        if let Some(i) = self.links_col {
            self.links_last = Some(values[i]);
        }
        let track = self.track_col.map(|i| values[i]);
        if let Some(e) = track
            && t >= 10.0
        {
            self.track_sq += e * e;
            self.track_n += 1;
        }
        if t >= self.t_half {
            for (w, c) in self.worst_second_half.iter_mut().zip(&centroids) {
                *w = w.max(*c);
            }
        }
        self.history.push(Sample {
            t,
            positions: pos.clone(),
            lambda2: lambda2.unwrap_or(f64::NAN),
            track_error: track.unwrap_or(f64::NAN),
        });
        self.last = pos;
    }

    /// The median over the agents of the RMS reference speed |p_ref| and of the RMS vehicle
    /// speed over the second half (from `t_half` on) [m/s]; None without such rows.
    pub fn median_rms_speeds_second_half(&self) -> (Option<f64>, Option<f64>) {
        let median = |sums: &[f64]| -> Option<f64> {
            let mut rms: Vec<f64> = sums
                .iter()
                .map(|s| (s / self.late_rows as f64).sqrt())
                .filter(|v| v.is_finite())
                .collect();
            if self.late_rows == 0 || rms.is_empty() {
                return None;
            }
            rms.sort_by(f64::total_cmp);
            let n = rms.len();
            Some(if n % 2 == 1 {
                rms[n / 2]
            } else {
                0.5 * (rms[n / 2 - 1] + rms[n / 2])
            })
        };
        (median(&self.ref_speed_sq), median(&self.speed_sq))
    }

    /// The share of reference samples (every agent at every row) at a speed limit; None
    /// without a limit or without reference columns.
    pub fn speed_limit_fraction(&self) -> Option<f64> {
        (self.limit_samples > 0).then(|| self.at_limit as f64 / self.limit_samples as f64)
    }

    /// Whether the rows have flock.lambda2 / the first vehicle's track_error (helix).
    pub fn has_lambda2(&self) -> bool {
        self.lambda2_col.is_some()
    }

    pub fn has_track_error(&self) -> bool {
        self.track_col.is_some()
    }

    /// RMS of the first vehicle's tracking error from t = 10 s on (helix scenarios).
    pub fn rms_tracking_error_after_10s(&self) -> Option<f64> {
        (self.track_n > 0).then(|| (self.track_sq / self.track_n as f64).sqrt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t: f64) -> Sample {
        Sample {
            t,
            positions: Vec::new(),
            lambda2: f64::NAN,
            track_error: f64::NAN,
        }
    }

    #[test]
    fn the_speed_limit_fraction_of_a_synthetic_series_is_the_analytic_value() {
        // Two agents over 31 rows: one reference at v_max = 0.3 m/s throughout, the other
        // below both limits (0.1 m/s sideways, 0.05 m/s down against vz_max = 0.1): half the
        // samples are at a limit. Then the other agent climbs at vz_max for the last 10 rows.
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.toml");
        std::fs::write(
            &path,
            r#"
name = "limits"
agents = 2
[experiment]
stop = 30.0
step = 1.0
[field]
kind = "quadratic"
c_f = 4.0
[flock]
v_max = 0.3
vz_max = 0.1
[vehicles]
model = "perfect"
[initial]
seed = 3
min = [0.0, 0.0, 0.0]
max = [30.0, 30.0, 30.0]
min_separation = 5.0
"#,
        )
        .unwrap();
        let loaded = crate::scenario::load(&path).unwrap();
        let mut names = vec!["time".to_owned()];
        for i in 1..=2 {
            for what in ["q_ref", "p_ref"] {
                names.extend((1..=3).map(|k| format!("flock.agent[{i}].{what}[{k}]")));
            }
        }
        let run = |climb_from: usize| {
            let mut d = Digest::new(&loaded, 0.0, 30.0);
            d.columns(&names);
            for r in 0..=30usize {
                let second = if r >= climb_from {
                    [0.0, 0.1, -0.1]
                } else {
                    [0.0, 0.1, 0.05]
                };
                let mut row = vec![r as f64];
                for p in [[0.3, 0.0, 0.0], second] {
                    row.extend([10.0, 10.0, 10.0]);
                    row.extend(p);
                }
                d.row(r as f64, &row);
            }
            d.speed_limit_fraction()
        };
        assert_eq!(run(usize::MAX), Some(0.5));
        assert_eq!(run(21), Some((31.0 + 10.0) / 62.0));
    }

    #[test]
    fn history_stays_within_its_cap_evenly_spaced_and_ends_at_the_last_row() {
        for n in [1u64, 2, 7, 8, 9, 100, 1000, 12345] {
            let mut h = History::new(8);
            for i in 0..n {
                h.push(sample(i as f64));
            }
            let t: Vec<f64> = h.samples().map(|s| s.t).collect();
            assert!(t.len() <= 9, "n = {n}: {} rows kept", t.len());
            assert_eq!(t[0], 0.0);
            assert_eq!(*t.last().unwrap(), (n - 1) as f64, "n = {n}");
            // The kept rows (all but a separate last one) are equally spaced.
            let kept = &t[..h.kept.len()];
            let gaps: Vec<f64> = kept.windows(2).map(|w| w[1] - w[0]).collect();
            assert!(gaps.iter().all(|g| *g == gaps[0]), "n = {n}: {kept:?}");
            // No more thinned than needed: at least half the cap is in use.
            assert!(n < 8 || h.kept.len() >= 4, "n = {n}: {kept:?}");
        }
    }
}
