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
//!
//! # Settling on a still reference (`Station::settle`)
//! That continuous approach does not come to rest on a still reference: it arrived within
//! ~9 cm and then ran a limit cycle ~2 cm off (u ~ 0, v ~ -1.6 mm/s, r ~ 0.087 rad/s for
//! good), the heading chasing the aim while the surge loop held u = 0, so its thrust was the
//! centripetal force of a circle. Nor can a drift just be left to the damping: Table 1's is
//! purely quadratic, so a sway v0 decays like 1/t and carries the vehicle
//! (m22/d_v) ln(1 + d_v v0 t / m22) on without bound (m22/d_v = 0.24 m; 5e-5 m/s of heave
//! moved a held vehicle 1.3 cm in 300 s). So once the reference and the water are still
//! (below `STILL_ENTER`, until above `STILL_LEAVE`) the mode flies a small plan of discrete
//! phases (`Phase`), each a simple loop, the next chosen only when one ends:
//! - Brake: the surge braked to rest. While there is momentum to have a direction, the axis
//!   (heading and pitch) follows its line, coasting until it is on it (`BRAKE_ANGLE`): with
//!   the axis on it there is no sway or heave, so nothing is left across the axis once the
//!   surge is stopped.
//! - Align (a drift across the axis left at rest): turn in place, coasting (no thrust), to the
//!   momentum's line, then brake again. Coasting, the momentum keeps its direction in the
//!   water while the body turns under it; braking while turning holds the sway in body axes.
//! - Turn: at rest, turn in place, coasting, to the attitude of the next leg (`plan_leg`):
//!   straight at the reference ahead or astern, whichever turn is smaller (at most 90
//!   degrees), or, steeper than the pitch the vehicle holds, the first of two legs at
//!   +-pitch in the vertical plane of the horizontal error (ahead nose-up, then astern
//!   nose-down: both climb). At rest a turn makes no sway: m22 v' = -m11 u r needs u.
//! - Drive: the leg along the axis, a speed profile on the distance to its end, the attitude
//!   on the momentum's line as in Brake (no turning to speak of, so no sway is made); a long
//!   leg ends `FINAL_LEG` short, so the heading's error is taken out by a small turn.
//! - Hold, once at rest within `SETTLE_HOLD_IN`: the attitude kept, no turn at all, only the
//!   error along the axis regulated; left only beyond `SETTLE_HOLD_OUT`, for Brake and a new
//!   plan.
//!
//! A reference creeping faster than `STILL_LEAVE`, or a current, is left to the continuous
//! approach, which follows it smoothly (a plan would move in steps).

use std::f64::consts::PI;

use crate::body_limits::BodyLimits;
use crate::plant::{State, rotation, wrap_angle};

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

