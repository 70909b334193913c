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
//! docs/design.md §5: this runtime runs a controller as given, it does not repair one). Measured with
//! this runtime on the helix: the roll error grows by ~10x every 0.25 s from t ~ 1.5 s until the
//! roll torque saturates at 4 Cd rotor_max = 0.0226 N m (t ~ 3.5 s); with the rotor saturation of
//! docs/design.md §4 the roll then stays in a bang-bang limit cycle of about +-0.14 rad instead of
//! passing pi/2, and the thrust, ~1e-7 N, is lost to the saturated roll allocation.
//!
//! # Two outer frames
//! - [`OuterFrame::World`], the paper's (and the reference file's) layout above.
//! - [`OuterFrame::Body`], shoal's own loop (`"frame": "body"` in the controller file, with the
//!   `"handle"` distance l): input = the body-axes error of the handle point H = x + l R e1,
//!   `e_b = R^T (H_ref - H)` with `H_ref = q_eff + l t`, scheduling `(u)`, output
//!   `(f, q_d, r_d)`, the thrust and the pitch and yaw rates (model: `lpv_model::body_plant_with`).
//!   The rates are integrated at the inner rate into the attitude references,
//!   `theta_d' = q_d`, `psi_d' = r_d / cos(theta_d)` (phi = 0), which the inner loop tracks. The
//!   direction `t` of the handle's reference is the unit reference velocity `p_ref`, faded into
//!   the previous direction below 0.05 m/s: once the vehicle moves along the path its axis R e1
//!   is `t` and the centre of gravity is on `q_ref`; a vehicle holding a point keeps its last
//!   direction: its handle point, which its thrust and rates actuate fully, settles on the
//!   reference's (a centre-of-gravity error cannot be regulated at rest without sway thrust:
//!   fading `t` into the vehicle's own axis instead was tried, and the vehicle orbited the
//!   point). When it has turned round meanwhile, the centre of gravity rests up to 2 l off.
//!   The thrust gets a feedforward `d_u |u_r| u_r` of the surge drag at the reference speed
//!   along the body axis, `u_r = p_ref . R e1`.
//!   Guidance around the linear loop (`shaped_error`): small errors reach it unchanged; a large
//!   one is capped at 1 m and, when it points behind, turned onto a cone around the body axis,
//!   so the vehicle turns round in yaw instead of backing up (the handle dynamics are unstable
//!   in reverse); the thrust feedforward acts forwards only.
//!   Limits: the commanded rates are clamped to 1 rad/s (the edge of the inner loop's grid), the
//!   attitude references stay within 0.5 rad of the measured attitude, and |theta_d| stays
//!   below the pitch the vehicle can hold against its restoring moment with 65 % of its pitch
//!   torque (0.43 rad for the Hippocampus, `BodyLimits`; beyond it every rotor saturates and
//!   nothing is left for thrust), |f| <= 4.7 N. While the rates or the thrust saturate, the
//!   outer controller runs with observer-form anti-windup ([`crate::anti_windup`]): its default
//!   design is not itself stable, and simply holding its state was tried first and made
//!   90-degree turns worse. (Feeding the attitude limits' cuts back as well was tried and lost
//!   references leaving astern and 20 degrees up: 0.28 m instead of 0.04 m.)
//!
//! Angles: the yaw error and the yaw used for scheduling are wrapped to (-pi, pi], because the
//! plant's attitude is periodic in psi while the integrated Euler state is not (a vehicle that has
//! turned once has psi = 2 pi and the same heading as at psi = 0).

use std::sync::Arc;

use crate::AuvError;
use crate::controller::{DiscreteLpv, LpvInstance};
use crate::lpv_model::{BODY_SCHEDULING, INNER_SCHEDULING, OUTER_SCHEDULING};
use crate::params::HippoParams;
use crate::plant::{State, rotation};

/// The frame the outer controller works in (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum OuterFrame {
    #[default]
    World,
    Body {
        /// Handle distance l ahead of the centre of gravity [m].
        handle: f64,
    },
}

