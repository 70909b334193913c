//! Continuous-time state-space toolkit on nalgebra: interconnections, balancing, frequency
//! response and an H-infinity norm that is computed independently of the LMIs (Hamiltonian
//! iteration after Boyd–Balakrishnan / Bruinsma–Steinbuch), so that LMI results can be checked.

use nalgebra::{Complex, DMatrix, DVector};

pub use lpv_file::StateSpace;

use crate::SynthError;

fn dim_err(what: &str, detail: String) -> SynthError {
    SynthError::Dimension(format!("{what}: {detail}"))
}

/// The analyses and interconnections of the synthesis on the shared [`StateSpace`] of
/// `lpv-file` (an extension trait: the type is the controller-file contract's, the operations
/// are this crate's).
pub trait Lti {
    /// `other ∘ self`: the output of `self` drives `other` (y = other(self(u))).
    fn series(&self, other: &StateSpace) -> Result<StateSpace, SynthError>;

    /// `self + other` (same inputs, outputs summed).
    fn parallel(&self, other: &StateSpace) -> Result<StateSpace, SynthError>;

    /// Negative feedback: `y = self(u - k(y))`, i.e. forward path `self`, feedback path `k`.
    fn feedback(&self, k: &StateSpace) -> Result<StateSpace, SynthError>;

    /// Lower LFT `F_l(P, K)`: the last `K.ny()` inputs of `self` are driven by `K`, whose input is
    /// the last `K.nu()` outputs of `self`. Requires `I - D22 Dk` invertible.
    fn lft_lower(&self, k: &StateSpace) -> Result<StateSpace, SynthError>;

    /// Similarity transform with a diagonal `T = diag(t)`: `A <- T^-1 A T`, `B <- T^-1 B`, `C <- C T`.
    fn scale_states(&self, t: &[f64]) -> StateSpace;

    /// Diagonal similarity balancing (LAPACK gebal / MATLAB ssbal style, powers of two so no
    /// rounding is introduced): rows of `[A B]` and columns of `[A; C]` get comparable norms.
    /// Returns the balanced system and the scaling `t` (x = T x_balanced).
    fn balance(&self) -> (StateSpace, Vec<f64>);

    /// Zero-order-hold discretisation `(Ad, Bd)` at period `h` (exponential of the augmented
    /// matrix `[[A, B], [0, 0]] h`), as the FMU's controller runtime samples the controllers.
    fn zoh(&self, h: f64) -> (DMatrix<f64>, DMatrix<f64>);

    /// Spectral radius of the sampled-data loop: plant `self` and controller `k` (input
    /// `e = -y`, reference zero) both held and sampled at period `h`.
    fn sampled_loop_radius(&self, k: &StateSpace, h: f64) -> Result<f64, SynthError>;

    /// Frequency response `G(s)` at a complex point.
    fn eval(&self, s: Complex<f64>) -> Result<DMatrix<Complex<f64>>, SynthError>;

    /// Largest singular value of `G(j w)`.
    fn sigma_max(&self, w: f64) -> Result<f64, SynthError>;

    /// The poles (eigenvalues of A).
    fn poles(&self) -> Result<Vec<Complex<f64>>, SynthError>;

    /// Largest real part of the poles (negative = asymptotically stable).
    fn spectral_abscissa(&self) -> Result<f64, SynthError>;

    /// Asymptotic stability; an eigenvalue failure counts as "not shown stable".
    fn is_stable(&self) -> bool;

    /// H-infinity norm of a stable system to relative accuracy `rel_tol`, by the Hamiltonian
    /// level-set iteration of Bruinsma & Steinbuch (1990), the quadratically convergent variant of
    /// Boyd & Balakrishnan's bisection. Returns `(norm, peak frequency)`. An unstable system has an
    /// infinite L2 gain as a causal operator, reported as an error so that callers cannot mistake it
    /// for a number.
    fn hinf_norm(&self, rel_tol: f64) -> Result<(f64, f64), SynthError>;
}

