//! The proximity graph of the flock and its figures: links, algebraic connectivity `lambda2`.
//!
//! `lambda2` is that of the **weighted** Laplacian `L = D - A` with Olfati-Saber's adjacency
//! `a_ij = rho_h(||q_j - q_i||_sigma / r_alpha)` — the very `L(x)` of the consensus term of the
//! dynamics — unless an unweighted graph (`a_ij = 1` for every link, the paper's §2 definition)
//! is asked for. It is computed exactly (dense symmetric eigensolver) up to
//! [`DENSE_LIMIT`] agents, by Lanczos with full reorthogonalisation on the sparse Laplacian beyond,
//! and is exactly 0 whenever the graph is disconnected (checked first, by union-find).
//! Memory is O(N + links) except for the Krylov basis (`KRYLOV_MAX` vectors of length N).

use crate::neighbors::CellGrid;
use crate::sigma::AlphaKernel;
use nalgebra::{DMatrix, SymmetricEigen};

/// Largest graph solved with the dense eigensolver (O(N^3), about a millisecond here).
pub const DENSE_LIMIT: usize = 300;
/// Largest Krylov basis before an explicit restart.
pub const KRYLOV_MAX: usize = 300;

/// An undirected weighted graph given by its edge list (each edge once, `i < j` not required).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Graph {
    /// Number of nodes.
    pub n: usize,
    /// Edges `(i, j, a_ij)`.
    pub edges: Vec<(u32, u32, f64)>,
}

/// How a `lambda2` value was obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lambda2Method {
    /// Fewer than two nodes: defined as 0.
    Trivial,
    /// The graph is disconnected, so `lambda2 = 0` exactly.
    Disconnected,
    /// Dense symmetric eigensolver.
    Dense,
    /// Lanczos iteration on the sparse Laplacian.
    Lanczos,
}

/// Result of a `lambda2` computation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lambda2 {
    /// The algebraic connectivity.
    pub value: f64,
    /// How it was computed.
    pub method: Lambda2Method,
    /// Residual `||L y - lambda y||` of the returned Ritz pair (0 for exact methods); a bound on
    /// the error of `value`.
    pub residual: f64,
    /// Matrix-vector products used (0 for exact methods).
    pub matvecs: usize,
    /// False when Lanczos stopped at its iteration budget before meeting its tolerance.
    pub converged: bool,
}

impl Graph {
    /// Graph from an explicit edge list.
    pub fn from_edges(n: usize, edges: Vec<(u32, u32, f64)>) -> Self {
        Graph { n, edges }
    }

    /// Proximity graph of `positions`: a link for every pair closer than the range `r`, weighted
    /// by `a_ij` (or 1 when `weighted` is false). Uses the grid, O(N + links).
    pub fn proximity(
        kernel: &AlphaKernel,
        grid: &mut CellGrid,
        positions: &[[f64; 3]],
        planar: bool,
        weighted: bool,
    ) -> Self {
        grid.build(positions, kernel.r, planar);
        let mut edges = Vec::new();
        grid.for_each_pair(|i, j, _, z2| {
            let w = if weighted {
                kernel.adjacency(crate::sigma::sigma_norm_sq(z2, kernel.eps))
            } else {
                1.0
            };
            edges.push((i as u32, j as u32, w));
        });
        Graph {
            n: positions.len(),
            edges,
        }
    }

    /// Number of links.
    pub fn links(&self) -> usize {
        self.edges.len()
    }

    /// Weighted degrees.
    pub fn degrees(&self) -> Vec<f64> {
        let mut deg = vec![0.0; self.n];
        for &(i, j, w) in &self.edges {
            deg[i as usize] += w;
            deg[j as usize] += w;
        }
        deg
    }

    /// Connected (a single node counts as connected; zero-weight edges do not connect).
    pub fn is_connected(&self) -> bool {
        self.components() <= 1
    }

    /// Number of connected components (union-find with path halving).
    pub fn components(&self) -> usize {
        let mut parent: Vec<usize> = (0..self.n).collect();
        fn find(parent: &mut [usize], mut x: usize) -> usize {
            while parent[x] != x {
                parent[x] = parent[parent[x]];
                x = parent[x];
            }
            x
        }
        let mut count = self.n;
        for &(i, j, w) in &self.edges {
            if w > 0.0 {
                let (a, b) = (find(&mut parent, i as usize), find(&mut parent, j as usize));
                if a != b {
                    parent[a] = b;
                    count -= 1;
                }
            }
        }
        count
    }

    /// Dense Laplacian.
    pub fn laplacian_dense(&self) -> DMatrix<f64> {
        let mut l = DMatrix::zeros(self.n, self.n);
        for &(i, j, w) in &self.edges {
            let (i, j) = (i as usize, j as usize);
            l[(i, j)] -= w;
            l[(j, i)] -= w;
            l[(i, i)] += w;
            l[(j, j)] += w;
        }
        l
    }