/// Reference speed [m/s] below which the handle direction fades into the previous one.
const DIRECTION_FADE_SPEED: f64 = 0.05;
/// Largest distance [rad] of an integrated attitude reference from the measured attitude.
const ATTITUDE_LEAD_MAX: f64 = 0.5;
/// Largest |theta_d| [rad] the body loop commands whatever the vehicle (Euler angles are
/// singular at pi/2); the vehicle's own bound is usually lower (`BodyLimits::of`).
const PITCH_MAX: f64 = 1.2;
/// Largest body rate [rad/s] the body loop commands: the edge of the inner loop's grid (its
/// controller is scheduled over |q|, |r| <= 1 rad/s and clamps outside).
const RATE_MAX: f64 = 1.0;
/// Share of the rotors' pitch torque that may go into holding a steady pitch against the
/// restoring moment; the rest is left for thrust and for pitching itself. (0.5 left too little
/// climb for a 20-degree path at 0.3 m/s; measured with `examples/direction_scan`.)
const PITCH_TORQUE_SHARE: f64 = 0.65;
/// Half-angle [rad] of the cone around the body axis that a large error is turned into.
const ERROR_CONE: f64 = 80.0 * std::f64::consts::PI / 180.0;
/// Largest error [m] the body loop sees: beyond it the loop would only saturate the rotors.
const ERROR_MAX: f64 = 1.0;
/// Error [m] up to which the linear loop sees the error as it is; the cone fades in up to twice
/// this. (0.15 m let a reference dead astern drag the vehicle backwards into the unstable
/// reversed handle dynamics; 0.4 m let it back up for too long before turning.)
const ERROR_LINEAR: f64 = 0.3;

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

/// The body loop's own states beside the controllers': the integrated attitude references
/// and the handle direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyAux {
    /// (theta_d, psi_d) [rad].
    pub attitude_ref: [f64; 2],
    /// Unit direction t of the handle reference.
    pub direction: [f64; 3],
}

impl BodyAux {
    /// At rest with attitude `euler`: references on the attitude, direction along the body axis.
    pub fn at_rest(euler: [f64; 3]) -> Self {
        let axis = rotation(euler[0], euler[1], euler[2])
            .column(0)
            .into_owned();
        Self {
            attitude_ref: [euler[1], euler[2]],
            direction: axis.into(),
        }
    }

    pub fn to_vec(self) -> Vec<f64> {
        let [a, b] = self.attitude_ref;
        let [c, d, e] = self.direction;
        vec![a, b, c, d, e]
    }

    pub fn from_slice(v: &[f64]) -> Option<Self> {
        match *v {
            [a, b, c, d, e] => Some(Self {
                attitude_ref: [a, b],
                direction: [c, d, e],
            }),
            _ => None,
        }
    }
}

/// The two loops' controllers and their held outputs.
#[derive(Debug, Clone)]
pub struct Cascade {
    pub outer: LpvInstance,
    pub inner: LpvInstance,
    pub frame: OuterFrame,
    /// Held outer output: (f, theta_d, psi_d) in the world frame, (f, q_d, r_d) in the body frame.
    pub outer_out: [f64; 3],
    /// Held inner output (tau_phi, tau_theta, tau_psi).
    pub inner_out: [f64; 3],
    /// Body frame only (unused in the world frame).
    pub aux: BodyAux,
    /// What the body frame knows of the vehicle.
    limits: BodyLimits,
}

/// The vehicle figures the body loop's guidance uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyLimits {
    /// Quadratic surge drag d_u [kg/m] of the thrust feedforward.
    pub surge_drag: f64,
    /// Largest |theta_d| [rad].
    pub pitch_max: f64,
    /// Largest |f| [N] the body loop commands: half of what the rotors give together, the
    /// other half left for the torques of the inner loop.
    pub thrust_max: f64,
}

impl BodyLimits {
    pub fn of(p: &HippoParams) -> Self {
        // All four rotors at their limit give h (-w1 - w2 + w3 + w4) = 4 h w_max; the restoring
        // moment z_g W sin(theta) must leave most of it for thrust and manoeuvre, or the vehicle
        // pitches into a state where every rotor is saturated and nothing is left to move with.
        let pitch_torque = 4.0 * p.arm * p.rotor_max;
        let sin_max = (PITCH_TORQUE_SHARE * pitch_torque / p.z_g_weight()).min(1.0);
        Self {
            surge_drag: p.damping()[0],
            pitch_max: sin_max.asin().min(PITCH_MAX),
            thrust_max: 0.5 * 4.0 * p.rotor_max,
        }
    }
}

impl Cascade {
    pub fn new(
        outer: Arc<DiscreteLpv>,
        inner: Arc<DiscreteLpv>,
        frame: OuterFrame,
        euler0: [f64; 3],
        limits: BodyLimits,
    ) -> Result<Self, AuvError> {
        match frame {
            OuterFrame::World => check(&outer, &OUTER_SCHEDULING, "outer")?,
            OuterFrame::Body { .. } => check(&outer, &BODY_SCHEDULING, "outer (body frame)")?,
        }
        check(&inner, &INNER_SCHEDULING, "inner")?;
        Ok(Self {
            outer: LpvInstance::new(outer),
            inner: LpvInstance::new(inner),
            frame,
            outer_out: [0.0; 3],
            inner_out: [0.0; 3],
            aux: BodyAux::at_rest(euler0),
            limits,
        })
    }

