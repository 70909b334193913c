//! Rectangular scheduling grids and the interpolation rule of gridded controllers: multilinear
//! in each cell, clamped at the grid edges, exact at the grid points.

use crate::Error;

/// A rectangular grid of scheduling points. Points are enumerated row-major (last axis fastest),
/// the order of a controller file's `points`.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// Name of each scheduling variable (for error messages and labels).
    pub names: Vec<String>,
    /// The grid values of each axis, strictly increasing.
    pub axes: Vec<Vec<f64>>,
    strides: Vec<usize>,
}

impl Grid {
    /// A grid whose axes are named `rho0`, `rho1`, ...
    pub fn new(axes: Vec<Vec<f64>>) -> Result<Self, Error> {
        let names = (0..axes.len()).map(|k| format!("rho{k}")).collect();
        Self::named(names, axes)
    }

    /// A grid with named axes. Errors name the axis as `grid[k]` and show its values.
    pub fn named(names: Vec<String>, axes: Vec<Vec<f64>>) -> Result<Self, Error> {
        if names.len() != axes.len() {
            return Err(Error::field(
                "grid",
                format!(
                    "has {} axes but `scheduling` names {} variables",
                    axes.len(),
                    names.len()
                ),
            ));
        }
        for (k, axis) in axes.iter().enumerate() {
            let err = |what: &str| {
                Error::field(
                    format!("grid[{k}]"),
                    format!("axis {k} ({}) {what}: {axis:?}", names[k]),
                )
            };
            if axis.is_empty() {
                return Err(err("is empty"));
            }
            if axis.iter().any(|v| !v.is_finite()) {
                return Err(err("has a non-finite value"));
            }
            if axis.windows(2).any(|w| w[1] <= w[0]) {
                return Err(err("is not strictly increasing"));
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

    /// Number of scheduling variables.
    pub fn dims(&self) -> usize {
        self.axes.len()
    }

    /// Number of grid points.
    pub fn len(&self) -> usize {
        self.axes.iter().map(Vec::len).product()
    }

    /// Whether the grid has no points (never true for a validated grid with at least one axis).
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

    /// Flat (row-major) index of a multi-index.
    pub fn flat(&self, idx: &[usize]) -> usize {
        idx.iter().zip(&self.strides).map(|(i, s)| i * s).sum()
    }

    /// Scheduling values of a multi-index.
    pub fn point(&self, idx: &[usize]) -> Vec<f64> {
        idx.iter().zip(&self.axes).map(|(&i, a)| a[i]).collect()
    }

    /// Scheduling values of a flat point index.
    pub fn coordinates(&self, flat: usize) -> Vec<f64> {
        self.point(&self.multi_index(flat))
    }

    /// Human-readable name of a point for error messages: `#17 [1, 0, 0, 1] (theta=1, p=-1, ...)`.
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

    /// The interpolation rule. Multilinear weights at `rho`, clamped to the grid box: fills
    /// `out` with (flat index, weight) for every corner of the enclosing cell whose weight is
    /// non-zero (`tmp` is scratch, so that a caller's update never allocates). At a grid point
    /// this is exactly one corner with weight 1.0, so interpolation is exact there. A NaN
    /// scheduling value (a diverged plant) clamps to the first grid value.
    // Inline: auv.fmu calls it every controller update, across the crate boundary.
    #[inline]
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

    /// [`Grid::weights`] into a new vector (analysis and tests).
    pub fn weights_at(&self, rho: &[f64]) -> Result<Vec<(usize, f64)>, Error> {
        if rho.len() != self.dims() {
            return Err(Error::Dimension(format!(
                "{} scheduling values for {} axes",
                rho.len(),
                self.dims()
            )));
        }
        let (mut w, mut tmp) = (Vec::new(), Vec::new());
        self.weights(rho, &mut w, &mut tmp);
        Ok(w)
    }
}

/// Cell index and fraction along one axis, clamped. `t` is exactly 0 at `axis[i0]` and exactly 1
/// at the last grid value, so grid points hit one corner only.
#[inline]
fn cell(axis: &[f64], x: f64) -> (usize, f64) {
    let n = axis.len();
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
