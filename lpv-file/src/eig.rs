//! Eigenvalues of real non-symmetric matrices: balancing, Householder Hessenberg reduction
//! (nalgebra) and the Francis double-shift QR iteration with exceptional shifts (EISPACK `hqr`,
//! in the form of Numerical Recipes §11.6).
//!
//! The one eigenvalue path of shoal: the synthesis' stability and norm checks and auv.fmu's
//! load-time spectral-radius check of the discretised controller both use it.
//!
//! Why our own: nalgebra 0.35's `complex_eigenvalues` iterates without bound and its
//! `Schur::try_new` fails to converge on the closed loops this crate produces (poles from -0.1 to
//! -2e5 in one 24x24 matrix); `hqr`'s exceptional shifts handle them. LAPACK is not an option
//! without foreign-function calls, which the house rules keep in fmu-core.

use nalgebra::{Complex, DMatrix};

use crate::Error;

/// All eigenvalues of the square matrix `m` (complex pairs adjacent), after balancing.
pub fn eigenvalues(m: &DMatrix<f64>) -> Result<Vec<Complex<f64>>, Error> {
    let n = m.nrows();
    if n == 0 {
        return Ok(Vec::new());
    }
    if n == 1 {
        return Ok(vec![Complex::new(m[(0, 0)], 0.0)]);
    }
    let t = balancing_scaling(&[m.abs()], &[DMatrix::zeros(n, 0)], &[DMatrix::zeros(0, n)]);
    let mb = DMatrix::from_fn(n, n, |i, j| m[(i, j)] * t[j] / t[i]);
    let h = mb.hessenberg().h();
    let mut a: Vec<Vec<f64>> = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| if j + 1 >= i { h[(i, j)] } else { 0.0 })
                .collect()
        })
        .collect();
    hqr(&mut a)
}

fn sign(a: f64, b: f64) -> f64 {
    if b >= 0.0 { a.abs() } else { -a.abs() }
}

/// Eigenvalues of an upper Hessenberg matrix (destroyed).
// Index loops kept as in the published algorithm, so that it can be audited line by line.
#[allow(clippy::many_single_char_names, clippy::needless_range_loop)]
fn hqr(a: &mut [Vec<f64>]) -> Result<Vec<Complex<f64>>, Error> {
    let n = a.len();
    let mut wr = vec![0.0; n];
    let mut wi = vec![0.0; n];
    let mut anorm = 0.0;
    for i in 0..n {
        for j in i.saturating_sub(1)..n {
            anorm += a[i][j].abs();
        }
    }
    let mut nn = n as isize - 1;
    let mut t = 0.0;
    let (mut p, mut q, mut r, mut s, mut w, mut x, mut y, mut z);
    while nn >= 0 {
        let mut its = 0;
        loop {
            // Look for a single small subdiagonal element.
            let mut l = nn;
            while l >= 1 {
                let lu = l as usize;
                s = a[lu - 1][lu - 1].abs() + a[lu][lu].abs();
                if s == 0.0 {
                    s = anorm;
                }
                if a[lu][lu - 1].abs() + s == s {
                    a[lu][lu - 1] = 0.0;
                    break;
                }
                l -= 1;
            }
            let nu = nn as usize;
            x = a[nu][nu];
            if l == nn {
                // One root.
                wr[nu] = x + t;
                wi[nu] = 0.0;
                nn -= 1;
                break;
            }
            y = a[nu - 1][nu - 1];
            w = a[nu][nu - 1] * a[nu - 1][nu];
            if l == nn - 1 {
                // Two roots.
                p = 0.5 * (y - x);
                q = p * p + w;
                z = q.abs().sqrt();
                x += t;
                if q >= 0.0 {
                    z = p + sign(z, p);
                    wr[nu - 1] = x + z;
                    wr[nu] = x + z;
                    if z != 0.0 {
                        wr[nu] = x - w / z;
                    }
                    wi[nu - 1] = 0.0;
                    wi[nu] = 0.0;
                } else {
                    wr[nu - 1] = x + p;
                    wr[nu] = x + p;
                    wi[nu - 1] = -z;
                    wi[nu] = z;
                }
                nn -= 2;
                break;
            }
            // LAPACK's budget (dhseqr: 30 max(10, n)); EISPACK's 30 per eigenvalue is too few
            // for the stiff closed loops here (a 34x34 loop at u = 1.14 m/s needed more).
            if its == 30 * n.max(10) {
                return Err(Error::Numerical(format!(
                    "QR iteration for the eigenvalues of a {n}x{n} matrix did not converge"
                )));
            }
            if its > 0 && its % 10 == 0 {
                // Exceptional shift.
                t += x;
                for i in 0..=nu {
                    a[i][i] -= x;
                }
                s = a[nu][nu - 1].abs() + a[nu - 1][nu - 2].abs();
                x = 0.75 * s;
                y = x;
                w = -0.4375 * s * s;
            }
            its += 1;
            // Form the shift and look for two consecutive small subdiagonal elements.
            let lu = l as usize;
            let mut m = nu - 2;
            loop {
                z = a[m][m];
                r = x - z;
                s = y - z;
                p = (r * s - w) / a[m + 1][m] + a[m][m + 1];
                q = a[m + 1][m + 1] - z - r - s;
                r = a[m + 2][m + 1];
                s = p.abs() + q.abs() + r.abs();
                p /= s;
                q /= s;
                r /= s;
                if m == lu {
                    break;
                }
                let u = a[m][m - 1].abs() * (q.abs() + r.abs());
                let v = p.abs() * (a[m - 1][m - 1].abs() + z.abs() + a[m + 1][m + 1].abs());
                if u + v == v {
                    break;
                }
                m -= 1;
            }
            for i in (m + 2)..=nu {
                a[i][i - 2] = 0.0;
                if i != m + 2 {
                    a[i][i - 3] = 0.0;
                }
            }
            // Double QR step on rows l..nn and columns m..nn.
            let mut k = m;
            while k < nu {
                if k != m {
                    p = a[k][k - 1];
                    q = a[k + 1][k - 1];
                    r = 0.0;
                    if k != nu - 1 {
                        r = a[k + 2][k - 1];
                    }
                    x = p.abs() + q.abs() + r.abs();
                    if x != 0.0 {
                        p /= x;
                        q /= x;
                        r /= x;
                    }
                }
                s = sign((p * p + q * q + r * r).sqrt(), p);
                if s != 0.0 {
                    if k == m {
                        if lu != m {
                            a[k][k - 1] = -a[k][k - 1];
                        }
                    } else {
                        a[k][k - 1] = -s * x;
                    }
                    p += s;
                    x = p / s;
                    y = q / s;
                    z = r / s;
                    q /= p;
                    r /= p;
                    for j in k..=nu {
                        p = a[k][j] + q * a[k + 1][j];
                        if k != nu - 1 {
                            p += r * a[k + 2][j];
                            a[k + 2][j] -= p * z;
                        }
                        a[k + 1][j] -= p * y;
                        a[k][j] -= p * x;
                    }
                    let mmin = if nu < k + 3 { nu } else { k + 3 };
                    for row in a.iter_mut().take(mmin + 1).skip(lu) {
                        p = x * row[k] + y * row[k + 1];
                        if k != nu - 1 {
                            p += z * row[k + 2];
                            row[k + 2] -= p * r;
                        }
                        row[k + 1] -= p * q;
                        row[k] -= p;
                    }
                }
                k += 1;
            }
        }
    }
    Ok(wr
        .into_iter()
        .zip(wi)
        .map(|(re, im)| Complex::new(re, im))
        .collect())
}

