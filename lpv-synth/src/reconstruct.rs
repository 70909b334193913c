//! Explicit controller reconstruction from (R, S, gamma) at one grid point.
//!
//! Gahinet & Apkarian (1994, §4): with `M N' = I - R S`, the closed-loop Lyapunov matrix
//! `X_cl = [I S; 0 N'] [R I; M' 0]^-1` is fixed, and the controller `Omega = [Ak Bk; Ck Dk]`
//! solves the bounded-real LMI `Gamma + U Omega V + (U Omega V)' < 0`, affine in Omega. Instead of
//! a second SDP, the central solution of Iwasaki & Skelton (1994, "All controllers for the general
//! H-infinity control problem", Automatica 30(8)), `Omega = -rho U' Phi V' (V Phi V')^-1` with
//! `Phi = (rho U U' - Gamma)^-1`, is used in its rho -> infinity limit, in closed form (see
//! [`controller`]). Since R, S (hence M, N, X_cl) are
//! common to all grid points, every point's controller lives in one state basis and entry-wise
//! interpolation between points is meaningful.

use nalgebra::DMatrix;

use crate::SynthError;
use crate::lmi::Blocks;
use crate::ss::{StateSpace, kernel_basis};

/// The part of the reconstruction that is the same at every grid point.
#[derive(Clone, Debug)]
pub struct CommonBasis {
    /// The closed-loop Lyapunov matrix `X_cl` built from R and S.
    pub xcl: DMatrix<f64>,
    /// `X_cl^{-1/2}`.
    pub xcl_inv_sqrt: DMatrix<f64>,
    /// The gamma the controllers are reconstructed for.
    pub gamma: f64,
}

impl CommonBasis {
    /// `X_cl` and its inverse square root from the LMI solution (R, S) at `gamma`.
    pub fn new(r: &DMatrix<f64>, s: &DMatrix<f64>, gamma: f64) -> Result<Self, SynthError> {
        let n = r.nrows();
        let e = DMatrix::<f64>::identity(n, n) - r * s;
        let svd = e.svd(true, true);
        let (Some(u), Some(vt)) = (svd.u, svd.v_t) else {
            return Err(SynthError::Numerical("SVD of I - R S failed".into()));
        };
        let smin = svd.singular_values.min();
        let smax = svd.singular_values.max();
        if smin <= 1e-12 * smax.max(1.0) {
            return Err(SynthError::Numerical(format!(
                "I - R S is singular (sigma_min {smin:.3e}): the coupling [R I; I S] is not \
                 strictly positive; increase the gamma back-off"
            )));
        }
        let sq = svd.singular_values.map(f64::sqrt);
        let m = &u * DMatrix::from_diagonal(&sq);
        let nmat = vt.transpose() * DMatrix::from_diagonal(&sq);
        let mut p1 = DMatrix::zeros(2 * n, 2 * n);
        p1.view_mut((0, 0), (n, n)).copy_from(r);
        p1.view_mut((0, n), (n, n))
            .copy_from(&DMatrix::identity(n, n));
        p1.view_mut((n, 0), (n, n)).copy_from(&m.transpose());
        let mut p2 = DMatrix::zeros(2 * n, 2 * n);
        p2.view_mut((0, 0), (n, n))
            .copy_from(&DMatrix::identity(n, n));
        p2.view_mut((0, n), (n, n)).copy_from(s);
        p2.view_mut((n, n), (n, n)).copy_from(&nmat.transpose());
        let p1inv = p1
            .try_inverse()
            .ok_or_else(|| SynthError::Numerical("[R I; M' 0] is singular".into()))?;
        let x = &p2 * p1inv;
        let xcl = (&x + x.transpose()) * 0.5;
        let eig = xcl.clone().symmetric_eigen();
        let lmin = eig.eigenvalues.min();
        if lmin <= 0.0 {
            return Err(SynthError::Numerical(format!(
                "closed-loop Lyapunov matrix not positive definite (min eigenvalue {lmin:.3e}): \
                 the coupling [R I; I S] is not strictly positive"
            )));
        }
        let isq = eig.eigenvalues.map(|l| 1.0 / l.sqrt());
        let xcl_inv_sqrt =
            &eig.eigenvectors * DMatrix::from_diagonal(&isq) * eig.eigenvectors.transpose();
        Ok(Self {
            xcl,
            xcl_inv_sqrt,
            gamma,
        })
    }
}

