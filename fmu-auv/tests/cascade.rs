//! The cascaded loops with the reference controllers, the external mode, and the reference
//! combination. docs/design.md §5: the published 6-DOF controllers do not stabilise the plant, so these
//! tests check that the runtime runs them *exactly as specified*, never that they track.

use fmu_auv::params::HippoParams;
use fmu_auv::plant::wrap_angle;
use fmu_auv::plant::{Hippocampus, rotation, state};
use fmu_auv::shipped;
use fmu_auv::vehicle::{ControlMode, ControllerSet, Inputs, Vehicle, VehicleConfig};
use nalgebra::{DMatrix, DVector, Vector3};
use serde_json::Value;

const REF: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../controllers/reference/hippocampus-lpvtools-controllers.json"
);

/// An independent implementation of the gridded controller: own JSON walk, own matrix
/// exponential (Taylor series with scaling and squaring, not nalgebra's Pade), own multilinear
/// weights over all 2^d corners.
struct TestLpv {
    axes: Vec<Vec<f64>>,
    ad: Vec<DMatrix<f64>>,
    bd: Vec<DMatrix<f64>>,
    c: Vec<DMatrix<f64>>,
    d: Vec<DMatrix<f64>>,
    x: DVector<f64>,
}

fn mat(v: &Value) -> DMatrix<f64> {
    let rows: Vec<Vec<f64>> = serde_json::from_value(v.clone()).unwrap();
    DMatrix::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j])
}

fn expm_taylor(m: &DMatrix<f64>) -> DMatrix<f64> {
    let norm = m.amax() * m.nrows() as f64;
    let s = if norm > 0.5 {
        (norm / 0.5).log2().ceil() as i32
    } else {
        0
    };
    let a = m / 2f64.powi(s);
    let n = m.nrows();
    let mut term = DMatrix::identity(n, n);
    let mut sum = DMatrix::identity(n, n);
    for k in 1..30 {
        term = &term * &a / k as f64;
        sum += &term;
    }
    for _ in 0..s {
        sum = &sum * &sum;
    }
    sum
}

impl TestLpv {
    fn new(v: &Value, h: f64) -> Self {
        let axes: Vec<Vec<f64>> = serde_json::from_value(v["grid"].clone()).unwrap();
        let mut t = TestLpv {
            axes,
            ad: vec![],
            bd: vec![],
            c: vec![],
            d: vec![],
            x: DVector::zeros(0),
        };
        for p in v["points"].as_array().unwrap() {
            let (a, b) = (mat(&p["A"]), mat(&p["B"]));
            let (n, m) = (a.nrows(), b.ncols());
            let mut aug = DMatrix::zeros(n + m, n + m);
            aug.view_mut((0, 0), (n, n)).copy_from(&(&a * h));
            aug.view_mut((0, n), (n, m)).copy_from(&(&b * h));
            let e = expm_taylor(&aug);
            t.ad.push(e.view((0, 0), (n, n)).into_owned());
            t.bd.push(e.view((0, n), (n, m)).into_owned());
            t.c.push(mat(&p["C"]));
            t.d.push(mat(&p["D"]));
            t.x = DVector::zeros(n);
        }
        t
    }

    fn step(&mut self, rho: &[f64], e: &[f64; 3]) -> [f64; 3] {
        let dims = self.axes.len();
        let cells: Vec<(usize, f64)> = (0..dims)
            .map(|k| {
                let a = &self.axes[k];
                let x = rho[k].clamp(a[0], a[a.len() - 1]);
                let i = (0..a.len() - 1).rfind(|&i| a[i] <= x).unwrap_or(0);
                (i, (x - a[i]) / (a[i + 1] - a[i]))
            })
            .collect();
        let n = self.x.len();
        let (mut ad, mut bd) = (DMatrix::zeros(n, n), DMatrix::zeros(n, 3));
        let (mut c, mut d) = (DMatrix::zeros(3, n), DMatrix::zeros(3, 3));
        for corner in 0..(1usize << dims) {
            let (mut flat, mut w) = (0, 1.0);
            for (k, &(i, t)) in cells.iter().enumerate() {
                let up = (corner >> (dims - 1 - k)) & 1;
                flat = flat * self.axes[k].len() + i + up;
                w *= if up == 1 { t } else { 1.0 - t };
            }
            ad += &self.ad[flat] * w;
            bd += &self.bd[flat] * w;
            c += &self.c[flat] * w;
            d += &self.d[flat] * w;
        }
        let ev = DVector::from_row_slice(e);
        let y = &c * &self.x + &d * &ev;
        self.x = &ad * &self.x + &bd * &ev;
        [y[0], y[1], y[2]]
    }
}

