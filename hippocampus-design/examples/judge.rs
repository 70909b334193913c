//! What a controller file does, judged from its numbers alone (tests/python/
//! test_controller_behaviour.py reads the JSON this writes): for a gridded controller (inner,
//! outer) at every grid point the frozen closed loop with the design plant and weights, its
//! stability and its independent H-infinity norm, and the sampled-data loop as auv.fmu runs it
//! (plant and controller both ZOH-sampled at the FMU's update period); for the planar controller
//! the sampled-data loop of `K0 + rho K1` at its `Ts` across the rho range and beyond it.
//!
//! `cargo run --release -p hippocampus-design --example judge -- inner|outer|planar CONTROLLER.json OUT.json`

use hippocampus_design::Config;
use hippocampus_design::loops::{BodyLoop, InnerLoop};
use hippocampus_design::planar::{DEFAULT_RHO, sampled_radius};
use lpv_synth::synth::NORM_TOL;
use lpv_synth::weights::{LoopWeights, augment};
use lpv_synth::{GriddedController, LpvPlant, Lti};
use serde_json::{Value, json};

/// Every grid point of `ctrl` with `plant` and the design weights `w`, sampled at `period` [s].
fn gridded(
    plant: &dyn LpvPlant,
    w: &LoopWeights,
    ctrl: &GriddedController,
    period: f64,
) -> Result<Vec<Value>, Box<dyn std::error::Error>> {
    let grid = ctrl.grid()?;
    let mut points = Vec::with_capacity(grid.len());
    for k in 0..grid.len() {
        let rho = grid.point(&grid.multi_index(k));
        let g = plant.at(&rho)?;
        let kk = ctrl.system(k)?;
        let cl = augment(&g, w)?.lft_lower(&kk)?;
        let stable = cl.is_stable();
        // An unstable loop has no norm (hinf_norm says so); null in the JSON.
        let norm = if stable {
            Some(cl.hinf_norm(NORM_TOL)?.0)
        } else {
            None
        };
        points.push(json!({
            "rho": rho,
            "stable": stable,
            "norm": norm,
            "sampled_radius": g.sampled_loop_radius(&kk, period)?,
        }));
    }
    Ok(points)
}

/// The planar law at nine values of rho over the grid range and at twice its ends (the runtime
/// extrapolates the affine law beyond them).
fn planar(
    config: &Config,
    ctrl: &lpv_file::PlanarLpv,
) -> Result<Vec<Value>, Box<dyn std::error::Error>> {
    let [ra, rb] = DEFAULT_RHO;
    let mut rhos: Vec<f64> = (0..=8).map(|i| ra + (rb - ra) * i as f64 / 8.0).collect();
    rhos.extend([2.0 * ra, 2.0 * rb]);
    let mut points = Vec::with_capacity(rhos.len());
    for rho in rhos {
        let at: [nalgebra::DMatrix<f64>; 4] =
            std::array::from_fn(|i| &ctrl.k0[i] + &ctrl.k1[i] * rho);
        let radius = sampled_radius(&config.planar.plant.at(&[rho])?, &at, ctrl.ts)?;
        points.push(json!({ "rho": [rho], "sampled_radius": radius }));
    }
    Ok(points)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [lp, file, out] = args.as_slice() else {
        return Err("usage: judge inner|outer|planar CONTROLLER.json OUT.json".into());
    };
    let text = std::fs::read_to_string(file).map_err(|e| format!("{file}: {e}"))?;
    let config = Config::default();
    // The update periods auv.fmu runs the loops at.
    let vehicle = fmu_auv::vehicle::VehicleConfig::default();
    let (period, points) = match lp.as_str() {
        "inner" => {
            let ctrl: GriddedController = lpv_file::schema::from_str_key(&text, None)?;
            let plant = InnerLoop {
                params: config.params,
            };
            let h = vehicle.inner_period;
            (h, gridded(&plant, &config.inner.weights, &ctrl, h)?)
        }
        "outer" => {
            let ctrl: GriddedController = lpv_file::schema::from_str_key(&text, None)?;
            let plant = BodyLoop {
                params: config.params,
                model: config.outer_model,
            };
            let h = vehicle.outer_period;
            (h, gridded(&plant, &config.outer.weights, &ctrl, h)?)
        }
        "planar" => {
            let ctrl = lpv_file::schema::from_str_key::<lpv_file::PlanarController>(&text, None)?
                .validate(file)?;
            (ctrl.ts, planar(&config, &ctrl)?)
        }
        other => return Err(format!("unknown loop {other:?} (inner, outer or planar)").into()),
    };
    let report = json!({ "loop": lp, "period": period, "points": points });
    std::fs::write(out, serde_json::to_string_pretty(&report)?)
        .map_err(|e| format!("{out}: {e}"))?;
    Ok(())
}