    /// The world-frame outer loop's error and scheduling for state `x` and position reference `q`.
    pub fn outer_signals(x: &State, q: &[f64; 3]) -> ([f64; 3], [f64; 5]) {
        let e = [q[0] - x[0], q[1] - x[1], q[2] - x[2]];
        let rho = [x[4], wrap_angle(x[5]), x[6], x[7], x[8]];
        (e, rho)
    }

    /// The body-frame outer loop's error `R^T (q + l t - x - l R e1)` and scheduling (u).
    pub fn body_signals(
        x: &State,
        q: &[f64; 3],
        handle: f64,
        t: &[f64; 3],
    ) -> ([f64; 3], [f64; 1]) {
        let r = rotation(x[3], x[4], x[5]);
        let axis = r.column(0);
        let ew = nalgebra::Vector3::from_fn(|i, _| q[i] + handle * (t[i] - axis[i]) - x[i]);
        ((r.transpose() * ew).into(), [x[6]])
    }

    /// The inner loop's error and scheduling for state `x` and attitude reference (theta_d, psi_d).
    pub fn inner_signals(x: &State, theta_d: f64, psi_d: f64) -> ([f64; 3], [f64; 4]) {
        let e = [-x[3], theta_d - x[4], wrap_angle(psi_d - x[5])];
        let rho = [x[4], x[9], x[10], x[11]];
        (e, rho)
    }

    /// Outer update with position reference `q` and reference velocity `p` at the update time.
    pub fn update_outer(&mut self, x: &State, q: &[f64; 3], p: &[f64; 3]) {
        match self.frame {
            OuterFrame::World => {
                let (e, rho) = Self::outer_signals(x, q);
                self.outer.step(&rho, &e, &mut self.outer_out);
            }
            OuterFrame::Body { handle } => {
                self.aux.direction = faded_direction(&self.aux.direction, p);
                let (e, rho) = Self::body_signals(x, q, handle, &self.aux.direction);
                let mut y = [0.0; 3];
                self.outer.step(&rho, &shaped_error(e), &mut y);
                // Thrust feedforward: the drag at the reference speed along the body axis. The
                // controller's low-frequency gain is finite (its weight's DC bound), so without it
                // a steady speed costs a steady lag (0.34 m at 0.3 m/s after 600 s, still growing).
                // Forward only: a reference moving backwards along the axis is to be turned to,
                // not backed after (see `shaped_error`).
                let axis = rotation(x[3], x[4], x[5]).column(0).into_owned();
                let along = (axis[0] * p[0] + axis[1] * p[1] + axis[2] * p[2]).max(0.0);
                let feedforward = self.limits.surge_drag * along * along;
                let f_max = self.limits.thrust_max;
                self.outer_out = [
                    (y[0] + feedforward).clamp(-f_max, f_max),
                    y[1].clamp(-RATE_MAX, RATE_MAX),
                    y[2].clamp(-RATE_MAX, RATE_MAX),
                ];
                let applied = [
                    self.outer_out[0] - feedforward,
                    self.outer_out[1],
                    self.outer_out[2],
                ];
                let dy: [f64; 3] = std::array::from_fn(|i| applied[i] - y[i]);
                self.outer.correct(&dy);
            }
        }
    }

    pub fn update_inner(&mut self, x: &State) {
        let (theta_d, psi_d) = match self.frame {
            OuterFrame::World => (self.outer_out[1], self.outer_out[2]),
            OuterFrame::Body { .. } => self.advance_attitude_ref(x),
        };
        let (e, rho) = Self::inner_signals(x, theta_d, psi_d);
        self.inner.step(&rho, &e, &mut self.inner_out);
    }

    /// Integrates the commanded body rates over one inner period into (theta_d, psi_d).
    fn advance_attitude_ref(&mut self, x: &State) -> (f64, f64) {
        let dt = self.inner.model.period;
        let [theta_d, psi_d] = self.aux.attitude_ref;
        let (q_d, r_d) = (self.outer_out[1], self.outer_out[2]);
        let theta = (theta_d + q_d * dt)
            .clamp(x[4] - ATTITUDE_LEAD_MAX, x[4] + ATTITUDE_LEAD_MAX)
            .clamp(-self.limits.pitch_max, self.limits.pitch_max);
        // Keep psi_d next to the measured (unwrapped) yaw so the wrapped error stays small.
        let lead = wrap_angle(psi_d + r_d * dt / theta_d.cos() - x[5]);
        let psi = x[5] + lead.clamp(-ATTITUDE_LEAD_MAX, ATTITUDE_LEAD_MAX);
        self.aux.attitude_ref = [theta, psi];
        (theta, psi)
    }
}

