//! The controller-file layout (that of `controllers/reference/hippocampus-lpvtools-controllers.json`
//! and of what `shoal synthesize` writes) and its reader.
//!
//! A gridded controller object:
//!
//! ```json
//! { "scheduling": ["theta", "p", "q", "r"], "grid": [[-1, 1], [-1, 1], [-1, 1], [-1, 1]],
//!   "inputs": [...], "outputs": [...], "time": "continuous",
//!   "interpolation": "multilinear, clamped at the grid edges",
//!   "points": [ { "index": [0,0,0,0], "A": [[..]], "B": [[..]], "C": [[..]], "D": [[..]] }, ... ] }
//! ```
//!
//! Points are row-major over the grid axes (last axis fastest); matrices are row-major nested
//! arrays; `x_K' = A x_K + B e`, `y = C x_K + D e`. A controller without states has `"A": []`,
//! `"B": []` and `"C": []` (or `p` empty rows). An outer controller may add `"frame": "body"` and
//! `"handle"` (metres). The planar unicycle's controller ([`PlanarController`]) is the discrete
//! affine law `K0 + rho K1`.
//!
//! Reading is two steps: serde into the file types ([`GriddedController`], [`PlanarController`]),
//! whose type errors carry the JSON path (serde_path_to_error), then validation into the
//! in-memory systems ([`GriddedLpv`], [`PlanarLpv`]), whose errors name the path too.

use nalgebra::DMatrix;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::{Error, Grid, StateSpace};

/// The interpolation rule a gridded controller file declares (the only one there is,
/// [`Grid::weights`]).
pub const INTERPOLATION: &str = "multilinear, clamped at the grid edges";

fn continuous() -> String {
    "continuous".into()
}

fn interpolation() -> String {
    INTERPOLATION.into()
}

/// Deserialises `v` as a `T`, an error naming the JSON path below `name` and what was found.
pub fn from_value<T: DeserializeOwned>(name: &str, v: &Value) -> Result<T, Error> {
    serde_path_to_error::deserialize(v).map_err(|e| {
        let path = join(name, &e.path().to_string());
        Error::field(path, e.into_inner().to_string())
    })
}

/// Parses a controller file and deserialises its member `key` (the whole document if None).
pub fn from_str_key<T: DeserializeOwned>(text: &str, key: Option<&str>) -> Result<T, Error> {
    let doc: Value =
        serde_json::from_str(text).map_err(|e| Error::field("<document>", e.to_string()))?;
    match key {
        Some(k) => {
            let v = doc
                .get(k)
                .ok_or_else(|| Error::field(k, "no such key in the controller file"))?;
            from_value(k, v)
        }
        None => from_value("<document>", &doc),
    }
}

fn join(name: &str, path: &str) -> String {
    match path {
        "" | "." => name.to_string(),
        p if p.starts_with('[') => format!("{name}{p}"),
        p => format!("{name}.{p}"),
    }
}

/// One grid point of a gridded controller file.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[allow(non_snake_case)]
pub struct ControllerPoint {
    /// Multi-index of the point; optional, checked against the row-major position if present.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub index: Option<Vec<usize>>,
    /// State matrix rows (`n x n`).
    pub A: Vec<Vec<f64>>,
    /// Input matrix rows (`n x m`).
    pub B: Vec<Vec<f64>>,
    /// Output matrix rows (`p x n`).
    pub C: Vec<Vec<f64>>,
    /// Feedthrough rows (`p x m`).
    pub D: Vec<Vec<f64>>,
}

/// A gridded continuous-time LPV controller as stored in a file (layout in the module docs).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct GriddedController {
    /// Names of the scheduling variables, one per grid axis.
    pub scheduling: Vec<String>,
    /// Grid values of each axis, strictly increasing.
    pub grid: Vec<Vec<f64>>,
    /// Names of the controller inputs (tracking errors).
    pub inputs: Vec<String>,
    /// Names of the controller outputs (plant inputs).
    pub outputs: Vec<String>,
    /// Time domain; only `"continuous"` is defined (the default).
    #[serde(default = "continuous")]
    pub time: String,
    /// The interpolation rule; only [`INTERPOLATION`] is defined (the default).
    #[serde(default = "interpolation")]
    pub interpolation: String,
    /// The systems at the grid points, row-major.
    pub points: Vec<ControllerPoint>,
    /// Frame of an outer controller: `"world"` (default) or `"body"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frame: Option<String>,
    /// Handle-point distance ahead of the centre of a body-frame outer controller [m].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub handle: Option<f64>,
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| m.row(i).iter().copied().collect())
        .collect()
}

