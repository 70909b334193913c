//! S/KS loop-shaping weights and the augmented (generalised) plant.
//!
//! Generalised plant for a plant `G` (inputs u, outputs y) and a reference `r`:
//! `e = r - G u`, `z = [W_S e; W_KS u]`, measurement `e`, so that the closed loop maps
//! `r -> [W_S S; W_KS K S]`. The controller input is the tracking error, as in the reference
//! controller layout (`x_K' = A x_K + B e`).

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::SynthError;
use crate::ss::{Lti, StateSpace};

/// Sensitivity weight per channel: `W_S(s) = (s/M + w_b) / (s + w_b eps)`.
/// `1/|W_S|` is eps at DC (near-integral action), crosses 1 near `w_b` and tends to `M` (peak
/// sensitivity bound) at high frequency. With `order = 2` the weight is the square of the same
/// form with `M^(1/2)` and `eps^(1/2)`: the same DC and high-frequency bounds, but `1/|W_S|`
/// falls as `s^2` below `w_b`, which asks for a double integrator in the loop, the type a loop
/// needs to follow a ramp (a reference moving at constant speed) without a steady lag.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SensitivityWeight {
    /// Closed-loop bandwidth target, rad/s.
    pub omega_b: f64,
    /// Bound on the sensitivity peak (high-frequency gain of 1/W_S).
    pub peak: f64,
    /// Low-frequency sensitivity bound (DC gain of 1/W_S); small = near-integral action.
    pub eps: f64,
    /// 1 (first order) or 2 (see above).
    #[serde(default = "first_order")]
    pub order: u32,
}

fn first_order() -> u32 {
    1
}

/// Control weight per channel: `W_KS(s) = (1/u_max) (s + w_u/M_u) / (eps_u s + w_u)`, a
/// high-pass: `|K S| <= M_u u_max` at DC, about `u_max` at `w_u` and `eps_u u_max` at high
/// frequency (roll-off).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ControlWeight {
    /// Per-input scale: the control magnitude regarded as "large" (actuator units).
    pub u_max: Vec<f64>,
    /// Corner frequency, rad/s.
    pub omega_u: f64,
    /// Low-frequency allowance (DC gain of 1/W_KS, relative to u_max).
    pub low: f64,
    /// High-frequency bound (relative to u_max); > 0 keeps D12 full rank.
    pub eps_u: f64,
}

/// Weights of one loop.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LoopWeights {
    /// W_S, on the tracking error.
    pub sensitivity: SensitivityWeight,
    /// W_KS, on the control effort.
    pub control: ControlWeight,
}

impl LoopWeights {
    /// Diagonal `W_S` for `ny` channels.
    pub fn w_s(&self, ny: usize) -> Result<StateSpace, SynthError> {
        let s = &self.sensitivity;
        if !(s.omega_b > 0.0 && s.peak > 0.0 && s.eps > 0.0) {
            return Err(SynthError::Config(format!(
                "sensitivity weight needs omega_b, peak, eps > 0 (got {}, {}, {})",
                s.omega_b, s.peak, s.eps
            )));
        }
        let root = match s.order {
            1 => 1.0,
            2 => 0.5,
            k => {
                return Err(SynthError::Config(format!(
                    "sensitivity weight order must be 1 or 2, got {k}"
                )));
            }
        };
        let (peak, eps) = (s.peak.powf(root), s.eps.powf(root));
        // (s/M + wb)/(s + wb eps) = 1/M + (wb - wb eps/M)/(s + wb eps)
        let p = s.omega_b * eps;
        let k = s.omega_b * (1.0 - eps / peak);
        let first = diag_first_order(ny, -p, k, 1.0 / peak);
        if s.order == 1 {
            Ok(first)
        } else {
            first.series(&first)
        }
    }

