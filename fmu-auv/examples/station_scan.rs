//! Station-keeping scan: the test `a_still_reference_is_reached_and_the_vehicle_comes_to_rest`'s
//! matrix (`fmu_auv::still_scan`: a still reference 2, 5 and 10 m away in each of the 26 cube
//! directions, from 4 start headings, plus references dead ahead with 1, 2 and 5 cm of sideways
//! offset; each flown for 400 s at a 0.1 s communication step) or a wider one, judged by the
//! test's criteria. Prints one line per failing case, the five largest final errors and the
//! worst of each criterion.
//!
//! `cargo run --release -p fmu-auv --example station_scan -- [seconds=400] [psi=0.3]
//! [headings=4] [dist=2,5,10] [side=0.01,0.02,0.05]`: start headings k pi/2 + psi for k below
//! `headings`, the distances [m] and the sideways offsets [m] (each both ways) to scan.

use fmu_auv::shipped;
use fmu_auv::still_scan::{self, Case, Outcome};
use fmu_auv::vehicle::ControllerSet;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // `key=value` arguments, each with the test's matrix as its default.
    let arg = |key: &str| {
        std::env::args()
            .skip(1)
            .find_map(|a| a.strip_prefix(&format!("{key}=")).map(str::to_owned))
    };
    let list = |key: &str, default: &[f64]| -> Result<Vec<f64>, std::num::ParseFloatError> {
        arg(key).map_or(Ok(default.to_vec()), |v| {
            v.split(',').map(|x| x.parse()).collect()
        })
    };
    let duration: f64 = arg("seconds").map_or(Ok(400.0), |a| a.parse())?;
    if duration.is_nan() || duration < 100.0 {
        return Err(
            format!("seconds={duration}: the late yaw rate is judged over the last 100 s").into(),
        );
    }
    let psi_offset: f64 = arg("psi").map_or(Ok(0.3), |a| a.parse())?;
    let distances = list("dist", &[2.0, 5.0, 10.0])?;
    let sides = list("side", &[0.01, 0.02, 0.05])?;
    let headings: usize = arg("headings").map_or(Ok(4), |a| a.parse())?;
    let set = ControllerSet::at_default_periods(&shipped::controller_file(false))?;
    let cases = still_scan::cases(headings, psi_offset, &distances, &sides);
    let results = still_scan::fly_all(&set, &cases, duration, 2);
    let line = |c: &Case, r: &Outcome| {
        format!(
            "psi0 {:.2} q [{:.3}, {:.3}, {:.3}]: {:.4} m, yaw travel {:.2} rad, late |r| {:.5} rad/s, saturated {:.2} s after 30 s",
            c.psi0,
            c.q[0],
            c.q[1],
            c.q[2],
            r.error,
            r.yaw_travel,
            r.late_yaw_rate,
            r.saturated_after_30s
        )
    };
    let pairs: Vec<_> = cases.iter().zip(&results).collect();
    let failures = pairs.iter().filter(|(_, r)| !r.holds()).count();
    for (c, r) in pairs.iter().filter(|(_, r)| !r.holds()) {
        println!("FAIL {}", line(c, r));
    }
    // The closest calls: the largest final errors.
    let mut by_error = pairs.clone();
    by_error.sort_by(|a, b| b.1.error.total_cmp(&a.1.error));
    for (c, r) in by_error.iter().take(5) {
        println!("largest: {}", line(c, r));
    }
    let worst = |f: fn(&Outcome) -> f64| results.iter().map(f).fold(0.0f64, f64::max);
    println!(
        "{} cases, {failures} failing; worst final error {:.4} m, worst yaw travel {:.2} rad, worst late yaw rate {:.5} rad/s, worst saturation after 30 s {:.2} s",
        results.len(),
        worst(|r| r.error),
        worst(|r| r.yaw_travel),
        worst(|r| r.late_yaw_rate),
        worst(|r| r.saturated_after_30s)
    );
    Ok(())
}
