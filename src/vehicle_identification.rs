//! The vehicle model of summary.json's sampled-loop check, identified from auv.fmu's own model
//! rather than assumed: the vehicle (fmu-auv's `Vehicle`, the model and cascade auv.fmu runs,
//! with shoal's default controllers, which the shipped scenarios fly) starts at rest at the origin
//! heading north, the reference steps by [`AMPLITUDE`] along one world axis (held, zero
//! reference velocity), and the position along that axis is sampled at the communication step
//! for [`DURATION`]. Per axis a second-order tracking loop (`fmu_flock::stability::VehicleLoop`,
//! `wb`, `zeta`) is fitted to that response by least squares; the RMS of what it misses is
//! reported beside it (tests/identification below: the fit against the simulated response).
//!
//! What this model leaves out, honestly: the Hippocampus is not linear (it turns to move
//! sideways; a larger step is not a scaled small one), its axes rotate with its heading while
//! the model's stay with the world, and the handle-point geometry is folded into the fit.

use fmu_auv::vehicle::{ControllerSet, Inputs, ModelKind, Vehicle, VehicleConfig};
use fmu_flock::stability::{VehicleAxes, VehicleLoop};
use serde::Serialize;

/// The reference step (m): small against the lattice spacing, the size of the offsets the
/// sampled-loop check linearises over, large against the vehicle's own jitter.
pub const AMPLITUDE: f64 = 0.5;

/// How long each step response is sampled (s): the slowest axis settles within it.
pub const DURATION: f64 = 40.0;

/// One axis' fit.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct AxisFit {
    /// The fitted loop.
    #[serde(flatten)]
    pub fit: VehicleLoop,
    /// RMS of the fitted model's step response against the vehicle's (m), of a step of
    /// [`AMPLITUDE`].
    pub rms: f64,
}

/// The identified vehicle: what summary.json's `sampled_loop.vehicle` reports.
#[derive(Debug, Clone, Serialize)]
pub struct Identified {
    /// "hippocampus" or "unicycle".
    pub model: &'static str,
    /// How the model was obtained.
    pub source: &'static str,
    /// Step (m) and sampling (s) of the identification.
    pub amplitude: f64,
    pub h: f64,
    pub duration: f64,
    /// Per world axis x, y (, z): the fit.
    pub axes: Vec<AxisFit>,
}

impl Identified {
    /// The loops per world axis for the check (in planar mode z repeats x, and is unused).
    pub fn loops(&self) -> VehicleAxes {
        std::array::from_fn(|k| self.axes.get(k).unwrap_or(&self.axes[0]).fit)
    }
}

/// The vehicle of `model` with shoal's default controllers at rest at the origin.
fn vehicle(model: ModelKind) -> Result<Vehicle, String> {
    let text = crate::export::default_controllers().map_err(|e| e.to_string())?;
    let text = String::from_utf8(text).map_err(|e| e.to_string())?;
    let set = ControllerSet::at_default_periods(&text).map_err(|e| e.to_string())?;
    let config = VehicleConfig {
        model,
        ..VehicleConfig::default()
    };
    Vehicle::new(config, &set, 0.0).map_err(|e| e.to_string())
}

/// The vehicle's position along `axis` at `h, 2h, ...` up to `duration` after the reference
/// steps by `amplitude` along it.
pub fn step_response(
    model: ModelKind,
    axis: usize,
    h: f64,
    amplitude: f64,
    duration: f64,
) -> Result<Vec<f64>, String> {
    let mut veh = vehicle(model)?;
    let mut q = [0.0; 3];
    q[axis] = amplitude;
    let input = Inputs {
        q_ref: q,
        ..Inputs::default()
    };
    let n = (duration / h).round() as usize;
    Ok((0..n)
        .map(|_| {
            veh.step(h, &input);
            veh.outputs().x[axis]
        })
        .collect())
}

/// Identifies `model`'s loops along the `dims` world axes at the communication step `h`.
pub fn identify(model: ModelKind, dims: usize, h: f64) -> Result<Identified, String> {
    let axes = (0..dims)
        .map(|axis| {
            let samples = step_response(model, axis, h, AMPLITUDE, DURATION)?;
            if samples.iter().any(|x| !x.is_finite()) {
                return Err(format!(
                    "the step response along axis {} diverged",
                    axis + 1
                ));
            }
            let (fit, rms) = VehicleLoop::fit_step(h, AMPLITUDE, &samples);
            Ok(AxisFit { fit, rms })
        })
        .collect::<Result<Vec<_>, String>>()?;
    Ok(Identified {
        model: match model {
            ModelKind::Hippocampus => "hippocampus",
            ModelKind::Unicycle => "unicycle",
        },
        source: "identified: auv.fmu's model and cascade with shoal's default controllers, a reference step along each world axis from rest heading north, a second-order loop (wb, zeta) fitted to the sampled response by least squares",
        amplitude: AMPLITUDE,
        h,
        duration: DURATION,
        axes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_identified_loops_fit_the_simulated_step_responses() {
        for (model, dims) in [(ModelKind::Hippocampus, 3), (ModelKind::Unicycle, 2)] {
            let id = identify(model, dims, 0.1).unwrap();
            for (axis, a) in id.axes.iter().enumerate() {
                // The truth: the vehicle's own response, simulated again; the fitted model's
                // response to the same step.
                let truth = step_response(model, axis, 0.1, AMPLITUDE, DURATION).unwrap();
                let model_x = a.fit.step_response(0.1, truth.len(), AMPLITUDE);
                let rms = (truth
                    .iter()
                    .zip(&model_x)
                    .map(|(t, m)| (t - m).powi(2))
                    .sum::<f64>()
                    / truth.len() as f64)
                    .sqrt();
                eprintln!(
                    "{} axis {}: {:?}, step-response RMS {rms:.4} m",
                    id.model,
                    axis + 1,
                    a
                );
                assert!((rms - a.rms).abs() < 1e-12, "{rms} vs {}", a.rms);
                // Within 6 % of the step on every axis (measured: 0.3 % forward, 5.2 % lateral
                // and 2.7 % vertical for the Hippocampus).
                assert!(rms < 0.06 * AMPLITUDE, "{rms}");
                // The vehicle ends near where it was sent (the fit could not hide a drift);
                // measured: the Hippocampus 0.5000, 0.5287 (lateral, still overshooting) and
                // 0.5186 m, the unicycle 0.5000 m.
                let end = *truth.last().unwrap();
                eprintln!("  after {DURATION} s at {end:.4} m of {AMPLITUDE} m");
                assert!((end - AMPLITUDE).abs() < 0.1 * AMPLITUDE, "{end}");
            }
        }
    }
}
