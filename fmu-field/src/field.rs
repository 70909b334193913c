//! The scalar field F (the cost the swarm minimises: negative concentration) with its exact
//! gradient and Hessian.
//!
//! - quadratic: `F = (x - s)' P (x - s)`, P symmetric (diagonal weights plus couplings); the
//!   paper's 3D field is `P = diag(1, 2, 0.5)`, `s = (1, 8, 5)`.
//! - gaussian: `F = -sum_j A_j exp(-sum_k c_jk (x_k - s_jk)^2)`; the paper's planar field is two
//!   sources with `c = 0.01` at (-3, 12) and `c = 0.02` at (17, 5) (`c_j3 = 0`: independent of z).
//! - time-varying: the gaussian sum with `s_j(t) = s_j + v_j t` and `A_j(t) = A_j + Adot_j t`.

// Index loops over r, c mirror the formulas (P_rc, H_rc) more clearly than iterator chains.
#![allow(clippy::needless_range_loop)]

use serde::{Deserialize, Serialize};

fmu_core::enumeration! {
    /// The kind of field: field.fmu's `kind` enumeration (`FieldKind`), items in this order.
    /// Serde names are the item names (a scenario's `kind = "gaussian"`).
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
    #[serde(rename_all = "snake_case")]
    pub enum FieldKind = "FieldKind", "Shape of the field" {
        /// `F = (x - s)' P (x - s)`.
        Quadratic = "quadratic": "F = (x - s)' P (x - s), P from quadratic.weight and quadratic.coupling",
        /// The sum of Gaussian sources.
        Gaussian = "gaussian": "F = -sum_j A_j exp(-sum_k c_jk (x_k - s_jk)^2), from source[j].*",
        /// The Gaussian sum with drifting centres and changing amplitudes.
        TimeVarying = "time_varying": "the gaussian sum with centres drifting at source[j].velocity and amplitudes changing at source[j].amplitude_rate",
    }
}

/// `F = (x - s)' P (x - s)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Quadratic {
    /// Source s (m).
    pub centre: [f64; 3],
    /// Symmetric weight matrix.
    pub p: [[f64; 3]; 3],
}

impl Quadratic {
    /// From diagonal weights and the couplings (P_xy, P_xz, P_yz).
    pub fn new(centre: [f64; 3], weight: [f64; 3], coupling: [f64; 3]) -> Self {
        let [xy, xz, yz] = coupling;
        Quadratic {
            centre,
            p: [
                [weight[0], xy, xz],
                [xy, weight[1], yz],
                [xz, yz, weight[2]],
            ],
        }
    }

    /// Whether P is positive definite (Sylvester's criterion): then F is strictly convex.
    pub fn is_positive_definite(&self) -> bool {
        let p = &self.p;
        let m1 = p[0][0];
        let m2 = p[0][0] * p[1][1] - p[0][1] * p[1][0];
        let m3 = p[0][0] * (p[1][1] * p[2][2] - p[1][2] * p[2][1])
            - p[0][1] * (p[1][0] * p[2][2] - p[1][2] * p[2][0])
            + p[0][2] * (p[1][0] * p[2][1] - p[1][1] * p[2][0]);
        m1 > 0.0 && m2 > 0.0 && m3 > 0.0
    }
}

/// One Gaussian source.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Source {
    /// Peak concentration A_j at t = 0.
    pub amplitude: f64,
    /// Centre s_j at t = 0 (m).
    pub centre: [f64; 3],
    /// The c_jk of `exp(-sum_k c_jk (x_k - s_jk)^2)` (1/m^2).
    pub width: [f64; 3],
    /// Drift of the centre (m/s), used by the time-varying kind.
    pub velocity: [f64; 3],
    /// Rate of change of the amplitude (1/s), used by the time-varying kind.
    pub amplitude_rate: f64,
}

/// F, its gradient and its Hessian at one point. Hessian order: xx, xy, xz, yy, yz, zz.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Eval {
    /// F at the point.
    pub f: f64,
    /// Gradient of F (1/m).
    pub grad: [f64; 3],
    /// Hessian of F, upper triangle xx, xy, xz, yy, yz, zz (1/m^2).
    pub hess: [f64; 6],
}

/// Index of (row, column) in the packed symmetric Hessian.
pub const HESS_INDEX: [[usize; 3]; 3] = [[0, 1, 2], [1, 3, 4], [2, 4, 5]];

