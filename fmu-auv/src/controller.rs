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
/// Instances one lane-batched update runs ([`LpvInstance::step_lanes`]).
pub use crate::blend::LANES;
use crate::blend::{LaneSlot, blend_lanes};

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

/// Scratch buffers of a lane-batched update ([`LpvInstance::step_lanes`]), kept by the caller
/// (a fleet) so that updates never allocate.
#[derive(Debug, Clone, Default)]
pub struct LaneScratch {
    slots: Vec<LaneSlot>,
    z: Vec<[f64; LANES]>,
}

impl DiscreteLpv {
    /// Rows `row0..row0 + H` of the lanes' blends ([`crate::blend::blend_lanes`]), written
    /// into each lane's new state `x` (rows below `n`) and output `y` (the rows after).
    fn blend_rows<const H: usize>(
        &self,
        row0: usize,
        ls: &LaneScratch,
        x: &mut [&mut [f64]; LANES],
        y: &mut [&mut [f64]; LANES],
    ) {
        let acc = blend_lanes::<H>(
            &self.packed,
            self.block(),
            self.stride,
            row0,
            &ls.slots,
            &ls.z,
        );
        for (r, row) in acc.iter().enumerate() {
            let at = row0 + r;
            for l in 0..LANES {
                if at < self.n {
                    x[l][at] = row[l];
                } else {
                    y[l][at - self.n] = row[l];
                }
            }
        }
    }
}