impl Lti for StateSpace {
    fn series(&self, other: &StateSpace) -> Result<StateSpace, SynthError> {
        if self.ny() != other.nu() {
            return Err(dim_err(
                "series",
                format!("{} outputs into {} inputs", self.ny(), other.nu()),
            ));
        }
        let (n1, n2) = (self.nx(), other.nx());
        let mut a = DMatrix::zeros(n1 + n2, n1 + n2);
        a.view_mut((0, 0), (n1, n1)).copy_from(&self.a);
        a.view_mut((n1, 0), (n2, n1))
            .copy_from(&(&other.b * &self.c));
        a.view_mut((n1, n1), (n2, n2)).copy_from(&other.a);
        let mut b = DMatrix::zeros(n1 + n2, self.nu());
        b.view_mut((0, 0), (n1, self.nu())).copy_from(&self.b);
        b.view_mut((n1, 0), (n2, self.nu()))
            .copy_from(&(&other.b * &self.d));
        let mut c = DMatrix::zeros(other.ny(), n1 + n2);
        c.view_mut((0, 0), (other.ny(), n1))
            .copy_from(&(&other.d * &self.c));
        c.view_mut((0, n1), (other.ny(), n2)).copy_from(&other.c);
        let d = &other.d * &self.d;
        Ok(StateSpace { a, b, c, d })
    }

    fn parallel(&self, other: &StateSpace) -> Result<StateSpace, SynthError> {
        if self.nu() != other.nu() || self.ny() != other.ny() {
            return Err(dim_err("parallel", "input/output counts differ".into()));
        }
        let (n1, n2) = (self.nx(), other.nx());
        let a = block_diag(&self.a, &other.a);
        let mut b = DMatrix::zeros(n1 + n2, self.nu());
        b.view_mut((0, 0), (n1, self.nu())).copy_from(&self.b);
        b.view_mut((n1, 0), (n2, self.nu())).copy_from(&other.b);
        let mut c = DMatrix::zeros(self.ny(), n1 + n2);
        c.view_mut((0, 0), (self.ny(), n1)).copy_from(&self.c);
        c.view_mut((0, n1), (self.ny(), n2)).copy_from(&other.c);
        Ok(StateSpace {
            a,
            b,
            c,
            d: &self.d + &other.d,
        })
    }

    fn feedback(&self, k: &StateSpace) -> Result<StateSpace, SynthError> {
        if k.nu() != self.ny() || k.ny() != self.nu() {
            return Err(dim_err("feedback", "loop dimensions do not match".into()));
        }
        // u = r - Dk y - Ck xk, y = C x + D u  =>  (I + D Dk) y = C x - D Ck xk + D r
        let ny = self.ny();
        let m = DMatrix::<f64>::identity(ny, ny) + &self.d * &k.d;
        let minv = m
            .try_inverse()
            .ok_or_else(|| SynthError::Numerical("feedback: I + D Dk is singular".into()))?;
        let (n1, n2) = (self.nx(), k.nx());
        // y = Minv (C x - D Ck xk + D r); u = r - Dk y - Ck xk
        let cy_x = &minv * &self.c;
        let cy_k = -(&minv * &self.d * &k.c);
        let dy = &minv * &self.d;
        let cu_x = -(&k.d * &cy_x);
        let cu_k = -(&k.d * &cy_k) - &k.c;
        let du = DMatrix::<f64>::identity(self.nu(), self.nu()) - &k.d * &dy;
        let mut a = DMatrix::zeros(n1 + n2, n1 + n2);
        a.view_mut((0, 0), (n1, n1))
            .copy_from(&(&self.a + &self.b * &cu_x));
        a.view_mut((0, n1), (n1, n2)).copy_from(&(&self.b * &cu_k));
        a.view_mut((n1, 0), (n2, n1)).copy_from(&(&k.b * &cy_x));
        a.view_mut((n1, n1), (n2, n2))
            .copy_from(&(&k.a + &k.b * &cy_k));
        let mut b = DMatrix::zeros(n1 + n2, self.nu());
        b.view_mut((0, 0), (n1, self.nu()))
            .copy_from(&(&self.b * &du));
        b.view_mut((n1, 0), (n2, self.nu()))
            .copy_from(&(&k.b * &dy));
        let mut c = DMatrix::zeros(ny, n1 + n2);
        c.view_mut((0, 0), (ny, n1)).copy_from(&cy_x);
        c.view_mut((0, n1), (ny, n2)).copy_from(&cy_k);
        Ok(StateSpace { a, b, c, d: dy })
    }

