//! Curve tracking: the body loop's mode for a reference that turns tightly (`crate::cascade`).
//!
//! The linear loop regulates a handle point 0.2 m ahead of the centre of gravity, designed on a
//! straight path at 0.4 m/s. A reference that turns on a radius comparable with that (a 0.1 m
//! circle at 0.05 m/s turns at 0.5 rad/s) is out of its reach: the handle point runs a circle
//! twice as large, and without sway thrust the turn slides the vehicle outwards at a sideslip of
//! about 60 degrees (`cascade::steady_turn`), so more thrust along the axis widens the circle
//! instead of closing on it. Measured with the linear loop: the vehicle orbited at 2.5 times the
//! reference's speed, 0.48 m off; with the turn fed forward to it, 1.9 times and 0.40 m (its
//! error along the axis drove the surge against the slide).
//!
//! This mode steers the centre of gravity itself, as a unicycle in its *course* (the direction
//! it moves through the water, not its axis), with the trajectory-tracking law of Kanayama et
//! al. (1990) in the form of Klancar and Skrjanc (2007): in the course frame, with the along and
//! cross errors `e_x`, `e_y` and the course error `e_c`,
//!
//! ```text
//! U_d   = U_r cos e_c + k e_x
//! chi_d' = omega_r + k_y U_r e_y + k sin e_c,    k = 2 zeta a,  k_y = (a^2 - omega_r^2) / U_r^2
//! ```
//!
//! which places the linearised error dynamics at (s + 2 zeta a)(s^2 + 2 zeta a s + a^2). The
//! course rate is commanded as the yaw rate (they agree once the sideslip is steady); the
//! speed `U_d` becomes a surge speed through the turn's sideslip, held with the surge drag and
//! the measured Coriolis force fed forward (the sideslip's `m22 r v`). The vertical is kept as
//! station keeping keeps it: a pitch towards the climb the error asks for.

use crate::body_limits::BodyLimits;
use crate::plant::{State, rotation, wrap_angle};

/// Natural frequency a [rad/s] of the error dynamics: below the 1 rad/s of the inner loop's
/// grid, above the fastest turn it is engaged for.
const BANDWIDTH: f64 = 0.7;
/// Damping zeta of the error dynamics.
const DAMPING: f64 = 0.8;
/// Smallest reference speed [m/s] the cross gain is computed for (it grows as 1 / U_r^2).
const SPEED_FLOOR: f64 = 0.03;
/// Largest speed [m/s] the mode commands.
const SPEED_MAX: f64 = 0.25;
/// Gain [1/s] of the surge speed loop (as station keeping's).
const SPEED_GAIN: f64 = 1.0;
/// Speed through the water [m/s] below which the course is taken as the axis.
const COURSE_SPEED: f64 = 0.01;
/// Gain [1/s] from the vertical error to the climb rate, and the share of the pitch limit a
/// climb is planned at.
const CLIMB_GAIN: f64 = 0.3;
const CLIMB_SHARE: f64 = 0.9;
/// Gain [1/s] from the pitch reference's distance to its target to the pitch rate.
const PITCH_GAIN: f64 = 1.0;

/// What the mode tracks: the guide point and how it moves (NED).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target {
    /// The guide point [m].
    pub point: [f64; 3],
    /// Its velocity through the water [m/s].
    pub water_velocity: [f64; 3],
    /// The rate [rad/s] at which that velocity turns.
    pub turn: [f64; 3],
}

/// The outputs (f [N], q_d, r_d [rad/s]) for state `x`, the target, the current `c` [m/s],
/// the integrated attitude references (theta_d, psi_d) [rad] and the outer loop's largest
/// rate [rad/s].
pub fn command(
    x: &State,
    target: &Target,
    c: &[f64; 3],
    attitude_ref: [f64; 2],
    limits: &BodyLimits,
    rate_max: f64,
) -> [f64; 3] {
    let (g, w, turn) = (&target.point, &target.water_velocity, &target.turn);
    let r = rotation(x[3], x[4], x[5]);
    let nu = nalgebra::Vector3::new(x[6], x[7], x[8]);
    let through_water = r * nu - nalgebra::Vector3::from(*c);
    let psi = x[5];
    let course = if through_water[0].hypot(through_water[1]) > COURSE_SPEED {
        through_water[1].atan2(through_water[0])
    } else {
        psi
    };
    let (s, co) = course.sin_cos();
    let e = [g[0] - x[0], g[1] - x[1], g[2] - x[2]];
    let e_x = co * e[0] + s * e[1];
    let e_y = -s * e[0] + co * e[1];
    let speed_ref = w[0].hypot(w[1]);
    let course_ref = if speed_ref > 0.0 {
        w[1].atan2(w[0])
    } else {
        course
    };
    let e_c = wrap_angle(course_ref - course);
    let omega = turn[2];
    let k = 2.0 * DAMPING * BANDWIDTH;
    let floor = speed_ref.max(SPEED_FLOOR);
    let k_y = ((BANDWIDTH * BANDWIDTH - omega * omega) / (floor * floor)).max(0.0);
    let speed_d = (speed_ref * e_c.cos() + k * e_x).clamp(0.0, SPEED_MAX);
    let course_rate = omega + k_y * speed_ref * e_y + k * e_c.sin();
    let theta_ref = attitude_ref[0];
    let yaw_rate = (course_rate * theta_ref.cos()).clamp(-rate_max, rate_max);
    // The surge speed of that speed through the water in the turn (its sideslip carries the
    // rest, `cascade::steady_turn`'s relation).
    let kt = limits.surge_mass * course_rate.abs() / limits.sway_drag;
    let u_d = 0.5 * ((kt * kt + 4.0 * speed_d * speed_d).sqrt() - kt);
    let nu_r = r.transpose() * through_water;
    let (v, wv, q, rr) = (x[7], x[8], x[10], x[11]);
    // m11 u' = f + m22 r v - m33 q w - d_u |u_r| u_r (Table 1's surge equation): the Coriolis
    // terms fed forward as measured, the drag at the speed wanted.
    let coriolis = -limits.sway_mass * (rr * v - q * wv);
    let ur = u_d - (nu[0] - nu_r[0]);
    let f = limits.surge_drag * ur.abs() * ur
        + coriolis
        + limits.surge_mass * SPEED_GAIN * (u_d - x[6]);
    // Vertical: climb at the reference's rate plus a share of the error.
    let climb = -(w[2] + CLIMB_GAIN * e[2]);
    let pitch_max = CLIMB_SHARE * limits.pitch_max;
    let theta_target = if speed_d > 0.0 {
        (climb / speed_d.max(SPEED_FLOOR))
            .clamp(-1.0, 1.0)
            .asin()
            .clamp(-pitch_max, pitch_max)
    } else {
        0.0
    };
    let pitch_rate = (PITCH_GAIN * (theta_target - theta_ref)).clamp(-rate_max, rate_max);
    [
        f.clamp(-limits.thrust_max, limits.thrust_max),
        pitch_rate,
        yaw_rate,
    ]
}