/// The whole field: its kind, the quadratic, and the Gaussian sources.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Field {
    /// Which formula applies.
    pub kind: FieldKind,
    /// The quadratic field (kind quadratic).
    pub quadratic: Quadratic,
    /// The Gaussian sources (kinds gaussian, time_varying).
    pub sources: Vec<Source>,
}

impl Field {
    /// The paper's 3D field (§5.2): `(x-1)^2 + 2(y-8)^2 + 0.5(z-5)^2`.
    pub fn paper_3d() -> Self {
        Field {
            kind: FieldKind::Quadratic,
            quadratic: Quadratic::new([1.0, 8.0, 5.0], [1.0, 2.0, 0.5], [0.0; 3]),
            sources: paper_planar_sources(),
        }
    }

    /// The paper's planar field (§5.3), two Gaussian sources.
    pub fn paper_planar() -> Self {
        Field {
            kind: FieldKind::Gaussian,
            ..Field::paper_3d()
        }
    }

    /// F, gradient and Hessian at `x` and time `t` (s).
    pub fn eval(&self, x: [f64; 3], t: f64) -> Eval {
        match self.kind {
            FieldKind::Quadratic => {
                let q = &self.quadratic;
                let d = [x[0] - q.centre[0], x[1] - q.centre[1], x[2] - q.centre[2]];
                let mut e = Eval::default();
                for r in 0..3 {
                    let pd: f64 = (0..3).map(|c| q.p[r][c] * d[c]).sum();
                    e.f += d[r] * pd;
                    e.grad[r] = 2.0 * pd;
                    for c in r..3 {
                        e.hess[HESS_INDEX[r][c]] = 2.0 * q.p[r][c];
                    }
                }
                e
            }
            FieldKind::Gaussian => self.gaussian_sum(x, 0.0, false),
            FieldKind::TimeVarying => self.gaussian_sum(x, t, true),
        }
    }

    fn gaussian_sum(&self, x: [f64; 3], t: f64, drifting: bool) -> Eval {
        let mut e = Eval::default();
        for s in &self.sources {
            let (centre, amplitude) = if drifting {
                (
                    [
                        s.centre[0] + s.velocity[0] * t,
                        s.centre[1] + s.velocity[1] * t,
                        s.centre[2] + s.velocity[2] * t,
                    ],
                    s.amplitude + s.amplitude_rate * t,
                )
            } else {
                (s.centre, s.amplitude)
            };
            let d = [x[0] - centre[0], x[1] - centre[1], x[2] - centre[2]];
            let g: f64 = (0..3).map(|k| s.width[k] * d[k] * d[k]).sum();
            // term = -A exp(-g); d term / dx_k = A exp(-g) 2 c_k d_k;
            // d2 term / dx_k dx_l = A exp(-g) (2 c_k delta_kl - 4 c_k c_l d_k d_l).
            let a = amplitude * (-g).exp();
            e.f -= a;
            let u = [
                2.0 * s.width[0] * d[0],
                2.0 * s.width[1] * d[1],
                2.0 * s.width[2] * d[2],
            ];
            for r in 0..3 {
                e.grad[r] += a * u[r];
                for c in r..3 {
                    let diag = if r == c { 2.0 * s.width[r] } else { 0.0 };
                    e.hess[HESS_INDEX[r][c]] += a * (diag - u[r] * u[c]);
                }
            }
        }
        e
    }

    /// The source positions at time `t`: the quadratic's centre, or every Gaussian centre.
    pub fn source_positions(&self, t: f64) -> Vec<[f64; 3]> {
        match self.kind {
            FieldKind::Quadratic => vec![self.quadratic.centre],
            FieldKind::Gaussian => self.sources.iter().map(|s| s.centre).collect(),
            FieldKind::TimeVarying => self
                .sources
                .iter()
                .map(|s| std::array::from_fn(|k| s.centre[k] + s.velocity[k] * t))
                .collect(),
        }
    }
}

/// The two sources of the paper's planar field.
pub fn paper_planar_sources() -> Vec<Source> {
    vec![
        Source {
            amplitude: 1.0,
            centre: [-3.0, 12.0, 0.0],
            width: [0.01, 0.01, 0.0],
            velocity: [0.0; 3],
            amplitude_rate: 0.0,
        },
        Source {
            amplitude: 1.0,
            centre: [17.0, 5.0, 0.0],
            width: [0.02, 0.02, 0.0],
            velocity: [0.0; 3],
            amplitude_rate: 0.0,
        },
    ]
}