/// Reference and current speeds [m/s] below which the mode settles by a plan (`settle`), and
/// above which it approaches continuously again. A reference creeping faster is followed
/// smoothly by the approach; one this slow moves under 2 cm in the time a correction takes.
const STILL_ENTER: f64 = 5e-4;
const STILL_LEAVE: f64 = 1e-3;
/// Settling: distances [m] from the reference within which the vehicle holds, and beyond which
/// it plans again (the bar is 5 cm).
const SETTLE_HOLD_IN: f64 = 0.01;
const SETTLE_HOLD_OUT: f64 = 0.025;
/// Settling: largest surge speed [m/s] of the hold.
const HOLD_SPEED: f64 = 0.02;
/// Settling: surge [m/s] and horizontal speed across the axis [m/s] below which the vehicle
/// counts as stopped, and body rates [rad/s] below which it counts as turned. Under quadratic
/// damping a drift v0 across the axis carries the vehicle (m22/d_v) ln(1 + d_v v0 t / m22)
/// on: 0.24 m ln(1 + 0.0033) = 0.8 mm over 800 s for 1e-6 m/s.
const U_STOP: f64 = 2e-5;
const ACROSS_STOP: f64 = 1e-5;
const RATE_STOP: f64 = 3e-4;
/// Settling: momentum [kg m/s] below which its direction is not followed (0.08 mm/s of
/// surge). What is left across the axis when following stops stays for good: at 5e-3 a held
/// vehicle kept 2.2e-6 m/s of heave (2.5 cm in 3 hours), at 2e-4 about 1e-7 m/s.
const MOMENTUM_MIN: f64 = 2e-4;
/// Settling: angle [rad] between the axis and the momentum's line (as far as the pitch limit
/// lets the axis turn to it) beyond which the vehicle coasts instead of braking or driving
/// (full thrust within half of it).
const BRAKE_ANGLE: f64 = 0.2;
/// Settling: elevation of the momentum's line, as a share of the pitch limit, beyond which the
/// heading does not follow it.
const STEEP_SHARE: f64 = 1.5;
/// Settling: attitude errors [rad] at which a turn ends.
const PITCH_DONE: f64 = 2e-3;
const YAW_DONE: f64 = 1e-3;
/// Settling: the longest a brake or a turn lasts [s] before the plan moves on regardless.
const BRAKE_TIME: f64 = 30.0;
const TURN_TIME: f64 = 30.0;
/// Settling: distance [m] short of its end at which a leg counts as done.
const LEG_DONE: f64 = 0.002;
/// Settling: horizontal distance [m] below which the reference's bearing is not used.
const BEARING_MIN: f64 = 0.005;
/// Settling: share of the pitch limit up to which a leg runs straight at the reference.
const DIRECT_SHARE: f64 = 0.95;
/// Settling: share of the pitch limit the two legs of a steep climb or dive fly at, far enough
/// below `DIRECT_SHARE` that the pitch's error on the first cannot make the second steep.
const LEG_CLIMB_SHARE: f64 = 0.8;
/// Settling: legs longer than `LONG_LEG` [m] end `FINAL_LEG` [m] short of the reference.
const LONG_LEG: f64 = 1.0;
const FINAL_LEG: f64 = 0.3;

/// The settling plan's phases (`Station::settle`), each a simple loop of its own; the plan
/// moves on only when a phase ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Phase {
    /// Deciding what to do next from the state as it is (ends at once).
    #[default]
    Plan,
    /// Surge braked to rest, the attitude held.
    Brake,
    /// Turning in place, coasting, to the axis the vehicle's momentum lies along.
    Align,
    /// Turning in place, coasting, to the attitude of the next leg.
    Turn,
    /// Driving the leg along the axis, the attitude held.
    Drive,
    /// At rest on the reference: the attitude held, the error along the axis regulated.
    Hold,
}

impl Phase {
    const ALL: [Phase; 6] = [
        Phase::Plan,
        Phase::Brake,
        Phase::Align,
        Phase::Turn,
        Phase::Drive,
        Phase::Hold,
    ];

    fn index(self) -> f64 {
        Self::ALL.iter().position(|p| *p == self).unwrap_or(0) as f64
    }

    fn from_index(v: f64) -> Self {
        Self::ALL
            .get(v as usize)
            .copied()
            .filter(|_| v >= 0.0)
            .unwrap_or_default()
    }
}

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
    /// Whether the reference is still and the water too, so the vehicle settles by a plan
    /// (`settle`) instead of approaching continuously.
    pub settling: bool,
    /// The plan's phase.
    pub phase: Phase,
    /// The attitude (theta, psi) [rad] the phase turns to or holds.
    pub goal: [f64; 2],
    /// +1 when the leg is driven ahead, -1 astern.
    pub sign: f64,
    /// Where [m] (NED) the leg ends.
    pub leg_end: [f64; 3],
    /// Time [s] spent in the phase.
    pub since: f64,
}

impl Station {
    /// The number of values of [`Self::to_array`].
    pub const LEN: usize = 14;

    /// The state as [`Self::LEN`] numbers for `BodyAux::to_vec`: engaged, reverse, holding,
    /// shuttle as 0/1, shuttle_bearing [rad], settling as 0/1, the phase's index, goal [rad],
    /// sign, leg_end [m], since [s].
    pub fn to_array(self) -> [f64; Self::LEN] {
        let flag = |b: bool| if b { 1.0 } else { 0.0 };
        [
            flag(self.engaged),
            flag(self.reverse),
            flag(self.holding),
            flag(self.shuttle),
            self.shuttle_bearing,
            flag(self.settling),
            self.phase.index(),
            self.goal[0],
            self.goal[1],
            self.sign,
            self.leg_end[0],
            self.leg_end[1],
            self.leg_end[2],
            self.since,
        ]
    }