    /// Diagonal `W_KS` for `nu` inputs.
    pub fn w_ks(&self, nu: usize) -> Result<StateSpace, SynthError> {
        let c = &self.control;
        if c.u_max.len() != nu {
            return Err(SynthError::Config(format!(
                "control weight: u_max has {} entries, the plant has {} inputs",
                c.u_max.len(),
                nu
            )));
        }
        if !(c.omega_u > 0.0 && c.low > 0.0 && c.eps_u > 0.0 && c.u_max.iter().all(|&u| u > 0.0)) {
            return Err(SynthError::Config(
                "control weight needs omega_u, low, eps_u, u_max > 0".into(),
            ));
        }
        // (1/umax)(s + wu/Mu)/(eps s + wu) = (1/umax)[1/eps + (wu/Mu - wu/eps)/(eps s + wu)]
        let p = c.omega_u / c.eps_u;
        let mut sys = diag_first_order(nu, -p, 1.0, 0.0);
        for i in 0..nu {
            let g = 1.0 / c.u_max[i];
            let resid = (c.omega_u / c.low - c.omega_u / c.eps_u) / c.eps_u;
            sys.c[(i, i)] = g * resid;
            sys.d[(i, i)] = g / c.eps_u;
        }
        Ok(sys)
    }
}

/// `n` decoupled first-order systems `k/(s - pole) + d`.
fn diag_first_order(n: usize, pole: f64, k: f64, d: f64) -> StateSpace {
    StateSpace {
        a: DMatrix::identity(n, n) * pole,
        b: DMatrix::identity(n, n),
        c: DMatrix::identity(n, n) * k,
        d: DMatrix::identity(n, n) * d,
    }
}

/// Generalised plant with inputs `[r (ny); u (nu)]` and outputs `[W_S e (ny); W_KS u (nu); e (ny)]`.
/// State order: plant, W_S, W_KS. Dimensions of the partition: `nw = ny`, `nz = ny + nu`.
pub fn augment(g: &StateSpace, w: &LoopWeights) -> Result<StateSpace, SynthError> {
    let (n, nu, ny) = (g.nx(), g.nu(), g.ny());
    let ws = w.w_s(ny)?;
    let wk = w.w_ks(nu)?;
    let (ns, nk) = (ws.nx(), wk.nx());
    let nt = n + ns + nk;
    let mut a = DMatrix::zeros(nt, nt);
    let mut b = DMatrix::zeros(nt, ny + nu);
    let mut c = DMatrix::zeros(ny + nu + ny, nt);
    let mut d = DMatrix::zeros(ny + nu + ny, ny + nu);
    // plant: x' = A x + B u
    a.view_mut((0, 0), (n, n)).copy_from(&g.a);
    b.view_mut((0, ny), (n, nu)).copy_from(&g.b);
    // e = r - C x - D u
    let ce = -&g.c;
    let de_u = -&g.d;
    // W_S: xs' = As xs + Bs e
    a.view_mut((n, 0), (ns, n)).copy_from(&(&ws.b * &ce));
    a.view_mut((n, n), (ns, ns)).copy_from(&ws.a);
    b.view_mut((n, 0), (ns, ny)).copy_from(&ws.b);
    b.view_mut((n, ny), (ns, nu)).copy_from(&(&ws.b * &de_u));
    // W_KS: xk' = Ak xk + Bk u
    a.view_mut((n + ns, n + ns), (nk, nk)).copy_from(&wk.a);
    b.view_mut((n + ns, ny), (nk, nu)).copy_from(&wk.b);
    // z1 = Cs xs + Ds e
    c.view_mut((0, 0), (ny, n)).copy_from(&(&ws.d * &ce));
    c.view_mut((0, n), (ny, ns)).copy_from(&ws.c);
    d.view_mut((0, 0), (ny, ny)).copy_from(&ws.d);
    d.view_mut((0, ny), (ny, nu)).copy_from(&(&ws.d * &de_u));
    // z2 = Ck xk + Dk u
    c.view_mut((ny, n + ns), (nu, nk)).copy_from(&wk.c);
    d.view_mut((ny, ny), (nu, nu)).copy_from(&wk.d);
    // y = e
    c.view_mut((ny + nu, 0), (ny, n)).copy_from(&ce);
    d.view_mut((ny + nu, 0), (ny, ny))
        .copy_from(&DMatrix::identity(ny, ny));
    d.view_mut((ny + nu, ny), (ny, nu)).copy_from(&de_u);
    Ok(StateSpace::new(a, b, c, d)?)
}
