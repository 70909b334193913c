//! The sampled closed loop of flock and vehicles, linearised about the equilibrium lattice: a
//! stability check that is not vacuous.
//!
//! Theorem 2 ([`crate::theorem2`]) cannot certify any physical vehicle: its tracking gain
//! `gamma_out` bounds `sup |S|` of the vehicles' loops, and for a strictly proper loop
//! `sup |S| >= 1`, so `gamma_out >= 1`, while the condition needs `gamma_out < c / (K1 + K2) < 1`.
//! This module asks the question directly instead: is the loop the co-simulation runs stable?
//!
//! * **Flock**: the held step of the coupling ([`crate::network`]) about the perfect-tracking
//!   equilibrium `q* = x*`, `p* = v* = 0`, with the Jacobians of the network's accelerations
//!   with respect to the positions and velocities (central differences of
//!   [`Dynamics::accelerations`], the field re-sampled at the perturbed positions). The
//!   carried gradient `grad F(x) + hess F(x) (q - x)` is, to first order, `grad F` at `q`, so
//!   in `reference` the same Jacobians act on `(q, p)`. The tethers' dead zone linearises to 0
//!   for `delta > 0` (the equilibrium is inside it) and to the identity for `delta = 0`.
//! * **Vehicles**: per world axis a second-order tracking loop of bandwidth `wb` and damping
//!   `zeta` ([`VehicleLoop`], one per axis: [`VehicleAxes`]), following what auv.fmu follows
//!   within a step, the ramp `q_c + p_c (t - t_c)` from the references sampled at the step
//!   start: its error `e = x - r` obeys `e'' = -wb^2 e - 2 zeta wb e'`, discretised exactly.
//!   The loops are not assumed: shoal identifies them from auv.fmu's own model by fitting
//!   [`VehicleLoop::fit_step`] to the vehicle's simulated response to a reference step along
//!   each axis (shoal's `vehicle_identification`, which reports the fit's RMS beside it). The
//!   model leaves out the vehicle's nonlinearity, its heading (the axes stay the world's) and
//!   the handle-point geometry; the fit's RMS says how much of the response that costs.
//! * **Ordering**: Jacobi (every component from the values at `t_k`, the vehicles get `q_k`)
//!   or Gauss-Seidel in the scenarios' order field, flock, vehicles (the vehicles get the
//!   references of `t_{k+1}`, the flock the vehicles' `x_k`). The field's gradient is taken at
//!   `x_k` in both: the extra step of lag Jacobi gives field.fmu's outputs (`grad F(x_{k-1})`
//!   beside `x_k`, which makes the `reference` coupling's correction err by `hess F v h`) is not
//!   modelled; the scenarios run Gauss-Seidel for that reason.
//!
//! The loop is `z_{k+1} = M z_k` with `z = (q, p, x, v)`; it is stable iff the spectral radius
//! `rho(M) < 1`, reported with the margin `1 - rho`.

use nalgebra::DMatrix;
use serde::Serialize;

use crate::neighbors::CellGrid;
use crate::network::{Coupling, Dynamics, FieldSample, HeldStep, Network, Params};

/// The vehicles' tracking loop, per axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct VehicleLoop {
    /// Bandwidth (rad/s).
    pub wb: f64,
    /// Damping ratio.
    pub zeta: f64,
}

impl VehicleLoop {
    /// The exact step of length `h` from `(x, v)` with the ramp reference `q_c + p_c t` held:
    /// coefficients `[[x_x, x_v, x_q, x_p], [v_x, v_v, v_q, v_p]]`.
    pub fn step(&self, h: f64) -> [[f64; 4]; 2] {
        let a = nalgebra::Matrix2::new(0.0, 1.0, -self.wb * self.wb, -2.0 * self.zeta * self.wb);
        let e = (a * h).exp();
        let (e00, e01, e10, e11) = (e[(0, 0)], e[(0, 1)], e[(1, 0)], e[(1, 1)]);
        // x1 = q_c + h p_c + e00 (x - q_c) + e01 (v - p_c); v1 = p_c + e10 (x - q_c) + e11 (v - p_c).
        [[e00, e01, 1.0 - e00, h - e01], [e10, e11, -e10, 1.0 - e11]]
    }

    /// The positions at `h, 2h, ..., n h` after the reference steps from 0 to `amplitude` (held,
    /// zero reference velocity) with the vehicle at rest at 0.
    pub fn step_response(&self, h: f64, n: usize, amplitude: f64) -> Vec<f64> {
        self.ramp_response(h, n, amplitude, 0.0)
    }