/// Reads nested rows as a `nr x nc` matrix; `nc == 0` also accepts `[]`. Errors name `path`.
fn matrix(
    r: &[Vec<f64>],
    nr: usize,
    nc: usize,
    path: &str,
    at: &str,
) -> Result<DMatrix<f64>, Error> {
    if nc == 0 && r.is_empty() {
        return Ok(DMatrix::zeros(nr, 0));
    }
    if r.len() != nr {
        return Err(Error::field(
            path,
            format!("has {} rows, expected {nr}x{nc}{at}", r.len()),
        ));
    }
    for (i, row) in r.iter().enumerate() {
        if row.len() != nc {
            return Err(Error::field(
                format!("{path}[{i}]"),
                format!("has {} entries, expected {nc} ({nr}x{nc}){at}", row.len()),
            ));
        }
        if let Some(j) = row.iter().position(|v| !v.is_finite()) {
            return Err(Error::field(
                format!("{path}[{i}][{j}]"),
                format!("= {}, not a finite number{at}", row[j]),
            ));
        }
    }
    Ok(DMatrix::from_fn(nr, nc, |i, j| r[i][j]))
}

impl GriddedController {
    /// The file form of `systems` (one per grid point, row-major), declaring the continuous time
    /// domain and [`INTERPOLATION`].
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
                index: Some(grid.multi_index(k)),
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
            time: continuous(),
            interpolation: interpolation(),
            points,
            frame: None,
            handle: None,
        }
    }

    /// The scheduling grid (named axes), validated.
    pub fn grid(&self) -> Result<Grid, Error> {
        Grid::named(self.scheduling.clone(), self.grid.clone())
    }

    /// Deserialises a controller object, errors naming the path below `name`.
    pub fn from_json(name: &str, v: &Value) -> Result<Self, Error> {
        from_value(name, v)
    }

    /// Validates the controller (grid, time domain, point count and order, matrix sizes) into
    /// its in-memory form; errors name the path below `name` (`inner.points[3].A[2]`).
    pub fn validate(&self, name: &str) -> Result<GriddedLpv, Error> {
        let at = |p: &str| join(name, p);
        let prefix = |e: Error| match e {
            Error::Field { path, message } => Error::field(at(&path), message),
            other => other,
        };
        let grid = Grid::named(self.scheduling.clone(), self.grid.clone()).map_err(prefix)?;
        if self.time != "continuous" {
            return Err(Error::field(
                at("time"),
                format!(
                    "= {:?}: only continuous-time gridded controllers are defined",
                    self.time
                ),
            ));
        }
        if self.interpolation != INTERPOLATION {
            return Err(Error::field(
                at("interpolation"),
                format!(
                    "= {:?}: the only rule defined is {INTERPOLATION:?}",
                    self.interpolation
                ),
            ));
        }
        if self.points.len() != grid.len() {
            return Err(Error::field(
                at("points"),
                format!(
                    "has {} points but the axes span {} (= {:?})",
                    self.points.len(),
                    grid.len(),
                    grid.axes.iter().map(Vec::len).collect::<Vec<_>>()
                ),
            ));
        }
        let (m, p) = (self.inputs.len(), self.outputs.len());
        // The state dimension is that of the first point; every other point must agree.
        let n = self.points.first().map_or(0, |pt| pt.A.len());
        let mut points = Vec::with_capacity(self.points.len());
        for (flat, pt) in self.points.iter().enumerate() {
            let here = format!(" at grid point {}", grid.label(flat));
            if let Some(idx) = &pt.index {
                let expected = grid.multi_index(flat);
                if *idx != expected {
                    return Err(Error::field(
                        at(&format!("points[{flat}].index")),
                        format!("= {idx:?}, but row-major order puts {expected:?} there"),
                    ));
                }
            }
            let mat = |r: &[Vec<f64>], nr, nc, which: &str| {
                matrix(r, nr, nc, &at(&format!("points[{flat}].{which}")), &here)
            };
            points.push(StateSpace {
                a: mat(&pt.A, n, n, "A")?,
                b: mat(&pt.B, n, m, "B")?,
                c: mat(&pt.C, p, n, "C")?,
                d: mat(&pt.D, p, m, "D")?,
            });
        }
        Ok(GriddedLpv {
            name: name.to_string(),
            grid,
            inputs: self.inputs.clone(),
            outputs: self.outputs.clone(),
            n,
            m,
            p,
            points,
        })
    }

    /// The system stored at grid point `k` (row-major position).
    pub fn system(&self, k: usize) -> Result<StateSpace, Error> {
        let name = format!("points[{k}]");
        let pt = self.points.get(k).ok_or_else(|| {
            Error::field(
                &name,
                format!("no such point ({} points)", self.points.len()),
            )
        })?;
        let (n, m, p) = (pt.A.len(), self.inputs.len(), self.outputs.len());
        StateSpace::new(
            matrix(&pt.A, n, n, &format!("{name}.A"), "")?,
            matrix(&pt.B, n, m, &format!("{name}.B"), "")?,
            matrix(&pt.C, p, n, &format!("{name}.C"), "")?,
            matrix(&pt.D, p, m, &format!("{name}.D"), "")?,
        )
    }

    /// The controller blended at `rho` by the interpolation rule ([`GriddedLpv::interpolate`]).
    pub fn interpolate(&self, rho: &[f64]) -> Result<StateSpace, Error> {
        self.validate("controller")?.interpolate(rho)
    }
}

