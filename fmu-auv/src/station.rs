//! Station keeping: the body loop's mode for a still or slow reference (`crate::cascade`).
//!
//! The linear loop regulates a handle point 0.2 m ahead of the centre of gravity. At rest that
//! cannot put the centre of gravity on the reference: the vehicle has no sway thrust, the sway
//! left from its turns decays under Table 1's purely quadratic damping only like 1/t, and the
//! loop holds the handle point by yawing, so the centre of gravity slides round it (up to
//! 2 l = 0.4 m off). A reference steeper than the pitch the vehicle can hold (0.43 rad) was
//! circled for good. This mode commands the outer loop's outputs (thrust f, pitch and yaw rates
//! q_d, r_d) from the centre of gravity's error directly:
//! - it drives *both ways* (the rotors reverse, |f| <= 4.7 N either way, and the plant is
//!   symmetric fore and aft: no handle point, so nothing is unstable in reverse), heading the axis
//!   at the aim point or away from it, so it never turns by more than about 90 degrees;
//! - it turns first and drives once the axis is within `ALIGN_ANGLE` of where it should point,
//!   so it moves along its axis and builds little sway;
//! - surge: a speed loop on the aim point's distance along the axis, with the drag feedforward
//!   at the speed through the water (a current from ahead or astern is held without offset);
//! - an aim too steep to climb at `CLIMB_SHARE` of the pitch limit is replaced by a point on the
//!   same level that far ahead or astern along the heading (`aim`): the vehicle climbs or dives
//!   along its heading past the reference and comes back in reverse, pitched the other way
//!   (nose-up forward and nose-down in reverse both climb), instead of circling;
//! - within `HOLD_IN` of the reference it holds: level, heading kept, surge to the reference's
//!   speed, and damping acts; it re-approaches once `HOLD_OUT` away (hysteresis).

use std::f64::consts::PI;

use crate::cascade::{BodyLimits, wrap_angle};
use crate::plant::{State, rotation};

/// Largest speed [m/s] along the axis the mode commands (about the guide's 0.2 m/s plus the
/// reference's; a 5 m climb needs about 13 m of path, and 0.25 m/s covers it well within 90 s).
const SPEED_MAX: f64 = 0.25;
/// Gain [1/s] from the aim point's distance along the axis to the speed command. With the
/// speed loop's `SPEED_GAIN` the approach is damped at zeta ~ 0.9 (s^2 + k_u s + k_u k_p).
const POSITION_GAIN: f64 = 0.3;
/// Gain [1/s] of the surge speed loop, f = m11 k_u (u_d - u) plus the drag feedforward.
const SPEED_GAIN: f64 = 1.0;
/// Distance [m] from the reference within which the mode holds, and beyond which it
/// re-approaches (the bar is 5 cm).
const HOLD_IN: f64 = 0.015;
const HOLD_OUT: f64 = 0.03;
/// Gain [1/s] from the attitude references' distance to their targets to the commanded rates.
const ATTITUDE_GAIN: f64 = 1.0;
/// Largest pitch and yaw rate [rad/s] the mode commands: slow turns, little sway and no
/// rotor saturation (the body loop's own limit is 1 rad/s).
const STATION_RATE_MAX: f64 = 0.3;
/// Share of `BodyLimits::pitch_max` a climb or dive is planned at, leaving the rest for the
/// pitch loop's transients.
const CLIMB_SHARE: f64 = 0.9;
/// Horizontal aim [m] below which its bearing means nothing: the heading is held and the drive
/// sign kept.
const HEADING_MIN: f64 = 0.05;
/// Surge [m/s] through the reference's frame below which the vehicle counts as stopped, and
/// distance [m] from the reference within which it turns only when stopped (fully beyond twice).
const TURN_SPEED: f64 = 0.03;
const NEAR: f64 = 0.3;
/// Time [s] the aim leads the motion by (`command`).
const AIM_LEAD: f64 = 2.0;
/// Time [s] the heading leads the drift across the axis by (`command`).
const DRIFT_LEAD: f64 = 5.0;
/// Hysteresis [rad] about 90 degrees off the heading at which the drive direction reverses.
const REVERSE_HYSTERESIS: f64 = 15.0 * PI / 180.0;
/// Angles [rad] between the axis and where it should point: beyond `ALIGN_ANGLE` the mode only
/// turns, within `ALIGNED` it drives at the full speed command, linearly between. (Fading in
/// from 0.5 rad, the vehicle turned 90 degrees while speeding up and kept 3 cm/s of sway.)
const ALIGN_ANGLE: f64 = 0.3;
const ALIGNED: f64 = 0.1;
/// Lateral offset [m] of the aim from the axis below which the heading is held; the turn
/// fades in up to twice it.
const LATERAL_HOLD: f64 = 0.01;

