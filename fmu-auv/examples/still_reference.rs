//! Flies a vehicle at rest at the origin (heading north) towards a reference held still at
//! (N, E, D) and prints its history once a second: the tool behind the test
//! `a_still_reference_5m_away_is_reached_by_the_centre_of_gravity_without_circling`.
//!
//! `cargo run --release -p fmu-auv --example still_reference -- N E D [SECONDS [CURRENT_N CURRENT_E CURRENT_D]]`
//!
//! `EVERY=k` prints every k-th 0.1 s step instead of every 10th.

use fmu_auv::vehicle::{ControllerSet, Inputs, Vehicle, VehicleConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<f64> = std::env::args()
        .skip(1)
        .map(|a| a.parse())
        .collect::<Result<_, _>>()?;
    let q = [args[0], args[1], args[2]];
    let duration = args.get(3).copied().unwrap_or(90.0);
    let current = [
        args.get(4).copied().unwrap_or(0.0),
        args.get(5).copied().unwrap_or(0.0),
        args.get(6).copied().unwrap_or(0.0),
    ];
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../controllers/");
    let part = |name: &str| -> Result<serde_json::Value, Box<dyn std::error::Error>> {
        Ok(serde_json::from_str(&std::fs::read_to_string(format!(
            "{root}{name}.json"
        ))?)?)
    };
    let doc = serde_json::json!({ "inner": part("inner")?, "outer": part("outer")? });
    let cfg = VehicleConfig::default();
    let set = ControllerSet::from_json_str(&doc.to_string(), cfg.inner_period, cfg.outer_period)?;
    let mut veh = Vehicle::new(cfg, &set, 0.0)?;
    println!("t,N,E,D,theta,psi,u,v,r,f,cg_error,saturated_time");
    let h = 0.1;
    for k in 1..=(duration / h).round() as usize {
        veh.step(
            h,
            &Inputs {
                q_ref: q,
                current,
                ..Inputs::default()
            },
        );
        if k % std::env::var("EVERY").map_or(10, |v| v.parse().unwrap_or(10)) == 0 {
            let o = veh.outputs();
            println!(
                "{:.1},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.4},{:.4},{:.3},{:.4},{:.2}",
                k as f64 * h,
                o.x[0],
                o.x[1],
                o.x[2],
                o.euler[1],
                o.euler[2],
                o.nu[0],
                o.nu[1],
                o.nu[5],
                o.f,
                o.track_error,
                o.saturated_time
            );
        }
    }
    Ok(())
}