    fn lft_lower(&self, k: &StateSpace) -> Result<StateSpace, SynthError> {
        let (nu2, ny2) = (k.ny(), k.nu());
        if nu2 > self.nu() || ny2 > self.ny() {
            return Err(dim_err("lft", "controller larger than plant".into()));
        }
        let nw = self.nu() - nu2;
        let nz = self.ny() - ny2;
        let (n, nk) = (self.nx(), k.nx());
        let b1 = self.b.columns(0, nw).into_owned();
        let b2 = self.b.columns(nw, nu2).into_owned();
        let c1 = self.c.rows(0, nz).into_owned();
        let c2 = self.c.rows(nz, ny2).into_owned();
        let d11 = self.d.view((0, 0), (nz, nw)).into_owned();
        let d12 = self.d.view((0, nw), (nz, nu2)).into_owned();
        let d21 = self.d.view((nz, 0), (ny2, nw)).into_owned();
        let d22 = self.d.view((nz, nw), (ny2, nu2)).into_owned();
        // u = Ck xk + Dk y, y = C2 x + D21 w + D22 u  =>  (I - Dk D22) u = Ck xk + Dk C2 x + Dk D21 w
        let e = (DMatrix::<f64>::identity(nu2, nu2) - &k.d * &d22)
            .try_inverse()
            .ok_or_else(|| SynthError::Numerical("lft: I - Dk D22 is singular".into()))?;
        let u_x = &e * &k.d * &c2;
        let u_k = &e * &k.c;
        let u_w = &e * &k.d * &d21;
        let y_x = &c2 + &d22 * &u_x;
        let y_k = &d22 * &u_k;
        let y_w = &d21 + &d22 * &u_w;
        let mut a = DMatrix::zeros(n + nk, n + nk);
        a.view_mut((0, 0), (n, n))
            .copy_from(&(&self.a + &b2 * &u_x));
        a.view_mut((0, n), (n, nk)).copy_from(&(&b2 * &u_k));
        a.view_mut((n, 0), (nk, n)).copy_from(&(&k.b * &y_x));
        a.view_mut((n, n), (nk, nk))
            .copy_from(&(&k.a + &k.b * &y_k));
        let mut b = DMatrix::zeros(n + nk, nw);
        b.view_mut((0, 0), (n, nw)).copy_from(&(&b1 + &b2 * &u_w));
        b.view_mut((n, 0), (nk, nw)).copy_from(&(&k.b * &y_w));
        let mut c = DMatrix::zeros(nz, n + nk);
        c.view_mut((0, 0), (nz, n)).copy_from(&(&c1 + &d12 * &u_x));
        c.view_mut((0, n), (nz, nk)).copy_from(&(&d12 * &u_k));
        let d = &d11 + &d12 * &u_w;
        Ok(StateSpace { a, b, c, d })
    }

    fn scale_states(&self, t: &[f64]) -> StateSpace {
        let n = self.nx();
        let mut s = self.clone();
        for i in 0..n {
            for j in 0..n {
                s.a[(i, j)] *= t[j] / t[i];
            }
            for j in 0..s.b.ncols() {
                s.b[(i, j)] /= t[i];
            }
            for r in 0..s.c.nrows() {
                s.c[(r, i)] *= t[i];
            }
        }
        s
    }

    fn balance(&self) -> (StateSpace, Vec<f64>) {
        let t = balancing_scaling(&[self.a.abs()], &[self.b.abs()], &[self.c.abs()]);
        (self.scale_states(&t), t)
    }

    fn zoh(&self, h: f64) -> (DMatrix<f64>, DMatrix<f64>) {
        lpv_file::ss::zoh(&self.a, &self.b, h)
    }

    fn sampled_loop_radius(&self, k: &StateSpace, h: f64) -> Result<f64, SynthError> {
        let (ad, bd) = self.zoh(h);
        let (akd, bkd) = k.zoh(h);
        let (n, nk) = (self.nx(), k.nx());
        let mut acl = DMatrix::zeros(n + nk, n + nk);
        acl.view_mut((0, 0), (n, n))
            .copy_from(&(&ad - &bd * &k.d * &self.c));
        acl.view_mut((0, n), (n, nk)).copy_from(&(&bd * &k.c));
        acl.view_mut((n, 0), (nk, n))
            .copy_from(&(-(&bkd * &self.c)));
        acl.view_mut((n, n), (nk, nk)).copy_from(&akd);
        Ok(eigenvalues(&acl)?
            .iter()
            .map(|l| l.norm())
            .fold(0.0, f64::max))
    }