/// The mode's state (a part of `cascade::BodyAux`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Station {
    /// Whether the body loop is in this mode (`cascade` switches it on the reference's speed).
    pub engaged: bool,
    /// Driving astern: the axis points away from the aim point.
    pub reverse: bool,
    /// Within `HOLD_IN` of the reference, until `HOLD_OUT` away.
    pub holding: bool,
    /// Whether a climb or dive too steep for the direct path is under way.
    pub shuttle: bool,
    /// Bearing [rad] of the line the climb or dive is flown along, fixed while it lasts (a line
    /// turning with the heading put a reference astern abeam of it and turned the vehicle round).
    pub shuttle_bearing: f64,
}

impl Station {
    /// The state as 5 numbers for `BodyAux::to_vec`: engaged, reverse, holding, shuttle as 0/1,
    /// then shuttle_bearing [rad].
    pub fn to_array(self) -> [f64; 5] {
        let flag = |b: bool| if b { 1.0 } else { 0.0 };
        [
            flag(self.engaged),
            flag(self.reverse),
            flag(self.holding),
            flag(self.shuttle),
            self.shuttle_bearing,
        ]
    }

    /// The inverse of [`Self::to_array`] (a flag is set when its number is not 0).
    pub fn from_array(v: [f64; 5]) -> Self {
        Self {
            engaged: v[0] != 0.0,
            reverse: v[1] != 0.0,
            holding: v[2] != 0.0,
            shuttle: v[3] != 0.0,
            shuttle_bearing: v[4],
        }
    }

    /// Starts the mode afresh: driving ahead, not holding, no climb planned.
    pub fn engage(&mut self) {
        *self = Self {
            engaged: true,
            ..Self::default()
        };
    }