/// The body-axes error as the body loop sees it (guidance around the linear loop):
/// - up to `ERROR_LINEAR` it is untouched: the LPV loop's own region;
/// - beyond, its horizontal part (body x, y) is turned onto the edge of a cone of half-angle
///   `ERROR_CONE` around the body axis when it points outside (fading in up to twice
///   `ERROR_LINEAR`). A reference far behind would otherwise make the vehicle back up, where
///   the handle point's dynamics are unstable; on the cone's edge the same error turns it round
///   in yaw (to starboard when dead astern) while it keeps moving on. The vertical part stays:
///   the vehicle turns in yaw, not by looping in pitch, which its restoring moment forbids;
/// - the result is at most `ERROR_MAX` long.
fn shaped_error(e: [f64; 3]) -> [f64; 3] {
    let r0 = ERROR_LINEAR;
    let norm = (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt();
    if !norm.is_finite() || norm == 0.0 {
        return e;
    }
    let cone = ERROR_CONE;
    let n = e[0].hypot(e[1]);
    let coned = if e[1].abs().atan2(e[0]) <= cone {
        e
    } else {
        let side = if e[1] < 0.0 { -1.0 } else { 1.0 };
        [n * cone.cos(), side * n * cone.sin(), e[2]]
    };
    let w = ((norm - r0) / r0).clamp(0.0, 1.0);
    let w = w * w * (3.0 - 2.0 * w);
    let mixed: [f64; 3] = std::array::from_fn(|i| (1.0 - w) * e[i] + w * coned[i]);
    let len = (mixed[0] * mixed[0] + mixed[1] * mixed[1] + mixed[2] * mixed[2]).sqrt();
    if len > ERROR_MAX {
        mixed.map(|c| c * ERROR_MAX / len)
    } else {
        mixed
    }
}

/// The handle direction after a reference velocity `p`: the unit of `p`, blended with the
/// previous direction by `|p| / DIRECTION_FADE_SPEED` below that speed (continuous in `p`).
fn faded_direction(prev: &[f64; 3], p: &[f64; 3]) -> [f64; 3] {
    let speed = p.iter().map(|v| v * v).sum::<f64>().sqrt();
    if speed.is_nan() || speed <= 0.0 {
        return *prev;
    }
    let w = (speed / DIRECTION_FADE_SPEED).min(1.0);
    let blend: [f64; 3] = std::array::from_fn(|i| w * p[i] / speed + (1.0 - w) * prev[i]);
    let norm = blend.iter().map(|v| v * v).sum::<f64>().sqrt();
    if norm > 1e-9 {
        blend.map(|v| v / norm)
    } else {
        *prev
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn norm(e: [f64; 3]) -> f64 {
        (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt()
    }

    #[test]
    fn small_errors_are_the_linear_loops_own() {
        for e in [[0.1, -0.2, 0.05], [-0.25, 0.0, 0.1], [0.0, 0.0, -0.3]] {
            assert_eq!(shaped_error(e), e);
        }
    }

    #[test]
    fn a_far_error_astern_turns_to_starboard_on_the_cone_and_is_capped() {
        let s = shaped_error([-5.0, 0.0, 0.0]);
        assert!((norm(s) - ERROR_MAX).abs() < 1e-12, "{s:?}");
        assert!((s[1].atan2(s[0]) - ERROR_CONE).abs() < 1e-12, "{s:?}");
        let port = shaped_error([-5.0, -1e-3, 0.0]);
        assert!(port[1] < 0.0 && port[0] > 0.0, "{port:?}");
    }

    #[test]
    fn the_vertical_part_is_kept_and_errors_inside_the_cone_only_capped() {
        let s = shaped_error([-2.0, 1.0, -0.8]);
        let a = [
            ERROR_CONE.cos() * 5f64.sqrt(),
            ERROR_CONE.sin() * 5f64.sqrt(),
            -0.8,
        ];
        let k = ERROR_MAX / norm(a);
        for i in 0..3 {
            assert!((s[i] - k * a[i]).abs() < 1e-12, "{s:?}");
        }
        let ahead = shaped_error([3.0, 1.0, 0.5]);
        let k = ERROR_MAX / norm([3.0, 1.0, 0.5]);
        assert_eq!(ahead, [3.0 * k, 1.0 * k, 0.5 * k]);
    }

    #[test]
    fn the_pitch_limit_spends_a_fixed_share_of_the_pitch_torque_on_the_restoring_moment() {
        let p = HippoParams::default();
        let limits = BodyLimits::of(&p);
        let restoring = p.z_g_weight() * limits.pitch_max.sin();
        let capacity = 4.0 * p.arm * p.rotor_max;
        assert!((restoring / capacity - PITCH_TORQUE_SHARE).abs() < 1e-12);
        assert!(
            limits.pitch_max > 0.4 && limits.pitch_max < 0.45,
            "{}",
            limits.pitch_max
        );
    }
}