    fn eval(&self, s: Complex<f64>) -> Result<DMatrix<Complex<f64>>, SynthError> {
        let n = self.nx();
        let d = self.d.map(|v| Complex::new(v, 0.0));
        if n == 0 {
            return Ok(d);
        }
        let m = DMatrix::<Complex<f64>>::from_fn(n, n, |i, j| {
            let v = Complex::new(-self.a[(i, j)], 0.0);
            if i == j { v + s } else { v }
        });
        let b = self.b.map(|v| Complex::new(v, 0.0));
        let x = m
            .lu()
            .solve(&b)
            .ok_or_else(|| SynthError::Numerical(format!("sI - A singular at s = {s}")))?;
        let c = self.c.map(|v| Complex::new(v, 0.0));
        Ok(c * x + d)
    }

    fn sigma_max(&self, w: f64) -> Result<f64, SynthError> {
        let g = self.eval(Complex::new(0.0, w))?;
        Ok(max_singular_complex(&g))
    }

    fn poles(&self) -> Result<Vec<Complex<f64>>, SynthError> {
        Ok(eigenvalues(&self.a)?)
    }

    fn spectral_abscissa(&self) -> Result<f64, SynthError> {
        Ok(self
            .poles()?
            .iter()
            .map(|p| p.re)
            .fold(f64::NEG_INFINITY, f64::max))
    }

    fn is_stable(&self) -> bool {
        self.nx() == 0 || self.spectral_abscissa().is_ok_and(|a| a < 0.0)
    }

    fn hinf_norm(&self, rel_tol: f64) -> Result<(f64, f64), SynthError> {
        let abscissa = if self.nx() == 0 {
            f64::NEG_INFINITY
        } else {
            self.spectral_abscissa()?
        };
        if abscissa >= 0.0 {
            return Err(SynthError::Unstable(abscissa));
        }
        let mut gl = max_singular_real(&self.d);
        let mut wpeak = f64::INFINITY;
        // Initial lower bound: DC, and the frequencies of all poles (the B–S choice of the most
        // lightly damped pole is contained in this set; trying them all costs little).
        let mut cands = vec![0.0];
        for p in self.poles()? {
            cands.push(p.norm());
            if p.im.abs() > 0.0 {
                cands.push(p.im.abs());
            }
        }
        for w in cands {
            let s = self.sigma_max(w)?;
            if s > gl {
                gl = s;
                wpeak = w;
            }
        }
        if self.nx() == 0 || gl == 0.0 {
            return Ok((gl, wpeak));
        }
        for _ in 0..60 {
            let g = (1.0 + 2.0 * rel_tol) * gl;
            let ws = imaginary_axis_crossings(self, g)?;
            if ws.is_empty() {
                return Ok(((gl + g) * 0.5, wpeak));
            }
            // Test the crossings themselves and the midpoints between consecutive crossings: the
            // peaks lie in between (B–S).
            let mut probe = ws.clone();
            for k in 0..ws.len().saturating_sub(1) {
                probe.push(0.5 * (ws[k] + ws[k + 1]));
            }
            let old = gl;
            for w in probe {
                let s = self.sigma_max(w)?;
                if s > gl {
                    gl = s;
                    wpeak = w;
                }
            }
            if gl <= old * (1.0 + rel_tol) {
                // Crossings that do not raise the lower bound are rounding artefacts of
                // eigenvalues close to the axis: the bracket [gl, g] is already tight.
                return Ok(((gl + g) * 0.5, wpeak));
            }
        }
        Err(SynthError::Numerical(
            "H-infinity norm iteration did not converge".into(),
        ))
    }
}