fn helix(t: f64) -> ([f64; 3], [f64; 3]) {
    let w = 2.0 * std::f64::consts::PI / 200.0;
    (
        [3.0 * (w * t).sin(), 3.0 * (w * t).cos(), t / 100.0],
        [3.0 * w * (w * t).cos(), -3.0 * w * (w * t).sin(), 0.01],
    )
}

#[test]
fn reference_6dof_controllers_run_exactly_as_specified() {
    let text = std::fs::read_to_string(REF).unwrap();
    let doc: Value = serde_json::from_str(&text).unwrap();
    let set = ControllerSet::from_json_str(&text, 1e-3, 0.033).unwrap();
    let cfg = VehicleConfig {
        x0: [0.0, 3.0, 0.0],
        ..Default::default()
    };
    let mut veh = Vehicle::new(cfg, &set, 0.0).unwrap();

    let plant = Hippocampus::new(HippoParams::default()).unwrap();
    let mut outer = TestLpv::new(&doc["outer"], 0.033);
    let mut inner = TestLpv::new(&doc["inner"], 1e-3);
    let mut x = state([0.0, 3.0, 0.0], [0.0; 3], [0.0; 6]);
    let mut cmd = [0.0; 3];
    let mut worst: f64 = 0.0;
    for k in 0..3000 {
        let t = k as f64 * 1e-3;
        let (q, p) = helix(t);
        if k % 33 == 0 {
            let e = [q[0] - x[0], q[1] - x[1], q[2] - x[2]];
            cmd = outer.step(&[x[4], wrap_angle(x[5]), x[6], x[7], x[8]], &e);
        }
        let e = [-x[3], cmd[1] - x[4], wrap_angle(cmd[2] - x[5])];
        let tau = inner.step(&[x[4], x[9], x[10], x[11]], &e);
        let (u, _) = plant.actuate(cmd[0], &tau);
        x = plant.rk4(&x, 1e-3, &u, &Vector3::zeros());

        veh.step(
            1e-3,
            &Inputs {
                q_ref: q,
                p_ref: p,
                ..Default::default()
            },
        );
        let o = veh.outputs();
        let ours = [o.x[0], o.x[1], o.x[2], o.euler[0], o.euler[1], o.euler[2]];
        for i in 0..6 {
            let scale = 1.0 + x[i].abs();
            worst = worst.max((ours[i] - x[i]).abs() / scale);
        }
        assert!(
            (o.f - u[0]).abs() <= 1e-9 * (1.0 + u[0].abs()),
            "t = {t}: f {} vs {}",
            o.f,
            u[0]
        );
        for i in 0..3 {
            assert!(
                (o.tau[i] - u[3 + i]).abs() <= 1e-9 * (1e-3 + u[3 + i].abs()),
                "t = {t}: tau {:?} vs {:?}",
                o.tau,
                u
            );
        }
    }
    let o = veh.outputs();
    eprintln!(
        "reference 6-DOF pair after 3 s: phi = {:.3} rad, theta = {:.3}, psi = {:.3}, f = {:.3e} N, \
         track error {:.3} m; max relative deviation from the independent run {worst:.2e}",
        o.euler[0], o.euler[1], o.euler[2], o.f, o.track_error
    );
    assert!(
        worst < 1e-9,
        "runtime deviates from the independent computation by {worst}"
    );
    assert!(o.x.iter().chain(&o.euler).all(|v| v.is_finite()));
}

