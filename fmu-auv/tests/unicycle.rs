//! The planar dynamic unicycle with the reference planar LPV controller (paper §5.3).

use fmu_auv::vehicle::{ControlMode, ControllerSet, Inputs, ModelKind, Vehicle, VehicleConfig};
use plotters::prelude::*;

const REF: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../controllers/reference/hippocampus-lpvtools-controllers.json"
);

const RADIUS: f64 = 5.0;
const SPEED: f64 = 0.5;

/// Circle through the origin, centre (0, R), counter-clockwise, starting tangent to the x axis.
fn circle(t: f64) -> ([f64; 3], [f64; 3]) {
    let w = SPEED / RADIUS;
    (
        [RADIUS * (w * t).sin(), RADIUS * (1.0 - (w * t).cos()), 0.0],
        [SPEED * (w * t).cos(), SPEED * (w * t).sin(), 0.0],
    )
}

fn vehicle() -> Vehicle {
    let set =
        ControllerSet::from_json_str(&std::fs::read_to_string(REF).unwrap(), 1e-3, 0.033).unwrap();
    let cfg = VehicleConfig {
        model: ModelKind::Unicycle,
        ..Default::default()
    };
    Vehicle::new(cfg, &set, 0.0).unwrap()
}

/// Runs the circle for `t_end` with communication step `h`; returns (t, x, y, error) samples.
fn run(h: f64, t_end: f64, use_p_ref: bool) -> Vec<(f64, f64, f64, f64)> {
    let mut v = vehicle();
    let steps = (t_end / h).round() as usize;
    let mut out = Vec::with_capacity(steps);
    for k in 0..steps {
        let (q, p) = circle(k as f64 * h);
        let p_ref = if use_p_ref { p } else { [0.0; 3] };
        v.step(
            h,
            &Inputs {
                q_ref: q,
                p_ref,
                ..Default::default()
            },
        );
        let t = v.time();
        let o = v.outputs();
        // Error against the true reference at t, independent of the vehicle's extrapolation.
        let (qt, _) = circle(t);
        let e = ((qt[0] - o.x[0]).powi(2) + (qt[1] - o.x[1]).powi(2)).sqrt();
        out.push((t, o.x[0], o.x[1], e));
    }
    out
}

fn rms_after(samples: &[(f64, f64, f64, f64)], t0: f64) -> f64 {
    let tail: Vec<f64> = samples.iter().filter(|s| s.0 >= t0).map(|s| s.3).collect();
    (tail.iter().map(|e| e * e).sum::<f64>() / tail.len() as f64).sqrt()
}

#[test]
fn reference_planar_controller_tracks_a_5m_circle() {
    let samples = run(1e-3, 63.0, true);
    let rms = rms_after(&samples, 10.0);
    let max_tail = samples
        .iter()
        .filter(|s| s.0 >= 10.0)
        .map(|s| s.3)
        .fold(0.0, f64::max);
    eprintln!(
        "unicycle circle r = 5 m at 0.5 m/s: RMS error after 10 s = {:.3} mm, max {:.3} mm",
        rms * 1e3,
        max_tail * 1e3
    );
    assert!(rms < 5e-3, "RMS error after 10 s: {rms} m");
    plot(&samples).unwrap();
}

#[test]
fn p_ref_integration_removes_the_sample_and_hold_lag() {
    // At a 0.5 s communication step a staircase q_ref lags by up to 0.25 m on average; the
    // extrapolation q_ref + p_ref (t - t_c) follows the circle between samples.
    let with = rms_after(&run(0.5, 40.0, true), 10.0);
    let without = rms_after(&run(0.5, 40.0, false), 10.0);
    eprintln!(
        "0.5 s communication step: RMS {:.2} mm with p_ref, {:.2} mm without",
        with * 1e3,
        without * 1e3
    );
    assert!(with < 0.02, "with p_ref: {with}");
    assert!(without > 5.0 * with, "without p_ref: {without}");
}

#[test]
fn external_unicycle_drives_straight_and_turns() {
    let cfg = VehicleConfig {
        model: ModelKind::Unicycle,
        control: ControlMode::External,
        euler0: [0.0, 0.0, 0.5],
        ..Default::default()
    };
    let mut v = Vehicle::new(cfg, &ControllerSet::default(), 0.0).unwrap();
    // u1 = 1 N for 1 s from rest along heading 0.5 rad: v = t, distance 1/2 m.
    v.step(
        1.0,
        &Inputs {
            f_cmd: 1.0,
            ..Default::default()
        },
    );
    let o = v.outputs();
    assert!(
        (o.x[0] - 0.5 * 0.5f64.cos()).abs() < 1e-12 && (o.x[1] - 0.5 * 0.5f64.sin()).abs() < 1e-12
    );
    assert!((o.nu[0] - 1.0).abs() < 1e-12);
    // A yaw torque turns it: omega = t / Iz.
    v.step(
        1.0,
        &Inputs {
            tau_cmd: [0.0, 0.0, 0.3],
            ..Default::default()
        },
    );
    assert!((v.outputs().nu[5] - 0.3).abs() < 1e-12);
    assert!((v.outputs().euler[2] - 0.65).abs() < 1e-12);
}

