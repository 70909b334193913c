//! Stability of shoal's body outer loop over surge speed, frozen plant + controller.
//! `cargo run --release -p hippocampus-design --example speed_scan -- OUTER.json [config.json]`
use hippocampus_design::Config;
use lpv_synth::weights::augment;
use lpv_synth::{GriddedController, LpvPlant, Lti};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let ctrl: GriddedController = serde_json::from_str(&std::fs::read_to_string(&args[0])?)?;
    let config: Config = match args.get(1) {
        Some(p) => serde_json::from_str(&std::fs::read_to_string(p)?)?,
        None => Config::default(),
    };
    let plant = hippocampus_design::loops::BodyLoop {
        params: config.params,
        model: config.outer_model,
    };
    for k in 0..=30 {
        let u = k as f64 * 0.05;
        let p = augment(&plant.at(&[u])?, &config.outer.weights)?;
        let cl = p.lft_lower(&ctrl.interpolate(&[u])?)?;
        match cl.hinf_norm(1e-6) {
            Ok((n, _)) => print!("{u:.2}:{n:.2} "),
            Err(_) => print!("{u:.2}:UNSTABLE "),
        }
    }
    println!();
    Ok(())
}
