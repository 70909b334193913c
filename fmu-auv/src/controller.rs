//! Gridded LPV controllers: the JSON layout, multilinear interpolation and the discretisation.
//!
//! # Layout (that of `reference/hippocampus-lpvtools-controllers.json`)
//!
//! ```json
//! { "scheduling": ["theta", "p", "q", "r"], "grid": [[-1, 1], [-1, 1], [-1, 1], [-1, 1]],
//!   "inputs": [...], "outputs": [...], "time": "continuous",
//!   "points": [ { "index": [0,0,0,0], "A": [[..]], "B": [[..]], "C": [[..]], "D": [[..]] }, ... ] }
//! ```
//!
//! Points are row-major over the grid axes (last axis fastest); matrices are row-major nested
//! arrays; `x_K' = A x_K + B e`, `y = C x_K + D e`. A controller without states has `"A": []`,
//! `"B": []` and `"C": []` (or `p` empty rows).
//!
//! # Discretisation: exact ZOH per grid point, then interpolation
//!
//! At load time every grid point is discretised exactly for a held input,
//! `[Ad Bd; 0 I] = expm([A B; 0 0] h)`; at run time the discrete matrices (Ad, Bd, C, D) are
//! blended multilinearly. Why:
//! - *exact*: at a grid point (and for a frozen rho there, or a one-point grid) the runtime
//!   reproduces the continuous controller at the sample instants to rounding for a held input;
//!   the tests check this to 1e-12 against closed-form responses.
//! - *stable for fast poles*: a pole lambda maps to exp(lambda h), inside the unit circle for
//!   every Re(lambda) < 0, whatever h: a pole at -2000 rad/s at h = 1 ms becomes 0.135 (forward
//!   Euler would give -1, the edge of instability; Tustin would be stable but not exact). Between
//!   grid points the blend is a convex combination of Schur-stable matrices; that is not stable by
//!   construction for every grid, so [`DiscreteLpv::spectral_radius_at_points`] and
//!   [`DiscreteLpv::spectral_radius_at_cell_centres`] report the check made at load time (a user
//!   can refuse a controller on it). As the grid is refined the blend tends to the exact ZOH of
//!   the blended continuous system.
//! - *cheap*: a matrix exponential of the interpolated 15x15 system per 1 ms update costs about
//!   15 us, i.e. 15 ms per simulated second of the inner loop alone, 15 times the performance
//!   budget; blending precomputed matrices costs 2^d axpys of (n+p)(n+m) entries.

use std::sync::Arc;

use nalgebra::DMatrix;
use serde_json::Value;

use crate::AuvError;

/// Grid axes of a gridded LPV object, with the row-major flattening of points.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    pub names: Vec<String>,
    pub axes: Vec<Vec<f64>>,
    strides: Vec<usize>,
}

impl Grid {
    pub fn new(
        controller: &str,
        names: Vec<String>,
        axes: Vec<Vec<f64>>,
    ) -> Result<Self, AuvError> {
        let err = |message: String| AuvError::Grid {
            controller: controller.to_string(),
            message,
        };
        if names.len() != axes.len() {
            return Err(err(format!(
                "has {} scheduling names but {} axes",
                names.len(),
                axes.len()
            )));
        }
        for (k, axis) in axes.iter().enumerate() {
            if axis.is_empty() {
                return Err(err(format!("axis {} ({}) is empty", k, names[k])));
            }
            if axis.iter().any(|v| !v.is_finite()) {
                return Err(err(format!(
                    "axis {} ({}) has a non-finite value",
                    k, names[k]
                )));
            }
            if axis.windows(2).any(|w| w[1] <= w[0]) {
                return Err(err(format!(
                    "axis {} ({}) is not strictly increasing: {:?}",
                    k, names[k], axis
                )));
            }
        }
        let mut strides = vec![1; axes.len()];
        for k in (0..axes.len().saturating_sub(1)).rev() {
            strides[k] = strides[k + 1] * axes[k + 1].len();
        }
        Ok(Self {
            names,
            axes,
            strides,
        })
    }

    pub fn dims(&self) -> usize {
        self.axes.len()
    }