    /// The positions at `h, 2h, ..., n h` after the reference steps from 0 to `amplitude` and
    /// moves on at `speed` from there (`amplitude + speed t`, velocity `speed`), the vehicle at
    /// rest at 0.
    pub fn ramp_response(&self, h: f64, n: usize, amplitude: f64, speed: f64) -> Vec<f64> {
        let c = self.step(h);
        let (mut x, mut v) = (0.0, 0.0);
        (0..n)
            .map(|k| {
                let q = amplitude + speed * k as f64 * h;
                (x, v) = (
                    c[0][0] * x + c[0][1] * v + c[0][2] * q + c[0][3] * speed,
                    c[1][0] * x + c[1][1] * v + c[1][2] * q + c[1][3] * speed,
                );
                x
            })
            .collect()
    }

    /// The loop whose [`VehicleLoop::step_response`] fits `samples` (positions at `h, 2h, ...`
    /// after a reference step of `amplitude`) best in the least-squares sense, and the RMS of
    /// what it misses (m). A grid over `wb` in [0.02, 20] rad/s (logarithmic) and `zeta` in
    /// [0.05, 5], refined five times about the best point: two parameters, no gradient needed,
    /// and no local minimum of a coarse start can trap it (nalgebra and the workspace have no
    /// bounded least-squares solver, so it is written here).
    pub fn fit_step(h: f64, amplitude: f64, samples: &[f64]) -> (VehicleLoop, f64) {
        Self::fit_ramp(h, amplitude, 0.0, samples)
    }

    /// [`VehicleLoop::fit_step`] for the reference of [`VehicleLoop::ramp_response`].
    pub fn fit_ramp(h: f64, amplitude: f64, speed: f64, samples: &[f64]) -> (VehicleLoop, f64) {
        let cost = |vl: VehicleLoop| -> f64 {
            let model = vl.ramp_response(h, samples.len(), amplitude, speed);
            let sq: f64 = model
                .iter()
                .zip(samples)
                .map(|(m, s)| (m - s).powi(2))
                .sum();
            (sq / samples.len() as f64).sqrt()
        };
        let (mut lw, mut lz) = ((0.02f64).ln(), (0.05f64).ln());
        let (mut hw, mut hz) = ((20.0f64).ln(), (5.0f64).ln());
        let mut best = (VehicleLoop { wb: 1.0, zeta: 1.0 }, f64::INFINITY);
        const N: usize = 40;
        for _ in 0..6 {
            for i in 0..=N {
                for j in 0..=N {
                    let vl = VehicleLoop {
                        wb: (lw + (hw - lw) * i as f64 / N as f64).exp(),
                        zeta: (lz + (hz - lz) * j as f64 / N as f64).exp(),
                    };
                    let c = cost(vl);
                    if c < best.1 {
                        best = (vl, c);
                    }
                }
            }
            // Refine: four grid cells either side of the best point.
            let (cw, cz) = (best.0.wb.ln(), best.0.zeta.ln());
            let (dw, dz) = (4.0 * (hw - lw) / N as f64, 4.0 * (hz - lz) / N as f64);
            (lw, hw, lz, hz) = (cw - dw, cw + dw, cz - dz, cz + dz);
        }
        best
    }
}

/// The vehicles' loops along the world axes x, y, z (identical vehicles; z unused in planar
/// mode).
pub type VehicleAxes = [VehicleLoop; 3];

/// The field's gradients and Hessians at the positions `x`.
fn sample_at(
    field: &dyn Fn(&[f64; 3]) -> FieldSample,
    x: &[[f64; 3]],
) -> (Vec<[f64; 3]>, Vec<[f64; 6]>) {
    x.iter()
        .map(|x| {
            let s = field(x);
            (s.grad, s.hess)
        })
        .unzip()
}

/// The Jacobians of the accelerations at `(x, v = 0)`, with the field sampled at the
/// positions: `(d a / d x, d a / d v)`, `n dims` square, by central differences.
pub fn jacobians(
    dynamics: &Dynamics,
    x: &[[f64; 3]],
    field: &dyn Fn(&[f64; 3]) -> FieldSample,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let dims = if dynamics.params.planar() { 2 } else { 3 };
    let n = x.len();
    let m = n * dims;
    let mut grid = CellGrid::new();
    let mut eval = |x: &[[f64; 3]], v: &[[f64; 3]]| {
        let (grad, hess) = sample_at(field, x);
        let mut out = vec![[0.0; 3]; n];
        dynamics.accelerations(&mut grid, x, v, &grad, &hess, &mut out);
        out
    };
    // Steps small against the lattice's length scale d (and the field's), large against rounding.
    let (dx, dv) = (1e-5 * dynamics.params.d, 1e-5);
    let v0 = vec![[0.0; 3]; n];
    let (mut ax, mut av) = (DMatrix::zeros(m, m), DMatrix::zeros(m, m));
    for col in 0..m {
        let (i, k) = (col / dims, col % dims);
        for (jac, step, by_position) in [(&mut ax, dx, true), (&mut av, dv, false)] {
            let (mut xp, mut xm, mut vp, mut vm) = (x.to_vec(), x.to_vec(), v0.clone(), v0.clone());
            if by_position {
                xp[i][k] += step;
                xm[i][k] -= step;
            } else {
                vp[i][k] += step;
                vm[i][k] -= step;
            }
            let (plus, minus) = (eval(&xp, &vp), eval(&xm, &vm));
            for row in 0..m {
                let (j, l) = (row / dims, row % dims);
                jac[(row, col)] = (plus[j][l] - minus[j][l]) / (2.0 * step);
            }
        }
    }
    (ax, av)
}

