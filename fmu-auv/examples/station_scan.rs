//! Station-keeping scan (issue 20 item 3): a still reference 2, 5 and 10 m away in each of the
//! 26 cube directions, from 4 start headings, plus references dead ahead with 1, 2 and 5 cm of
//! sideways offset; each flown for 400 s at a 0.1 s communication step. Prints one line per
//! failing case and the worst final error, yaw travel and late yaw rate.
//!
//! `cargo run --release -p fmu-auv --example station_scan -- [seconds=400] [psi=0.3]
//! [headings=4] [dist=2,5,10] [side=0.01,0.02,0.05]`: start headings k pi/2 + psi for k below
//! `headings`, the distances [m] and the sideways offsets [m] (each both ways) to scan.

use std::f64::consts::PI;

use fmu_auv::vehicle::{ControllerSet, Inputs, Vehicle, VehicleConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // `key=value` arguments, each with the matrix as its default.
    let arg = |key: &str| {
        std::env::args()
            .skip(1)
            .find_map(|a| a.strip_prefix(&format!("{key}=")).map(str::to_owned))
    };
    let list = |key: &str, default: &[f64]| -> Result<Vec<f64>, std::num::ParseFloatError> {
        arg(key).map_or(Ok(default.to_vec()), |v| {
            v.split(',').map(|x| x.parse()).collect()
        })
    };
    let duration: f64 = arg("seconds").map_or(Ok(400.0), |a| a.parse())?;
    let psi_offset: f64 = arg("psi").map_or(Ok(0.3), |a| a.parse())?;
    let distances = list("dist", &[2.0, 5.0, 10.0])?;
    let sides = list("side", &[0.01, 0.02, 0.05])?;
    let headings: usize = arg("headings").map_or(Ok(4), |a| a.parse())?;
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../controllers/");
    let part = |name: &str| -> Result<serde_json::Value, Box<dyn std::error::Error>> {
        Ok(serde_json::from_str(&std::fs::read_to_string(format!(
            "{root}{name}.json"
        ))?)?)
    };
    let doc = serde_json::json!({ "inner": part("inner")?, "outer": part("outer")? });
    let cfg = VehicleConfig::default();
    let set = ControllerSet::from_json_str(&doc.to_string(), cfg.inner_period, cfg.outer_period)?;
    let mut cases = vec![];
    for k in 0..headings {
        let psi0 = k as f64 * PI / 2.0 + psi_offset;
        for &dist in &distances {
            for dx in -1i32..=1 {
                for dy in -1i32..=1 {
                    for dz in -1i32..=1 {
                        if (dx, dy, dz) == (0, 0, 0) {
                            continue;
                        }
                        let d = [dx as f64, dy as f64, dz as f64];
                        let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                        cases.push((psi0, d.map(|c| dist * c / n)));
                    }
                }
            }
            for side in sides.iter().flat_map(|s| [*s, -*s]) {
                let (s, c) = f64::sin_cos(psi0);
                cases.push((psi0, [dist * c - side * s, dist * s + side * c, 0.0]));
            }
        }
    }
    let results: Vec<_> = std::thread::scope(|scope| {
        let chunks: Vec<_> = cases.chunks(cases.len().div_ceil(2)).collect();
        let handles: Vec<_> = chunks
            .into_iter()
            .map(|chunk| {
                let set = &set;
                let cfg = &cfg;
                scope.spawn(move || {
                    chunk
                        .iter()
                        .map(|&(psi0, q)| (psi0, q, fly(set, cfg, psi0, q, duration)))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap())
            .collect()
    });
    let (mut we, mut wy, mut wr, mut failures) = (0.0f64, 0.0f64, 0.0f64, 0);
    for (psi0, q, (err, travel, late)) in &results {
        we = we.max(*err);
        wy = wy.max(*travel);
        wr = wr.max(*late);
        if !(*err <= 0.05 && *travel < 3.0 * PI && *late < 0.005) {
            failures += 1;
            println!(
                "FAIL psi0 {psi0:.2} q [{:.3}, {:.3}, {:.3}]: {err:.4} m, yaw travel {travel:.2} rad, late |r| {late:.4} rad/s",
                q[0], q[1], q[2]
            );
        }
    }
    // The closest calls: the largest final errors.
    let mut by_error: Vec<_> = results.iter().collect();
    by_error.sort_by(|a, b| b.2.0.total_cmp(&a.2.0));
    for (psi0, q, (err, travel, late)) in by_error.iter().take(5) {
        println!(
            "largest: psi0 {psi0:.2} q [{:.3}, {:.3}, {:.3}]: {err:.4} m, yaw travel {travel:.2} rad, late |r| {late:.5} rad/s",
            q[0], q[1], q[2]
        );
    }
    println!(
        "{} cases, {failures} failing; worst final error {we:.4} m, worst yaw travel {wy:.2} rad, worst late yaw rate {wr:.5} rad/s",
        results.len()
    );
    Ok(())
}

/// (final CG error [m], yaw travel [rad], largest |yaw rate| over the last 100 s [rad/s]).
fn fly(
    set: &ControllerSet,
    cfg: &VehicleConfig,
    psi0: f64,
    q: [f64; 3],
    duration: f64,
) -> (f64, f64, f64) {
    let cfg = VehicleConfig {
        euler0: [0.0, 0.0, psi0],
        ..*cfg
    };
    let mut veh = Vehicle::new(cfg, set, 0.0).unwrap();
    let h = 0.1;
    let (mut travel, mut psi_prev, mut late, mut err) = (0.0, psi0, 0.0f64, 0.0);
    let steps = (duration / h).round() as usize;
    for k in 1..=steps {
        veh.step(
            h,
            &Inputs {
                q_ref: q,
                ..Inputs::default()
            },
        );
        let o = veh.outputs();
        let mut dpsi = o.euler[2] - psi_prev;
        dpsi = (dpsi + PI).rem_euclid(2.0 * PI) - PI;
        travel += dpsi.abs();
        psi_prev = o.euler[2];
        if k as f64 * h > duration - 100.0 {
            late = late.max(o.nu[5].abs());
        }
        err = (0..3).map(|i| (q[i] - o.x[i]).powi(2)).sum::<f64>().sqrt();
    }
    (err, travel, late)
}
