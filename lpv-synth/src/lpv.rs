//! Gridded LPV plants and gridded LPV controllers in the controller-JSON layout that auv.fmu
//! reads (the layout of `reference/hippocampus-lpvtools-controllers.json`).

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::SynthError;
use crate::ss::StateSpace;

/// A quasi-LPV plant that can be frozen at any scheduling point.
pub trait LpvPlant {
    fn scheduling(&self) -> Vec<String>;
    /// Names of the controller inputs (tracking errors), one per plant output.
    fn error_names(&self) -> Vec<String>;
    /// Names of the controller outputs (plant inputs).
    fn input_names(&self) -> Vec<String>;
    fn at(&self, rho: &[f64]) -> Result<StateSpace, SynthError>;
}

/// A rectangular grid; points are enumerated row-major (last axis fastest).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Grid {
    pub axes: Vec<Vec<f64>>,
}

impl Grid {
    pub fn new(axes: Vec<Vec<f64>>) -> Result<Self, SynthError> {
        for (k, a) in axes.iter().enumerate() {
            if a.is_empty() || a.windows(2).any(|w| w[1] <= w[0]) {
                return Err(SynthError::Config(format!(
                    "grid axis {k} must be non-empty and strictly increasing: {a:?}"
                )));
            }
        }
        Ok(Self { axes })
    }

    pub fn len(&self) -> usize {
        self.axes.iter().map(Vec::len).product()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Multi-index of the `k`-th point in row-major order.
    pub fn index(&self, mut k: usize) -> Vec<usize> {
        let mut idx = vec![0; self.axes.len()];
        for d in (0..self.axes.len()).rev() {
            let n = self.axes[d].len();
            idx[d] = k % n;
            k /= n;
        }
        idx
    }

    pub fn point(&self, idx: &[usize]) -> Vec<f64> {
        idx.iter().zip(&self.axes).map(|(&i, a)| a[i]).collect()
    }

    fn flat(&self, idx: &[usize]) -> usize {
        idx.iter()
            .zip(&self.axes)
            .fold(0, |acc, (&i, a)| acc * a.len() + i)
    }
}

/// One grid point of a controller (`x_K' = A x_K + B e`, `y = C x_K + D e`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[allow(non_snake_case)]
pub struct ControllerPoint {
    pub index: Vec<usize>,
    pub A: Vec<Vec<f64>>,
    pub B: Vec<Vec<f64>>,
    pub C: Vec<Vec<f64>>,
    pub D: Vec<Vec<f64>>,
}

/// A gridded continuous-time LPV controller in the shared JSON layout.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct GriddedController {
    pub scheduling: Vec<String>,
    pub grid: Vec<Vec<f64>>,
    pub inputs: Vec<String>,
    pub outputs: Vec<String>,
    pub time: String,
    pub interpolation: String,
    pub points: Vec<ControllerPoint>,
}

pub const INTERPOLATION: &str = "multilinear, clamped at the grid edges";

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| m.row(i).iter().copied().collect())
        .collect()
}

fn from_rows(r: &[Vec<f64>], nr: usize, nc: usize, what: &str) -> Result<DMatrix<f64>, SynthError> {
    if r.len() != nr || r.iter().any(|row| row.len() != nc) {
        return Err(SynthError::Dimension(format!(
            "controller matrix {what} is not {nr}x{nc}"
        )));
    }
    Ok(DMatrix::from_fn(nr, nc, |i, j| r[i][j]))
}

impl GriddedController {
    pub fn from_systems(
        scheduling: Vec<String>,
        grid: &Grid,
        inputs: Vec<String>,
        outputs: Vec<String>,
        systems: &[StateSpace],
    ) -> Self {
        let points = systems
            .iter()
            .enumerate()
            .map(|(k, s)| ControllerPoint {
                index: grid.index(k),
                A: rows(&s.a),
                B: rows(&s.b),
                C: rows(&s.c),
                D: rows(&s.d),
            })
            .collect();
        Self {
            scheduling,
            grid: grid.axes.clone(),
            inputs,
            outputs,
            time: "continuous".into(),
            interpolation: INTERPOLATION.into(),
            points,
        }
    }

    pub fn grid(&self) -> Result<Grid, SynthError> {
        Grid::new(self.grid.clone())
    }

    /// The state-space system stored at grid point `k` (row-major position).
    pub fn system(&self, k: usize) -> Result<StateSpace, SynthError> {
        let p = self
            .points
            .get(k)
            .ok_or_else(|| SynthError::Dimension(format!("no controller point {k}")))?;
        let n = p.A.len();
        let ni = self.inputs.len();
        let no = self.outputs.len();
        StateSpace::new(
            from_rows(&p.A, n, n, "A")?,
            from_rows(&p.B, n, ni, "B")?,
            from_rows(&p.C, no, n, "C")?,
            from_rows(&p.D, no, ni, "D")?,
        )
    }

    /// Multilinear entry-wise interpolation, clamped at the grid edges (the rule the FMU runtime
    /// applies). Meaningful because all points share one controller state basis.
    pub fn interpolate(&self, rho: &[f64]) -> Result<StateSpace, SynthError> {
        let grid = self.grid()?;
        if rho.len() != grid.axes.len() {
            return Err(SynthError::Dimension(format!(
                "{} scheduling values for {} axes",
                rho.len(),
                grid.axes.len()
            )));
        }
        if self.points.len() != grid.len() {
            return Err(SynthError::Dimension(
                "controller point count != grid size".into(),
            ));
        }
        // Per axis: lower cell index and weight of the upper node.
        let mut cells = Vec::with_capacity(rho.len());
        for (a, &x) in grid.axes.iter().zip(rho) {
            if a.len() == 1 {
                cells.push((0usize, 0.0));
                continue;
            }
            let x = x.clamp(a[0], a[a.len() - 1]);
            let mut i = a.partition_point(|&v| v <= x).saturating_sub(1);
            i = i.min(a.len() - 2);
            let t = (x - a[i]) / (a[i + 1] - a[i]);
            cells.push((i, t));
        }
        let mut acc: Option<StateSpace> = None;
        for corner in 0..(1usize << rho.len()) {
            let mut w = 1.0;
            let mut idx = Vec::with_capacity(rho.len());
            for (d, &(i, t)) in cells.iter().enumerate() {
                let up = (corner >> d) & 1 == 1;
                if grid.axes[d].len() == 1 {
                    if up {
                        w = 0.0;
                    }
                    idx.push(0);
                    continue;
                }
                w *= if up { t } else { 1.0 - t };
                idx.push(if up { i + 1 } else { i });
            }
            if w == 0.0 {
                continue;
            }
            let s = self.system(grid.flat(&idx))?;
            acc = Some(match acc {
                None => StateSpace {
                    a: s.a * w,
                    b: s.b * w,
                    c: s.c * w,
                    d: s.d * w,
                },
                Some(mut a) => {
                    a.a += s.a * w;
                    a.b += s.b * w;
                    a.c += s.c * w;
                    a.d += s.d * w;
                    a
                }
            });
        }
        acc.ok_or_else(|| SynthError::Numerical("interpolation produced no weight".into()))
    }
}
