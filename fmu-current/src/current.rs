//! The ocean current `v(x, t)` (NED, m/s) at a query point x (m) and time t (s):
//!
//! - uniform (steady): `v = velocity + shear * x_D`;
//! - tidal: `v = velocity + shear * x_D + amplitude * sin(2 pi t / period + phase)`.
//!
//! `shear` is the growth of each component per metre of depth, so that a vehicle deeper down
//! sees another current than one at the surface; with `shear = 0` the current is the same
//! everywhere. The tide's default period is that of the principal lunar semidiurnal
//! constituent M2, 12.42 h.

use serde::{Deserialize, Serialize};

fmu_core::enumeration! {
    /// The kind of current: current.fmu's `kind` enumeration (`CurrentKind`), items in this
    /// order. Serde names are the item names (a scenario's `kind = "tidal"`).
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
    #[serde(rename_all = "snake_case")]
    pub enum CurrentKind = "CurrentKind", "Time dependence of the current" {
        /// Steady: `velocity + shear * x_D`.
        Uniform = "uniform": "steady current velocity + shear * x_D (the same everywhere when shear = 0)",
        /// The steady current plus a sinusoidal tide.
        Tidal = "tidal": "velocity + shear * x_D + tide.amplitude * sin(2 pi t / tide.period + tide.phase)",
    }
}

/// The period of the M2 tide, 12.42 h (s): the default `tide.period`.
pub const M2_PERIOD: f64 = 44_712.0;

/// The sinusoidal part of a tidal current.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Tide {
    /// Amplitude of each NED component (m/s).
    pub amplitude: [f64; 3],
    /// Period (s), > 0.
    pub period: f64,
    /// Phase at t = 0 (rad).
    pub phase: f64,
}

/// The current's parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Current {
    /// Which formula applies.
    pub kind: CurrentKind,
    /// Mean current at depth 0 (m/s, NED).
    pub velocity: [f64; 3],
    /// Growth of each component per metre of depth (1/s).
    pub shear: [f64; 3],
    /// The tide (kind tidal).
    pub tide: Tide,
}

impl Default for Current {
    /// current.fmu's start values: no current at all, and an M2 tide of zero amplitude.
    fn default() -> Self {
        Current {
            kind: CurrentKind::Uniform,
            velocity: [0.0; 3],
            shear: [0.0; 3],
            tide: Tide {
                amplitude: [0.0; 3],
                period: M2_PERIOD,
                phase: 0.0,
            },
        }
    }
}

/// A parameter the current cannot be computed with.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CurrentError {
    /// A parameter outside its admissible range; `name` is the FMU's variable name.
    #[error("parameter {name} = {value:?} {unit}: {reason}")]
    InvalidParameter {
        /// The variable, as current.fmu names it (`tide.period`, `velocity[2]`).
        name: String,
        /// The value given.
        value: f64,
        /// Its unit.
        unit: &'static str,
        /// Why it is refused.
        reason: &'static str,
    },
}

fn finite(name: &str, unit: &'static str, values: &[f64]) -> Result<(), CurrentError> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(k) => Err(CurrentError::InvalidParameter {
            name: if values.len() == 1 {
                name.to_owned()
            } else {
                format!("{name}[{}]", k + 1)
            },
            value: values[k],
            unit,
            reason: "must be finite",
        }),
    }
}

impl Current {
    /// Refuses parameters the formulas cannot use: non-finite values, a period that is not > 0.
    pub fn validate(&self) -> Result<(), CurrentError> {
        finite("velocity", "m/s", &self.velocity)?;
        finite("shear", "1/s", &self.shear)?;
        finite("tide.amplitude", "m/s", &self.tide.amplitude)?;
        finite("tide.phase", "rad", &[self.tide.phase])?;
        // Checked whatever the kind: the parameter is there to be switched to, and a value that
        // a tidal run would refuse is a mistake in a uniform one too.
        let period = self.tide.period;
        if !(period.is_finite() && period > 0.0) {
            return Err(CurrentError::InvalidParameter {
                name: "tide.period".to_owned(),
                value: period,
                unit: "s",
                reason: "must be finite and > 0",
            });
        }
        Ok(())
    }

    /// The current (m/s, NED) at point `x` (m, NED) and time `t` (s).
    pub fn at(&self, x: [f64; 3], t: f64) -> [f64; 3] {
        let depth = x[2];
        let tide = match self.kind {
            CurrentKind::Uniform => None,
            CurrentKind::Tidal => {
                Some((std::f64::consts::TAU * t / self.tide.period + self.tide.phase).sin())
            }
        };
        std::array::from_fn(|k| {
            let steady = self.velocity[k] + self.shear[k] * depth;
            match tide {
                None => steady,
                Some(s) => steady + self.tide.amplitude[k] * s,
            }
        })
    }
}