/// Open-loop inputs: thrust and three torques as slow sinusoids.
fn sinusoids(t: f64) -> Inputs {
    Inputs {
        f_cmd: 1.5 + (0.3 * t).sin(),
        tau_cmd: [
            0.002 * (0.7 * t).sin(),
            0.02 * (0.2 * t).cos(),
            0.01 * (0.1 * t + 0.5).sin(),
        ],
        ..Default::default()
    }
}

#[test]
fn external_mode_equals_the_plant_api() {
    let cfg = VehicleConfig {
        control: ControlMode::External,
        euler0: [0.05, -0.1, 0.3],
        ..Default::default()
    };
    let mut veh = Vehicle::new(cfg, &ControllerSet::default(), 0.0).unwrap();
    let plant = Hippocampus::new(HippoParams::default()).unwrap();
    let mut x = state([0.0; 3], [0.05, -0.1, 0.3], [0.0; 6]);
    for k in 0..30_000 {
        let inp = sinusoids(k as f64 * 1e-3);
        let (u, _) = plant.actuate(inp.f_cmd, &inp.tau_cmd);
        x = plant.rk4(&x, 1e-3, &u, &Vector3::zeros());
        veh.step(1e-3, &inp);
    }
    let o = veh.outputs();
    for i in 0..3 {
        assert_eq!(o.x[i], x[i]);
        assert_eq!(o.euler[i], x[3 + i]);
    }
    eprintln!(
        "open-loop sinusoids, 30 s: x = {:?}, euler = {:?}",
        o.x, o.euler
    );
}

#[test]
fn external_path_follows_r_not_r_transposed() {
    // Pitched (theta0) and yawed (psi0), the pitch held by a torque balancing the restoring
    // moment: the body x axis is fixed, the surge obeys m u' = f - d u^2, and the path is the
    // straight line x(t) = R(0, theta0, psi0) e1 * U tc ln cosh(t / tc).
    let hp = HippoParams::default();
    let (theta0, psi0, f) = (-0.4, 0.9, 2.0);
    let cfg = VehicleConfig {
        control: ControlMode::External,
        euler0: [0.0, theta0, psi0],
        ..Default::default()
    };
    let mut veh = Vehicle::new(cfg, &ControllerSet::default(), 0.0).unwrap();
    let inp = Inputs {
        f_cmd: f,
        tau_cmd: [0.0, hp.z_g_weight() * theta0.sin(), 0.0],
        ..Default::default()
    };
    for _ in 0..200 {
        veh.step(0.1, &inp);
    }
    let m11 = hp.m - hp.x_udot;
    let d = -hp.x_uu;
    let (big_u, tc) = ((f / d).sqrt(), m11 / (f * d).sqrt());
    let dist = big_u * tc * (20.0 / tc).cosh().ln();
    let r = rotation(0.0, theta0, psi0);
    let expect = r * Vector3::new(dist, 0.0, 0.0);
    let wrong = r.transpose() * Vector3::new(dist, 0.0, 0.0);
    let o = veh.outputs();
    let got = Vector3::from(o.x);
    eprintln!("path end {got:?}, expected {expect:?}, with R^T {wrong:?}");
    assert!((got - expect).norm() < 1e-6, "{got:?} vs {expect:?}");
    assert!(
        (wrong - expect).norm() > 5.0,
        "the test must be able to see R^T"
    );
    // The inertial velocity output is R nu_1 as well.
    let v = Vector3::from(o.v);
    assert!((v - r * Vector3::new(o.nu[0], 0.0, 0.0)).norm() < 1e-12);
    assert!((v.normalize() - r.column(0)).norm() < 1e-9);
}