    /// `y = L x`.
    pub fn laplacian_mul(&self, deg: &[f64], x: &[f64], y: &mut [f64]) {
        for ((yi, di), xi) in y.iter_mut().zip(deg).zip(x) {
            *yi = di * xi;
        }
        for &(i, j, w) in &self.edges {
            let (i, j) = (i as usize, j as usize);
            y[i] -= w * x[j];
            y[j] -= w * x[i];
        }
    }

    /// `lambda2`, exact below [`DENSE_LIMIT`] nodes, Lanczos above.
    pub fn lambda2(&self) -> Lambda2 {
        if self.n < 2 {
            return exact(0.0, Lambda2Method::Trivial);
        }
        if !self.is_connected() {
            return exact(0.0, Lambda2Method::Disconnected);
        }
        if self.n <= DENSE_LIMIT {
            exact(self.lambda2_dense(), Lambda2Method::Dense)
        } else {
            self.lambda2_lanczos(1e-10, 40)
        }
    }

    /// Second smallest eigenvalue of the dense Laplacian (no connectivity shortcut).
    pub fn lambda2_dense(&self) -> f64 {
        if self.n < 2 {
            return 0.0;
        }
        // Eigenvalues only: accumulating the unused eigenvectors as well made this about 75 %
        // dearer (callgrind, 20 agents), and flock.fmu refreshes lambda2 after every step.
        let mut ev: Vec<f64> = self
            .laplacian_dense()
            .symmetric_eigenvalues()
            .iter()
            .copied()
            .collect();
        ev.sort_by(f64::total_cmp);
        ev[1].max(0.0)
    }

    /// Smallest eigenvalue of `L` on the complement of the constant vector, by Lanczos with full
    /// reorthogonalisation and explicit restarts from the best Ritz vector. Converged when the
    /// residual is below `rel_tol` times the Gershgorin bound on `||L||`.
    pub fn lambda2_lanczos(&self, rel_tol: f64, max_restarts: usize) -> Lambda2 {
        let n = self.n;
        if n < 2 {
            return exact(0.0, Lambda2Method::Trivial);
        }
        let deg = self.degrees();
        let norm_bound = 2.0 * deg.iter().fold(0.0f64, |m, d| m.max(*d));
        if norm_bound == 0.0 {
            return exact(0.0, Lambda2Method::Disconnected);
        }
        let tol = rel_tol * norm_bound;
        let m_max = KRYLOV_MAX.min(n - 1);
        // Deterministic start vector (xorshift), so that the output is reproducible.
        let mut state = 0x2545_F491_4F6C_DD1Du64;
        let mut start: Vec<f64> = (0..n)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            })
            .collect();
        let mut matvecs = 0;
        let mut best = Lambda2 {
            value: f64::NAN,
            method: Lambda2Method::Lanczos,
            residual: f64::INFINITY,
            matvecs: 0,
            converged: false,
        };
        let mut basis: Vec<Vec<f64>> = Vec::with_capacity(m_max);
        let mut w = vec![0.0; n];
        for _restart in 0..=max_restarts {
            project_out_mean(&mut start);
            let nrm = norm(&start);
            if nrm == 0.0 {
                break;
            }
            start.iter_mut().for_each(|x| *x /= nrm);
            basis.clear();
            let mut alpha: Vec<f64> = Vec::with_capacity(m_max);
            let mut beta: Vec<f64> = Vec::with_capacity(m_max);
            let mut v = std::mem::take(&mut start);
            let mut ritz: Option<(f64, Vec<f64>)> = None;
            for j in 0..m_max {
                self.laplacian_mul(&deg, &v, &mut w);
                matvecs += 1;
                let a = dot(&w, &v);
                alpha.push(a);
                basis.push(v);
                // Full reorthogonalisation, twice (Kahan's "twice is enough"), against the
                // basis and the constant vector; this also subtracts a v_j + b v_{j-1}.
                for _ in 0..2 {
                    project_out_mean(&mut w);
                    for u in &basis {
                        let c = dot(&w, u);
                        axpy(-c, u, &mut w);
                    }
                }
                let b = norm(&w);
                let last = j + 1 == m_max;
                let invariant = b <= 1e-13 * norm_bound;
                if last || invariant || (j + 1) % 5 == 0 {
                    let (theta, y_last) = smallest_ritz_last(&alpha, &beta);
                    let residual = if invariant { 0.0 } else { b * y_last.abs() };
                    if residual < best.residual {
                        best.value = theta;
                        best.residual = residual;
                    }
                    if residual <= tol || invariant {
                        best.matvecs = matvecs;
                        best.converged = true;
                        best.value = theta.max(0.0);
                        best.residual = residual;
                        return best;
                    }
                    if last {
                        ritz = Some(smallest_ritz(&alpha, &beta));
                        break;
                    }
                }
                beta.push(b);
                let mut next = std::mem::take(&mut w);
                next.iter_mut().for_each(|x| *x /= b);
                w = vec![0.0; n];
                v = next;
            }
            // Restart from the Ritz vector of the smallest Ritz value.
            let y = match ritz {
                Some((_, y)) => y,
                None => break,
            };
            start = vec![0.0; n];
            for (u, c) in basis.iter().zip(&y) {
                axpy(*c, u, &mut start);
            }
        }
        best.matvecs = matvecs;
        best.value = best.value.max(0.0);
        best
    }
}