/// Data of the affine BRL at one point: `Gamma + U Omega V + (U Omega V)'`.
struct Brl {
    gamma_m: DMatrix<f64>,
    u: DMatrix<f64>,
    v: DMatrix<f64>,
    n: usize,
    nu: usize,
    ny: usize,
}

fn brl(p: &Blocks, basis: &CommonBasis) -> Brl {
    let n = p.a.nrows();
    let nk = n;
    let (nw, nu) = (p.b1.ncols(), p.b2.ncols());
    let (nz, ny) = (p.c1.nrows(), p.c2.nrows());
    let nc = n + nk;
    let x = &basis.xcl;
    let g = basis.gamma;
    let mut a0 = DMatrix::zeros(nc, nc);
    a0.view_mut((0, 0), (n, n)).copy_from(&p.a);
    let mut b0 = DMatrix::zeros(nc, nw);
    b0.view_mut((0, 0), (n, nw)).copy_from(&p.b1);
    let mut c0 = DMatrix::zeros(nz, nc);
    c0.view_mut((0, 0), (nz, n)).copy_from(&p.c1);
    // B~ = [0 B2; I 0], C~ = [0 I; C2 0], D~12 = [0 D12], D~21 = [0; D21]
    let mut bt = DMatrix::zeros(nc, nk + nu);
    bt.view_mut((0, nk), (n, nu)).copy_from(&p.b2);
    bt.view_mut((n, 0), (nk, nk))
        .copy_from(&DMatrix::identity(nk, nk));
    let mut ct = DMatrix::zeros(nk + ny, nc);
    ct.view_mut((0, n), (nk, nk))
        .copy_from(&DMatrix::identity(nk, nk));
    ct.view_mut((nk, 0), (ny, n)).copy_from(&p.c2);
    let mut d12t = DMatrix::zeros(nz, nk + nu);
    d12t.view_mut((0, nk), (nz, nu)).copy_from(&p.d12);
    let mut d21t = DMatrix::zeros(nk + ny, nw);
    d21t.view_mut((nk, 0), (ny, nw)).copy_from(&p.d21);

    let m = nc + nw + nz;
    let mut gm = DMatrix::zeros(m, m);
    let xa = x * &a0;
    gm.view_mut((0, 0), (nc, nc))
        .copy_from(&(&xa + xa.transpose()));
    let xb = x * &b0;
    gm.view_mut((0, nc), (nc, nw)).copy_from(&xb);
    gm.view_mut((nc, 0), (nw, nc)).copy_from(&xb.transpose());
    gm.view_mut((0, nc + nw), (nc, nz))
        .copy_from(&c0.transpose());
    gm.view_mut((nc + nw, 0), (nz, nc)).copy_from(&c0);
    gm.view_mut((nc, nc + nw), (nw, nz))
        .copy_from(&p.d11.transpose());
    gm.view_mut((nc + nw, nc), (nz, nw)).copy_from(&p.d11);
    for i in nc..m {
        gm[(i, i)] = -g;
    }
    let mut u = DMatrix::zeros(m, nk + nu);
    u.view_mut((0, 0), (nc, nk + nu)).copy_from(&(x * &bt));
    u.view_mut((nc + nw, 0), (nz, nk + nu)).copy_from(&d12t);
    let mut v = DMatrix::zeros(nk + ny, m);
    v.view_mut((0, 0), (nk + ny, nc)).copy_from(&ct);
    v.view_mut((0, nc), (nk + ny, nw)).copy_from(&d21t);
    // Congruence with T = blkdiag(X_cl^-1/2, I, I): an equivalent LMI in which the two
    // projections have comparable scales. Without it the U-side projection is shrunk by
    // ||X_cl||^2 and the explicit formula loses every significant digit.
    let mut t = DMatrix::<f64>::identity(m, m);
    t.view_mut((0, 0), (nc, nc)).copy_from(&basis.xcl_inv_sqrt);
    let gm = t.transpose() * gm * &t;
    let gm = (&gm + gm.transpose()) * 0.5;
    let u = t.transpose() * u;
    let v = v * &t;
    Brl {
        gamma_m: gm,
        u,
        v,
        n,
        nu,
        ny,
    }
}