#[test]
fn position_reference_is_q_ref_plus_integrated_p_ref() {
    // External mode, vehicle at rest at the origin: track_error at the end of a 2 s step is the
    // distance to q_ref + p_ref * 2 s, not to q_ref.
    let cfg = VehicleConfig {
        control: ControlMode::External,
        ..Default::default()
    };
    let mut veh = Vehicle::new(cfg, &ControllerSet::default(), 0.0).unwrap();
    let inp = Inputs {
        q_ref: [1.0, 0.0, 2.0],
        p_ref: [0.5, 0.0, -1.0],
        ..Default::default()
    };
    veh.step(2.0, &inp);
    assert!((veh.outputs().track_error - (4.0f64 + 0.0).sqrt()).abs() < 1e-12);
    assert_eq!(veh.reference_at(3.0), [2.5, 0.0, -1.0]);
    // A new sample restarts the integration from the new q_ref.
    veh.step(
        1.0,
        &Inputs {
            p_ref: [0.0; 3],
            ..inp
        },
    );
    assert!((veh.outputs().track_error - 5f64.sqrt()).abs() < 1e-12);
}

#[test]
fn cascade_refuses_controllers_on_the_wrong_loop() {
    let text = std::fs::read_to_string(REF).unwrap();
    let set = ControllerSet::from_json_str(&text, 1e-3, 0.033).unwrap();
    let swapped = ControllerSet {
        inner: set.outer.clone(),
        outer: set.inner.clone(),
        outer_frame: Default::default(),
        planar: None,
    };
    let err = Vehicle::new(VehicleConfig::default(), &swapped, 0.0).unwrap_err();
    assert!(err.to_string().contains("scheduled on"), "{err}");
    // A loop period that differs from the discretisation period is refused, naming it.
    let cfg = VehicleConfig {
        outer_period: 0.05,
        ..Default::default()
    };
    let err = Vehicle::new(cfg, &set, 0.0).unwrap_err();
    assert!(err.to_string().contains("outer_period"), "{err}");
}

/// Flies `veh` for `duration` seconds at communication step `h` along `reference(t) = (q, p)`
/// (held over each step), calls `each(t, distance from q_ref(t))` after every step and returns
/// the final time.
fn fly(
    veh: &mut Vehicle,
    h: f64,
    duration: f64,
    reference: impl Fn(f64) -> ([f64; 3], [f64; 3]),
    mut each: impl FnMut(f64, f64),
) -> f64 {
    let mut t = 0.0;
    while t < duration - 1e-9 {
        let (q, p) = reference(t);
        veh.step(
            h,
            &Inputs {
                q_ref: q,
                p_ref: p,
                ..Inputs::default()
            },
        );
        t += h;
        let (q, _) = reference(t);
        let x = veh.outputs().x;
        each(t, (0..3).map(|i| (q[i] - x[i]).powi(2)).sum::<f64>().sqrt());
    }
    t
}

#[test]
fn body_frame_outer_loop_tracks_the_helix() {
    // The helix, 200 s from rest at q_ref(0), through the plant's Rust API (the fmpy
    // test drives the exported FMU the same way).
    use std::f64::consts::PI;
    let w = 2.0 * PI / 200.0;
    let reference = |t: f64| {
        (
            [3.0 * (w * t).sin(), 3.0 * (w * t).cos(), t / 100.0],
            [3.0 * w * (w * t).cos(), -3.0 * w * (w * t).sin(), 0.01],
        )
    };
    let set = ControllerSet::from_json_str(&shipped::controller_file(false), 1e-3, 0.033).unwrap();
    assert!(
        matches!(set.outer_frame, fmu_auv::cascade::OuterFrame::Body { handle } if handle > 0.0)
    );
    let cfg = VehicleConfig {
        x0: reference(0.0).0,
        ..VehicleConfig::default()
    };
    let mut veh = Vehicle::new(cfg, &set, 0.0).unwrap();
    let (mut sum, mut n, mut max) = (0.0, 0usize, 0.0f64);
    let (mut sum100, mut n100) = (0.0, 0usize);
    let t = fly(&mut veh, 0.033, 200.0, reference, |t, e| {
        if t > 10.0 {
            sum += e * e;
            n += 1;
            max = max.max(e);
        }
        if t > 100.0 {
            sum100 += e * e;
            n100 += 1;
        }
    });
    let rms = (sum / n as f64).sqrt();
    let rms100 = (sum100 / n100 as f64).sqrt();
    let saturated = veh.outputs().saturated_time / t;
    eprintln!(
        "helix: RMS after 10 s {rms:.4} m, after 100 s {rms100:.4} m, max {max:.4} m, saturated \
         {:.2} %",
        100.0 * saturated
    );
    // Issue 11 item 3: without integral action the error settled on a steady 5.07 cm offset
    // (RMS after 10 s 0.0495 m).
    assert!(
        rms <= 0.02 && rms100 <= 0.005 && max <= 0.3 && saturated <= 0.01,
        "{rms} {rms100} {max} {saturated}"
    );
}