    /// The inverse of [`Self::to_array`] (a flag is set when its number is not 0).
    pub fn from_array(v: [f64; Self::LEN]) -> Self {
        Self {
            engaged: v[0] != 0.0,
            reverse: v[1] != 0.0,
            holding: v[2] != 0.0,
            shuttle: v[3] != 0.0,
            shuttle_bearing: v[4],
            settling: v[5] != 0.0,
            phase: Phase::from_index(v[6]),
            goal: [v[7], v[8]],
            sign: v[9],
            leg_end: [v[10], v[11], v[12]],
            since: v[13],
        }
    }

    /// Advances the clock of the settling plan's phase by `dt` [s], the time since the last
    /// [`Self::command`].
    pub fn tick(&mut self, dt: f64) {
        self.since += dt;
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
        let (speed, drift) = (norm(p), norm(c));
        let settle = if self.settling {
            speed <= STILL_LEAVE && drift <= STILL_LEAVE
        } else {
            speed < STILL_ENTER && drift < STILL_ENTER
        };
        if settle != self.settling {
            // Either way the new loop starts from scratch where the vehicle is.
            *self = Self {
                engaged: true,
                settling: settle,
                ..Self::default()
            };
        }
        if self.settling {
            return self.settle(x, q, attitude_ref, limits);
        }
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

    /// Settling on a still reference `q` in still water: (f [N], q_d, r_d [rad/s]) for state `x`
    /// and the integrated attitude references, after `dt` [s] more in the phase. See the
    /// module docs for the plan; every phase ends on a condition that the next phase does not
    /// undo, so no decision can flip back at once.
    fn settle(
        &mut self,
        x: &State,
        q: &[f64; 3],
        attitude_ref: [f64; 2],
        limits: &BodyLimits,
    ) -> [f64; 3] {
        let e: [f64; 3] = std::array::from_fn(|i| q[i] - x[i]);
        let dist = norm(&e);
        let r = rotation(x[3], x[4], x[5]);
        let axis: [f64; 3] = r.column(0).into_owned().into();
        let nu = nalgebra::Vector3::new(x[6], x[7], x[8]);
        let velocity = r * nu;
        let (u, rates) = (x[6], [x[10], x[11]]);
        // Speed across the axis, horizontal part (what a turn can bring onto the axis).
        let (sp, cp) = x[5].sin_cos();
        let across = -velocity[0] * sp + velocity[1] * cp;
        let still_rates = rates[0].abs() < RATE_STOP && rates[1].abs() < RATE_STOP;
        let [theta_ref, psi_ref] = attitude_ref;
        // Rates that take the attitude references to `goal` and hold them there.
        let steer = |goal: [f64; 2]| {
            let q_d =
                (ATTITUDE_GAIN * (goal[0] - theta_ref)).clamp(-STATION_RATE_MAX, STATION_RATE_MAX);
            let r_d = (ATTITUDE_GAIN * wrap_angle(goal[1] - psi_ref))
                .clamp(-STATION_RATE_MAX, STATION_RATE_MAX);
            (q_d, r_d * theta_ref.cos())
        };
        let at_goal = |goal: [f64; 2]| {
            (goal[0] - x[4]).abs() < PITCH_DONE && wrap_angle(goal[1] - x[5]).abs() < YAW_DONE
        };
        // The surge speed loop (still water: the drag is the state's own u).
        let thrust = |u_d: f64| {
            let f =
                limits.surge_drag * u_d.abs() * u_d + limits.surge_mass * SPEED_GAIN * (u_d - u);
            f.clamp(-limits.thrust_max, limits.thrust_max)
        };
        // Phase changes. Each phase ends on a condition of its own and the next is chosen then,
        // once, from the state: Plan -> Brake; Brake (at rest, or after `BRAKE_TIME`) -> Align
        // if a drift across the axis is left, else Hold within `SETTLE_HOLD_IN`, else Turn to
        // a planned leg; Align and Turn (at the goal and at rest, or after `TURN_TIME`) ->
        // Brake and Drive; Drive (at the leg's end) -> Brake; Hold (beyond `SETTLE_HOLD_OUT`)
        // -> Brake. Nothing decides from a threshold the phase itself moves across, so no
        // decision can flip back at once: Hold is left only 1.5 cm further out than it is
        // entered, and a leg, once planned, is flown to its end.
        let next = match self.phase {
            Phase::Plan => Some(Phase::Brake),
            Phase::Brake => {
                let timed_out = self.since > BRAKE_TIME;
                (u.abs() < U_STOP && still_rates || timed_out).then(|| {
                    if across.abs() > ACROSS_STOP && !timed_out {
                        // The momentum through the water, whose direction coasting keeps: its
                        // line (either way along it, whichever is nearer the heading) is where
                        // the axis must lie for the surge to brake it.
                        let masses = [limits.surge_mass, limits.sway_mass, limits.sway_mass];
                        let m = r * nalgebra::Vector3::from_fn(|i, _| masses[i] * nu[i]);
                        let line = m[1].atan2(m[0]);
                        let line = if wrap_angle(line - x[5]).abs() <= PI / 2.0 {
                            line
                        } else {
                            line + PI
                        };
                        self.goal = [theta_ref, x[5] + wrap_angle(line - x[5])];
                        Phase::Align
                    } else if dist < SETTLE_HOLD_IN {
                        self.goal = attitude_ref;
                        Phase::Hold
                    } else {
                        self.plan_leg(&e, x[5], limits.pitch_max, [x[0], x[1], x[2]]);
                        Phase::Turn
                    }
                })
            }
            Phase::Align => (at_goal(self.goal) && still_rates || self.since > TURN_TIME)
                .then_some(Phase::Brake),
            Phase::Turn => (at_goal(self.goal) && still_rates || self.since > TURN_TIME)
                .then_some(Phase::Drive),
            Phase::Drive => (self.remaining(x) < LEG_DONE).then(|| {
                self.goal = attitude_ref;
                Phase::Brake
            }),
            Phase::Hold => (dist > SETTLE_HOLD_OUT).then(|| {
                self.goal = attitude_ref;
                Phase::Brake
            }),
        };
        if let Some(p) = next {
            self.phase = p;
            self.since = 0.0;
            if p == Phase::Brake {
                self.goal = attitude_ref;
            }
        }
        // Driving and braking, the axis follows the line of the momentum through the water
        // while there is enough of it to have a direction: with the axis on it there is no sway
        // or heave, so nothing is left across the axis once the surge is braked. (Turning to it
        // at rest instead cost up to 90 degrees of yaw; and a pitch drifting by 7 mrad while
        // driving left 5e-5 m/s of heave that carried a held vehicle 1.3 cm in 300 s.)
        // Thrust, too, only once the axis is on that line (fading in from `BRAKE_ANGLE` to
        // half of it): braking the surge while the axis is still turning onto the momentum
        // removes the momentum's part along the axis and turns what is left away from it,
        // and the axis chased it round (measured: 8 rad of turning after a reference moving
        // at 0.1 m/s stopped).
        let mut brake = 1.0;
        if matches!(self.phase, Phase::Drive | Phase::Brake) {
            let masses = [limits.surge_mass, limits.sway_mass, limits.sway_mass];
            let m = r * nalgebra::Vector3::from_fn(|i, _| masses[i] * nu[i]);
            let follow = m.norm() > MOMENTUM_MIN;
            let [theta_g, psi_g] = self.goal;
            let goal_axis = [
                psi_g.cos() * theta_g.cos(),
                psi_g.sin() * theta_g.cos(),
                -theta_g.sin(),
            ];
            let along = m[0] * goal_axis[0] + m[1] * goal_axis[1] + m[2] * goal_axis[2];
            let d = if along >= 0.0 { m } else { -m };
            let horizontal = d[0].hypot(d[1]);
            if follow {
                let elevation = (-d[2]).atan2(horizontal);
                // The heading only follows a line it can nearly point along: the bearing of a
                // steep line is ill-defined, and the heading chased it round (8 rad in 30 s
                // after a reference climbing at 0.3 m/s stopped).
                let heading = if elevation.abs() <= STEEP_SHARE * limits.pitch_max {
                    psi_g + wrap_angle(d[1].atan2(d[0]) - psi_g)
                } else {
                    psi_g
                };
                self.goal = [
                    elevation.clamp(-limits.pitch_max, limits.pitch_max),
                    heading,
                ];
            }
            if follow {
                // How far the axis is from where it turns to (a line steeper than the pitch
                // limit is turned to only as far as the limit: braking beyond that waits for
                // nothing).
                let [theta_g, psi_g] = self.goal;
                let to = [
                    psi_g.cos() * theta_g.cos(),
                    psi_g.sin() * theta_g.cos(),
                    -theta_g.sin(),
                ];
                let off = dot(&axis, &to).clamp(-1.0, 1.0).acos();
                brake = (2.0 * (BRAKE_ANGLE - off) / BRAKE_ANGLE).clamp(0.0, 1.0);
            }
        }
        let (q_d, r_d) = steer(self.goal);
        match self.phase {
            // Coasting: with no thrust the momentum keeps its direction in the water while the
            // body turns under it (braking while turning made the brake the centripetal force of
            // a circle). At rest a turn makes no sway (m22 v' = -m11 u r needs u).
            Phase::Align | Phase::Turn => [0.0, q_d, r_d],
            Phase::Brake | Phase::Plan => [brake * thrust(0.0), q_d, r_d],
            Phase::Drive => {
                let remaining = self.remaining(x);
                let u_d = self.sign * (POSITION_GAIN * remaining).clamp(0.0, SPEED_MAX);
                [brake * thrust(u_d), q_d, r_d]
            }
            Phase::Hold => {
                // Only the error along the axis can be moved without a turn.
                let u_d = (POSITION_GAIN * dot(&e, &axis)).clamp(-HOLD_SPEED, HOLD_SPEED);
                [thrust(u_d), q_d, r_d]
            }
        }
    }

    /// The distance [m] still to go along the leg's direction to its end (negative past it).
    fn remaining(&self, x: &State) -> f64 {
        let [theta, psi] = self.goal;
        let dir = [
            self.sign * psi.cos() * theta.cos(),
            self.sign * psi.sin() * theta.cos(),
            -self.sign * theta.sin(),
        ];
        (0..3).map(|i| (self.leg_end[i] - x[i]) * dir[i]).sum()
    }

    /// Plans the next leg from rest at `position` with heading `psi`, the reference at `e`
    /// from it: the attitude to turn to (`goal`), the drive's sign and where the leg ends.
    /// - Within `DIRECT_SHARE` of `pitch_max` of elevation: straight at the reference, ahead or
    ///   astern, whichever needs the smaller turn (at most 90 degrees). A leg longer than
    ///   `LONG_LEG` ends `FINAL_LEG` short: the heading's error then costs a turn of a few
    ///   degrees on the last leg, not a 90-degree turn for a few cm abeam at the end.
    /// - Steeper: two legs in the vertical plane of the horizontal error (of the heading when
    ///   that error is under `BEARING_MIN`), the heading kept along it, climbing (or diving) at
    ///   `LEG_CLIMB_SHARE` of `pitch_max` both: ahead nose-up, then astern nose-down (both climb),
    ///   s1 + s2 = |dz| / sin th, s1 - s2 = a / cos th. Only the first is planned here; after
    ///   it the rest is at elevation th < `DIRECT_SHARE` pitch_max, a straight leg back.
    fn plan_leg(&mut self, e: &[f64; 3], psi: f64, pitch_max: f64, position: [f64; 3]) {
        let a = e[0].hypot(e[1]);
        let up = -e[2];
        let bearing = if a > BEARING_MIN {
            e[1].atan2(e[0])
        } else {
            psi
        };
        let (heading, sign) = if wrap_angle(bearing - psi).abs() <= PI / 2.0 {
            (psi + wrap_angle(bearing - psi), 1.0)
        } else {
            (psi + wrap_angle(bearing + PI - psi), -1.0)
        };
        let elevation = up.atan2(a);
        let (theta, length) = if elevation.abs() <= DIRECT_SHARE * pitch_max {
            let d = norm(e);
            (
                sign * elevation,
                if d > LONG_LEG { d - FINAL_LEG } else { d },
            )
        } else {
            let th = LEG_CLIMB_SHARE * pitch_max;
            let s1 = 0.5 * (up.abs() / th.sin() + a / th.cos());
            // Moving towards the bearing: up when climbing.
            (sign * th * up.signum(), s1)
        };
        self.goal = [theta, heading];
        self.sign = sign;
        let dir = [
            sign * heading.cos() * theta.cos(),
            sign * heading.sin() * theta.cos(),
            -sign * theta.sin(),
        ];
        self.leg_end = std::array::from_fn(|i| position[i] + length * dir[i]);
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