/// Largest eigenvalues of the two projections of the bounded-real LMI at X_cl
/// (`W_perp' Gamma W_perp`, `V_perp' Gamma V_perp`): both negative iff a controller exists for
/// this X_cl. Used to explain reconstruction failures.
pub fn projections(p: &Blocks, basis: &CommonBasis) -> Result<(f64, f64), SynthError> {
    let b = brl(p, basis);
    let wp = kernel_basis(&b.u.transpose())?;
    let vp = kernel_basis(&b.v)?;
    let pu = wp.transpose() * &b.gamma_m * &wp;
    let pv = vp.transpose() * &b.gamma_m * &vp;
    let mx = |m: DMatrix<f64>| {
        ((&m + m.transpose()) * 0.5)
            .symmetric_eigen()
            .eigenvalues
            .max()
    };
    Ok((mx(pu), mx(pv)))
}

/// Controller at one grid point. Returns the controller and the largest eigenvalue of the
/// bounded-real LMI it achieves at X_cl (negative = certified for gamma).
///
/// Closed form: with `U = W Sigma Z'` (thin SVD), `W_perp` spanning ker U', `G = [W W_perp]'
/// Gamma [W W_perp]`, `Q = -G22 > 0` (the projection certified by the R-LMI) and `V1 = V W`,
/// `V2 = V W_perp`, the Schur complement of the BRL is
/// `F0 + Oh E + E' Oh' + Oh H Oh'` with `Oh = Sigma Z' Omega`, `F0 = G11 + G12 Q^-1 G21`,
/// `E = V1 + V2 Q^-1 G21`, `H = V2 Q^-1 V2' > 0`. Its matrix minimiser `Oh = -E' H^-1` is the
/// rho -> infinity limit of the Iwasaki–Skelton central solution, computed without forming
/// `rho U U' - Gamma` (which cancels catastrophically when the LMI margins are small), and it is
/// a solution whenever any controller is: `F0 - E' H^-1 E < 0` is the S-side projection.
pub fn controller(p: &Blocks, basis: &CommonBasis) -> Result<(StateSpace, f64), SynthError> {
    let b = brl(p, basis);
    let svd = b.u.clone().svd(true, true);
    let (Some(w), Some(zt)) = (svd.u, svd.v_t) else {
        return Err(SynthError::Numerical("SVD of U failed".into()));
    };
    let sig = &svd.singular_values;
    if sig.min() <= 1e-12 * sig.max() {
        return Err(SynthError::Numerical(
            "U lacks full column rank (B2 or D12 rank deficient)".into(),
        ));
    }
    let wp = kernel_basis(&b.u.transpose())?;
    let g = &b.gamma_m;
    let g12 = w.transpose() * g * &wp;
    let q = -(wp.transpose() * g * &wp);
    let q = (&q + q.transpose()) * 0.5;
    let qmin = q.clone().symmetric_eigen().eigenvalues.min();
    if qmin <= 0.0 {
        return Err(SynthError::Numerical(format!(
            "projected bounded-real LMI (R side) fails, max eigenvalue {:.3e}: the Lyapunov pair \
             does not certify gamma here",
            -qmin
        )));
    }
    let qinv = q
        .try_inverse()
        .ok_or_else(|| SynthError::Numerical("projected LMI singular".into()))?;
    let v1 = &b.v * &w;
    let v2 = &b.v * &wp;
    let h = &v2 * &qinv * v2.transpose();
    let e = &v1 + &v2 * &qinv * g12.transpose();
    let hinv = ((&h + h.transpose()) * 0.5).try_inverse().ok_or_else(|| {
        SynthError::Numerical("V W_perp lacks full row rank: C2 or D21 rank deficient".into())
    })?;
    let oh = -(e.transpose() * hinv);
    let sinv = DMatrix::from_diagonal(&sig.map(|v| 1.0 / v));
    let omega = zt.transpose() * sinv * oh;
    let uov = &b.u * &omega * &b.v;
    let lmi = g + &uov + uov.transpose();
    let lmi = (&lmi + lmi.transpose()) * 0.5;
    let worst = lmi.symmetric_eigen().eigenvalues.max();
    let (nk, nu, ny) = (b.n, b.nu, b.ny);
    let k = StateSpace::new(
        omega.view((0, 0), (nk, nk)).into_owned(),
        omega.view((0, nk), (nk, ny)).into_owned(),
        omega.view((nk, 0), (nu, nk)).into_owned(),
        omega.view((nk, nk), (nu, ny)).into_owned(),
    )?;
    Ok((k, worst))
}
