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
//!   `theta_d' = q_d`, `psi_d' = r_d / cos(theta_d)` (phi = 0), which the inner loop tracks.
//!   The loop tracks a *guide* point (`crate::guide`): the reference itself while it is within
//!   reach, otherwise a point closing on it at 0.2 m/s, so a reference metres away is reached
//!   driving instead of at full thrust (which overshot it and circled it for good).
//!   The direction `t` of the handle's reference is a trailer pulled by the guide's velocity
//!   through the water `w` (the guide's less the current's, `trailer_direction`):
//!   `t' = (I - t t^T) w / l_t`, l_t = 0.4 m >= l. It turns no faster than `|w| / l_t`, so a
//!   slow reference cannot swing the handle reference round (the direction used to be faded onto
//!   the unit reference velocity at every update, so 0.02 m/s snapped it round within 0.1 s and
//!   the vehicle orbited slow references), and it settles on the direction the vehicle travels
//!   through the water: after a straight approach, or facing a current, the axis R e1 is `t`
//!   and the centre of gravity on the reference. A vehicle at rest keeps its direction.
//!   Integral action on the centre of gravity's error (the error `track_error` measures), in
//!   body axes, is added to the handle error the loop sees: the LPV loop's gain is finite at low
//!   frequency, which left the helix a steady 5 cm off. It runs only while the guide is on the
//!   reference, the loop in its linear region, nothing saturated, the pitch away from its limit,
//!   the axis within 26 degrees of `t` and the vehicle moving through the water at 0.07 m/s or
//!   more, and is bounded at 0.2 m.
//!   Below `STATION_ENTER` of reference speed (until above `STATION_LEAVE`) the loop keeps
//!   station instead ([`crate::station`]): outputs from the centre of gravity's error directly,
//!   driving both ways, which the handle point cannot do at rest.
//!   The thrust gets a feedforward `d_u |u_r| u_r` of the surge drag at the guide's speed
//!   through the water along the body axis, `u_r = w . R e1`.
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
use crate::station::Station;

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

/// Speed [m/s] at which the guide closes on a reference out of the loop's reach (beyond what
/// the reference moves at): below the 0.3 m/s the loop follows from rest in any direction.
const GUIDE_SPEED: f64 = 0.2;
/// Bar length l_t [m] of the handle direction's trailer (`trailer_direction`), at least the
/// handle distance l.
const TRAILER_LENGTH: f64 = 0.4;
/// Rate [1/s] of the integral action on the centre of gravity's error (measured on the helix,
/// RMS after 10 s / after 100 s: 0.05: 15 / 0.2 mm, 0.1: 12 / 0.1 mm, 0.2: 14 / 3.5 mm; and the
/// 0.3 m/s references leaving in 35 directions: 17, 24, 36 mm after 120 s).
const INTEGRAL_RATE: f64 = 0.1;
/// Largest integral action [m] (the helix needs about 0.1).
const INTEGRAL_MAX: f64 = 0.2;
/// Speed through the water [m/s] below which the integral action holds. At rest the centre of
/// gravity cannot be moved sideways (no sway thrust): integrating its error there winds the
/// integral up while the vehicle yaws in place (measured: it spun). 0.05 m/s currents are held
/// within 1 cm without it.
const INTEGRAL_MIN_SPEED: f64 = 0.07;
/// Smallest cosine between the body axis and the handle direction at which the integral action
/// runs: further apart the vehicle is turning, and the body-axes error is the turn's transient,
/// not a steady offset (integrating it too, the 0.3 m/s reference leaving at -135 degrees
/// azimuth was 0.11 m off after 120 s instead of 0.02 m).
const INTEGRAL_ALIGNMENT: f64 = 0.9;
/// Share of `BodyLimits::pitch_max` beyond which the integral action holds: the attitude
/// references' limits are not in the anti-windup's view.
const INTEGRAL_PITCH_SHARE: f64 = 0.8;
/// Reference speeds [m/s] below which the body loop keeps station (`crate::station`) and above
/// which it returns to the linear loop.
const STATION_ENTER: f64 = 0.02;
const STATION_LEAVE: f64 = 0.04;
/// Largest change [rad/s^2] of the rates station keeping commands.
const STATION_RATE_SLEW: f64 = 0.5;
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

