//! `cargo run --release -p hippocampus-design --example planar_circle -- [config.json] [-o planar.json]`
//! Synthesises shoal's planar controller (the `planar` part of a hippocampus-design Config, defaults
//! otherwise), prints gamma and the sampled-data checks, and runs fmu-auv's unicycle vehicle on
//! the 5 m / 0.5 m/s circle with it and with the published `planar_unicycle` controller: RMS
//! error after 10 s of each (the same run as tests/python/test_planar_controller.py, without the
//! FMU wrapper).

use fmu_auv::vehicle::{ControllerSet, Inputs, ModelKind, Vehicle, VehicleConfig};
use hippocampus_design::Config;

const REF: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../controllers/reference/hippocampus-lpvtools-controllers.json"
);

/// RMS distance to the circle after 10 s and the largest one, 63 s at a 10 ms step.
fn circle_rms(planar: &serde_json::Value) -> Result<(f64, f64), Box<dyn std::error::Error>> {
    let doc = serde_json::json!({ "planar_unicycle": planar });
    let set = ControllerSet::from_json_str(&doc.to_string(), 1e-3, 0.033)?;
    let cfg = VehicleConfig {
        model: ModelKind::Unicycle,
        ..Default::default()
    };
    let mut v = Vehicle::new(cfg, &set, 0.0)?;
    let (r, s) = (5.0, 0.5);
    let w = s / r;
    let circle = |t: f64| [r * (w * t).sin(), r * (1.0 - (w * t).cos())];
    let h = 0.01;
    let (mut sum, mut n, mut max) = (0.0, 0usize, 0.0f64);
    for k in 0..6300 {
        let t = k as f64 * h;
        let q = circle(t);
        v.step(
            h,
            &Inputs {
                q_ref: [q[0], q[1], 0.0],
                p_ref: [s * (w * t).cos(), s * (w * t).sin(), 0.0],
                ..Default::default()
            },
        );
        let te = v.time();
        let o = v.outputs();
        let qt = circle(te);
        let e = (qt[0] - o.x[0]).hypot(qt[1] - o.x[1]);
        if te >= 10.0 {
            sum += e * e;
            n += 1;
            max = max.max(e);
        }
    }
    Ok(((sum / n as f64).sqrt(), max))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut config = Config::default();
    let mut out = None;
    let mut i = 0;
    while i < args.len() {
        if args[i] == "-o" {
            out = args.get(i + 1).cloned();
            i += 2;
        } else {
            config = serde_json::from_str(&std::fs::read_to_string(&args[i])?)?;
            i += 1;
        }
    }
    let rep = hippocampus_design::planar::synthesize(&config.planar, &config.solver, &mut |_| {})?;
    let r = &rep.report;
    println!(
        "planar: gamma_opt {:.4}, gamma {:.4} ({}), {} iterations, wall {:.2} s, order {}, worst grid point rho {:?} norm {:.4}",
        r.gamma_opt,
        r.gamma,
        r.solver_status,
        r.iterations,
        r.wall_time_s,
        r.controller_order,
        r.worst_point.rho,
        r.worst_point.norm
    );
    for c in &r.sampled {
        println!(
            "  sampled-data loop at rho = {:+.3}: spectral radius {:.6}",
            c.rho, c.radius
        );
    }
    let reference: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(REF)?)?;
    let (rs, ms) = circle_rms(&r.controller)?;
    let (rp, mp) = circle_rms(&reference["planar_unicycle"])?;
    println!(
        "circle 5 m at 0.5 m/s, after 10 s: shoal RMS {:.3} mm (max {:.3} mm), published RMS {:.3} mm (max {:.3} mm)",
        rs * 1e3,
        ms * 1e3,
        rp * 1e3,
        mp * 1e3
    );
    if let Some(path) = out {
        std::fs::write(&path, serde_json::to_string_pretty(&r.controller)?)?;
        println!("wrote {path}");
    }
    Ok(())
}