    /// Number of grid points.
    pub fn len(&self) -> usize {
        self.axes.iter().map(Vec::len).product()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Multi-index of a flat (row-major) point index.
    pub fn multi_index(&self, flat: usize) -> Vec<usize> {
        self.strides
            .iter()
            .zip(&self.axes)
            .map(|(s, a)| (flat / s) % a.len())
            .collect()
    }

    /// Coordinates of a flat point index.
    pub fn coordinates(&self, flat: usize) -> Vec<f64> {
        self.multi_index(flat)
            .iter()
            .zip(&self.axes)
            .map(|(&i, a)| a[i])
            .collect()
    }

    /// Human-readable name of a point for error messages: `#17 [1,0,0,1] (theta=1, p=-1, ...)`.
    pub fn label(&self, flat: usize) -> String {
        let idx = self.multi_index(flat);
        let coords: Vec<String> = self
            .names
            .iter()
            .zip(self.coordinates(flat))
            .map(|(n, v)| format!("{n}={v}"))
            .collect();
        format!("#{flat} {:?} ({})", idx, coords.join(", "))
    }

    /// Multilinear interpolation weights at `rho`, clamped to the grid box: appends
    /// (flat index, weight) for every corner of the enclosing cell whose weight is non-zero. At a
    /// grid point this is exactly one corner with weight 1.0, so interpolation is exact there.
    pub fn weights(&self, rho: &[f64], out: &mut Vec<(usize, f64)>, tmp: &mut Vec<(usize, f64)>) {
        debug_assert_eq!(rho.len(), self.dims());
        out.clear();
        out.push((0, 1.0));
        for (k, axis) in self.axes.iter().enumerate() {
            let (i0, t) = cell(axis, rho[k]);
            let s = self.strides[k];
            tmp.clear();
            for &(idx, w) in out.iter() {
                if t < 1.0 {
                    tmp.push((idx + i0 * s, w * (1.0 - t)));
                }
                if t > 0.0 {
                    tmp.push((idx + (i0 + 1) * s, w * t));
                }
            }
            std::mem::swap(out, tmp);
        }
    }
}

/// Cell index and fraction along one axis, clamped. `t` is exactly 0 at `axis[i0]` and exactly 1
/// at the last grid value, so grid points hit one corner only.
fn cell(axis: &[f64], x: f64) -> (usize, f64) {
    let n = axis.len();
    // NaN scheduling (a diverged plant) clamps to the first point rather than poisoning indices.
    if n == 1 || x.is_nan() || x <= axis[0] {
        return (0, 0.0);
    }
    if x >= axis[n - 1] {
        return (n - 2, 1.0);
    }
    // Grids are short (<= a few dozen points): a linear scan beats a binary search here.
    let mut i = 0;
    while axis[i + 1] <= x {
        i += 1;
    }
    if x == axis[i] {
        return (i, 0.0);
    }
    (i, (x - axis[i]) / (axis[i + 1] - axis[i]))
}

/// One grid point of a continuous-time controller.
#[derive(Debug, Clone, PartialEq)]
pub struct PointSystem {
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    pub c: DMatrix<f64>,
    pub d: DMatrix<f64>,
}

/// A gridded continuous-time LPV controller as read from JSON, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct GriddedLpv {
    pub name: String,
    pub grid: Grid,
    pub inputs: Vec<String>,
    pub outputs: Vec<String>,
    /// States, inputs, outputs.
    pub n: usize,
    pub m: usize,
    pub p: usize,
    pub points: Vec<PointSystem>,
}

fn json_err(context: &str, message: impl Into<String>) -> AuvError {
    AuvError::Json {
        context: context.to_string(),
        message: message.into(),
    }
}

fn strings(v: &Value, context: &str, key: &str) -> Result<Vec<String>, AuvError> {
    let arr = v
        .get(key)
        .and_then(Value::as_array)
        .ok_or_else(|| json_err(context, format!("missing array `{key}`")))?;
    arr.iter()
        .map(|s| {
            s.as_str()
                .map(str::to_string)
                .ok_or_else(|| json_err(context, format!("`{key}` must hold strings")))
        })
        .collect()
}

