//! Exports the stage-1 SDP (gamma minimisation) of one loop for the cvxpy benchmark
//! (`lpv-synth/benches/lmi_cvxpy.py`) and times the same problem here.
//!
//! `cargo run --release -p hippocampus-design --example lmi_export -- inner|outer|paper-outer|planar OUT.json [config.json]`
//!
//! `outer` is shoal's body-axes loop (one design point); `paper-outer` the paper's world-frame
//! G_out over the 108-point envelope of `auv::default_outer_grid`, the larger SDP.

use std::time::Instant;

use hippocampus_design::loops::{BodyLoop, InnerLoop, OuterLoop};
use hippocampus_design::planar::{DEFAULT_RHO, ShapedPlanar};
use hippocampus_design::{Config, Loop, loops as auv};
use lpv_synth::{Grid, LpvPlant, lmi, synth};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let name = args.first().map_or("inner", String::as_str);
    let paper_outer = name == "paper-outer";
    let lp: Loop = if paper_outer { "outer" } else { name }.parse()?;
    let out = args
        .get(1)
        .ok_or("usage: lmi_export LOOP OUT.json [config.json]")?;
    let config: Config = match args.get(2) {
        Some(f) => serde_json::from_str(&std::fs::read_to_string(f)?)?,
        None => Config::default(),
    };
    let paper_cfg = auv::default_outer(&config.params);
    let (plant, cfg, grid): (Box<dyn LpvPlant>, _, _) = match lp {
        Loop::Outer if paper_outer => (
            Box::new(OuterLoop {
                params: config.params,
            }),
            &paper_cfg,
            auv::default_outer_grid(),
        ),
        Loop::Inner => (
            Box::new(InnerLoop {
                params: config.params,
            }),
            &config.inner,
            config.inner.grid.clone().unwrap_or_else(auv::inner_grid),
        ),
        Loop::Outer => (
            Box::new(BodyLoop {
                params: config.params,
                model: config.outer_model,
            }),
            &config.outer,
            config.outer.grid.clone().unwrap_or_else(auv::body_grid),
        ),
        // The plant the planar SDP sees: the unicycle behind its PI pre-compensator.
        Loop::Planar => (
            Box::new(ShapedPlanar {
                plant: config.planar.plant,
                integral_corner: config.planar.integral_corner,
            }),
            &config.planar.synthesis,
            config
                .planar
                .synthesis
                .grid
                .clone()
                .unwrap_or_else(|| vec![DEFAULT_RHO.to_vec()]),
        ),
    };
    let grid = Grid::new(grid)?;
    let t0 = Instant::now();
    let prob = synth::grid_problem(plant.as_ref(), &grid, cfg)?;
    let blocks = prob
        .balanced
        .iter()
        .map(|p| lmi::Blocks::split(p, prob.part))
        .collect::<Result<Vec<_>, _>>()?;
    let solver = cfg.solver(&config.solver);
    let (_, _, gamma, info) = lmi::min_gamma(&blocks, prob.part, &solver)?;
    let wall = t0.elapsed().as_secs_f64();
    let mut data = lmi::stage1_data(&blocks, prob.part)?;
    data["margin"] = solver.margin.into();
    // The bound of the solve that succeeded, so that cvxpy solves that same problem.
    data["lyap_bound"] = info.lyap_bound.unwrap_or(solver.lyap_bound).into();
    data["rust"] = serde_json::json!({
        "gamma": gamma,
        "status": info.status,
        "iterations": info.iterations,
        "solve_time_s": info.solve_time_s,
        "wall_time_s": wall,
        "grid_points": grid.len(),
    });
    std::fs::write(out, serde_json::to_string(&data)?)?;
    println!(
        "{}: {} points, gamma {gamma:.5} ({}, {} it), clarabel {:.3} s, wall (assembly + solve) {wall:.3} s",
        lp.name(),
        grid.len(),
        info.status,
        info.iterations,
        info.solve_time_s
    );
    Ok(())
}
