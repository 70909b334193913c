//! Writes the data of the python-control cross-check (tests/python/test_synthesis_crosscheck.py):
//! for each loop, three frozen grid points with the augmented S/KS plant exactly as the LMIs
//! see it (unbalanced; the balancing is internal) and the LMI's minimal gamma.
//!
//! `cargo run --release -p hippocampus-design --example crosscheck -- OUT.json`
//!
//! Riccati-based hinfsyn (SLICOT SB10AD) requires that no plant pole lie on the imaginary axis
//! (the S/KS plant with D21 = I inherits the plant's poles in A - B1 D21^-1 C2); the AUV models
//! have pure integrators (heading; N, E, D; and the velocities at zero speed). So the cross-check
//! plants move every plant pole left by `pole_shift` = 1e-3 omega_b, identically on both sides.

use hippocampus_design::Config;
use hippocampus_design::loops::{self as auv, BodyLoop, InnerLoop, OuterLoop};
use lpv_synth::synth::frozen_gamma;
use lpv_synth::{LoopConfig, LpvPlant, SolverOptions};
use serde_json::json;

fn rows(m: &nalgebra::DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| m.row(i).iter().copied().collect())
        .collect()
}

fn points(
    name: &str,
    plant: &dyn LpvPlant,
    cfg: &LoopConfig,
    opts: &SolverOptions,
    rhos: &[Vec<f64>],
) -> Result<Vec<serde_json::Value>, lpv_synth::SynthError> {
    let mut cfg = cfg.clone();
    cfg.pole_shift = 1e-3 * cfg.weights.sensitivity.omega_b;
    let mut out = Vec::new();
    for rho in rhos {
        let t = std::time::Instant::now();
        // A solver failure is recorded, not fatal: the Python side reports it as a failure next
        // to what hinfsyn says about the same plant.
        let (gamma, p, part, error) = match frozen_gamma(plant, rho, &cfg, opts) {
            Ok((g, p, part)) => (Some(g), p, part, None),
            Err(e) => {
                let (p, part) = lpv_synth::synth::frozen_plant(plant, rho, &cfg)?;
                (None, p, part, Some(e.to_string()))
            }
        };
        eprintln!(
            "{name} {rho:?}: LMI gamma {gamma:?} {error:?} ({:.2} s)",
            t.elapsed().as_secs_f64()
        );
        out.push(json!({
            "loop": name,
            "rho": rho,
            "A": rows(&p.a), "B": rows(&p.b), "C": rows(&p.c), "D": rows(&p.d),
            "nmeas": part.ny, "ncon": part.nu,
            "gamma_lmi": gamma,
            "error": error,
            "pole_shift": cfg.pole_shift,
        }));
    }
    Ok(out)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args()
        .nth(1)
        .ok_or("usage: crosscheck OUT.json")?;
    let config = Config::default();
    let mut all = points(
        "inner",
        &InnerLoop {
            params: config.params,
        },
        &config.inner,
        &config.solver,
        &[
            vec![-1.0, -1.0, -1.0, -1.0],
            vec![1.0, 1.0, -1.0, -1.0],
            vec![1.0, -1.0, 1.0, 1.0],
        ],
    )?;
    all.extend(points(
        "paper-outer",
        &OuterLoop {
            params: config.params,
        },
        &auv::default_outer(&config.params),
        &config.solver,
        &[
            // Points of the paper's G_out envelope (`auv::default_outer_grid`; at zero speeds
            // the quasi-LPV G_out has no controller at all, see there).
            vec![0.0, 0.0, 0.6, 0.2, 0.2],
            vec![0.3, -0.5, 0.2, -0.2, 0.2],
            vec![-0.3, 0.5, 1.0, 0.2, -0.2],
        ],
    )?);
    // The shipped outer loop's weights with R, S <= 1e5 I: the LMI machinery is checked where it
    // reaches the optimum; the shipped design's own bound (1e3, loops::default_body) costs 8 %
    // of gamma at 0.4 m/s, a design choice and not the solver's inaccuracy.
    let outer = LoopConfig {
        lyap_bound: Some(1e5),
        ..config.outer.clone()
    };
    all.extend(points(
        "outer",
        &BodyLoop {
            params: config.params,
            model: config.outer_model,
        },
        &outer,
        &config.solver,
        // The shipped loop's design point and two frozen speeds around it.
        &[vec![0.1], vec![0.4], vec![1.0]],
    )?);
    // The planar loop as its SDP sees it: the unicycle behind its PI pre-compensator.
    all.extend(points(
        "planar",
        &hippocampus_design::planar::ShapedPlanar {
            plant: config.planar.plant,
            integral_corner: config.planar.integral_corner,
        },
        &config.planar.synthesis,
        &config.solver,
        // The two grid points and one between them.
        &[vec![-0.2], vec![0.1], vec![0.2]],
    )?);
    std::fs::write(&out, serde_json::to_string_pretty(&all)?)?;
    Ok(())
}
