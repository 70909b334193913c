//! What the body loop's guidance knows of the vehicle ([`BodyLimits`]): its drag and inertias
//! and the largest pitch and thrust it may command. Below the cascade and the guidance modes
//! that read it (`curve`, `station`).

use crate::params::HippoParams;

/// Largest |theta_d| [rad] the body loop commands whatever the vehicle (Euler angles are
/// singular at pi/2); the vehicle's own bound is usually lower (`BodyLimits::of`).
pub(crate) const PITCH_MAX: f64 = 1.2;
/// Share of the rotors' pitch torque that may go into holding a steady pitch against the
/// restoring moment; the rest is left for thrust and for pitching itself. (0.5 left too little
/// climb for a 20-degree path at 0.3 m/s; measured with `examples/direction_scan`.)
pub(crate) const PITCH_TORQUE_SHARE: f64 = 0.65;

/// The vehicle figures the body loop's guidance uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyLimits {
    /// Quadratic surge drag d_u [kg/m] of the thrust feedforward.
    pub surge_drag: f64,
    /// Surge inertia m11 = m - X_udot [kg] (station keeping's speed loop, the steady turn).
    pub surge_mass: f64,
    /// Sway (= heave) inertia m22 = m - Y_vdot [kg] of the steady turn's sideslip
    /// (`steady_turn`).
    pub sway_mass: f64,
    /// Quadratic sway (= heave) damping d_v [kg/m] of the steady turn's sideslip.
    pub sway_drag: f64,
    /// Largest |theta_d| [rad].
    pub pitch_max: f64,
    /// Largest |f| [N] the body loop commands: half of what the rotors give together, the
    /// other half left for the torques of the inner loop.
    pub thrust_max: f64,
}

impl BodyLimits {
    /// The figures of a vehicle with parameters `p` (Table 1): surge and sway drag and inertia,
    /// `pitch_max` where the restoring moment z_g W sin(theta) takes `PITCH_TORQUE_SHARE` of the
    /// four rotors' pitch torque (at most `PITCH_MAX`), `thrust_max` = 2 rotor_max.
    pub fn of(p: &HippoParams) -> Self {
        // All four rotors at their limit give h (-w1 - w2 + w3 + w4) = 4 h w_max; the restoring
        // moment z_g W sin(theta) must leave most of it for thrust and manoeuvre, or the vehicle
        // pitches into a state where every rotor is saturated and nothing is left to move with.
        let pitch_torque = 4.0 * p.arm * p.rotor_max;
        let sin_max = (PITCH_TORQUE_SHARE * pitch_torque / p.z_g_weight()).min(1.0);
        Self {
            surge_drag: p.damping()[0],
            surge_mass: p.m_total()[0],
            sway_mass: p.m_total()[1],
            sway_drag: p.damping()[1],
            pitch_max: sin_max.asin().min(PITCH_MAX),
            thrust_max: 0.5 * 4.0 * p.rotor_max,
        }
    }
}