/// The body loop's own states beside the controllers': the integrated attitude references, the
/// handle direction, the guide point and the integral of the centre of gravity's error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyAux {
    /// (theta_d, psi_d) [rad].
    pub attitude_ref: [f64; 2],
    /// Unit direction t of the handle reference.
    pub direction: [f64; 3],
    /// The guide point [m] (NED) the loop tracks (`crate::guide`).
    pub guide: [f64; 3],
    /// Integral action [m], body axes: added to the handle error the loop sees.
    pub integral: [f64; 3],
    /// Station keeping (`crate::station`), the mode for still and slow references.
    pub station: Station,
}

impl BodyAux {
    /// At rest at `position` with attitude `euler`: references on the attitude, direction along
    /// the body axis, the guide on the vehicle, no integral action yet.
    pub fn at_rest(position: [f64; 3], euler: [f64; 3]) -> Self {
        let axis = rotation(euler[0], euler[1], euler[2])
            .column(0)
            .into_owned();
        Self {
            attitude_ref: [euler[1], euler[2]],
            direction: axis.into(),
            guide: position,
            integral: [0.0; 3],
            station: Station::default(),
        }
    }

    pub fn to_vec(self) -> Vec<f64> {
        let mut v = Vec::with_capacity(16);
        v.extend_from_slice(&self.attitude_ref);
        v.extend_from_slice(&self.direction);
        v.extend_from_slice(&self.guide);
        v.extend_from_slice(&self.integral);
        v.extend_from_slice(&self.station.to_array());
        v
    }