    /// The outputs (f [N], q_d, r_d [rad/s]) for state `x`, position reference `q` moving at
    /// `p` [m/s], current `c` [m/s] (NED) and the integrated attitude references
    /// (theta_d, psi_d) [rad].
    pub fn command(
        &mut self,
        x: &State,
        q: &[f64; 3],
        p: &[f64; 3],
        c: &[f64; 3],
        attitude_ref: [f64; 2],
        limits: &BodyLimits,
    ) -> [f64; 3] {
        let e: [f64; 3] = std::array::from_fn(|i| q[i] - x[i]);
        let dist = norm(&e);
        self.holding = if self.holding {
            dist <= HOLD_OUT
        } else {
            dist < HOLD_IN
        };
        let r = rotation(x[3], x[4], x[5]);
        let axis: [f64; 3] = r.column(0).into_owned().into();
        let [theta_ref, psi_ref] = attitude_ref;
        let (theta, psi) = (x[4], x[5]);
        let pitch_rate = |target: f64| {
            (ATTITUDE_GAIN * (target - theta_ref)).clamp(-STATION_RATE_MAX, STATION_RATE_MAX)
        };
        let p_axis = dot(&axis, p);
        let thrust = |u_d: f64| {
            // Drag acts on the speed through the water, the state's u is over the ground.
            let ur = u_d - dot(&axis, c);
            let f =
                limits.surge_drag * ur.abs() * ur + limits.surge_mass * SPEED_GAIN * (u_d - x[6]);
            f.clamp(-limits.thrust_max, limits.thrust_max)
        };
        if self.holding {
            self.shuttle = false;
            let u_d = p_axis + POSITION_GAIN * dot(&e, &axis);
            return [thrust(u_d), pitch_rate(0.0), 0.0];
        }
        let velocity = r * nalgebra::Vector3::new(x[6], x[7], x[8]);
        // Aimed from where the vehicle will be in `AIM_LEAD`: the pitch lags by seconds, and
        // aimed from where it is, the vehicle overshot small climbs and shuttled round them.
        let ahead: [f64; 3] = std::array::from_fn(|i| e[i] - AIM_LEAD * (velocity[i] - p[i]));
        let aim = self.aim(&ahead, psi, limits.pitch_max);
        // The heading leads the horizontal drift across the axis by `DRIFT_LEAD`: sway left
        // from a turn (which the quadratic damping hardly removes) carries the vehicle past
        // the aim, and turning after the aim's bearing then kept it circling at a few cm.
        let (sp, cp) = psi.sin_cos();
        let across = -(velocity[0] - p[0]) * sp + (velocity[1] - p[1]) * cp;
        // Only once stopped: driving, turning against the drift makes more of it (m22 v' =
        // -m11 u r), and the lead turned the vehicle ever further off its path.
        let stopped = (1.0 - (x[6] - dot(&axis, p)).abs() / TURN_SPEED).clamp(0.0, 1.0);
        let tau = DRIFT_LEAD * stopped;
        let lead = [aim[0] + tau * across * sp, aim[1] - tau * across * cp];
        let horizontal = lead[0].hypot(lead[1]);
        let bearing = lead[1].atan2(lead[0]);
        if horizontal > HEADING_MIN {
            let off = wrap_angle(bearing - psi).abs();
            if !self.reverse && off > PI / 2.0 + REVERSE_HYSTERESIS {
                self.reverse = true;
            } else if self.reverse && off < PI / 2.0 - REVERSE_HYSTERESIS {
                self.reverse = false;
            }
        }
        let sign = if self.reverse { -1.0 } else { 1.0 };
        let psi_target = if self.reverse { bearing + PI } else { bearing };
        let elevation = (-aim[2]).atan2(aim[0].hypot(aim[1]));
        let theta_target = (sign * elevation).clamp(-limits.pitch_max, limits.pitch_max);
        // A short horizontal aim's bearing means nothing: the heading fades out of the loop.
        let weight = (horizontal / HEADING_MIN).min(1.0);
        // Within `LATERAL_HOLD` of the axis line the aim is driven to, not turned after: turning
        // while creeping forwards drives sway (m11 u r), and chasing the bearing of a close
        // aim kept the vehicle circling it.
        let off = wrap_angle(psi_target - psi_ref);
        let lateral = if off.abs() < PI / 2.0 {
            horizontal * off.sin().abs()
        } else {
            horizontal
        };
        let yaw_err = weight * off * ((lateral - LATERAL_HOLD) / LATERAL_HOLD).clamp(0.0, 1.0);
        // Close to the reference it turns only when stopped: turning while creeping builds
        // sway (m11 u r) that the damping hardly removes.
        let far = ((dist - NEAR) / NEAR).clamp(0.0, 1.0);
        let yaw_rate =
            far.max(stopped) * (ATTITUDE_GAIN * yaw_err).clamp(-STATION_RATE_MAX, STATION_RATE_MAX);
        let off_axis = (weight * wrap_angle(psi_target - psi)).hypot(theta_target - theta);
        let align = ((ALIGN_ANGLE - off_axis) / (ALIGN_ANGLE - ALIGNED)).clamp(0.0, 1.0);
        // Turning, the vehicle coasts: braking the surge while the body turns holds the sway
        // in body axes (the brake is the centripetal force, m11 u' = m22 v r), so the vehicle
        // circled; coasting, its momentum stays in the water's frame and the turn brings the
        // sway onto the axis, where the speed loop removes it.
        let u_d = (p_axis + POSITION_GAIN * dot(&aim, &axis)).clamp(-SPEED_MAX, SPEED_MAX);
        let coast = yaw_rate.abs() / STATION_RATE_MAX;
        [
            (1.0 - coast) * thrust(align * u_d),
            pitch_rate(theta_target),
            yaw_rate * theta_ref.cos(),
        ]
    }

    /// The point to drive at, relative to the vehicle: the error `e` itself while the vehicle
    /// can climb (or dive) to it at `CLIMB_SHARE` of `pitch_max`; otherwise a point at the same
    /// level as far along a line as the climb needs, the line's bearing fixed when the climb
    /// starts. The vehicle then
    /// passes the reference horizontally until the direct path is flyable and returns to it
    /// driving the other way.
    fn aim(&mut self, e: &[f64; 3], psi: f64, pitch_max: f64) -> [f64; 3] {
        let need = e[2].abs() / (CLIMB_SHARE * pitch_max).tan();
        if e[0].hypot(e[1]) >= need {
            self.shuttle = false;
            return *e;
        }
        if !self.shuttle {
            // Along the horizontal error, so the vehicle passes over (or under) the reference
            // and comes back on the same line; along the heading when the error is (nearly)
            // straight up or down.
            let horizontal = e[0].hypot(e[1]);
            let bearing = if horizontal > HEADING_MIN {
                e[1].atan2(e[0])
            } else {
                psi
            };
            self.shuttle = true;
            self.shuttle_bearing = bearing;
        }
        let (s, c) = self.shuttle_bearing.sin_cos();
        let abeam = -e[0] * s + e[1] * c;
        let ahead = (need * need - abeam * abeam).max(0.0).sqrt();
        [ahead * c - abeam * s, ahead * s + abeam * c, e[2]]
    }
}

fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn norm(a: &[f64; 3]) -> f64 {
    dot(a, a).sqrt()
}
