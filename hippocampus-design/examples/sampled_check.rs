//! Sampled-data sanity check of synthesised controllers as the FMU runs them: controller and
//! plant discretised by ZOH at the loop period, closed-loop spectral radius at every grid point.
//!
//! `cargo run --release -p hippocampus-design --example sampled_check -- inner|outer|paper-outer CONTROLLER.json PERIOD_S`

use hippocampus_design::loops::{BodyLoop, InnerLoop, OuterLoop};
use lpv_synth::{GriddedController, LpvPlant, Lti, ss::eigenvalues};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let plant: Box<dyn LpvPlant> = match args[0].as_str() {
        "inner" => Box::new(InnerLoop::default()),
        "paper-outer" => Box::new(OuterLoop::default()),
        _ => Box::new(BodyLoop::default()),
    };
    let ctrl: GriddedController = serde_json::from_str(&std::fs::read_to_string(&args[1])?)?;
    let h: f64 = args[2].parse()?;
    let grid = ctrl.grid()?;
    let mut worst: f64 = 0.0;
    let mut kpole: f64 = 0.0;
    for k in 0..grid.len() {
        let rho = grid.point(&grid.multi_index(k));
        let g = plant.at(&rho)?;
        let kk = ctrl.system(k)?;
        kpole = kpole.max(
            eigenvalues(&kk.a)?
                .iter()
                .map(|l| l.norm())
                .fold(0.0, f64::max),
        );
        let r = g.sampled_loop_radius(&kk, h)?;
        worst = worst.max(r);
    }
    println!(
        "{}: period {h} s, largest controller pole |s| {kpole:.3e} rad/s, worst closed-loop spectral radius {worst:.6}",
        args[0]
    );
    Ok(())
}