/// The linearised sampled loop `M` (`z = (q, p, x, v)`, `4 n dims` square) of the coupling
/// `params.coupling` with step `h`, from the Jacobians of [`jacobians`].
pub fn loop_matrix(
    params: &Params,
    ax: &DMatrix<f64>,
    av: &DMatrix<f64>,
    h: f64,
    vehicle: &VehicleAxes,
    gauss_seidel: bool,
) -> DMatrix<f64> {
    let m = ax.nrows();
    let dims = if params.planar() { 2 } else { 3 };
    let eye = DMatrix::<f64>::identity(m, m);
    // The flock's rows [q1; p1] as blocks over (q, p, x, v).
    let mut flock = DMatrix::zeros(2 * m, 4 * m);
    let mut put = |row: usize, col: usize, block: &DMatrix<f64>| {
        let mut view = flock.view_mut((row * m, col * m), (m, m));
        view += block;
    };
    // HeldStep is linear in all its arguments: its coefficients are its values at unit inputs.
    let unit = |f: &dyn Fn([f64; 5]) -> (f64, f64)| -> [(f64, f64); 5] {
        std::array::from_fn(|j| {
            let mut e = [0.0; 5];
            e[j] = 1.0;
            f(e)
        })
    };
    match params.coupling {
        Coupling::Measured => {
            // Arguments (q, p, x, v, a); a = Ax x + Av v.
            let held = HeldStep::new(h, params.tether_q, params.tether_p);
            let c = unit(&|e| held.advance(e[0], e[1], e[2], e[3], e[4]));
            for (row, pick) in [(0, 0usize), (1, 1)] {
                let k = |j: usize| if pick == 0 { c[j].0 } else { c[j].1 };
                put(row, 0, &(&eye * k(0)));
                put(row, 1, &(&eye * k(1)));
                put(row, 2, &(&eye * k(2) + ax * k(4)));
                put(row, 3, &(&eye * k(3) + av * k(4)));
            }
        }
        Coupling::Reference => {
            // Arguments (q, p, uq, up); uq = -tq (q - x), up = a - tp (p - v), a = Ax q + Av p.
            let (tq, tp) = if params.delta > 0.0 {
                (0.0, 0.0)
            } else {
                (params.tether_q, params.tether_p)
            };
            let held = HeldStep::new(h, 0.0, 0.0);
            let c = unit(&|e| held.advance_inputs(e[0], e[1], e[2], e[3]));
            for (row, pick) in [(0, 0usize), (1, 1)] {
                let k = |j: usize| if pick == 0 { c[j].0 } else { c[j].1 };
                put(row, 0, &(&eye * (k(0) - k(2) * tq) + ax * k(3)));
                put(row, 1, &(&eye * (k(1) - k(3) * tp) + av * k(3)));
                put(row, 2, &(&eye * (k(2) * tq)));
                put(row, 3, &(&eye * (k(3) * tp)));
            }
        }
    }
    // The vehicles' step per axis: coefficient `c` of the output `r` (x, v) on (x, v, q, p) as a
    // diagonal over the state index 3 i + k (i the agent, k the axis).
    let steps: Vec<[[f64; 4]; 2]> = vehicle[..dims].iter().map(|v| v.step(h)).collect();
    let diag = |r: usize, c: usize| -> DMatrix<f64> {
        DMatrix::from_diagonal(&nalgebra::DVector::from_fn(m, |row, _| {
            steps[row % dims][r][c]
        }))
    };
    let mut out = DMatrix::zeros(4 * m, 4 * m);
    out.view_mut((0, 0), (2 * m, 4 * m)).copy_from(&flock);
    for r in 0..2 {
        let row = 2 + r;
        // The vehicle's own state.
        let mut own = out.view_mut((row * m, 2 * m), (m, m));
        own += diag(r, 0);
        let mut own = out.view_mut((row * m, 3 * m), (m, m));
        own += diag(r, 1);
        // The references it follows: q_k, p_k (Jacobi) or q_{k+1}, p_{k+1} (Gauss-Seidel).
        if gauss_seidel {
            let refs = diag(r, 2) * flock.rows(0, m) + diag(r, 3) * flock.rows(m, m);
            let mut view = out.view_mut((row * m, 0), (m, 4 * m));
            view += refs;
        } else {
            let mut q = out.view_mut((row * m, 0), (m, m));
            q += diag(r, 2);
            let mut p = out.view_mut((row * m, m), (m, m));
            p += diag(r, 3);
        }
    }
    out
}