/// Spectral radius of a square matrix: the largest eigenvalue modulus ([`eigenvalues`]). Should
/// the QR iteration not converge, Gelfand's formula rho = lim ||A^k||^(1/k) with k = 2^12 gives
/// an upper bound tight to about (ln cond / 4096) relative.
pub fn spectral_radius(a: &DMatrix<f64>) -> f64 {
    if a.nrows() == 0 {
        return 0.0;
    }
    if let Ok(ev) = eigenvalues(a) {
        return ev.iter().map(|z| z.norm()).fold(0.0, f64::max);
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

/// Common diagonal balancing for a family of systems (all grid points of an LPV plant) so that a
/// single state coordinate system serves every point: it balances the element-wise maxima.
pub fn balancing_scaling(
    a_abs: &[DMatrix<f64>],
    b_abs: &[DMatrix<f64>],
    c_abs: &[DMatrix<f64>],
) -> Vec<f64> {
    let n = a_abs.first().map_or(0, |a| a.nrows());
    let emax = |ms: &[DMatrix<f64>]| -> Option<DMatrix<f64>> {
        let mut it = ms.iter();
        let first = it.next()?.clone();
        Some(it.fold(first, |acc, m| acc.zip_map(m, f64::max)))
    };
    let (Some(a), Some(b), Some(c)) = (emax(a_abs), emax(b_abs), emax(c_abs)) else {
        return vec![1.0; n];
    };
    let mut t = vec![1.0f64; n];
    // gebal's iteration on |A| with B's rows and C's columns included (ssbal), radix 2.
    for _sweep in 0..100 {
        let mut changed = false;
        for i in 0..n {
            let mut col = 0.0; // column i of [A; C] without the diagonal, in scaled units
            let mut row = 0.0; // row i of [A B]
            for k in 0..n {
                if k != i {
                    col += (a[(k, i)] * t[i] / t[k]).powi(2);
                    row += (a[(i, k)] * t[k] / t[i]).powi(2);
                }
            }
            for r in 0..c.nrows() {
                col += (c[(r, i)] * t[i]).powi(2);
            }
            for j in 0..b.ncols() {
                row += (b[(i, j)] / t[i]).powi(2);
            }
            let (mut col, mut row) = (col.sqrt(), row.sqrt());
            if col == 0.0 || row == 0.0 {
                continue;
            }
            let total = col + row;
            let mut f = 1.0;
            while col < row / 2.0 {
                col *= 2.0;
                row /= 2.0;
                f *= 2.0;
            }
            while col >= row * 2.0 {
                col /= 2.0;
                row *= 2.0;
                f /= 2.0;
            }
            if (col + row) < 0.95 * total && f != 1.0 {
                t[i] *= f;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    t
}
