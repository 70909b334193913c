//! Gridded LPV controllers: the JSON layout, multilinear interpolation and the discretisation.
//!
//! The file layout, its reader, the grid and the interpolation rule are `lpv-file`'s (the
//! contract shared with lpv-synth); this module runs what that reader returns.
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

/// The planar unicycle's discrete affine controller `K0 + rho K1`, as read and run by `lpv-file`.
pub use lpv_file::PlanarLpv as AffineLpv;
pub use lpv_file::ss::zoh;
pub use lpv_file::{Grid, GriddedLpv, StateSpace, spectral_radius};

use crate::AuvError;

impl DiscreteLpv {
    /// Exact zero-order-hold discretisation of every grid point of `c` at `period`.
    pub fn new(c: &GriddedLpv, period: f64) -> Result<DiscreteLpv, AuvError> {
        if !(period > 0.0 && period.is_finite()) {
            return Err(AuvError::Parameter {
                name: format!("{} period", c.name),
                value: period,
                message: "must be > 0 and finite".into(),
            });
        }
        let (n, m, p) = (c.n, c.m, c.p);
        let stride = padded_rows(n + p);
        let mut packed = Vec::with_capacity(stride * (n + m) * c.points.len());
        for (flat, s) in c.points.iter().enumerate() {
            let (ad, bd) = zoh(&s.a, &s.b, period);
            let check_finite = |mat: &DMatrix<f64>, which: &'static str| -> Result<(), AuvError> {
                if let Some((k, v)) = mat.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                    return Err(AuvError::NonFinite {
                        controller: c.name.clone(),
                        matrix: which,
                        point: c.grid.label(flat),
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
            name: c.name.clone(),
            grid: c.grid.clone(),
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
        d.radius_points = (0..c.points.len())
            .map(|i| d.spectral_radius(&[(i, 1.0)]))
            .fold(0.0, f64::max);
        d.radius_centres = d.cell_centre_radius();
        Ok(d)
    }
}

/// A gridded controller discretised for one update period, ready to run. Immutable and shared
/// (`Arc`) between instances; the controller state lives with the caller ([`LpvState`]).
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteLpv {
    /// The controller's name, its key in the controller file (`inner`, `outer`), named in errors.
    pub name: String,
    /// The scheduling grid: axis names and breakpoints.
    pub grid: Grid,
    /// Number of controller states.
    pub n: usize,
    /// Number of inputs (the error the loop feeds in).
    pub m: usize,
    /// Number of outputs.
    pub p: usize,
    /// Update period [s] the matrices were discretised at.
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

    /// Whether anti-windup gains were added ([`Self::with_anti_windup`]).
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
        let acc = crate::blend::blend_columns::<R>(&self.packed, self.block(), weights, z);
        blend.clear();
        blend.extend_from_slice(&acc);
    }
}

/// `rows` rounded up to a multiple of 4: columns of whole 256-bit (or two 128-bit) vectors.
fn padded_rows(rows: usize) -> usize {
    rows.div_ceil(4) * 4
}

/// A ready-to-run gridded controller: the shared discretised model and this instance's state.
#[derive(Debug, Clone)]
pub struct LpvInstance {
    /// The shared discretised controller.
    pub model: Arc<DiscreteLpv>,
    /// This instance's controller state (`model.n` entries), zero at start.
    pub x: Vec<f64>,
    scratch: Scratch,
}

impl LpvInstance {
    /// An instance of `model` with zero state.
    pub fn new(model: Arc<DiscreteLpv>) -> Self {
        let x = vec![0.0; model.n];
        Self {
            model,
            x,
            scratch: Scratch::default(),
        }
    }

    /// Sets the controller state back to zero.
    pub fn reset(&mut self) {
        self.x.iter_mut().for_each(|v| *v = 0.0);
    }

    /// One update ([`DiscreteLpv::step`]) at scheduling `rho` with error `e`, writing the output
    /// to `y`; keeps the interpolation weights for [`correct`](Self::correct).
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