/// A validated gridded continuous-time LPV controller: the grid and one system per grid point,
/// all of `n` states, `m` inputs, `p` outputs, in one state basis.
#[derive(Debug, Clone, PartialEq)]
pub struct GriddedLpv {
    /// Name (file key) of the controller, for messages.
    pub name: String,
    /// The scheduling grid.
    pub grid: Grid,
    /// Names of the inputs.
    pub inputs: Vec<String>,
    /// Names of the outputs.
    pub outputs: Vec<String>,
    /// Number of states.
    pub n: usize,
    /// Number of inputs.
    pub m: usize,
    /// Number of outputs.
    pub p: usize,
    /// The systems at the grid points, row-major.
    pub points: Vec<StateSpace>,
}

impl GriddedLpv {
    /// Reads and validates the controller object `v`, errors naming the path below `name`.
    pub fn from_json(name: &str, v: &Value) -> Result<Self, Error> {
        GriddedController::from_json(name, v)?.validate(name)
    }

    /// Reads and validates member `key` of a controller file (the whole document if None).
    pub fn from_json_str(text: &str, key: Option<&str>) -> Result<Self, Error> {
        let name = key.unwrap_or("<document>");
        from_str_key::<GriddedController>(text, key)?.validate(name)
    }

    /// The multilinear blend of the matrices at `rho` by the interpolation rule
    /// ([`Grid::weights`]). Meaningful because all points share one state basis.
    pub fn interpolate(&self, rho: &[f64]) -> Result<StateSpace, Error> {
        let w = self.grid.weights_at(rho)?;
        let mut out = StateSpace::zeros(self.n, self.m, self.p);
        for (i, wi) in w {
            let s = &self.points[i];
            out.a += &s.a * wi;
            out.b += &s.b * wi;
            out.c += &s.c * wi;
            out.d += &s.d * wi;
        }
        Ok(out)
    }
}

/// The planar unicycle's discrete-time affine LPV controller `K(rho) = K0 + rho K1` as stored in
/// a file (key `planar_unicycle`): `x+ = A x + B e`, `y = C x + D e`, sampled at `Ts`, with two
/// inputs (body-frame handle-point errors) and two outputs (force, torque).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct PlanarController {
    /// Where the numbers come from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub about: Option<String>,
    /// Sample period [s].
    #[serde(rename = "Ts")]
    pub ts: f64,
    /// Handle-point distance ahead of the axle of the design plant [m].
    pub d: f64,
    /// Mass of the design plant [kg].
    pub m: f64,
    /// Yaw inertia of the design plant [kg m^2].
    #[serde(rename = "Iz")]
    pub iz: f64,
    /// `A` of K0 (`n x n`).
    #[serde(rename = "Ak0")]
    pub ak0: Vec<Vec<f64>>,
    /// `A` of K1.
    #[serde(rename = "Ak1")]
    pub ak1: Vec<Vec<f64>>,
    /// `B` of K0 (`n x 2`).
    #[serde(rename = "Bk0")]
    pub bk0: Vec<Vec<f64>>,
    /// `B` of K1.
    #[serde(rename = "Bk1")]
    pub bk1: Vec<Vec<f64>>,
    /// `C` of K0 (`2 x n`).
    #[serde(rename = "Ck0")]
    pub ck0: Vec<Vec<f64>>,
    /// `C` of K1.
    #[serde(rename = "Ck1")]
    pub ck1: Vec<Vec<f64>>,
    /// `D` of K0 (`2 x 2`).
    #[serde(rename = "Dk0")]
    pub dk0: Vec<Vec<f64>>,
    /// `D` of K1.
    #[serde(rename = "Dk1")]
    pub dk1: Vec<Vec<f64>>,
}