/// The largest eigenvalue modulus.
pub fn spectral_radius(m: &DMatrix<f64>) -> Option<f64> {
    let schur = nalgebra::linalg::Schur::try_new(m.clone(), 1e-13, 100_000)?;
    Some(
        schur
            .complex_eigenvalues()
            .iter()
            .map(|z| z.norm())
            .fold(0.0, f64::max),
    )
}

/// One coupling's verdict.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Verdict {
    /// `rho(M)`.
    pub spectral_radius: f64,
    /// `1 - rho(M)`: > 0 stable.
    pub margin: f64,
}

/// The check for both couplings, as summary.json reports it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SampledLoop {
    /// The vehicles' loops along x, y, z.
    pub vehicle: VehicleAxes,
    /// Communication step (s).
    pub h: f64,
    /// `"jacobi"` or `"gauss-seidel"`.
    pub ordering: &'static str,
    /// Largest |p| of the equilibrium found (m/s): how well it settled.
    pub equilibrium_speed: f64,
    /// Eq. (9).
    pub measured: Verdict,
    /// The filter on its own state.
    pub reference: Verdict,
}

/// The perfect-tracking equilibrium reached from `q0` at rest after `settle` seconds of the
/// flock's held step `h` (a fixed point of that step is one of the ideal flock: there `p = 0`
/// and the accelerations vanish), and the largest `|p|` left (m/s).
pub fn equilibrium(
    params: &Params,
    q0: &[[f64; 3]],
    field: &dyn Fn(&[f64; 3]) -> FieldSample,
    h: f64,
    settle: f64,
) -> Result<(Vec<[f64; 3]>, f64), crate::FlockError> {
    let measured = Params {
        coupling: Coupling::Measured,
        ..params.clone()
    };
    let mut net = Network::new(measured, q0.to_vec(), vec![[0.0; 3]; q0.len()])?;
    for _ in 0..(settle / h).ceil() as usize {
        let (x, v) = (net.q().to_vec(), net.p().to_vec());
        let (grad, hess) = sample_at(field, &x);
        net.step_measured(
            h,
            &crate::Measured {
                x: &x,
                v: &v,
                grad: &grad,
                hess: &hess,
            },
        )?;
    }
    let speed = net
        .p()
        .iter()
        .map(|p| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt())
        .fold(0.0, f64::max);
    Ok((net.q().to_vec(), speed))
}

/// How long [`sampled_loop`] lets the ideal flock settle (s): the lattice's slowest
/// rearrangements take well over the scenarios' 600 s.
pub const SETTLE: f64 = 3000.0;

/// Both couplings' sampled loops about the equilibrium reached from `q0` (speed limits do not
/// act at an equilibrium; the tethers and the dead zone of `params` are kept).
pub fn sampled_loop(
    params: &Params,
    q0: &[[f64; 3]],
    field: &dyn Fn(&[f64; 3]) -> FieldSample,
    h: f64,
    vehicle: VehicleAxes,
    gauss_seidel: bool,
) -> Result<SampledLoop, String> {
    let (eq, equilibrium_speed) =
        equilibrium(params, q0, field, h, SETTLE).map_err(|e| e.to_string())?;
    let dynamics = Dynamics::new(params.clone()).map_err(|e| e.to_string())?;
    let (ax, av) = jacobians(&dynamics, &eq, field);
    let verdict = |coupling| -> Result<Verdict, String> {
        let p = Params {
            coupling,
            ..params.clone()
        };
        let rho = spectral_radius(&loop_matrix(&p, &ax, &av, h, &vehicle, gauss_seidel))
            .ok_or("the eigenvalues of the sampled loop did not converge")?;
        Ok(Verdict {
            spectral_radius: rho,
            margin: 1.0 - rho,
        })
    };
    Ok(SampledLoop {
        vehicle,
        h,
        ordering: if gauss_seidel {
            "gauss-seidel"
        } else {
            "jacobi"
        },
        equilibrium_speed,
        measured: verdict(Coupling::Measured)?,
        reference: verdict(Coupling::Reference)?,
    })
}
