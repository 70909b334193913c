//! The plant's Rust API driven open loop by slow sinusoids (thrust and three torques) for 30 s
//! at 1 ms, from rest at Euler angles (0.05, -0.1, 0.3) rad: prints `t, N, E, D, phi, theta, psi`
//! every 0.1 s with round-trip precision. tests/python/test_auv_fmu.py runs auv.fmu in external
//! mode through fmpy with the same inputs and expects the very same numbers.

use fmu_auv::params::HippoParams;
use fmu_auv::plant::{Hippocampus, state};
use nalgebra::Vector3;

fn main() {
    let plant = Hippocampus::new(HippoParams::default()).expect("Table 1 parameters are valid");
    let mut x = state([0.0; 3], [0.05, -0.1, 0.3], [0.0; 6]);
    println!("t,N,E,D,phi,theta,psi");
    for k in 0..30_000u32 {
        let t = f64::from(k) * 1e-3;
        let f = 1.5 + (0.3 * t).sin();
        let tau = [
            0.002 * (0.7 * t).sin(),
            0.02 * (0.2 * t).cos(),
            0.01 * (0.1 * t + 0.5).sin(),
        ];
        let (u, _) = plant.actuate(f, &tau);
        x = plant.rk4(&x, 1e-3, &u, &Vector3::zeros());
        if (k + 1) % 100 == 0 {
            let row: Vec<String> = (0..6).map(|i| format!("{:?}", x[i])).collect();
            println!("{:?},{}", f64::from(k + 1) * 1e-3, row.join(","));
        }
    }
}