impl PlanarController {
    /// The file form of `K0 + rho K1` (`[A, B, C, D]` each).
    pub fn from_matrices(
        about: Option<String>,
        ts: f64,
        (d, m, iz): (f64, f64, f64),
        k0: &[DMatrix<f64>; 4],
        k1: &[DMatrix<f64>; 4],
    ) -> Self {
        Self {
            about,
            ts,
            d,
            m,
            iz,
            ak0: rows(&k0[0]),
            ak1: rows(&k1[0]),
            bk0: rows(&k0[1]),
            bk1: rows(&k1[1]),
            ck0: rows(&k0[2]),
            ck1: rows(&k1[2]),
            dk0: rows(&k0[3]),
            dk1: rows(&k1[3]),
        }
    }

    /// Validates sizes and constants into the runnable form; errors name the path below `name`.
    pub fn validate(&self, name: &str) -> Result<PlanarLpv, Error> {
        let at = |p: &str| join(name, p);
        for (key, x) in [
            ("Ts", self.ts),
            ("d", self.d),
            ("m", self.m),
            ("Iz", self.iz),
        ] {
            if !(x.is_finite() && x > 0.0) {
                return Err(Error::field(
                    at(key),
                    format!("= {x}: must be > 0 and finite"),
                ));
            }
        }
        let n = self.ak0.len();
        let mat = |r: &[Vec<f64>], key: &str, nr, nc| matrix(r, nr, nc, &at(key), "");
        let k0 = [
            mat(&self.ak0, "Ak0", n, n)?,
            mat(&self.bk0, "Bk0", n, 2)?,
            mat(&self.ck0, "Ck0", 2, n)?,
            mat(&self.dk0, "Dk0", 2, 2)?,
        ];
        let k1 = [
            mat(&self.ak1, "Ak1", n, n)?,
            mat(&self.bk1, "Bk1", n, 2)?,
            mat(&self.ck1, "Ck1", 2, n)?,
            mat(&self.dk1, "Dk1", 2, 2)?,
        ];
        Ok(PlanarLpv {
            ts: self.ts,
            d: self.d,
            m: self.m,
            iz: self.iz,
            n,
            k0,
            k1,
        })
    }
}

/// A validated planar controller `K(rho) = K0 + rho K1`, ready to run.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarLpv {
    /// Sample period [s].
    pub ts: f64,
    /// Handle-point distance ahead of the axle of the design plant [m].
    pub d: f64,
    /// Mass of the design plant [kg].
    pub m: f64,
    /// Yaw inertia of the design plant [kg m^2].
    pub iz: f64,
    /// Number of controller states.
    pub n: usize,
    /// `[A, B, C, D]` of K0.
    pub k0: [DMatrix<f64>; 4],
    /// `[A, B, C, D]` of K1.
    pub k1: [DMatrix<f64>; 4],
}

impl PlanarLpv {
    /// Reads and validates member `key` of a controller file.
    pub fn from_json_str(text: &str, key: &str) -> Result<Self, Error> {
        from_str_key::<PlanarController>(text, Some(key))?.validate(key)
    }

    /// Reads and validates the controller object `v`, errors naming the path below `name`.
    pub fn from_json(name: &str, v: &Value) -> Result<Self, Error> {
        from_value::<PlanarController>(name, v)?.validate(name)
    }

    /// One update of the affine law: `y = (C0 + rho C1) x + (D0 + rho D1) e`, then
    /// `x <- (A0 + rho A1) x + (B0 + rho B1) e`.
    pub fn step(&self, x: &mut [f64], rho: f64, e: &[f64; 2]) -> [f64; 2] {
        let n = self.n;
        let [a0, b0, c0, d0] = &self.k0;
        let [a1, b1, c1, d1] = &self.k1;
        let mut y = [0.0; 2];
        for (i, yi) in y.iter_mut().enumerate() {
            let mut acc = 0.0;
            for j in 0..n {
                acc += (c0[(i, j)] + rho * c1[(i, j)]) * x[j];
            }
            for j in 0..2 {
                acc += (d0[(i, j)] + rho * d1[(i, j)]) * e[j];
            }
            *yi = acc;
        }
        let old = x.to_vec();
        for (i, xi) in x.iter_mut().enumerate() {
            let mut acc = 0.0;
            for j in 0..n {
                acc += (a0[(i, j)] + rho * a1[(i, j)]) * old[j];
            }
            for j in 0..2 {
                acc += (b0[(i, j)] + rho * b1[(i, j)]) * e[j];
            }
            *xi = acc;
        }
        y
    }
}
