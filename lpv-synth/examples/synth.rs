//! `cargo run --release -p lpv-synth --example synth -- inner|outer|planar [config.json | dump] [-o out.json]`
//! Synthesises one loop with the library entry point, prints the report, optionally writes the
//! controller JSON. (The shoal CLI offers the same as `shoal synthesize`.)

use std::io::Write;

use lpv_synth::{Config, Loop, synthesize};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let lp: Loop = args.first().map_or("inner", String::as_str).parse()?;
    let mut out = None;
    let mut config = Config::default();
    if args.get(1).map(String::as_str) == Some("dump") {
        println!("{}", serde_json::to_string(&config)?);
        return Ok(());
    }
    let mut i = 1;
    while i < args.len() {
        if args[i] == "-o" {
            out = args.get(i + 1).cloned();
            i += 2;
        } else {
            config = serde_json::from_str(&std::fs::read_to_string(&args[i])?)?;
            i += 1;
        }
    }
    let mut last = None;
    let rep = synthesize(lp, &config, &mut |p| {
        if last != Some(p.stage) {
            eprint!("\n{:?}", p.stage);
            last = Some(p.stage);
        }
        if p.total > 0 && p.done % (p.total / 10).max(1) == 0 {
            eprint!(" {}/{}", p.done, p.total);
        }
        let _ = std::io::stderr().flush();
    })?;
    eprintln!();
    println!(
        "{}: gamma_opt {:.4}, gamma {:.4} ({}), {} iterations, solve {:.2} s, wall {:.2} s, {} points, order {}, coupling min eig {:.3e}, worst grid point {:?} rho {:?} norm {:.4}",
        rep.loop_name,
        rep.gamma_opt,
        rep.gamma,
        rep.solver_status,
        rep.iterations,
        rep.solve_time_s,
        rep.wall_time_s,
        rep.grid_points,
        rep.controller_order,
        rep.coupling_min_eig,
        rep.worst_point.index,
        rep.worst_point.rho,
        rep.worst_point.norm
    );
    if let Some(path) = out {
        std::fs::write(&path, serde_json::to_string(&rep.controller)?)?;
        println!("controller written to {path}");
    }
    Ok(())
}