/// Parses a nested row-major array as a `rows x cols` matrix, naming matrix and point on error.
/// `rows == 0` accepts `[]`; `cols == 0` accepts `rows` empty rows or `[]`.
fn matrix(
    v: Option<&Value>,
    controller: &str,
    name: &'static str,
    point: &dyn Fn() -> String,
    rows: usize,
    cols: usize,
) -> Result<DMatrix<f64>, AuvError> {
    let dim_err = |found: String| AuvError::Dimension {
        controller: controller.to_string(),
        matrix: name,
        point: point(),
        expected_rows: rows,
        expected_cols: cols,
        found,
    };
    let arr = v
        .and_then(Value::as_array)
        .ok_or_else(|| dim_err("no array".into()))?;
    if cols == 0 && arr.is_empty() {
        return Ok(DMatrix::zeros(rows, 0));
    }
    if arr.len() != rows {
        return Err(dim_err(format!("{} rows", arr.len())));
    }
    let mut out = DMatrix::zeros(rows, cols);
    for (i, row) in arr.iter().enumerate() {
        let row = row
            .as_array()
            .ok_or_else(|| dim_err(format!("row {i} is not an array")))?;
        if row.len() != cols {
            return Err(dim_err(format!("row {i} has {} entries", row.len())));
        }
        for (j, x) in row.iter().enumerate() {
            let value = x.as_f64().unwrap_or(f64::NAN);
            if !value.is_finite() {
                return Err(AuvError::NonFinite {
                    controller: controller.to_string(),
                    matrix: name,
                    point: point(),
                    row: i,
                    col: j,
                    value,
                });
            }
            out[(i, j)] = value;
        }
    }
    Ok(out)
}

impl GriddedLpv {
    /// Reads `key` (e.g. "inner") of a controller file, or the whole document if `key` is None.
    pub fn from_json_str(text: &str, key: Option<&str>) -> Result<Self, AuvError> {
        let doc: Value = serde_json::from_str(text)
            .map_err(|e| json_err(key.unwrap_or("<document>"), e.to_string()))?;
        match key {
            Some(k) => {
                let v = doc
                    .get(k)
                    .ok_or_else(|| json_err(k, "no such key in the controller file"))?;
                Self::from_json(k, v)
            }
            None => Self::from_json("<document>", &doc),
        }
    }

    /// Validates and reads one controller object (layout in the module docs).
    pub fn from_json(name: &str, v: &Value) -> Result<Self, AuvError> {
        let names = strings(v, name, "scheduling")?;
        let axes_v = v
            .get("grid")
            .and_then(Value::as_array)
            .ok_or_else(|| json_err(name, "missing array `grid`"))?;
        let mut axes = Vec::with_capacity(axes_v.len());
        for (k, a) in axes_v.iter().enumerate() {
            let a = a
                .as_array()
                .ok_or_else(|| json_err(name, format!("grid axis {k} is not an array")))?;
            axes.push(a.iter().map(|x| x.as_f64().unwrap_or(f64::NAN)).collect());
        }
        let grid = Grid::new(name, names, axes)?;
        let inputs = strings(v, name, "inputs")?;
        let outputs = strings(v, name, "outputs")?;
        let time = v
            .get("time")
            .and_then(Value::as_str)
            .unwrap_or("continuous");
        if time != "continuous" {
            return Err(json_err(
                name,
                format!(
                    "`time` = {time:?}: only continuous-time gridded controllers are supported"
                ),
            ));
        }
        let pts = v
            .get("points")
            .and_then(Value::as_array)
            .ok_or_else(|| json_err(name, "missing array `points`"))?;
        if pts.len() != grid.len() {
            return Err(AuvError::Grid {
                controller: name.to_string(),
                message: format!(
                    "has {} points but the axes span {} (= {:?})",
                    pts.len(),
                    grid.len(),
                    grid.axes.iter().map(Vec::len).collect::<Vec<_>>()
                ),
            });
        }
        let (m, p) = (inputs.len(), outputs.len());
        // The state dimension is that of the first point; every other point must agree.
        let n = pts
            .first()
            .and_then(|pt| pt.get("A"))
            .and_then(Value::as_array)
            .map_or(0, Vec::len);
        let mut points = Vec::with_capacity(pts.len());
        for (flat, pt) in pts.iter().enumerate() {
            let label = || grid.label(flat);
            if let Some(idx) = pt.get("index") {
                let expected = grid.multi_index(flat);
                let found: Option<Vec<usize>> = idx.as_array().map(|a| {
                    a.iter()
                        .filter_map(|x| x.as_u64().map(|u| u as usize))
                        .collect()
                });
                if found.as_ref() != Some(&expected) {
                    return Err(AuvError::Grid {
                        controller: name.to_string(),
                        message: format!(
                            "point {} carries index {idx}, but row-major order puts {:?} there",
                            flat, expected
                        ),
                    });
                }
            }
            points.push(PointSystem {
                a: matrix(pt.get("A"), name, "A", &label, n, n)?,
                b: matrix(pt.get("B"), name, "B", &label, n, m)?,
                c: matrix(pt.get("C"), name, "C", &label, p, n)?,
                d: matrix(pt.get("D"), name, "D", &label, p, m)?,
            });
        }
        Ok(Self {
            name: name.to_string(),
            grid,
            inputs,
            outputs,
            n,
            m,
            p,
            points,
        })
    }

