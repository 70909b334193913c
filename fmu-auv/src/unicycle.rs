//! The planar dynamic unicycle of the paper's §5.3 (Attallah & Werner 2020), in a fixed z-plane.
//!
//! State `[qx, qy, phi, v, omega]` with `(qx, qy)` the *handle point* a distance `d` ahead of the
//! axle (the point a unicycle can steer in any direction, which is what makes the tracking problem
//! well posed), `phi` the heading, `v` the forward speed, `omega` the yaw rate:
//!
//! ```text
//! qx' = v cos(phi) - omega d sin(phi) + c_N      v'     = u1 / m
//! qy' = v sin(phi) + omega d cos(phi) + c_E      omega' = u2 / Iz
//! ```
//!
//! `(c_N, c_E)` is the horizontal ocean current, added kinematically (the vehicle drifts with the
//! water); the reference file's design plant has none.
//!
//! # Far references
//! The planar controllers are linear loops designed for errors of centimetres to a metre. A
//! reference 5 m away made them command forces that spun the unicycle past rho = d omega = 1,
//! far outside the two grid points the affine law `K0 + rho K1` interpolates, where it is not
//! stabilising: the state went non-finite within a second (issue 15, F4). So the controller
//! tracks a *guide* point ([`guide_towards`]) that follows the reference exactly while it is
//! within reach and otherwise moves towards it at [`GUIDE_SPEED`] plus the reference's own speed
//! (`crate::guide`).

use nalgebra::SVector;

/// Unicycle state `[qx, qy, phi, v, omega]`: handle point (N, E) [m], heading [rad], forward
/// speed [m/s], yaw rate [rad/s].
pub type UniState = SVector<f64, 5>;

/// Speed [m/s] at which the guide point closes on a reference out of reach: what the controllers
/// track well (the 5 m circle at 0.5 m/s, a few mm), beyond the flocks' speed limits.
pub const GUIDE_SPEED: f64 = 0.5;

/// The guide point (`crate::guide`) after one controller period `ts` [s]: it closes on the
/// reference `target` at `GUIDE_SPEED` plus the reference's own speed `|p_ref|`.
pub fn guide_towards(prev: &[f64; 2], target: &[f64; 2], p_ref: &[f64; 2], ts: f64) -> [f64; 2] {
    let reach = (GUIDE_SPEED + p_ref[0].hypot(p_ref[1])) * ts;
    crate::guide::approach(prev, target, reach).0
}

/// Parameters of the planar dynamic unicycle (the FMU's `unicycle.*`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Unicycle {
    /// Handle-point distance ahead of the axle [m].
    pub d: f64,
    /// Mass [kg].
    pub m: f64,
    /// Yaw inertia Iz [kg m^2].
    pub iz: f64,
}

impl Unicycle {
    /// State derivative (the module docs' equations) for inputs `u` = (u1 [N], u2 [N m]), the
    /// forward force and the yaw torque, and the horizontal current (c_N, c_E) [m/s].
    pub fn derivative(&self, x: &UniState, u: &[f64; 2], current: &[f64; 2]) -> UniState {
        let (s, c) = x[2].sin_cos();
        let (v, w) = (x[3], x[4]);
        UniState::new(
            v * c - w * self.d * s + current[0],
            v * s + w * self.d * c + current[1],
            w,
            u[0] / self.m,
            u[1] / self.iz,
        )
    }

    /// One classical RK4 step of length `dt` [s] with `u` and `current` held.
    pub fn rk4(&self, x: &UniState, dt: f64, u: &[f64; 2], current: &[f64; 2]) -> UniState {
        let k1 = self.derivative(x, u, current);
        let k2 = self.derivative(&(x + k1 * (0.5 * dt)), u, current);
        let k3 = self.derivative(&(x + k2 * (0.5 * dt)), u, current);
        let k4 = self.derivative(&(x + k3 * dt), u, current);
        x + (k1 + (k2 + k3) * 2.0 + k4) * (dt / 6.0)
    }

    /// The controller's input: the position error rotated into the body frame, R(phi)^T (ref - q).
    pub fn body_error(x: &UniState, q_ref: &[f64; 2]) -> [f64; 2] {
        let (s, c) = x[2].sin_cos();
        let (ex, ey) = (q_ref[0] - x[0], q_ref[1] - x[1]);
        [c * ex + s * ey, -s * ex + c * ey]
    }

    /// The controller's scheduling parameter rho = d omega.
    pub fn scheduling(&self, x: &UniState) -> f64 {
        self.d * x[4]
    }
}
