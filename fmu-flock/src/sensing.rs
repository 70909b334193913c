//! What an agent knows of the field: the exact gradient and Hessian from field.fmu
//! (`sensing = exact`, the paper), or estimates from concentration samples alone
//! (`sensing = estimated`, [`crate::estimator`]).
//!
//! With `estimated`, agent i's samples at a step's start time t are:
//! - its own reading at t, weight 1;
//! - its own last [`OWN_SAMPLES`] readings before t, each where it was then, weight
//!   `exp(-(t - t_k) / memory)` (0 when `memory` is 0): a path of recent samples, which older
//!   ones leave as the field or the agent moves on;
//! - the readings at t of its neighbours within the interaction range r, weight 1.
//!
//! The estimate is held over the step as the exact inputs are; the readings of t join the
//! memory after it. The memory is part of the FMU state.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use crate::estimator::{Estimate, Fit, Sample, estimate};
use crate::neighbors::CellGrid;

/// The readings before the current one that an agent keeps of its own path.
pub const OWN_SAMPLES: usize = 16;

fmu_core::enumeration! {
    /// flock.fmu's `sensing`: where the gradient and Hessian of the gamma-agent come from.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
    #[serde(rename_all = "snake_case")]
    pub enum Sensing = "FlockSensing", "Where the gamma-agent's gradient and Hessian come from" {
        /// The inputs `agent[i].grad`, `agent[i].hess` (the paper).
        Exact = "exact": "the inputs agent[i].grad and agent[i].hess: the field's exact derivatives (the paper)",
        /// Fitted to the concentration readings `agent[i].sensor`.
        Estimated = "estimated": "fitted to the concentration readings agent[i].sensor: the agent's own along its recent path and its neighbours' within r (docs/design.md §8)",
    }
}

/// flock.fmu's output `fit` under exact sensing: the inputs were used.
pub const FIT_EXACT: i32 = 3;

/// flock.fmu's output `fit` for an estimate of this model.
pub fn fit_output(fit: Fit) -> i32 {
    match fit {
        Fit::Quadratic => 2,
        Fit::Linear => 1,
        Fit::None => 0,
    }
}

/// One reading of one agent.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct Reading {
    /// Where (m).
    at: [f64; 3],
    /// What the sensor read.
    value: f64,
    /// When (s).
    t: f64,
}

/// Each agent's own past readings, newest last.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Memory {
    own: Vec<VecDeque<Reading>>,
}

impl Memory {
    /// An empty memory for `n` agents.
    pub fn new(n: usize) -> Self {
        Memory {
            own: vec![VecDeque::with_capacity(OWN_SAMPLES + 1); n],
        }
    }

    /// The number of agents.
    pub fn len(&self) -> usize {
        self.own.len()
    }

    /// Whether it holds no agent.
    pub fn is_empty(&self) -> bool {
        self.own.is_empty()
    }

    /// Whether every stored reading is finite (a check of a restored FMU state).
    pub fn is_finite(&self) -> bool {
        self.own
            .iter()
            .flatten()
            .all(|r| r.t.is_finite() && r.at.iter().all(|a| a.is_finite()))
    }

    /// The estimates of every agent at time `t` from the memory and the readings `value` taken
    /// at `x` now (see the module docs), neighbours within `r`.
    #[allow(clippy::too_many_arguments)] // the readings, the time and the three settings
    pub fn estimates(
        &self,
        grid: &mut CellGrid,
        t: f64,
        x: &[[f64; 3]],
        value: &[f64],
        r: f64,
        memory: f64,
        planar: bool,
    ) -> Vec<Estimate> {
        let n = x.len();
        let mut neighbours: Vec<Vec<usize>> = vec![Vec::new(); n];
        if n > 1 && r > 0.0 && r.is_finite() && x.iter().flatten().all(|c| c.is_finite()) {
            grid.build(x, r, planar);
            grid.for_each_pair(|i, j, _, _| {
                neighbours[i].push(j);
                neighbours[j].push(i);
            });
        }
        let mut samples = Vec::new();
        (0..n)
            .map(|i| {
                samples.clear();
                let now = |j: usize| Sample {
                    at: x[j],
                    value: value[j],
                    weight: 1.0,
                };
                samples.push(now(i));
                if memory > 0.0 {
                    samples.extend(self.own[i].iter().map(|p| Sample {
                        at: p.at,
                        value: p.value,
                        weight: (-(t - p.t) / memory).exp(),
                    }));
                }
                // Pair order is unspecified: sort, so that the fit's sums run in one order.
                neighbours[i].sort_unstable();
                samples.extend(neighbours[i].iter().map(|&j| now(j)));
                estimate(x[i], &samples, planar)
            })
            .collect()
    }

    /// Adds the readings of time `t` to each agent's path, dropping the oldest beyond
    /// [`OWN_SAMPLES`].
    pub fn record(&mut self, t: f64, x: &[[f64; 3]], value: &[f64]) {
        for ((own, at), value) in self.own.iter_mut().zip(x).zip(value) {
            if own.len() == OWN_SAMPLES {
                own.pop_front();
            }
            own.push_back(Reading {
                at: *at,
                value: *value,
                t,
            });
        }
    }
}