/// Frequencies `w >= 0` at which `gamma` is a singular value of `G(jw)`: the imaginary
/// eigenvalues of the Hamiltonian `H(gamma)`.
fn imaginary_axis_crossings(this: &StateSpace, gamma: f64) -> Result<Vec<f64>, SynthError> {
    let n = this.nx();
    let (p, m) = this.d.shape();
    let g2 = gamma * gamma;
    // R = D'D - g^2 I, S = D D' - g^2 I (both negative definite since g > sigma(D))
    let r = this.d.transpose() * &this.d - DMatrix::<f64>::identity(m, m) * g2;
    let s = &this.d * this.d.transpose() - DMatrix::<f64>::identity(p, p) * g2;
    let ri = r
        .try_inverse()
        .ok_or_else(|| SynthError::Numerical("Hamiltonian: D'D - g^2 I singular".into()))?;
    let si = s
        .try_inverse()
        .ok_or_else(|| SynthError::Numerical("Hamiltonian: D D' - g^2 I singular".into()))?;
    let dt = this.d.transpose();
    let h11 = &this.a - &this.b * &ri * &dt * &this.c;
    let h12 = -(&this.b * &ri * this.b.transpose()) * gamma;
    let h21 = this.c.transpose() * &si * &this.c * gamma;
    let h22 = -this.a.transpose() + this.c.transpose() * &this.d * &ri * this.b.transpose();
    let mut h = DMatrix::zeros(2 * n, 2 * n);
    h.view_mut((0, 0), (n, n)).copy_from(&h11);
    h.view_mut((0, n), (n, n)).copy_from(&h12);
    h.view_mut((n, 0), (n, n)).copy_from(&h21);
    h.view_mut((n, n), (n, n)).copy_from(&h22);
    let scale = h.abs().max().max(1.0);
    let mut ws: Vec<f64> = eigenvalues(&h)?
        .iter()
        .filter(|l| l.im >= 0.0 && l.re.abs() <= 1e-8 * scale.max(l.norm()))
        .map(|l| l.im)
        .collect();
    ws.sort_by(|a, b| a.total_cmp(b));
    ws.dedup_by(|a, b| (*a - *b).abs() <= 1e-10 * b.abs().max(1.0));
    Ok(ws)
}

pub use lpv_file::eig::{balancing_scaling, eigenvalues};

/// The block-diagonal matrix `diag(a, b)`.
pub fn block_diag(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    let mut m = DMatrix::zeros(a.nrows() + b.nrows(), a.ncols() + b.ncols());
    m.view_mut((0, 0), a.shape()).copy_from(a);
    m.view_mut((a.nrows(), a.ncols()), b.shape()).copy_from(b);
    m
}

/// Largest singular value of a real matrix (0 for an empty one).
pub fn max_singular_real(m: &DMatrix<f64>) -> f64 {
    if m.is_empty() {
        return 0.0;
    }
    m.clone().svd(false, false).singular_values.max()
}

/// Largest singular value of a complex matrix (0 for an empty one).
pub fn max_singular_complex(m: &DMatrix<Complex<f64>>) -> f64 {
    if m.is_empty() {
        return 0.0;
    }
    m.clone().svd(false, false).singular_values.max()
}

/// Peak of `sigma_max(G(jw))` over a log-spaced grid; a dense sweep is the independent check
/// of `hinf_norm` used in tests and reports.
pub fn sweep_peak(
    sys: &StateSpace,
    w_lo: f64,
    w_hi: f64,
    points: usize,
) -> Result<f64, SynthError> {
    let mut peak = sigma_at(sys, 0.0)?;
    let (l0, l1) = (w_lo.ln(), w_hi.ln());
    for k in 0..points {
        let w = (l0 + (l1 - l0) * k as f64 / (points - 1).max(1) as f64).exp();
        peak = peak.max(sigma_at(sys, w)?);
    }
    Ok(peak)
}

fn sigma_at(sys: &StateSpace, w: f64) -> Result<f64, SynthError> {
    sys.sigma_max(w)
}

/// Eigen-decomposition-based orthonormal basis of the kernel of a full-row-rank wide matrix `m`.
pub fn kernel_basis(m: &DMatrix<f64>) -> Result<DMatrix<f64>, SynthError> {
    let (r, k) = m.shape();
    let mmt = m * m.transpose();
    let inv = mmt.try_inverse().ok_or_else(|| {
        SynthError::Numerical("kernel basis: matrix does not have full row rank".into())
    })?;
    // Projector onto ker(m): eigenvalues exactly 0 or 1, so the split is well conditioned.
    let proj = DMatrix::<f64>::identity(k, k) - m.transpose() * inv * m;
    let proj = (&proj + proj.transpose()) * 0.5;
    let eig = proj.symmetric_eigen();
    let mut idx: Vec<usize> = (0..k).collect();
    idx.sort_by(|&i, &j| eig.eigenvalues[j].total_cmp(&eig.eigenvalues[i]));
    let dim = k - r;
    let mut basis = DMatrix::zeros(k, dim);
    for (c, &i) in idx.iter().take(dim).enumerate() {
        basis.set_column(c, &eig.eigenvectors.column(i));
    }
    Ok(basis)
}

/// A column vector of `v`.
pub fn dvec(v: &[f64]) -> DVector<f64> {
    DVector::from_column_slice(v)
}