#[test]
fn an_unknown_outer_frame_is_refused_naming_the_field() {
    let mut doc: serde_json::Value =
        serde_json::from_str(&shipped::controller_file(false)).unwrap();
    doc["outer"]["frame"] = "sideways".into();
    let err = ControllerSet::from_json_str(&doc.to_string(), 1e-3, 0.033).unwrap_err();
    assert!(err.to_string().contains("\"frame\""), "{err}");
    doc["outer"]["frame"] = "body".into();
    doc["outer"]["handle"] = (-1.0).into();
    let err = ControllerSet::from_json_str(&doc.to_string(), 1e-3, 0.033).unwrap_err();
    assert!(err.to_string().contains("handle"), "{err}");
}

/// A reference that starts on the vehicle at rest (heading north) and accelerates at
/// 0.1 m/s^2 to 0.3 m/s along `d`: the start of every agent of a flock.
fn ramp(d: [f64; 3], t: f64) -> ([f64; 3], [f64; 3]) {
    let (speed, accel) = (0.3, 0.1);
    let tr = speed / accel;
    let (s, dist) = if t < tr {
        (accel * t, 0.5 * accel * t * t)
    } else {
        (speed, 0.5 * accel * tr * tr + speed * (t - tr))
    };
    (d.map(|c| c * dist), d.map(|c| c * s))
}

#[test]
fn body_frame_guidance_follows_a_reference_leaving_in_any_direction() {
    // Seven azimuths (dead astern included) times five elevations up to 20 degrees (the
    // Hippocampus climbs only by pitching against its restoring moment): without the guidance
    // of `cascade::shaped_error` a reference astern drags the vehicle backwards and one above
    // pitches it until every rotor is saturated (measured without it: 33.6 m off after 120 s,
    // 20 degrees up, dead astern).
    let set = ControllerSet::from_json_str(&shipped::controller_file(false), 1e-3, 0.033).unwrap();
    let mut worst = (0.0f64, 0.0, 0.0);
    for el in [-20.0f64, -10.0, 0.0, 10.0, 20.0] {
        for az in [0.0f64, 45.0, 90.0, 135.0, 180.0, -135.0, -90.0] {
            let (e, a) = (el.to_radians(), az.to_radians());
            let d = [e.cos() * a.cos(), e.cos() * a.sin(), -e.sin()];
            let mut veh = Vehicle::new(VehicleConfig::default(), &set, 0.0).unwrap();
            let mut err = 0.0;
            fly(&mut veh, 0.1, 120.0, |t| ramp(d, t), |_, e| err = e);
            if err.is_nan() || err > worst.0 {
                worst = (err, el, az);
            }
        }
    }
    eprintln!(
        "worst error after 120 s: {:.3} m (elevation {} deg, azimuth {} deg)",
        worst.0, worst.1, worst.2
    );
    assert!(worst.0 <= 0.1, "{worst:?}");
}