    /// The multilinear blend of the continuous-time matrices at `rho` (analysis and tests; the
    /// runtime blends the discretised matrices instead, see the module docs).
    pub fn interpolate(&self, rho: &[f64]) -> PointSystem {
        let (mut w, mut tmp) = (Vec::new(), Vec::new());
        self.grid.weights(rho, &mut w, &mut tmp);
        let mut out = PointSystem {
            a: DMatrix::zeros(self.n, self.n),
            b: DMatrix::zeros(self.n, self.m),
            c: DMatrix::zeros(self.p, self.n),
            d: DMatrix::zeros(self.p, self.m),
        };
        for (i, wi) in w {
            let s = &self.points[i];
            out.a += &s.a * wi;
            out.b += &s.b * wi;
            out.c += &s.c * wi;
            out.d += &s.d * wi;
        }
        out
    }

    /// Exact zero-order-hold discretisation of every grid point at `period`.
    pub fn discretize(&self, period: f64) -> Result<DiscreteLpv, AuvError> {
        if !(period > 0.0 && period.is_finite()) {
            return Err(AuvError::Parameter {
                name: format!("{} period", self.name),
                value: period,
                message: "must be > 0 and finite".into(),
            });
        }
        let (n, m, p) = (self.n, self.m, self.p);
        let stride = padded_rows(n + p);
        let mut packed = Vec::with_capacity(stride * (n + m) * self.points.len());
        for (flat, s) in self.points.iter().enumerate() {
            let (ad, bd) = zoh(&s.a, &s.b, period);
            let check_finite = |mat: &DMatrix<f64>, which: &'static str| -> Result<(), AuvError> {
                if let Some((k, v)) = mat.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                    return Err(AuvError::NonFinite {
                        controller: self.name.clone(),
                        matrix: which,
                        point: self.grid.label(flat),
                        row: k % mat.nrows().max(1),
                        col: k / mat.nrows().max(1),
                        value: *v,
                    });
                }
                Ok(())
            };
            check_finite(&ad, "Ad = expm(A h)")?;
            check_finite(&bd, "Bd")?;
            // Column-major [Ad Bd; C D]: column j of the block is contiguous, so the update is
            // a sequence of axpys `out += z_j * column_j` that vectorise without reassociation.
            let pad = stride - (n + p);
            for j in 0..n {
                packed.extend((0..n).map(|i| ad[(i, j)]));
                packed.extend((0..p).map(|i| s.c[(i, j)]));
                packed.extend(std::iter::repeat_n(0.0, pad));
            }
            for j in 0..m {
                packed.extend((0..n).map(|i| bd[(i, j)]));
                packed.extend((0..p).map(|i| s.d[(i, j)]));
                packed.extend(std::iter::repeat_n(0.0, pad));
            }
        }
        let mut d = DiscreteLpv {
            name: self.name.clone(),
            grid: self.grid.clone(),
            n,
            m,
            p,
            period,
            stride,
            packed,
            anti_windup: Vec::new(),
            radius_points: 0.0,
            radius_centres: 0.0,
        };
        d.radius_points = (0..self.points.len())
            .map(|i| d.spectral_radius(&[(i, 1.0)]))
            .fold(0.0, f64::max);
        d.radius_centres = d.cell_centre_radius();
        Ok(d)
    }
}

