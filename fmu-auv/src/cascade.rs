//! The cascaded tracking loop of the paper's Fig. 2.
//!
//! - Outer (position) controller, every `outer_period` (33 ms by default, the reference file's
//!   `loop_rates`): input `e = q_eff - [N E D]`, scheduling `(theta, psi, u, v, w)`, output
//!   `(f, theta_d, psi_d)`, held until its next update.
//! - Inner (attitude) controller, every `inner_period` (1 ms): input
//!   `e = (0, theta_d, psi_d) - (phi, theta, psi)` (phi_ref = 0), scheduling `(theta, p, q, r)`,
//!   output `(tau_phi, tau_theta, tau_psi)`, held until its next update.
//!
//! Sign: `tau = K_in (att_ref - att)` and `(f, ...) = K_out (q_ref - pos)`, the documented
//! convention of the reference file (with which the published 6-DOF pair is *not* stabilising,
//! DESIGN §5: this runtime runs a controller as given, it does not repair one). Measured with
//! this runtime on the helix: the roll error grows by ~10x every 0.25 s from t ~ 1.5 s until the
//! roll torque saturates at 4 Cd rotor_max = 0.0226 N m (t ~ 3.5 s); with the rotor saturation of
//! DESIGN §4 the roll then stays in a bang-bang limit cycle of about +-0.14 rad instead of
//! passing pi/2, and the thrust, ~1e-7 N, is lost to the saturated roll allocation.
//!
//! Angles: the yaw error and the yaw used for scheduling are wrapped to (-pi, pi], because the
//! plant's attitude is periodic in psi while the integrated Euler state is not (a vehicle that has
//! turned once has psi = 2 pi and the same heading as at psi = 0).

use std::sync::Arc;

use crate::AuvError;
use crate::controller::{DiscreteLpv, LpvInstance};
use crate::lpv_model::{INNER_SCHEDULING, OUTER_SCHEDULING};
use crate::plant::State;

/// Wraps an angle to (-pi, pi].
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::PI;
    let w = a.rem_euclid(2.0 * PI);
    if w > PI { w - 2.0 * PI } else { w }
}

/// Refuses a controller whose interface does not fit the loop it is plugged into, naming it.
fn check(c: &DiscreteLpv, scheduling: &[&str], role: &str) -> Result<(), AuvError> {
    let err = |message: String| AuvError::Grid {
        controller: c.name.clone(),
        message,
    };
    if c.grid.names != scheduling {
        return Err(err(format!(
            "the {role} loop is scheduled on {scheduling:?}, the controller on {:?}",
            c.grid.names
        )));
    }
    if c.m != 3 || c.p != 3 {
        return Err(err(format!(
            "the {role} loop needs 3 inputs and 3 outputs, the controller has {} and {}",
            c.m, c.p
        )));
    }
    Ok(())
}

/// The two loops' controllers and their held outputs.
#[derive(Debug, Clone)]
pub struct Cascade {
    pub outer: LpvInstance,
    pub inner: LpvInstance,
    /// Held outer output (f, theta_d, psi_d).
    pub outer_out: [f64; 3],
    /// Held inner output (tau_phi, tau_theta, tau_psi).
    pub inner_out: [f64; 3],
}

impl Cascade {
    pub fn new(outer: Arc<DiscreteLpv>, inner: Arc<DiscreteLpv>) -> Result<Self, AuvError> {
        check(&outer, &OUTER_SCHEDULING, "outer")?;
        check(&inner, &INNER_SCHEDULING, "inner")?;
        Ok(Self {
            outer: LpvInstance::new(outer),
            inner: LpvInstance::new(inner),
            outer_out: [0.0; 3],
            inner_out: [0.0; 3],
        })
    }

    /// The outer loop's error and scheduling for state `x` and position reference `q`.
    pub fn outer_signals(x: &State, q: &[f64; 3]) -> ([f64; 3], [f64; 5]) {
        let e = [q[0] - x[0], q[1] - x[1], q[2] - x[2]];
        let rho = [x[4], wrap_angle(x[5]), x[6], x[7], x[8]];
        (e, rho)
    }

    /// The inner loop's error and scheduling for state `x` and attitude reference (theta_d, psi_d).
    pub fn inner_signals(x: &State, theta_d: f64, psi_d: f64) -> ([f64; 3], [f64; 4]) {
        let e = [-x[3], theta_d - x[4], wrap_angle(psi_d - x[5])];
        let rho = [x[4], x[9], x[10], x[11]];
        (e, rho)
    }

    pub fn update_outer(&mut self, x: &State, q: &[f64; 3]) {
        let (e, rho) = Self::outer_signals(x, q);
        self.outer.step(&rho, &e, &mut self.outer_out);
    }

    pub fn update_inner(&mut self, x: &State) {
        let (e, rho) = Self::inner_signals(x, self.outer_out[1], self.outer_out[2]);
        self.inner.step(&rho, &e, &mut self.inner_out);
    }
}
