//! Replays a recorded reference (lines `t qx qy qz px py pz`, the communication points of a
//! co-simulation) through one vehicle and prints its state every `EVERY` seconds.
//!
//! `cargo run --release -p fmu-auv --example replay -- INNER.json OUTER.json REF.txt [EVERY]`

use fmu_auv::vehicle::{ControllerSet, Inputs, Vehicle, VehicleConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let inner: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&args[0])?)?;
    let outer: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&args[1])?)?;
    let rows: Vec<Vec<f64>> = std::fs::read_to_string(&args[2])?
        .lines()
        .map(|l| l.split_whitespace().map(|v| v.parse().unwrap()).collect())
        .collect();
    let every: f64 = args.get(3).map(|s| s.parse()).transpose()?.unwrap_or(1.0);
    let doc = serde_json::json!({ "inner": inner, "outer": outer });
    let cfg = VehicleConfig {
        x0: [rows[0][1], rows[0][2], rows[0][3]],
        ..VehicleConfig::default()
    };
    let ctrl = ControllerSet::from_json_str(&doc.to_string(), cfg.inner_period, cfg.outer_period)?;
    let mut veh = Vehicle::new(cfg, &ctrl, rows[0][0])?;
    for w in rows.windows(2) {
        let (r, next) = (&w[0], &w[1]);
        veh.step(
            next[0] - r[0],
            &Inputs {
                q_ref: [r[1], r[2], r[3]],
                p_ref: [r[4], r[5], r[6]],
                ..Inputs::default()
            },
        );
        if ((next[0] / every).round() * every - next[0]).abs() < 1e-6 {
            let o = veh.outputs();
            let e: Vec<f64> = (0..3).map(|i| next[1 + i] - o.x[i]).collect();
            println!(
                "t {:6.1} q-x {:6.2?} euler {:6.2?} nu {:6.2?} f {:5.2} tau {:7.4?}",
                next[0], e, o.euler, o.nu, o.f, o.tau
            );
        }
    }
    Ok(())
}
