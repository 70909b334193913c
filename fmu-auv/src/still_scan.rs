//! The still-reference matrix of station keeping (docs/design.md §7): a reference held still
//! at a distance in each of the 26 directions of the cube, and dead ahead with a small
//! sideways offset either way, from several start headings. The test
//! `a_still_reference_is_reached_and_the_vehicle_comes_to_rest` and `examples/station_scan`
//! fly it through this one module, so that the scan's wider matrices judge what the test
//! judges.

use std::f64::consts::PI;

use crate::vehicle::{ControllerSet, Inputs, Vehicle, VehicleConfig};

/// One case: a vehicle at rest at the origin heading `psi0` [rad], its reference held at `q` [m].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Case {
    /// Start heading [rad].
    pub psi0: f64,
    /// The still reference, NED [m].
    pub q: [f64; 3],
}

/// The cases: start headings `k pi/2 + psi_offset` for `k < headings`; for each, every
/// distance [m] in each of the 26 cube directions, then dead ahead with each sideways offset
/// [m] of `sides`, first to starboard (`+s`) and then to port (`-s`).
pub fn cases(headings: usize, psi_offset: f64, distances: &[f64], sides: &[f64]) -> Vec<Case> {
    let mut cases = vec![];
    for k in 0..headings {
        let psi0 = k as f64 * PI / 2.0 + psi_offset;
        for &dist in distances {
            for dx in -1i32..=1 {
                for dy in -1i32..=1 {
                    for dz in -1i32..=1 {
                        if (dx, dy, dz) == (0, 0, 0) {
                            continue;
                        }
                        let d = [dx as f64, dy as f64, dz as f64];
                        let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                        cases.push(Case {
                            psi0,
                            q: d.map(|c| dist * c / n),
                        });
                    }
                }
            }
            for side in sides.iter().copied().chain(sides.iter().map(|s| -*s)) {
                let (s, c) = f64::sin_cos(psi0);
                cases.push(Case {
                    psi0,
                    q: [dist * c - side * s, dist * s + side * c, 0.0],
                });
            }
        }
    }
    cases
}

/// How a case ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outcome {
    /// The CG's distance from the reference at the end [m].
    pub error: f64,
    /// Yaw travel over the whole flight [rad]: the sum of the wrapped yaw steps.
    pub yaw_travel: f64,
    /// The largest |yaw rate| over the last 100 s [rad/s].
    pub late_yaw_rate: f64,
    /// Time a rotor spent saturated after the first 30 s [s].
    pub saturated_after_30s: f64,
}

impl Outcome {
    /// Station keeping's criteria: within 5 cm, under 3 pi of yaw travel, the yaw rate over
    /// the last 100 s under 0.005 rad/s and no rotor saturated after the first 30 s.
    pub fn holds(&self) -> bool {
        self.error <= 0.05
            && self.yaw_travel < 3.0 * PI
            && self.late_yaw_rate < 0.005
            && self.saturated_after_30s == 0.0
    }
}

/// Flies one case for `duration` seconds (at least 100) at a 0.1 s communication step.
pub fn fly(set: &ControllerSet, case: Case, duration: f64) -> Outcome {
    let cfg = VehicleConfig {
        euler0: [0.0, 0.0, case.psi0],
        ..VehicleConfig::default()
    };
    let mut veh = Vehicle::new(cfg, set, 0.0).expect("the default configuration is valid");
    let h = 0.1;
    let (mut error, mut yaw_travel, mut psi_prev, mut late_yaw_rate) =
        (0.0, 0.0, case.psi0, 0.0f64);
    let mut saturated_at_30 = 0.0;
    let steps = (duration / h).round() as usize;
    let inputs = Inputs {
        q_ref: case.q,
        ..Inputs::default()
    };
    for k in 1..=steps {
        veh.step(h, &inputs);
        let t = k as f64 * h;
        let o = veh.outputs();
        // The yaw output is wrapped: its travel is the sum of the wrapped steps.
        yaw_travel += ((o.euler[2] - psi_prev + PI).rem_euclid(2.0 * PI) - PI).abs();
        psi_prev = o.euler[2];
        if t > duration - 100.0 + 1e-9 {
            late_yaw_rate = late_yaw_rate.max(o.nu[5].abs());
        }
        if k == 300 {
            saturated_at_30 = o.saturated_time;
        }
        error = (0..3)
            .map(|i| (case.q[i] - o.x[i]).powi(2))
            .sum::<f64>()
            .sqrt();
    }
    Outcome {
        error,
        yaw_travel,
        late_yaw_rate,
        saturated_after_30s: veh.outputs().saturated_time - saturated_at_30,
    }
}

/// Flies every case on `threads` threads (each a contiguous share); the outcomes in case order.
pub fn fly_all(set: &ControllerSet, cases: &[Case], duration: f64, threads: usize) -> Vec<Outcome> {
    let share = cases.len().div_ceil(threads.max(1)).max(1);
    std::thread::scope(|scope| {
        let handles: Vec<_> = cases
            .chunks(share)
            .map(|chunk| {
                scope.spawn(move || {
                    chunk
                        .iter()
                        .map(|c| fly(set, *c, duration))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("a still-reference flight panicked"))
            .collect()
    })
}
