//! Replays one agent's references from a `shoal simulate` run (its `results.csv`) through a
//! single vehicle and prints the vehicle's state every EVERY seconds: how a vehicle of the
//! swarm flew, with its attitude, body velocities, thrust and torques, which the CSV does not
//! record.
//!
//! `cargo run --release -p fmu-auv --example replay -- INNER.json OUTER.json RESULTS.csv AGENT [EVERY]`

use fmu_auv::vehicle::{ControllerSet, Inputs, Vehicle, VehicleConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 4 {
        return Err("usage: replay INNER.json OUTER.json RESULTS.csv AGENT [EVERY]".into());
    }
    let part = |i: usize| -> Result<serde_json::Value, Box<dyn std::error::Error>> {
        Ok(serde_json::from_str(&std::fs::read_to_string(&args[i])?)?)
    };
    let doc = serde_json::json!({ "inner": part(0)?, "outer": part(1)? });
    let text = std::fs::read_to_string(&args[2])?;
    let agent: usize = args[3].parse()?;
    let every: f64 = args.get(4).map(|s| s.parse()).transpose()?.unwrap_or(1.0);
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().ok_or("empty CSV")?.split(',').collect();
    let column = |name: String| {
        head.iter()
            .position(|h| *h == name)
            .ok_or(format!("{}: no column {name}", args[2]))
    };
    let mut cols = vec![0];
    for what in ["q_ref", "p_ref"] {
        for k in 1..=3 {
            cols.push(column(format!("flock.agent[{agent}].{what}[{k}]"))?);
        }
    }
    let rows: Vec<Vec<f64>> = lines
        .map(|l| {
            let v: Vec<&str> = l.split(',').collect();
            cols.iter().map(|&c| v[c].parse()).collect()
        })
        .collect::<Result<_, _>>()?;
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