    pub fn from_slice(v: &[f64]) -> Option<Self> {
        match *v {
            [a, b, c, d, e, g1, g2, g3, i1, i2, i3, s1, s2, s3, s4, s5] => Some(Self {
                attitude_ref: [a, b],
                direction: [c, d, e],
                guide: [g1, g2, g3],
                integral: [i1, i2, i3],
                station: Station::from_array([s1, s2, s3, s4, s5]),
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
    /// Surge inertia m11 = m - X_udot [kg] (station keeping's speed loop).
    pub surge_mass: f64,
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
            surge_mass: p.m_total()[0],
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
        x0: [f64; 3],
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
            aux: BodyAux::at_rest(x0, euler0),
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

    /// Outer update with position reference `q`, reference velocity `p` and ocean current `c`
    /// [m/s] at the update time.
    pub fn update_outer(&mut self, x: &State, q: &[f64; 3], p: &[f64; 3], c: &[f64; 3]) {
        match self.frame {
            OuterFrame::World => {
                let (e, rho) = Self::outer_signals(x, q);
                self.outer.step(&rho, &e, &mut self.outer_out);
            }
            OuterFrame::Body { handle } => {
                if self.station_keeps(x, p) {
                    let y =
                        self.aux
                            .station
                            .command(x, q, p, c, self.aux.attitude_ref, &self.limits);
                    // The rates change by at most `STATION_RATE_SLEW`: a yaw rate reversed at
                    // once saturated the rotors for a moment (measured: 0.05 s after 30 s).
                    let slew = STATION_RATE_SLEW * self.outer.model.period;
                    let prev = self.outer_out;
                    self.outer_out = [
                        y[0],
                        y[1].clamp(prev[1] - slew, prev[1] + slew),
                        y[2].clamp(prev[2] - slew, prev[2] + slew),
                    ];
                    return;
                }
                let dt = self.outer.model.period;
                let (g, pg, on) = guide_step(&self.aux.guide, q, p, dt);
                self.aux.guide = g;
                // What the vehicle must do through the water: the guide's velocity less the
                // current's, which carries the vehicle along.
                let w: [f64; 3] = std::array::from_fn(|i| pg[i] - c[i]);
                self.aux.direction =
                    trailer_direction(&self.aux.direction, &w, dt, self.limits.pitch_max);
                let (e, rho) = Self::body_signals(x, &g, handle, &self.aux.direction);
                let z = self.aux.integral;
                let mut y = [0.0; 3];
                self.outer.step(
                    &rho,
                    &shaped_error(std::array::from_fn(|i| e[i] + z[i])),
                    &mut y,
                );
                // Thrust feedforward: the drag at the reference speed along the body axis. The
                // controller's low-frequency gain is finite (its weight's DC bound), so without it
                // a steady speed costs a steady lag (0.34 m at 0.3 m/s after 600 s, still growing).
                // Forward only: a reference moving backwards along the axis is to be turned to,
                // not backed after (see `shaped_error`).
                let r = rotation(x[3], x[4], x[5]);
                let axis = r.column(0).into_owned();
                let along = (axis[0] * w[0] + axis[1] * w[1] + axis[2] * w[2]).max(0.0);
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
                // (Not `dy != 0`: `(y + feedforward) - feedforward` rounds.)
                let saturated = (y[0] + feedforward).abs() > f_max
                    || y[1].abs() > RATE_MAX
                    || y[2].abs() > RATE_MAX;
                // Integral action on the centre of gravity's error (what `track_error`
                // measures), in body axes, where a steady offset along a path is constant.
                // Anti-windup: it integrates only while the guide is on the reference, the loop
                // is in its linear region (no cap, no cone) and nothing saturated, and it is
                // bounded.
                let linear = (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt() <= ERROR_LINEAR;
                let water_speed = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
                let moving = water_speed >= INTEGRAL_MIN_SPEED;
                let pitch_free =
                    self.aux.attitude_ref[0].abs() < INTEGRAL_PITCH_SHARE * self.limits.pitch_max;
                let t = self.aux.direction;
                let aligned = axis[0] * t[0] + axis[1] * t[1] + axis[2] * t[2] > INTEGRAL_ALIGNMENT;
                if on && linear && moving && pitch_free && aligned && !saturated {
                    let ew = nalgebra::Vector3::from_fn(|i, _| g[i] - x[i]);
                    let eb = r.transpose() * ew;
                    let next: [f64; 3] = std::array::from_fn(|i| z[i] + dt * INTEGRAL_RATE * eb[i]);
                    let len = (next[0] * next[0] + next[1] * next[1] + next[2] * next[2]).sqrt();
                    self.aux.integral = if len > INTEGRAL_MAX {
                        next.map(|c| c * INTEGRAL_MAX / len)
                    } else {
                        next
                    };
                }
            }
        }
    }

    /// Switches the body loop between station keeping and the linear loop on the reference's
    /// speed |p| [m/s] (hysteresis between `STATION_ENTER` and `STATION_LEAVE`) and says
    /// whether it keeps station. Leaving, the linear loop starts as from rest where the vehicle
    /// is: guide on the centre of gravity, direction on the axis, no integral action,
    /// controller state zero.
    fn station_keeps(&mut self, x: &State, p: &[f64; 3]) -> bool {
        let speed = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        let station = &mut self.aux.station;
        if !station.engaged && speed < STATION_ENTER {
            station.engage();
        } else if station.engaged && speed > STATION_LEAVE {
            let [theta_d, psi_d] = self.aux.attitude_ref;
            self.aux = BodyAux {
                attitude_ref: [theta_d, psi_d],
                ..BodyAux::at_rest([x[0], x[1], x[2]], [x[3], x[4], x[5]])
            };
            self.outer.reset();
        }
        self.aux.station.engaged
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

/// One guide update (`crate::guide`) over the outer period `dt` towards the position reference
/// `q` moving at `p`: the new guide, its velocity (`p` on the reference, `p` plus
/// `GUIDE_SPEED` towards it otherwise) and whether it is on the reference.
fn guide_step(prev: &[f64; 3], q: &[f64; 3], p: &[f64; 3], dt: f64) -> ([f64; 3], [f64; 3], bool) {
    let speed = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
    let (g, on) = crate::guide::approach(prev, q, (GUIDE_SPEED + speed) * dt);
    if on {
        return (g, *p, true);
    }
    let d: [f64; 3] = std::array::from_fn(|i| q[i] - prev[i]);
    let dist = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    (
        g,
        std::array::from_fn(|i| p[i] + GUIDE_SPEED * d[i] / dist),
        false,
    )
}

/// The handle direction after one outer period `dt` of the guide moving at `w`: a trailer of
/// bar length `TRAILER_LENGTH` pulled by the guide, `t' = (I - t t^T) w / l_t`. It turns no
/// faster than `|w| / l_t`, so the handle reference `q + l t` moves no faster than
/// `|w| (1 + l / l_t)` and a slow reference cannot swing it round; it settles on the direction
/// the guide travels, so a vehicle that reached its reference driving has its axis on `t` and
/// its centre of gravity on the reference. Pulled backwards (`t . w < 0`), where the trailer's
/// equilibrium is unstable, it also turns to starboard at `-t . w / l_t` (the way
/// `shaped_error` turns the vehicle). Its elevation stays within the pitch the vehicle holds,
/// `pitch_max` [rad]: a steeper `t` would put the handle reference where the vehicle's axis
/// cannot point.
fn trailer_direction(t: &[f64; 3], w: &[f64; 3], dt: f64, pitch_max: f64) -> [f64; 3] {
    let along = t[0] * w[0] + t[1] * w[1] + t[2] * w[2];
    if !along.is_finite() {
        return *t;
    }
    let horizontal = t[0].hypot(t[1]);
    let starboard = if horizontal > 0.0 {
        [-t[1] / horizontal, t[0] / horizontal, 0.0]
    } else {
        [0.0; 3]
    };
    let back = (-along).max(0.0);
    let k = dt / TRAILER_LENGTH;
    let moved: [f64; 3] =
        std::array::from_fn(|i| t[i] + k * (w[i] - along * t[i] + back * starboard[i]));
    let norm = (moved[0] * moved[0] + moved[1] * moved[1] + moved[2] * moved[2]).sqrt();
    if norm.is_nan() || norm <= 1e-9 {
        return *t;
    }
    let u = moved.map(|c| c / norm);
    let (sin_max, h) = (pitch_max.sin(), u[0].hypot(u[1]));
    if u[2].abs() <= sin_max || h == 0.0 {
        return u;
    }
    let scale = pitch_max.cos() / h;
    [u[0] * scale, u[1] * scale, sin_max.copysign(u[2])]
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

    #[test]
    fn the_trailer_turns_no_faster_than_the_guide_pulls_it_and_settles_on_its_velocity() {
        let dt = 0.033;
        let mut t = [1.0, 0.0, 0.0];
        let w = [0.0, 0.02, 0.0];
        for _ in 0..100_000 {
            let next = trailer_direction(&t, &w, dt, 0.43);
            let turn = (next[0] * t[0] + next[1] * t[1] + next[2] * t[2])
                .min(1.0)
                .acos();
            assert!(turn <= 0.02 * dt / TRAILER_LENGTH * (1.0 + 1e-9), "{turn}");
            t = next;
        }
        assert!((t[1] - 1.0).abs() < 1e-9, "{t:?}");
        // Still: it keeps its direction.
        assert_eq!(trailer_direction(&t, &[0.0; 3], dt, 0.43), t);
    }

    #[test]
    fn pulled_dead_astern_the_trailer_turns_to_starboard_and_keeps_within_the_pitch_limit() {
        let t = trailer_direction(&[1.0, 0.0, 0.0], &[-0.2, 0.0, 0.0], 0.033, 0.43);
        assert!(t[1] > 0.0, "{t:?}");
        // Pulled straight down it pitches down to the limit, no further.
        let mut t = [1.0, 0.0, 0.0];
        for _ in 0..10_000 {
            t = trailer_direction(&t, &[0.0, 0.0, 0.2], 0.033, 0.43);
        }
        assert!((t[2] - 0.43f64.sin()).abs() < 1e-12 && t[0] > 0.0, "{t:?}");
    }
}