/// `[Ad Bd; 0 I] = expm([A B; 0 0] h)`: the exact discretisation for an input held over h.
pub fn zoh(a: &DMatrix<f64>, b: &DMatrix<f64>, h: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let (n, m) = (a.nrows(), b.ncols());
    if n == 0 {
        return (DMatrix::zeros(0, 0), DMatrix::zeros(0, m));
    }
    let mut aug = DMatrix::zeros(n + m, n + m);
    aug.view_mut((0, 0), (n, n)).copy_from(&(a * h));
    aug.view_mut((0, n), (n, m)).copy_from(&(b * h));
    let e = aug.exp();
    (
        e.view((0, 0), (n, n)).into_owned(),
        e.view((0, n), (n, m)).into_owned(),
    )
}

/// A gridded controller discretised for one update period, ready to run. Immutable and shared
/// (`Arc`) between instances; the controller state lives with the caller ([`LpvState`]).
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteLpv {
    pub name: String,
    pub grid: Grid,
    pub n: usize,
    pub m: usize,
    pub p: usize,
    pub period: f64,
    /// Rows of a packed column: `n + p` padded with zeros to whole SIMD vectors
    /// ([`padded_rows`]).
    stride: usize,
    /// Per point, column-major `stride x (n+m)`: `[Ad Bd; C D]` and the padding.
    packed: Vec<f64>,
    /// Per point, column-major `n x p`: the anti-windup gain L (empty: none).
    anti_windup: Vec<f64>,
    radius_points: f64,
    radius_centres: f64,
}

/// Scratch buffers of a controller update, kept by the caller so that updates never allocate.
#[derive(Debug, Clone, Default)]
pub struct Scratch {
    weights: Vec<(usize, f64)>,
    tmp: Vec<(usize, f64)>,
    blend: Vec<f64>,
    z: Vec<f64>,
}

impl DiscreteLpv {
    fn block(&self) -> usize {
        self.stride * (self.n + self.m)
    }

    /// `[Ad, C]` of grid point `pt`.
    fn point_matrices(&self, pt: usize) -> (DMatrix<f64>, DMatrix<f64>) {
        let (n, p) = (self.n, self.p);
        let base = pt * self.block();
        let at = |i: usize, j: usize| self.packed[base + j * self.stride + i];
        (
            DMatrix::from_fn(n, n, at),
            DMatrix::from_fn(p, n, |i, j| at(n + i, j)),
        )
    }

    /// Adds the observer-form anti-windup gain of [`crate::anti_windup`] at every grid point.
    pub fn with_anti_windup(mut self) -> Result<Self, AuvError> {
        let mut gains = Vec::with_capacity(self.n * self.p * self.grid.len());
        for pt in 0..self.grid.len() {
            let (ad, c) = self.point_matrices(pt);
            let l =
                crate::anti_windup::observer_gain(&ad, &c).map_err(|message| AuvError::Grid {
                    controller: self.name.clone(),
                    message: format!("anti-windup at {}: {message}", self.grid.label(pt)),
                })?;
            gains.extend(l.iter());
        }
        self.anti_windup = gains;
        Ok(self)
    }

    pub fn has_anti_windup(&self) -> bool {
        !self.anti_windup.is_empty()
    }

    /// Largest spectral radius of Ad over the grid points.
    pub fn spectral_radius_at_points(&self) -> f64 {
        self.radius_points
    }

    /// Largest spectral radius of the blended Ad over the centres of all grid cells (where the
    /// blend is furthest from any exactly discretised point).
    pub fn spectral_radius_at_cell_centres(&self) -> f64 {
        self.radius_centres
    }

    fn spectral_radius(&self, weights: &[(usize, f64)]) -> f64 {
        let n = self.n;
        if n == 0 {
            return 0.0;
        }
        let mut ad = DMatrix::zeros(n, n);
        for &(pt, w) in weights {
            let base = pt * self.block();
            for i in 0..n {
                for j in 0..n {
                    ad[(i, j)] += w * self.packed[base + j * self.stride + i];
                }
            }
        }
        spectral_radius(&ad)
    }