impl LpvInstance {
    /// [`step`](Self::step) of [`LANES`] instances at once, instance `l` at scheduling `rho[l]`
    /// with error `e[l]` writing its output to `y[l]`: each instance's state, output and kept
    /// weights have the bits its own `step` gives (one vehicle per SIMD lane,
    /// `blend::blend_lanes`).
    ///
    /// Each lane's weights are [`Grid::weights`]'s, in its order. Their slots: on a grid of
    /// one cell (every axis at most two values, the shipped inner controller) a corner's slot
    /// is its flat index, so every lane reads the same matrix in a slot, and a corner a lane
    /// does not have (on a grid point, clamped) gets weight 0 there; on a larger grid a lane's
    /// i-th corner is in slot i, padded with weight 0 on its first corner, and lanes in
    /// different cells read their own matrices. Instances of different models, and lanes whose
    /// state or error is not finite (where a zero weight would not add zero), run their own
    /// `step` instead.
    pub fn step_lanes(
        lanes: [&mut LpvInstance; LANES],
        rho: [&[f64]; LANES],
        e: [&[f64]; LANES],
        y: [&mut [f64]; LANES],
        ls: &mut LaneScratch,
    ) {
        let shared = lanes.iter().all(|l| Arc::ptr_eq(&l.model, &lanes[0].model));
        let finite = lanes
            .iter()
            .zip(&e)
            .all(|(l, e)| l.x.iter().chain(e.iter()).all(|v| v.is_finite()));
        if !(shared && finite) {
            for (((l, r), e), y) in lanes.into_iter().zip(rho).zip(e).zip(y) {
                l.step(r, e, y);
            }
            return;
        }
        let model = Arc::clone(&lanes[0].model);
        let m = &*model;
        let (n, p) = (m.n, m.p);
        debug_assert!(
            lanes
                .iter()
                .zip(&e)
                .zip(&y)
                .all(|((l, e), y)| { (l.x.len(), e.len(), y.len()) == (n, m.m, p) })
        );
        let mut lanes = lanes;
        for (l, r) in lanes.iter_mut().zip(rho) {
            let s = &mut l.scratch;
            m.grid.weights(r, &mut s.weights, &mut s.tmp);
        }
        ls.z.clear();
        ls.z.extend((0..n).map(|j| std::array::from_fn(|l| lanes[l].x[j])));
        ls.z.extend((0..m.m).map(|j| std::array::from_fn(|l| e[l][j])));
        ls.slots.clear();
        if m.grid.axes.iter().all(|a| a.len() <= 2) {
            ls.slots.extend((0..m.grid.len()).map(|pt| LaneSlot {
                pt: [pt; LANES],
                w: [0.0; LANES],
            }));
            for (l, lane) in lanes.iter().enumerate() {
                for &(pt, w) in &lane.scratch.weights {
                    ls.slots[pt].w[l] = w;
                }
            }
        } else {
            let most = lanes
                .iter()
                .map(|l| l.scratch.weights.len())
                .max()
                .unwrap_or(0);
            ls.slots.extend((0..most).map(|i| {
                let at = |l: usize| {
                    let w = &lanes[l].scratch.weights;
                    w.get(i)
                        .copied()
                        .unwrap_or((w.first().map_or(0, |c| c.0), 0.0))
                };
                LaneSlot {
                    pt: std::array::from_fn(|l| at(l).0),
                    w: std::array::from_fn(|l| at(l).1),
                }
            }));
        }
        let [x0, x1, x2, x3] = lanes.map(|l| &mut l.x[..]);
        let mut x = [x0, x1, x2, x3];
        let mut y = y;
        let rows = n + p;
        let mut row0 = 0;
        while row0 < rows {
            let h = (rows - row0).min(8);
            match h {
                8 => m.blend_rows::<8>(row0, ls, &mut x, &mut y),
                7 => m.blend_rows::<7>(row0, ls, &mut x, &mut y),
                6 => m.blend_rows::<6>(row0, ls, &mut x, &mut y),
                5 => m.blend_rows::<5>(row0, ls, &mut x, &mut y),
                4 => m.blend_rows::<4>(row0, ls, &mut x, &mut y),
                3 => m.blend_rows::<3>(row0, ls, &mut x, &mut y),
                2 => m.blend_rows::<2>(row0, ls, &mut x, &mut y),
                _ => m.blend_rows::<1>(row0, ls, &mut x, &mut y),
            }
            row0 += h;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::ControllerSet;

    const REFERENCE: &str =
        include_str!("../../controllers/reference/hippocampus-lpvtools-controllers.json");

    /// Deterministic values in (-scale/2, scale/2).
    fn values(n: usize, seed: u64, scale: f64) -> Vec<f64> {
        let mut s = seed;
        (0..n)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((s >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * scale
            })
            .collect()
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    /// Runs `updates` updates of four instances of `model` through `step_lanes` and four
    /// through their own `step`, lane `l` at scheduling `rho(k, l)` with a random error, and
    /// compares states, outputs and kept weights bit for bit after each.
    fn lanes_match(
        model: &Arc<DiscreteLpv>,
        models: [&Arc<DiscreteLpv>; LANES],
        rho: impl Fn(usize, usize) -> Vec<f64>,
        x0: impl Fn(usize) -> Vec<f64>,
        updates: usize,
    ) {
        let fresh = |l: usize| {
            let mut i = LpvInstance::new(Arc::clone(models[l]));
            i.x = x0(l);
            i
        };
        let mut batched: Vec<LpvInstance> = (0..LANES).map(fresh).collect();
        let mut alone: Vec<LpvInstance> = (0..LANES).map(fresh).collect();
        let mut ls = LaneScratch::default();
        for k in 0..updates {
            let rhos: Vec<Vec<f64>> = (0..LANES).map(|l| rho(k, l)).collect();
            let es: Vec<Vec<f64>> = (0..LANES)
                .map(|l| values(model.m, (k * LANES + l) as u64 + 7, 0.4))
                .collect();
            let mut yb = vec![vec![0.0; model.p]; LANES];
            let mut ya = yb.clone();
            for l in 0..LANES {
                alone[l].step(&rhos[l], &es[l], &mut ya[l]);
            }
            {
                let [a, b, c, d] = &mut batched[..] else {
                    unreachable!()
                };
                let [y0, y1, y2, y3] = &mut yb[..] else {
                    unreachable!()
                };
                LpvInstance::step_lanes(
                    [a, b, c, d],
                    std::array::from_fn(|l| &rhos[l][..]),
                    std::array::from_fn(|l| &es[l][..]),
                    [y0, y1, y2, y3],
                    &mut ls,
                );
            }
            for l in 0..LANES {
                let what = format!("{} update {k} lane {l} at {:?}", model.name, rhos[l]);
                assert_eq!(bits(&batched[l].x), bits(&alone[l].x), "state: {what}");
                assert_eq!(bits(&yb[l]), bits(&ya[l]), "output: {what}");
                assert_eq!(
                    batched[l].scratch.weights, alone[l].scratch.weights,
                    "weights: {what}"
                );
            }
        }
    }

    fn shipped_inner() -> Arc<DiscreteLpv> {
        ControllerSet::at_default_periods(&crate::shipped::controller_file(false))
            .unwrap()
            .inner
            .unwrap()
    }

    #[test]
    fn batched_updates_of_one_cell_have_each_lanes_bits_inside_on_the_grid_and_clamped() {
        let inner = shipped_inner();
        assert!(inner.grid.axes.iter().all(|a| a.len() == 2) && inner.grid.len() == 16);
        let n = inner.n;
        // Lane 0 inside the cell; lane 1 on grid points and faces (corners dropped); lane 2
        // clamped beyond the grid, sometimes NaN (clamps to the first value); lane 3 moving
        // through all of these.
        let special = [-1.0, 1.0, -1.7, 3.0, f64::NAN, 0.0, 1e-300, 1.0 - 1e-16];
        let rho = |k: usize, l: usize| -> Vec<f64> {
            let v = values(4, (k * 4 + l) as u64 + 100, 1.9);
            (0..4)
                .map(|i| match l {
                    0 => v[i],
                    1 if (k + i).is_multiple_of(2) => [-1.0, 1.0][(k / 2 + i) % 2],
                    2 if !(k + i).is_multiple_of(3) => special[(k + i) % 5 + 2],
                    3 => special[(k * 3 + i) % special.len()],
                    _ => v[i],
                })
                .collect()
        };
        let x0 = |l: usize| values(n, l as u64 + 50, 2.0);
        lanes_match(&inner, [&inner; LANES], rho, x0, 400);
    }

    #[test]
    fn batched_updates_on_a_grid_of_many_cells_have_each_lanes_bits() {
        // The published outer loop: 5 x 5 x 3 x 3 x 3 points over (theta, psi, u, v, w), up to
        // 32 corners a cell; lanes in different cells read their own matrices (gather).
        let outer = ControllerSet::from_json_str(REFERENCE, 1e-3, 0.033)
            .unwrap()
            .outer
            .unwrap();
        assert!(outer.grid.len() > 32);
        let n = outer.n;
        let rho = |k: usize, l: usize| -> Vec<f64> {
            let v = values(5, (k * 4 + l) as u64 + 300, 5.0);
            match (l, k % 4) {
                // Now and then all four in one cell (theta, u, v in (0, 1), psi, w in (-1, 0)) at
                // points of their own: the slots are shared as well as gathered.
                (_, 3) => {
                    let d = 0.1 * l as f64 + 0.01 * (k % 7) as f64;
                    vec![0.5 + d, -0.5 - d, 0.3 + d, 0.2 + 0.5 * d, -0.4]
                }
                // Two lanes in one cell, the others not.
                (1, 0) => values(5, (k * 4) as u64 + 300, 5.0),
                // On interior grid points of some axes.
                (2, _) => v
                    .iter()
                    .enumerate()
                    .map(|(i, &x)| {
                        if (i + k).is_multiple_of(2) {
                            x.round().clamp(-1.0, 1.0)
                        } else {
                            x
                        }
                    })
                    .collect(),
                // Far outside: clamped on every axis.
                (3, 1) => vec![9.0, -9.0, 4.0, -4.0, f64::NAN],
                _ => v,
            }
        };
        let x0 = |l: usize| values(n, l as u64 + 60, 0.5);
        lanes_match(&outer, [&outer; LANES], rho, x0, 400);
    }

    #[test]
    fn lanes_of_other_models_or_not_finite_run_their_own_update() {
        let inner = shipped_inner();
        let n = inner.n;
        let rho = |k: usize, l: usize| values(4, (k * 4 + l) as u64 + 9, 2.4);
        // A lane of an equal but separate model.
        let twin = Arc::new((*inner).clone());
        lanes_match(
            &inner,
            [&inner, &twin, &inner, &inner],
            rho,
            |l| values(n, l as u64, 1.0),
            20,
        );
        // A lane whose state has diverged (inf, then NaN): a zero weight on a missing corner
        // would not add zero there. Clamped scheduling drops corners.
        let clamped = |k: usize, l: usize| {
            let mut r = values(4, (k * 4 + l) as u64 + 9, 2.4);
            r[0] = 5.0;
            r
        };
        let diverged = |l: usize| {
            let mut x = values(n, l as u64, 1.0);
            if l == 2 {
                x[3] = f64::INFINITY;
            }
            x
        };
        lanes_match(&inner, [&inner; LANES], clamped, diverged, 20);
    }
}
