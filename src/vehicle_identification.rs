//! The vehicle model of summary.json's sampled-loop check, identified from auv.fmu's own model
//! rather than assumed: the vehicle (fmu-auv's `Vehicle`, the model and cascade auv.fmu runs,
//! with shoal's default controllers, which the shipped scenarios fly) starts at rest at the origin
//! heading north, the reference steps by [`AMPLITUDE`] along one world axis and creeps on along
//! it at [`CREEP`], and the position along that axis is sampled at the communication step for
//! [`DURATION`]. Per axis a second-order tracking loop (`fmu_flock::stability::VehicleLoop`,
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

/// The reference's speed along the axis after its step (m/s). The check is about references
/// that move, and a reference held still is not flown by a linear loop: station keeping
/// settles on it by a plan of turns at rest and straight legs (fmu-auv's station.rs), which
/// put a 0.5 m sideways step 15 % RMS off the best second-order fit. Above the plan's 1 mm/s the
/// vehicle approaches continuously, as it does behind the flock's moving references.
pub const CREEP: f64 = 2e-3;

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
    /// Step (m), creep after it (m/s) and sampling (s) of the identification.
    pub amplitude: f64,
    pub creep: f64,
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
fn vehicle(model: ModelKind) -> Result<Vehicle, IdentificationError> {
    let text = crate::export::default_controllers().map_err(Box::new)?;
    let text = String::from_utf8(text)?;
    let set = ControllerSet::at_default_periods(&text).map_err(IdentificationError::Controllers)?;
    let config = VehicleConfig {
        model,
        ..VehicleConfig::default()
    };
    Vehicle::new(config, &set, 0.0).map_err(IdentificationError::Vehicle)
}

/// Why a vehicle's loops could not be identified.
#[derive(Debug, thiserror::Error)]
pub enum IdentificationError {
    /// The built-in controllers cannot be assembled.
    #[error(transparent)]
    BuiltIn(#[from] Box<crate::error::CliError>),
    /// The built-in controllers are not UTF-8.
    #[error(transparent)]
    NotUtf8(#[from] std::string::FromUtf8Error),
    /// fmu-auv refuses the controllers.
    #[error("{0}")]
    Controllers(fmu_auv::AuvError),
    /// fmu-auv refuses the vehicle.
    #[error("{0}")]
    Vehicle(fmu_auv::AuvError),
    /// The simulated step response stopped being finite.
    #[error("the step response along axis {axis} diverged")]
    Diverged {
        /// The world axis, 1-based.
        axis: usize,
    },
}

/// The vehicle's position along `axis` at `h, 2h, ...` up to `duration` after the reference
/// steps by `amplitude` along it and moves on at `creep` (`amplitude + creep t`).
pub fn step_response(
    model: ModelKind,
    axis: usize,
    h: f64,
    amplitude: f64,
    creep: f64,
    duration: f64,
) -> Result<Vec<f64>, IdentificationError> {
    let mut veh = vehicle(model)?;
    let n = (duration / h).round() as usize;
    Ok((0..n)
        .map(|k| {
            let (mut q, mut p) = ([0.0; 3], [0.0; 3]);
            q[axis] = amplitude + creep * k as f64 * h;
            p[axis] = creep;
            let input = Inputs {
                q_ref: q,
                p_ref: p,
                ..Inputs::default()
            };
            veh.step(h, &input);
            veh.outputs().x[axis]
        })
        .collect())
}

/// Identifies `model`'s loops along the `dims` world axes at the communication step `h`.
pub fn identify(model: ModelKind, dims: usize, h: f64) -> Result<Identified, IdentificationError> {
    let axes = (0..dims)
        .map(|axis| {
            let samples = step_response(model, axis, h, AMPLITUDE, CREEP, DURATION)?;
            if samples.iter().any(|x| !x.is_finite()) {
                return Err(IdentificationError::Diverged { axis: axis + 1 });
            }
            let (fit, rms) = VehicleLoop::fit_ramp(h, AMPLITUDE, CREEP, &samples);
            Ok(AxisFit { fit, rms })
        })
        .collect::<Result<Vec<_>, IdentificationError>>()?;
    Ok(Identified {
        model: match model {
            ModelKind::Hippocampus => "hippocampus",
            ModelKind::Unicycle => "unicycle",
        },
        source: "identified: auv.fmu's model and cascade with shoal's default controllers, a reference step along each world axis creeping on at 2 mm/s, from rest heading north, a second-order loop (wb, zeta) fitted to the sampled response by least squares",
        amplitude: AMPLITUDE,
        creep: CREEP,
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
                let truth = step_response(model, axis, 0.1, AMPLITUDE, CREEP, DURATION).unwrap();
                let model_x = a.fit.ramp_response(0.1, truth.len(), AMPLITUDE, CREEP);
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
                // Within 6 % of the step on every axis (measured: 0.3 % forward, 5.6 % lateral
                // and 2.1 % vertical for the Hippocampus; a still step, flown by station
                // keeping's plan since issue 20, 15 % lateral).
                assert!(rms < 0.06 * AMPLITUDE, "{rms}");
                // The vehicle ends near where it was sent (the fit could not hide a drift);
                // measured: the Hippocampus 0.5800, 0.5983 (lateral, still overshooting) and
                // 0.5840 m of 0.58 m, the unicycle 0.5800 m.
                let (end, sent) = (*truth.last().unwrap(), AMPLITUDE + CREEP * DURATION);
                eprintln!("  after {DURATION} s at {end:.4} m of {sent} m");
                assert!((end - sent).abs() < 0.1 * AMPLITUDE, "{end}");
            }
        }
    }
}