    fn cell_centre_radius(&self) -> f64 {
        let counts: Vec<usize> = self.grid.axes.iter().map(|a| a.len().max(2) - 1).collect();
        let cells: usize = counts.iter().product();
        let (mut w, mut tmp) = (Vec::new(), Vec::new());
        let mut worst: f64 = 0.0;
        for c in 0..cells {
            let mut rem = c;
            let mut rho = vec![0.0; self.grid.dims()];
            for k in (0..counts.len()).rev() {
                let i = rem % counts[k];
                rem /= counts[k];
                let a = &self.grid.axes[k];
                rho[k] = if a.len() == 1 {
                    a[0]
                } else {
                    0.5 * (a[i] + a[i + 1])
                };
            }
            self.grid.weights(&rho, &mut w, &mut tmp);
            worst = worst.max(self.spectral_radius(&w));
        }
        worst
    }

    /// One controller update at scheduling `rho` with error `e` (held over the period):
    /// `y = C x + D e`, then `x <- Ad x + Bd e`, all matrices blended at `rho`.
    pub fn step(&self, x: &mut [f64], rho: &[f64], e: &[f64], y: &mut [f64], s: &mut Scratch) {
        let (n, m, p) = (self.n, self.m, self.p);
        debug_assert_eq!((x.len(), e.len(), y.len()), (n, m, p));
        let block = self.block();
        self.grid.weights(rho, &mut s.weights, &mut s.tmp);
        s.z.clear();
        s.z.extend_from_slice(x);
        s.z.extend_from_slice(e);
        // sum_i w_i M_i z with M_i z accumulated column by column; a single corner has w = 1
        // exactly, so at a grid point this is that point's update to rounding of the products.
        // Small strides get an accumulator that lives in registers (the Hippocampus loops,
        // 12 states, 3 in, 3 out: stride 16, about twice as fast as the general path).
        let (weights, z, blend) = (&s.weights, &s.z, &mut s.blend);
        match self.stride {
            4 => self.blend_fixed::<4>(weights, z, blend),
            8 => self.blend_fixed::<8>(weights, z, blend),
            12 => self.blend_fixed::<12>(weights, z, blend),
            16 => self.blend_fixed::<16>(weights, z, blend),
            stride => {
                blend.clear();
                blend.resize(stride, 0.0);
                for &(pt, w) in weights {
                    let mat = &self.packed[pt * block..(pt + 1) * block];
                    for (col, &zj) in mat.chunks_exact(stride.max(1)).zip(z) {
                        let wz = w * zj;
                        for (a, c) in blend.iter_mut().zip(col) {
                            *a += wz * c;
                        }
                    }
                }
            }
        }
        x.copy_from_slice(&blend[..n]);
        y.copy_from_slice(&blend[n..n + p]);
    }

    /// `blend = sum_i w_i M_i z` for a stride of `R` rows.
    fn blend_fixed<const R: usize>(
        &self,
        weights: &[(usize, f64)],
        z: &[f64],
        blend: &mut Vec<f64>,
    ) {
        let acc = fmu_core::simd::blend_columns::<R>(&self.packed, self.block(), weights, z);
        blend.clear();
        blend.extend_from_slice(&acc);
    }
}

/// `rows` rounded up to a multiple of 4: columns of whole 256-bit (or two 128-bit) vectors.
fn padded_rows(rows: usize) -> usize {
    rows.div_ceil(4) * 4
}

/// Spectral radius of a square matrix. Uses the real Schur form when its QR iteration converges
/// (nalgebra's plain `complex_eigenvalues` iterates without limit and hangs on some of the
/// reference controllers' matrices); otherwise Gelfand's formula rho = lim ||A^k||^(1/k) with
/// k = 2^12, an upper bound tight to about (ln cond / 4096) relative.
pub fn spectral_radius(a: &DMatrix<f64>) -> f64 {
    if a.nrows() == 0 {
        return 0.0;
    }
    if let Some(schur) = nalgebra::linalg::Schur::try_new(a.clone(), 1e-14, 20_000) {
        return schur
            .complex_eigenvalues()
            .iter()
            .map(|z| z.norm())
            .fold(0.0, f64::max);
    }
    // Repeated squaring with renormalisation: log_scale tracks ln of the factored-out norms.
    let mut m = a.clone();
    let mut log_scale = 0.0;
    let mut k = 1.0;
    for _ in 0..12 {
        let norm = m.norm();
        if norm == 0.0 {
            return 0.0;
        }
        m /= norm;
        log_scale += norm.ln() / k;
        m = &m * &m;
        k *= 2.0;
    }
    (log_scale + m.norm().ln() / k).exp()
}