#[test]
fn anti_windup_keeps_a_vehicle_on_a_reference_that_keeps_reversing() {
    // What a flock asks of its vehicles: a slow reference that turns back every 10 s. Each turn
    // holds the yaw rate at its limit for seconds; without anti-windup (controller::LpvInstance
    // ::correct) the outer controller's unstable modes wind up until the vehicle spins and backs
    // away (measured without it: 36.5 m off; with it 1.57 m).
    let set = ControllerSet::from_json_str(&shipped::controller_file(false), 1e-3, 0.033).unwrap();
    let mut veh = Vehicle::new(VehicleConfig::default(), &set, 0.0).unwrap();
    let p_at = |t: f64| {
        let s = if (t / 10.0).floor() as i64 % 2 == 0 {
            0.2
        } else {
            -0.2
        };
        [s, 0.05, 0.0]
    };
    let (h, mut t, mut q, mut worst) = (0.1, 0.0, [0.0f64; 3], 0.0f64);
    while t < 300.0 - 1e-9 {
        let p = p_at(t);
        veh.step(
            h,
            &Inputs {
                q_ref: q,
                p_ref: p,
                ..Inputs::default()
            },
        );
        q = std::array::from_fn(|i| q[i] + h * p[i]);
        t += h;
        let x = veh.outputs().x;
        worst = worst.max((0..3).map(|i| (q[i] - x[i]).powi(2)).sum::<f64>().sqrt());
    }
    eprintln!("reversing reference: largest error over 300 s {worst:.3} m");
    assert!(worst < 2.0, "{worst}");
}

/// Flies a vehicle at rest at the origin (heading north) for `duration` s at a 0.1 s
/// communication step, the reference `reference(t)` and the current `current` held over each
/// step; calls `each(t, outputs, CG error to q_ref(t))` after every step.
fn fly_in(
    set: &ControllerSet,
    duration: f64,
    current: [f64; 3],
    reference: impl Fn(f64) -> ([f64; 3], [f64; 3]),
    mut each: impl FnMut(f64, &fmu_auv::vehicle::Outputs, f64),
) {
    let mut veh = Vehicle::new(VehicleConfig::default(), set, 0.0).unwrap();
    let h = 0.1;
    for k in 0..(duration / h).round() as usize {
        let t = k as f64 * h;
        let (q, p) = reference(t);
        veh.step(
            h,
            &Inputs {
                q_ref: q,
                p_ref: p,
                current,
                ..Inputs::default()
            },
        );
        let (q, _) = reference(t + h);
        let o = veh.outputs();
        let e = (0..3).map(|i| (q[i] - o.x[i]).powi(2)).sum::<f64>().sqrt();
        each(t + h, &o, e);
    }
}

#[test]
fn a_reference_moving_steeper_than_the_vehicle_can_climb_is_followed_in_legs() {
    // Issue 20: in a 3D swarm run (source-seeking-3d, seed 23) one vehicle sat still for 200 s
    // 1.4 m above its reference, which sank straight down (its p_ref 0.07 m/s, its position held
    // by the tether to 0.005 m/s): the linear loop cannot follow a climb steeper than the pitch
    // it holds, and above 0.04 m/s station keeping, which flies such a climb in legs, was off.
    // Before station keeping took the steep part (`flyable_speed`): 1.93 m off and 68 rad of
    // yaw travel (circling) for a reference sinking at 0.05 m/s, 0.78 m for the tethered one.
    use std::f64::consts::PI;
    let set = ControllerSet::from_json_str(&shipped::controller_file(false), 1e-3, 0.033).unwrap();
    // Each case: the reference starts at q0 [m] and moves at `speed` [m/s] with the p_ref `p`
    // [m/s]; the bounds on the CG error after 60 s [m] and on the yaw travel [rad].
    struct Case {
        name: &'static str,
        q0: [f64; 3],
        speed: [f64; 3],
        p: [f64; 3],
        bound: f64,
        travel_bound: f64,
    }
    let sinking = Case {
        name: "sinking at 0.05 m/s",
        q0: [0.0, 0.0, 1.4],
        speed: [0.0, 0.0, 0.05],
        p: [0.0, 0.0, 0.05],
        bound: 0.6,
        travel_bound: 3.0 * PI,
    };
    let rising = Case {
        name: "rising at 0.05 m/s",
        q0: [0.0, 0.0, -1.4],
        speed: [0.0, 0.0, -0.05],
        p: [0.0, 0.0, -0.05],
        ..sinking
    };
    // Held by the tether: it moves at 0.005 m/s while its p_ref says 0.07 m/s.
    let tethered = Case {
        name: "tethered",
        q0: [0.0, 0.1, 1.4],
        speed: [0.0, 0.0, 0.005],
        p: [0.0, 0.0, 0.07],
        bound: 0.35,
        travel_bound: f64::INFINITY,
    };
    for case in [sinking, rising, tethered] {
        let Case {
            name,
            q0,
            speed,
            p,
            bound,
            travel_bound,
        } = case;
        let (mut worst, mut travel, mut psi_prev) = (0.0f64, 0.0, 0.0);
        fly_in(
            &set,
            400.0,
            [0.0; 3],
            |t| (std::array::from_fn(|i| q0[i] + speed[i] * t), p),
            |t, o, e| {
                if t >= 60.0 {
                    worst = worst.max(e);
                }
                travel += ((o.euler[2] - psi_prev + PI).rem_euclid(2.0 * PI) - PI).abs();
                psi_prev = o.euler[2];
            },
        );
        eprintln!("{name}: CG at most {worst:.3} m off after 60 s, yaw travel {travel:.2} rad");
        assert!(worst <= bound, "{name}: {worst} m");
        assert!(travel < travel_bound, "{name}: {travel} rad of yaw travel");
    }
}

