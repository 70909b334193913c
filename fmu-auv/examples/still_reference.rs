//! Flies a vehicle at rest at the origin (heading north, or PSI0) towards a reference held still at
//! (N, E, D) and prints its history once a second, for 400 s unless SECONDS says otherwise: the
//! tool behind the test `a_still_reference_is_reached_and_the_vehicle_comes_to_rest`
//! (`examples/station_scan` runs its whole matrix).
//!
//! `cargo run --release -p fmu-auv --example still_reference -- N E D [SECONDS [CURRENT_N CURRENT_E CURRENT_D]]`
//!
//! `EVERY=k` prints every k-th 0.1 s step instead of every 10th; `PSI0=rad` sets the start
//! heading. The last column is station keeping's phase (`fmu_auv::station::Phase`, in order
//! from 0) while it settles, -1 otherwise.

use fmu_auv::shipped;
use fmu_auv::vehicle::{ControllerSet, Inputs, Vehicle, VehicleConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<f64> = std::env::args()
        .skip(1)
        .map(|a| a.parse())
        .collect::<Result<_, _>>()?;
    let q = [args[0], args[1], args[2]];
    let duration = args.get(3).copied().unwrap_or(400.0);
    let current = [
        args.get(4).copied().unwrap_or(0.0),
        args.get(5).copied().unwrap_or(0.0),
        args.get(6).copied().unwrap_or(0.0),
    ];
    let psi0 = std::env::var("PSI0").map_or(Ok(0.0), |v| v.parse())?;
    let cfg = VehicleConfig {
        euler0: [0.0, 0.0, psi0],
        ..VehicleConfig::default()
    };
    let set = ControllerSet::from_json_str(
        &shipped::controller_file(false),
        cfg.inner_period,
        cfg.outer_period,
    )?;
    let mut veh = Vehicle::new(cfg, &set, 0.0)?;
    println!("t,N,E,D,theta,psi,u,v,r,f,cg_error,saturated_time,phase");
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
            // `Station::to_array` starts at 11 in the body loop's state: settling at 5, phase 6.
            let aux = veh.snapshot().outer_aux;
            let phase = if aux.get(16).is_some_and(|v| *v != 0.0) {
                aux[17]
            } else {
                -1.0
            };
            println!(
                "{:.1},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.6},{:.6},{:.3},{:.4},{:.2},{phase}",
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
                o.saturated_time,
            );
        }
    }
    Ok(())
}