/// A ready-to-run gridded controller: the shared discretised model and this instance's state.
#[derive(Debug, Clone)]
pub struct LpvInstance {
    pub model: Arc<DiscreteLpv>,
    pub x: Vec<f64>,
    scratch: Scratch,
}

impl LpvInstance {
    pub fn new(model: Arc<DiscreteLpv>) -> Self {
        let x = vec![0.0; model.n];
        Self {
            model,
            x,
            scratch: Scratch::default(),
        }
    }

    pub fn reset(&mut self) {
        self.x.iter_mut().for_each(|v| *v = 0.0);
    }

    pub fn step(&mut self, rho: &[f64], e: &[f64], y: &mut [f64]) {
        self.model.step(&mut self.x, rho, e, y, &mut self.scratch);
    }

    /// After a [`step`](Self::step) whose output `y` was applied as `y + dy` (saturated): adds
    /// `L dy` to the new state, L blended with the step's grid weights. No-op without gains.
    pub fn correct(&mut self, dy: &[f64]) {
        let m = &self.model;
        if !m.has_anti_windup() {
            return;
        }
        let size = m.n * m.p;
        for &(pt, w) in &self.scratch.weights {
            let l = &m.anti_windup[pt * size..(pt + 1) * size];
            for (col, &d) in l.chunks_exact(m.n).zip(dy) {
                for (x, g) in self.x.iter_mut().zip(col) {
                    *x += w * d * g;
                }
            }
        }
    }
}

/// The planar unicycle's discrete-time affine LPV controller K(rho) = K0 + rho K1
/// (reference key `planar_unicycle`): `x+ = A x + B e`, `y = C x + D e`, sampled at `ts`.
#[derive(Debug, Clone, PartialEq)]
pub struct AffineLpv {
    pub ts: f64,
    /// Handle-point distance ahead of the axle, mass and yaw inertia of the design plant.
    pub d: f64,
    pub m: f64,
    pub iz: f64,
    pub n: usize,
    pub k0: [DMatrix<f64>; 4],
    pub k1: [DMatrix<f64>; 4],
}

impl AffineLpv {
    pub fn from_json_str(text: &str, key: &str) -> Result<Self, AuvError> {
        let doc: Value = serde_json::from_str(text).map_err(|e| json_err(key, e.to_string()))?;
        let v = doc
            .get(key)
            .ok_or_else(|| json_err(key, "no such key in the controller file"))?;
        Self::from_json(key, v)
    }

    pub fn from_json(name: &str, v: &Value) -> Result<Self, AuvError> {
        let num = |k: &str| -> Result<f64, AuvError> {
            let x = v
                .get(k)
                .and_then(Value::as_f64)
                .ok_or_else(|| json_err(name, format!("missing number `{k}`")))?;
            if !(x.is_finite() && x > 0.0) {
                return Err(AuvError::Parameter {
                    name: format!("{name}.{k}"),
                    value: x,
                    message: "must be > 0 and finite".into(),
                });
            }
            Ok(x)
        };
        let (ts, d, m, iz) = (num("Ts")?, num("d")?, num("m")?, num("Iz")?);
        let n = v.get("Ak0").and_then(Value::as_array).map_or(0, Vec::len);
        let label = || "(affine)".to_string();
        let mat = |k: &'static str, r, c| matrix(v.get(k), name, k, &label, r, c);
        let k0 = [
            mat("Ak0", n, n)?,
            mat("Bk0", n, 2)?,
            mat("Ck0", 2, n)?,
            mat("Dk0", 2, 2)?,
        ];
        let k1 = [
            mat("Ak1", n, n)?,
            mat("Bk1", n, 2)?,
            mat("Ck1", 2, n)?,
            mat("Dk1", 2, 2)?,
        ];
        Ok(Self {
            ts,
            d,
            m,
            iz,
            n,
            k0,
            k1,
        })
    }

    /// One update: `y = (C0 + rho C1) x + (D0 + rho D1) e`, `x <- (A0 + rho A1) x + (B0 + rho B1) e`.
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