/// A still reference at `q` flown at for 400 s from rest at the origin with heading `psi0`:
/// (CG error [m] at the end, total yaw travel [rad], largest |r| [rad/s] over the last 100 s,
/// rotor saturation [s] after the first 30 s).
#[test]
fn a_still_reference_is_reached_and_the_vehicle_comes_to_rest() {
    // Issue 20 item 3: a reference held still 2, 5 or 10 m away in each of the 26 directions of
    // the cube (faces, edges, corners; astern, straight up and down included), and dead ahead
    // with 1, 2 and 5 cm of sideways offset either way, from 4 start headings
    // (k pi/2 + 0.3): after 400 s the CG is within 5 cm, the yaw travel over the 400 s is under
    // 3 pi, the yaw rate over the last 100 s under 0.005 rad/s, and no rotor saturates after
    // the first 30 s. Measured before settling by a plan (`fmu_auv::station`): 360 of these
    // 384 failed, the vehicle circling 1.8 cm off the reference for good (yaw rate 0.087
    // rad/s, up to 39 rad of yaw travel). `examples/station_scan` runs the same matrix (and
    // others), `examples/still_reference` flies one case and prints its history.
    use fmu_auv::still_scan;
    let set = ControllerSet::from_json_str(&shipped::controller_file(false), 1e-3, 0.033).unwrap();
    let cases = still_scan::cases(4, 0.3, &[2.0, 5.0, 10.0], &[0.01, 0.02, 0.05]);
    assert_eq!(cases.len(), 384);
    let results = still_scan::fly_all(&set, &cases, 400.0, 2);
    let worst = |f: fn(&still_scan::Outcome) -> f64| results.iter().map(f).fold(0.0f64, f64::max);
    eprintln!(
        "384 still references after 400 s: CG within {:.4} m, yaw travel up to {:.2} rad, late \
         yaw rate up to {:.2e} rad/s, saturated up to {:.2} s after 30 s",
        worst(|r| r.error),
        worst(|r| r.yaw_travel),
        worst(|r| r.late_yaw_rate),
        worst(|r| r.saturated_after_30s)
    );
    let failures: Vec<_> = cases
        .iter()
        .zip(&results)
        .filter(|(_, r)| !r.holds())
        .collect();
    assert!(
        failures.is_empty(),
        "{} of 384: {failures:?}",
        failures.len()
    );
}

#[test]
fn a_vehicle_holds_station_in_a_slow_current() {
    // Issue 11 item 2: 0.05 m/s of current from ahead, abeam (both sides) and astern, reference
    // held on the start point: after 60 s the CG stays within 0.1 m of it. Measured before the
    // trailer direction on the water-relative guide velocity: 0.30 m off abeam (the handle
    // direction stayed north while the vehicle faced the current). A vertical current is not
    // held: the vehicle swims up or down only pitched (at most 0.43 rad) and moving forwards,
    // so holding against one means circling.
    let set = ControllerSet::from_json_str(&shipped::controller_file(false), 1e-3, 0.033).unwrap();
    let c = 0.05;
    for current in [[-c, 0.0, 0.0], [0.0, c, 0.0], [0.0, -c, 0.0], [c, 0.0, 0.0]] {
        let mut worst = 0.0f64;
        fly_in(
            &set,
            180.0,
            current,
            |_| ([0.0; 3], [0.0; 3]),
            |t, _, e| {
                if t > 60.0 {
                    worst = worst.max(e);
                }
            },
        );
        eprintln!("current {current:?} m/s: CG within {worst:.4} m of the station after 60 s");
        assert!(worst <= 0.1, "current {current:?}: {worst} m");
    }
}