fn exact(value: f64, method: Lambda2Method) -> Lambda2 {
    Lambda2 {
        value,
        method,
        residual: 0.0,
        matvecs: 0,
        converged: true,
    }
}

/// Smallest eigenvalue of the Lanczos tridiagonal (diagonal `alpha`, off-diagonal `beta`,
/// `beta.len() >= alpha.len() - 1`) and the last component of its unit eigenvector, which is all
/// the residual estimate needs: O(m^2) by implicit QL that rotates only the last row of the
/// eigenvector matrix (the Golub-Welsch trick), instead of O(m^3) for the full eigenvectors.
fn smallest_ritz_last(alpha: &[f64], beta: &[f64]) -> (f64, f64) {
    let m = alpha.len();
    let mut d = alpha.to_vec();
    let mut e: Vec<f64> = beta[..m - 1].to_vec();
    e.push(0.0);
    let mut z = vec![0.0; m];
    z[m - 1] = 1.0;
    tql_rows(&mut d, &mut e, &mut z);
    let k = (0..m)
        .min_by(|&a, &b| d[a].total_cmp(&d[b]))
        .expect("m >= 1");
    (d[k], z[k])
}

/// Implicit QL with Wilkinson shifts on a symmetric tridiagonal matrix (Numerical Recipes'
/// `tqli`): `d` becomes the eigenvalues; `z` (one row of the accumulated rotations, initially a
/// row of the identity) becomes that row of the eigenvector matrix.
fn tql_rows(d: &mut [f64], e: &mut [f64], z: &mut [f64]) {
    let n = d.len();
    for l in 0..n {
        let mut iter = 0;
        loop {
            let mut m = l;
            while m + 1 < n {
                let dd = d[m].abs() + d[m + 1].abs();
                if e[m].abs() <= f64::EPSILON * dd {
                    break;
                }
                m += 1;
            }
            if m == l || iter == 60 {
                break;
            }
            iter += 1;
            let mut g = (d[l + 1] - d[l]) / (2.0 * e[l]);
            let mut r = g.hypot(1.0);
            g = d[m] - d[l] + e[l] / (g + r.copysign(g));
            let (mut s, mut c, mut p) = (1.0, 1.0, 0.0);
            let mut i = m;
            let mut underflow = false;
            while i > l {
                i -= 1;
                let f = s * e[i];
                let b = c * e[i];
                r = f.hypot(g);
                e[i + 1] = r;
                if r == 0.0 {
                    d[i + 1] -= p;
                    e[m] = 0.0;
                    underflow = true;
                    break;
                }
                s = f / r;
                c = g / r;
                g = d[i + 1] - p;
                r = (d[i] - g) * s + 2.0 * c * b;
                p = s * r;
                d[i + 1] = g + p;
                g = c * r - b;
                let f = z[i + 1];
                z[i + 1] = s * z[i] + c * f;
                z[i] = c * z[i] - s * f;
            }
            if underflow {
                continue;
            }
            d[l] -= p;
            e[l] = g;
            e[m] = 0.0;
        }
    }
}

/// Smallest eigenpair of the tridiagonal, full eigenvector (O(m^3), once per restart).
fn smallest_ritz(alpha: &[f64], beta: &[f64]) -> (f64, Vec<f64>) {
    let m = alpha.len();
    let mut t = DMatrix::zeros(m, m);
    for i in 0..m {
        t[(i, i)] = alpha[i];
        if i + 1 < m {
            t[(i, i + 1)] = beta[i];
            t[(i + 1, i)] = beta[i];
        }
    }
    let eig = SymmetricEigen::new(t);
    let (k, theta) = eig
        .eigenvalues
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .map(|(k, v)| (k, *v))
        .expect("m >= 1");
    (theta, eig.eigenvectors.column(k).iter().copied().collect())
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

fn axpy(c: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += c * xi;
    }
}

fn project_out_mean(x: &mut [f64]) {
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    x.iter_mut().for_each(|v| *v -= mean);
}
