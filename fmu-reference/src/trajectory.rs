//! The reference trajectory: position `q_ref(t)` (m, NED) and velocity `p_ref(t)` (m/s).
//!
//! - helix: `q = c + (R cos(w t + phase), R sin(w t + phase), climb t)`, `p = dq/dt`, the
//!   paper's single-vehicle tracking test (§5.1).

use serde::{Deserialize, Serialize};

fmu_core::enumeration! {
    /// The shape of the trajectory: reference.fmu's `kind` enumeration (`ReferenceKind`), items
    /// in this order. Serde names are the item names. One item today; an enumeration so that
    /// more shapes can come without renaming the variable.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
    #[serde(rename_all = "snake_case")]
    pub enum ReferenceKind = "ReferenceKind", "Shape of the reference trajectory" {
        /// A helix about a vertical axis.
        Helix = "helix": "helix.centre + (R cos(w t + phase), R sin(w t + phase), climb t), from helix.*",
    }
}

/// A helix about the vertical (D) axis through `centre`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Helix {
    /// Centre c at t = 0 (m, NED).
    pub centre: [f64; 3],
    /// Radius R (m), >= 0.
    pub radius: f64,
    /// Angular rate w (rad/s; negative turns from E towards N).
    pub omega: f64,
    /// Phase at t = 0 (rad).
    pub phase: f64,
    /// Climb rate along D (m/s; positive goes down).
    pub climb: f64,
}

impl Default for Helix {
    /// reference.fmu's start values: the helix of the helix scenario (radius 3 m, one turn in
    /// 200 s, 0.01 m/s downwards), with the scenario file's defaults for what it may leave out
    /// (`phase = 0`, `centre = [0, 0, 0]`, src/scenario/schema.rs `HelixCfg`).
    fn default() -> Self {
        Helix {
            centre: [0.0; 3],
            radius: 3.0,
            omega: -std::f64::consts::TAU / 200.0,
            phase: 0.0,
            climb: 0.01,
        }
    }
}

/// A parameter the trajectory cannot be computed with.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReferenceError {
    /// A parameter outside its admissible range; `name` is the FMU's variable name.
    #[error("parameter {name} = {value:?} {unit}: {reason}")]
    InvalidParameter {
        /// The variable, as reference.fmu names it (`helix.radius`, `helix.centre[2]`).
        name: String,
        /// The value given.
        value: f64,
        /// Its unit.
        unit: &'static str,
        /// Why it is refused.
        reason: &'static str,
    },
}

impl Helix {
    /// Refuses parameters the formula cannot use: non-finite values, a negative radius.
    pub fn validate(&self) -> Result<(), ReferenceError> {
        let bad = |name: String, value: f64, unit, reason| {
            Err(ReferenceError::InvalidParameter {
                name,
                value,
                unit,
                reason,
            })
        };
        for (k, &c) in self.centre.iter().enumerate() {
            if !c.is_finite() {
                return bad(format!("helix.centre[{}]", k + 1), c, "m", "must be finite");
            }
        }
        for (name, value, unit) in [
            ("helix.omega", self.omega, "rad/s"),
            ("helix.phase", self.phase, "rad"),
            ("helix.climb", self.climb, "m/s"),
        ] {
            if !value.is_finite() {
                return bad(name.to_owned(), value, unit, "must be finite");
            }
        }
        if !(self.radius.is_finite() && self.radius >= 0.0) {
            return bad(
                "helix.radius".to_owned(),
                self.radius,
                "m",
                "must be finite and >= 0",
            );
        }
        Ok(())
    }

    /// The reference at time `t` (s): (position q (m), velocity p (m/s)).
    ///
    /// The one formula of the helix: reference.fmu's outputs, and what shoal's helix plot draws
    /// (`Loaded::helix_at` calls this). Its expressions, in their order, are those of the master
    /// signal that drove the helix before this FMU did, so a run gives the same doubles at the
    /// same times.
    pub fn at(&self, t: f64) -> ([f64; 3], [f64; 3]) {
        let (s, c) = (self.omega * t + self.phase).sin_cos();
        (
            [
                self.centre[0] + self.radius * c,
                self.centre[1] + self.radius * s,
                self.centre[2] + self.climb * t,
            ],
            [
                -self.radius * self.omega * s,
                self.radius * self.omega * c,
                self.climb,
            ],
        )
    }
}
