//! Nonlinear check of synthesised controllers in fmu-auv's 6-DOF plant (not through the FMU):
//! the helix q_ref(t) = [3 sin(2 pi t/200), 3 cos(2 pi t/200), t/100], starting at rest
//! at q_ref(0), 200 s. Prints the RMS position error after 10 s and the maximum.
//!
//! `cargo run --release -p hippocampus-design --example helix -- INNER.json OUTER.json`

use fmu_auv::vehicle::{ControllerSet, Inputs, Vehicle, VehicleConfig};
use std::f64::consts::PI;

fn reference(t: f64) -> ([f64; 3], [f64; 3]) {
    let w = 2.0 * PI / 200.0;
    (
        [3.0 * (w * t).sin(), 3.0 * (w * t).cos(), t / 100.0],
        [3.0 * w * (w * t).cos(), -3.0 * w * (w * t).sin(), 0.01],
    )
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let inner: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&args[0])?)?;
    let outer: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&args[1])?)?;
    let doc = serde_json::json!({ "inner": inner, "outer": outer });
    let cfg = VehicleConfig {
        x0: reference(0.0).0,
        ..VehicleConfig::default()
    };
    let ctrl = ControllerSet::from_json_str(&doc.to_string(), cfg.inner_period, cfg.outer_period)?;
    let mut veh = Vehicle::new(cfg, &ctrl, 0.0)?;
    let h = 0.033;
    let (mut sum, mut cnt, mut max_err, mut t) = (0.0, 0usize, 0.0f64, 0.0);
    let mut fmax: f64 = 0.0;
    while t < 200.0 {
        let (q, p) = reference(t);
        veh.step(
            h,
            &Inputs {
                q_ref: q,
                p_ref: p,
                ..Inputs::default()
            },
        );
        t += h;
        let out = veh.outputs();
        let (q, _) = reference(t);
        let e = ((out.x[0] - q[0]).powi(2) + (out.x[1] - q[1]).powi(2) + (out.x[2] - q[2]).powi(2))
            .sqrt();
        if !e.is_finite() || e > 100.0 {
            println!(
                "diverged at t = {t:.2} s (error {e:.3e} m, euler {:?})",
                out.euler
            );
            return Ok(());
        }
        fmax = fmax.max(out.f.abs());
        if t > 10.0 {
            sum += e * e;
            cnt += 1;
            max_err = max_err.max(e);
        }
        if (t / 20.0).fract() < h / 20.0 {
            println!("t {t:6.1} x {:?} err {e:.4} euler {:?}", out.x, out.euler);
        }
    }
    println!(
        "rotors saturated {:.2} % of the time",
        100.0 * veh.outputs().saturated_time / t
    );
    println!(
        "helix: RMS error after 10 s {:.4} m, max {max_err:.4} m, max |f| {fmax:.3} N",
        (sum / cnt as f64).sqrt()
    );
    Ok(())
}
