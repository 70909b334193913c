//! Scans the directions a reference can leave a vehicle at rest in: the vehicle starts at the
//! origin heading north, the reference starts on it and accelerates at ACCEL (m/s^2, `inf` for
//! a jump) to SPEED (m/s) along a direction of the given elevation and azimuth. Prints the
//! final position error after SECONDS (400 s by default) per direction; `TRACE=el,az` prints
//! one run's history. (The test `body_frame_guidance_follows_a_reference_leaving_in_any_direction`
//! is one such scan at 0.3 m/s and 0.1 m/s^2 over 120 s.)
//!
//! `cargo run --release -p fmu-auv --example direction_scan -- INNER.json OUTER.json [SPEED [ACCEL [SECONDS]]]`

use fmu_auv::vehicle::{ControllerSet, Inputs, Vehicle, VehicleConfig};

/// Distance travelled and speed at time t of a ramp to `speed` at `accel`.
fn ramp(speed: f64, accel: f64, t: f64) -> (f64, f64) {
    let tr = if accel.is_finite() {
        speed / accel
    } else {
        0.0
    };
    if t < tr {
        (0.5 * accel * t * t, accel * t)
    } else {
        (0.5 * speed * tr + speed * (t - tr), speed)
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let part = |i: usize| -> Result<serde_json::Value, Box<dyn std::error::Error>> {
        Ok(serde_json::from_str(&std::fs::read_to_string(&args[i])?)?)
    };
    let doc = serde_json::json!({ "inner": part(0)?, "outer": part(1)? });
    let speed: f64 = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(0.3);
    let accel: f64 = args.get(3).map(|s| s.parse()).transpose()?.unwrap_or(0.1);
    let duration: f64 = args.get(4).map(|s| s.parse()).transpose()?.unwrap_or(400.0);
    let cfg = VehicleConfig::default();
    let ctrl = ControllerSet::from_json_str(&doc.to_string(), cfg.inner_period, cfg.outer_period)?;
    let trace: Option<(f64, f64)> = match std::env::var("TRACE") {
        Ok(v) => {
            let (a, b) = v.split_once(',').ok_or("TRACE=el,az")?;
            Some((a.parse()?, b.parse()?))
        }
        Err(_) => None,
    };
    let els = trace.map_or(vec![-60.0, -20.0, -10.0, 0.0, 10.0, 20.0, 60.0], |t| {
        vec![t.0]
    });
    let azs = trace.map_or(vec![0.0, 45.0, 90.0, 135.0, 180.0, -135.0, -90.0], |t| {
        vec![t.1]
    });
    println!(
        "final error [m] after {duration} s at {speed} m/s (rows: elevation, columns: azimuth)"
    );
    println!(
        "{:>6}{}",
        "",
        azs.iter().map(|a| format!("{a:>8}")).collect::<String>()
    );
    for &el in &els {
        let mut row = format!("{el:>6}");
        for &az in &azs {
            let (e, a) = (f64::to_radians(el), f64::to_radians(az));
            // NED: positive elevation is up, -z.
            let d = [e.cos() * a.cos(), e.cos() * a.sin(), -e.sin()];
            let mut veh = Vehicle::new(cfg, &ctrl, 0.0)?;
            let (h, mut t) = (0.1, 0.0);
            while t < duration - 1e-9 {
                let (dist, s) = ramp(speed, accel, t);
                veh.step(
                    h,
                    &Inputs {
                        q_ref: d.map(|c| c * dist),
                        p_ref: d.map(|c| c * s),
                        ..Inputs::default()
                    },
                );
                t += h;
                let o = veh.outputs();
                if trace.is_some() && (t * 10.0).round() as i64 % 5 == 0 {
                    println!(
                        "t {t:5.1} x {:7.2?} euler {:6.2?} nu {:6.2?} f {:6.2} tau {:8.4?}",
                        o.x, o.euler, o.nu, o.f, o.tau
                    );
                }
            }
            let x = veh.outputs().x;
            let dist = ramp(speed, accel, t).0;
            let err = (0..3)
                .map(|i| (x[i] - d[i] * dist).powi(2))
                .sum::<f64>()
                .sqrt();
            row += &format!("{err:8.2}");
        }
        println!("{row}");
    }
    Ok(())
}