#[test]
fn a_slow_small_circle_is_followed_without_orbiting() {
    // Issue 11 item 2: a 0.1 m circle at 0.05 m/s, starting on the vehicle at rest along its
    // axis: after the first 30 s the vehicle moves at most 1.5 times the reference's speed and
    // its CG stays within 0.1 m of the reference. Measured with the linear loop on it (the
    // handle point 0.2 m ahead runs a 0.22 m circle): 2.54 times the speed, 0.48 m off; with
    // station keeping on it 1.13 times, 0.35 m. With curve tracking (`fmu_auv::curve`): 1.03
    // times, 3.3 mm.
    let (radius, speed) = (0.1, 0.05);
    let w = speed / radius;
    let set = ControllerSet::from_json_str(&shipped::controller_file(false), 1e-3, 0.033).unwrap();
    let (mut worst_speed, mut worst_err) = (0.0f64, 0.0f64);
    fly_in(
        &set,
        150.0,
        [0.0; 3],
        |t| {
            (
                [radius * (w * t).sin(), radius * (1.0 - (w * t).cos()), 0.0],
                [speed * (w * t).cos(), speed * (w * t).sin(), 0.0],
            )
        },
        |t, o, e| {
            if t > 30.0 {
                worst_speed = worst_speed.max(o.v.iter().map(|c| c * c).sum::<f64>().sqrt());
                worst_err = worst_err.max(e);
            }
        },
    );
    eprintln!(
        "0.1 m circle at 0.05 m/s after 30 s: vehicle speed up to {:.2} x the reference's, CG \
         within {worst_err:.4} m",
        worst_speed / speed
    );
    assert!(
        worst_speed <= 1.5 * speed && worst_err <= 0.1,
        "{worst_speed} m/s, {worst_err} m"
    );
}

#[test]
fn tight_circles_either_way_are_followed_without_orbiting() {
    // The same bar (issue 11 item 2) on other tight circles: to port and to starboard, inside
    // curve tracking's radius (0.3 m) and beyond it, where the linear loop with the turn fed
    // forward follows (`fmu_auv::cascade`).
    let set = ControllerSet::from_json_str(&shipped::controller_file(false), 1e-3, 0.033).unwrap();
    let mut failures = vec![];
    for (radius, speed, side) in [
        (0.1, 0.05, -1.0),
        (0.2, 0.08, -1.0),
        (0.25, 0.1, 1.0),
        (0.5, 0.1, 1.0),
        (1.0, 0.15, -1.0),
    ] {
        let w = speed / radius;
        let (mut worst_speed, mut worst_err) = (0.0f64, 0.0f64);
        fly_in(
            &set,
            150.0,
            [0.0; 3],
            |t| {
                (
                    [
                        radius * (w * t).sin(),
                        side * radius * (1.0 - (w * t).cos()),
                        0.0,
                    ],
                    [speed * (w * t).cos(), side * speed * (w * t).sin(), 0.0],
                )
            },
            |t, o, e| {
                if t > 30.0 {
                    worst_speed = worst_speed.max(o.v.iter().map(|c| c * c).sum::<f64>().sqrt());
                    worst_err = worst_err.max(e);
                }
            },
        );
        eprintln!(
            "{radius} m circle at {speed} m/s to {}: after 30 s vehicle speed up to {:.2} x the \
             reference's, CG within {worst_err:.4} m",
            if side > 0.0 { "starboard" } else { "port" },
            worst_speed / speed
        );
        if !(worst_speed <= 1.5 * speed && worst_err <= 0.1) {
            failures.push((radius, speed, side, worst_speed, worst_err));
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}