fn plot(samples: &[(f64, f64, f64, f64)]) -> Result<(), Box<dyn std::error::Error>> {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../out");
    std::fs::create_dir_all(dir)?;
    let path = format!("{dir}/unicycle_circle.png");
    let root = BitMapBackend::new(&path, (1200, 560)).into_drawing_area();
    root.fill(&WHITE)?;
    let (left, right) = root.split_horizontally(560);
    let mut c = ChartBuilder::on(&left)
        .caption(
            "Unicycle, reference planar LPV controller",
            ("sans-serif", 20),
        )
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(45)
        .build_cartesian_2d(-6.0..6.0, -1.0..11.0)?;
    c.configure_mesh().x_desc("x [m]").y_desc("y [m]").draw()?;
    let n = 400;
    c.draw_series(LineSeries::new(
        (0..=n).map(|i| {
            let a = i as f64 / n as f64 * std::f64::consts::TAU;
            (RADIUS * a.sin(), RADIUS * (1.0 - a.cos()))
        }),
        BLUE.stroke_width(3),
    ))?
    .label("reference")
    .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLUE));
    c.draw_series(LineSeries::new(
        samples.iter().step_by(20).map(|s| (s.1, s.2)),
        RED.stroke_width(1),
    ))?
    .label("vehicle (handle point)")
    .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], RED));
    c.configure_series_labels()
        .border_style(BLACK)
        .background_style(WHITE)
        .draw()?;
    let emax = samples
        .iter()
        .map(|s| s.3 * 1e3)
        .fold(0.0, f64::max)
        .max(1.0);
    let mut c = ChartBuilder::on(&right)
        .caption("Tracking error |q_ref - q| [mm]", ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(55)
        .build_cartesian_2d(
            0.0..samples.last().unwrap().0,
            (0.01..emax * 1.5).log_scale(),
        )?;
    c.configure_mesh()
        .x_desc("t [s]")
        .y_desc("error [mm]")
        .draw()?;
    c.draw_series(LineSeries::new(
        samples
            .iter()
            .step_by(20)
            .map(|s| (s.0, (s.3 * 1e3).max(0.01))),
        RED,
    ))?;
    root.present()?;
    Ok(())
}

/// shoal's own planar controller (controllers/planar.json, auv.fmu's default), as the scenarios
/// fly it.
fn shoal_vehicle() -> Vehicle {
    let planar = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../controllers/planar.json"
    ))
    .unwrap();
    let doc = format!("{{\"planar_unicycle\": {planar}}}");
    let set = ControllerSet::from_json_str(&doc, 1e-3, 0.033).unwrap();
    let cfg = VehicleConfig {
        model: ModelKind::Unicycle,
        ..Default::default()
    };
    Vehicle::new(cfg, &set, 0.0).unwrap()
}

#[test]
fn a_far_reference_is_followed_without_the_state_going_non_finite() {
    // Issue 15 F4: a reference 5 m or more away drove the state non-finite within 0.2-0.8 s.
    // Held still at 5, 50 and 500 m ahead, abeam, astern and between, from a unicycle at rest
    // heading along x: with either controller the vehicle stays finite and closes the distance
    // (5 m: reached; 50 and 500 m: the distance falls at a steady speed).
    for (name, make) in [
        ("published", vehicle as fn() -> Vehicle),
        ("shoal", shoal_vehicle),
    ] {
        for dist in [5.0, 50.0, 500.0] {
            for az in [0.0f64, 60.0, 90.0, 150.0, 180.0, -120.0] {
                let a = az.to_radians();
                let q = [dist * a.cos(), dist * a.sin(), 0.0];
                let mut v = make();
                let (h, t_end) = (0.1, 60.0);
                let mut speed_max = 0.0f64;
                for k in 0..(t_end / h) as usize {
                    v.step(
                        h,
                        &Inputs {
                            q_ref: q,
                            ..Default::default()
                        },
                    );
                    let o = v.outputs();
                    let finite =
                        o.x.iter()
                            .chain(&o.nu)
                            .chain(&o.euler)
                            .all(|c| c.is_finite());
                    assert!(
                        finite && o.track_error.is_finite(),
                        "{name}: {dist} m at {az} deg: non-finite at t = {:.1} s: {o:?}",
                        (k + 1) as f64 * h
                    );
                    speed_max = speed_max.max(o.v[0].hypot(o.v[1]));
                }
                let e = v.outputs().track_error;
                eprintln!(
                    "{name}: {dist} m at {az:>4} deg: {e:.4} m left after {t_end} s, top speed \
                     {speed_max:.2} m/s"
                );
                if dist == 5.0 {
                    assert!(e < 0.05, "{name}: {dist} m at {az} deg: {e} m left");
                } else {
                    // At least 0.45 m/s on average towards the reference (the guide closes at 0.5 m/s).
                    assert!(
                        e < dist - 0.45 * t_end,
                        "{name}: {dist} m at {az} deg: {e} m left"
                    );
                }
            }
        }
    }
}
