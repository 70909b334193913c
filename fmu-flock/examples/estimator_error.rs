//! The estimator's relative error on the shipped fields, as a function of the neighbours'
//! spread and the sensor noise: the table of docs/design.md §8.
//!
//! `cargo run --release -p fmu-flock --example estimator_error`
//!
//! Each cell is the median over 400 agents of `|g - grad F| / |grad F|` and of
//! `|H - hess F|_F / |hess F|_F` (the median, because near a source or far from one grad F is
//! nearly 0 and a relative error there says little), each agent at a random point of the field's working region
//! with 12 neighbours at random directions and distances of 0.8-1.2 times the spread (a
//! lattice of spacing d has its neighbours at about d), plus its own last 10 samples along a
//! straight path of 0.3 m. Noise: Gaussian, its standard deviation a fraction of the field's
//! range over the region. Seeded: the same table on every run.

use fmu_field::field::Field;
use fmu_flock::estimator::{Sample, estimate};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// A standard normal number (Box-Muller).
fn normal(rng: &mut StdRng) -> f64 {
    let (u, v): (f64, f64) = (rng.random::<f64>().max(f64::MIN_POSITIVE), rng.random());
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

fn unit(rng: &mut StdRng, planar: bool) -> [f64; 3] {
    loop {
        let z = if planar { 0.0 } else { normal(rng) };
        let v = [normal(rng), normal(rng), z];
        let n = v.iter().map(|c| c * c).sum::<f64>().sqrt();
        if n > 1e-9 {
            return v.map(|c| c / n);
        }
    }
}

struct Case {
    name: &'static str,
    field: Field,
    planar: bool,
    /// The region agents sit in: a box's low and high corners (m).
    low: [f64; 3],
    high: [f64; 3],
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|c| c * c).sum::<f64>().sqrt()
}

/// The Hessian's Frobenius norm from its xx, xy, xz, yy, yz, zz entries.
fn hess_norm(h: &[f64; 6]) -> f64 {
    (h[0] * h[0] + h[3] * h[3] + h[5] * h[5] + 2.0 * (h[1] * h[1] + h[2] * h[2] + h[4] * h[4]))
        .sqrt()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn errors(case: &Case, spread: f64, noise: f64, seed: u64) -> (f64, f64) {
    let mut rng = StdRng::seed_from_u64(seed);
    let point = |rng: &mut StdRng| -> [f64; 3] {
        [0, 1, 2].map(|k| case.low[k] + (case.high[k] - case.low[k]) * rng.random::<f64>())
    };
    // The field's range over the region, which the noise is a fraction of.
    let values: Vec<f64> = (0..2000)
        .map(|_| case.field.eval(point(&mut rng), 0.0).f)
        .collect();
    let range = values.iter().cloned().fold(f64::MIN, f64::max)
        - values.iter().cloned().fold(f64::MAX, f64::min);
    let (mut eg, mut eh) = (Vec::new(), Vec::new());
    let agents = 400;
    for _ in 0..agents {
        let x = point(&mut rng);
        let mut samples = Vec::new();
        let mut take = |at: [f64; 3], rng: &mut StdRng| {
            let value = case.field.eval(at, 0.0).f + noise * range * normal(rng);
            samples.push(Sample {
                at,
                value,
                weight: 1.0,
            });
        };
        let heading = unit(&mut rng, case.planar);
        for k in 0..10 {
            let back = 0.03 * k as f64;
            take([0, 1, 2].map(|c| x[c] - back * heading[c]), &mut rng);
        }
        for _ in 0..12 {
            let dir = unit(&mut rng, case.planar);
            let r = spread * (0.8 + 0.4 * rng.random::<f64>());
            take([0, 1, 2].map(|c| x[c] + r * dir[c]), &mut rng);
        }
        let truth = case.field.eval(x, 0.0);
        let e = estimate(x, &samples, case.planar);
        let dims = if case.planar { 2 } else { 3 };
        let dg: Vec<f64> = (0..dims).map(|k| e.grad[k] - truth.grad[k]).collect();
        let mut th = truth.hess;
        let mut dh = [0.0; 6];
        for k in 0..6 {
            if case.planar && [2, 4, 5].contains(&k) {
                th[k] = 0.0;
            }
            dh[k] = e.hess[k] - th[k];
        }
        eg.push(norm(&dg) / norm(&truth.grad[..dims]));
        eh.push(hess_norm(&dh) / hess_norm(&th));
    }
    (median(eg), median(eh))
}

fn main() {
    let cases = [
        Case {
            name: "3D quadratic (the paper's 3D field)",
            field: Field::paper_3d(),
            planar: false,
            low: [-20.0, -15.0, -10.0],
            high: [20.0, 25.0, 15.0],
        },
        Case {
            name: "planar two Gaussians (the paper's planar field)",
            field: Field::paper_planar(),
            planar: true,
            low: [-15.0, -5.0, 0.0],
            high: [25.0, 25.0, 0.0],
        },
    ];
    let spreads = [1.0, 2.0, 4.0, 7.0, 14.0];
    let noises = [0.0, 0.001, 0.01, 0.05];
    for case in &cases {
        println!(
            "\n{}: median relative error of grad F / of hess F\n",
            case.name
        );
        print!("| noise (of the range) |");
        for s in spreads {
            print!(" spread {s} m |");
        }
        println!();
        println!("|---:|{}", "---:|".repeat(spreads.len()));
        for noise in noises {
            print!("| {} % |", noise * 100.0);
            for s in spreads {
                let (g, h) = errors(case, s, noise, 1);
                print!(" {g:.2e} / {h:.2e} |");
            }
            println!();
        }
    }
}
