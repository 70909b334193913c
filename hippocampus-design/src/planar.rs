//! The planar dynamic unicycle of the paper's §5.3 as an LPV plant, and shoal's own planar
//! controller in the discrete-time affine layout `planar_unicycle` that auv.fmu runs
//! (`K(rho) = K0 + rho K1`, sampled at `Ts`, `rho = d omega`).
//!
//! # The design model: body-frame handle-point error dynamics
//!
//! fmu-auv's unicycle (`fmu_auv::unicycle`) moves its handle point `q` (a distance `d` ahead of
//! the axle) with `q' = R(phi) xi`, `xi = [v, d omega]`, `v' = u1/m`, `omega' = u2/Iz`. The
//! controller sees the body-frame error `e = R(phi)^T (q_ref - q)`. With `R' = omega R S`,
//! `S = [[0, -1], [1, 0]]`:
//!
//! ```text
//! e' = -omega S e - xi + R(phi)^T q_ref'
//! ```
//!
//! The design plant has the states `[p, xi]` with `p = -e = R^T (q - q_ref)` (the vehicle's
//! position relative to the reference, in the body frame) and the output `y = p`, so that the
//! augmentation's `r - y` with `r = 0` is exactly the runtime's controller input `e`:
//!
//! ```text
//! p'  = -(rho/d) S p + xi          (+ R^T q_ref', an exogenous disturbance)
//! xi' = diag(1/m, d/Iz) u
//! ```
//!
//! Nothing is Jacobian-linearised: the only nonlinearity of the error dynamics is the product
//! `omega S p`, and the quasi-LPV embedding keeps it exactly by treating `rho = d omega` as a
//! parameter (it is the state `xi[2]` itself). What the frozen-parameter design leaves out is
//! (a) that rho varies (the Wu form with constant X, Y covers arbitrarily fast variation inside
//! the grid box for the grid points, not between them), and (b) the reference velocity term
//! `R^T q_ref'`, which is a disturbance behind the integrators `xi`; the S weight shapes its
//! effect through the sensitivity. The current (`c_N, c_E`) enters the same way as `q_ref'`.
//!
//! # Integral action (input pre-compensator)
//!
//! On the 5 m circle at 0.5 m/s the body-frame disturbance `R^T q_ref'` is nearly constant
//! (0.5 m/s forward). Behind the plant's integrators it leaves a steady error
//! `p_ss = -K(0)^-1 R^T q_ref'`, and the S/KS weights do not force a large `K(0)` for a double
//! integrator (the plant alone already makes `S(0) = 0`). So the synthesis designs `K` for the
//! shaped plant `G W1` with `W1(s) = (s + a)/s` per input (a PI pre-compensator, as in
//! McFarlane–Glover loop shaping) and ships `W1 K`: the loop transfer `G W1 K` and hence S are the
//! ones the synthesis certified, and the shipped controller has an integrator per input, so a
//! constant body-frame disturbance leaves no steady error. `a = 0` switches this off.
//!
//! # From the two grid points to `K0 + rho K1`
//!
//! The Wu reconstruction uses one X, Y for all grid points, so the controllers at the grid points
//! share one state basis (and the pre-compensator states are the same at both). Each endpoint
//! controller is discretised exactly for a held input (ZOH at Ts, the runtime's sample-and-hold);
//! `K0`, `K1` are the affine interpolation of the two *discretised* endpoint controllers:
//! `K(rho_a) = K_a`, `K(rho_b) = K_b` exactly, linear in between. Stability in between is not
//! certified by construction, so [`synthesize`] checks the sampled-data closed loop (plant ZOH
//! at Ts, frozen rho, controller `K0 + rho K1`) at both endpoints and at interior points, and
//! refuses a controller whose loop is not Schur stable there.

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use lpv_synth::SolverOptions;
use lpv_synth::ss::{Lti, StateSpace, eigenvalues};
pub use lpv_synth::synth::SampledCheck;
use lpv_synth::weights::{ControlWeight, LoopWeights, SensitivityWeight};
use lpv_synth::{Grid, GriddedController, LpvPlant};
use lpv_synth::{LoopConfig, Report, synthesize_lpv};
use lpv_synth::{Progress, SynthError};

/// The unicycle's design parameters (those of the `planar_unicycle` layout: d, m, Iz).
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PlanarLoop {
    /// Handle-point distance ahead of the axle, m.
    pub d: f64,
    /// Mass, kg.
    pub m: f64,
    /// Yaw inertia, kg m^2.
    pub iz: f64,
}

impl Default for PlanarLoop {
    /// The reference file's design plant (and auv.fmu's unicycle defaults).
    fn default() -> Self {
        Self {
            d: 0.2,
            m: 1.0,
            iz: 1.0,
        }
    }
}

impl PlanarLoop {
    fn check(&self) -> Result<(), SynthError> {
        for (name, v) in [("d", self.d), ("m", self.m), ("iz", self.iz)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(SynthError::Config(format!(
                    "planar plant: {name} must be > 0 and finite, got {v}"
                )));
            }
        }
        Ok(())
    }
}

impl LpvPlant for PlanarLoop {
    fn scheduling(&self) -> Vec<String> {
        vec!["rho = d omega".into()]
    }
    fn error_names(&self) -> Vec<String> {
        ["e_x (body)", "e_y (body)"].map(String::from).to_vec()
    }
    fn input_names(&self) -> Vec<String> {
        ["u1", "u2"].map(String::from).to_vec()
    }
    /// States `[p_x, p_y, v, d omega]`, inputs `[u1, u2]`, outputs `p` (module doc).
    fn at(&self, rho: &[f64]) -> Result<StateSpace, SynthError> {
        self.check()?;
        let &[rho] = rho else {
            return Err(SynthError::Dimension(format!(
                "{} scheduling values, the planar loop has 1 (rho = d omega)",
                rho.len()
            )));
        };
        let w = rho / self.d;
        let mut a = DMatrix::zeros(4, 4);
        // -(omega) S p with S = [[0, -1], [1, 0]].
        a[(0, 1)] = w;
        a[(1, 0)] = -w;
        a[(0, 2)] = 1.0;
        a[(1, 3)] = 1.0;
        let mut b = DMatrix::zeros(4, 2);
        b[(2, 0)] = 1.0 / self.m;
        b[(3, 1)] = self.d / self.iz;
        let mut c = DMatrix::zeros(2, 4);
        c[(0, 0)] = 1.0;
        c[(1, 1)] = 1.0;
        Ok(StateSpace::new(a, b, c, DMatrix::zeros(2, 2))?)
    }
}

/// The plant the synthesis sees: [`PlanarLoop`] behind the PI pre-compensator
/// `W1 = (s + a)/s` per input (module doc). States `[p, xi, w]`, `w' = u_K`, `u = u_K + a w`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShapedPlanar {
    /// The unicycle's error model.
    pub plant: PlanarLoop,
    /// Corner of the pre-compensator, rad/s; 0 = no pre-compensator.
    pub integral_corner: f64,
}

impl LpvPlant for ShapedPlanar {
    fn scheduling(&self) -> Vec<String> {
        self.plant.scheduling()
    }
    fn error_names(&self) -> Vec<String> {
        self.plant.error_names()
    }
    fn input_names(&self) -> Vec<String> {
        self.plant.input_names()
    }
    fn at(&self, rho: &[f64]) -> Result<StateSpace, SynthError> {
        let g = self.plant.at(rho)?;
        let a = self.integral_corner;
        if a == 0.0 {
            return Ok(g);
        }
        let (n, m) = (g.nx(), g.nu());
        let mut aa = DMatrix::zeros(n + m, n + m);
        aa.view_mut((0, 0), (n, n)).copy_from(&g.a);
        aa.view_mut((0, n), (n, m)).copy_from(&(&g.b * a));
        let mut bb = DMatrix::zeros(n + m, m);
        bb.view_mut((0, 0), (n, m)).copy_from(&g.b);
        bb.view_mut((n, 0), (m, m))
            .copy_from(&DMatrix::identity(m, m));
        let mut cc = DMatrix::zeros(g.ny(), n + m);
        cc.view_mut((0, 0), (g.ny(), n)).copy_from(&g.c);
        Ok(StateSpace::new(aa, bb, cc, g.d.clone())?)
    }
}

impl ShapedPlanar {
    /// The controller shipped for the physical plant: `W1 K` (K then the pre-compensator),
    /// states `[x_K, w]`. With `a = 0` it is `K` itself.
    pub fn shipped(&self, k: &StateSpace) -> Result<StateSpace, SynthError> {
        let a = self.integral_corner;
        if a == 0.0 {
            return Ok(k.clone());
        }
        let (n, m, p) = (k.nx(), k.nu(), k.ny());
        let mut aa = DMatrix::zeros(n + p, n + p);
        aa.view_mut((0, 0), (n, n)).copy_from(&k.a);
        aa.view_mut((n, 0), (p, n)).copy_from(&k.c);
        let mut bb = DMatrix::zeros(n + p, m);
        bb.view_mut((0, 0), (n, m)).copy_from(&k.b);
        bb.view_mut((n, 0), (p, m)).copy_from(&k.d);
        let mut cc = DMatrix::zeros(p, n + p);
        cc.view_mut((0, 0), (p, n)).copy_from(&k.c);
        cc.view_mut((0, n), (p, p))
            .copy_from(&(DMatrix::identity(p, p) * a));
        Ok(StateSpace::new(aa, bb, cc, k.d.clone())?)
    }
}

/// Planar synthesis settings.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct PlanarConfig {
    /// The design plant's constants.
    pub plant: PlanarLoop,
    /// Sample period of the shipped discrete controller, s.
    pub ts: f64,
    /// Corner `a` of the PI pre-compensator `(s + a)/s`, rad/s; 0 = none.
    pub integral_corner: f64,
    /// Weights and grid (one axis, rho = d omega, exactly two points: the affine layout).
    pub synthesis: LoopConfig,
}

/// The default rho range: |omega| <= 1 rad/s at d = 0.2 m. The 5 m / 0.5 m/s circle needs
/// rho = 0.02; the flocking references of the planar scenario turn at well under 1 rad/s once the
/// lattice has formed; beyond the box the runtime extrapolates the affine law.
pub const DEFAULT_RHO: [f64; 2] = [-0.2, 0.2];

impl Default for PlanarConfig {
    /// Bandwidth 5 rad/s (an order of magnitude below the Nyquist rate of Ts = 10 ms, and about
    /// the published design's closed-loop poles). u_max is the control regarded as large per
    /// metre of error: omega_b^2 = 25 N for the force (m = 1 kg), and 5x that for the torque,
    /// whose authority on the handle point's lateral speed is d/Iz = 0.2 (m/s^2)/(N m). The PI
    /// corner 1 rad/s sits well below the bandwidth. Measured (`examples/planar_circle.rs`): on
    /// the 5 m / 0.5 m/s circle this gives 0.16 mm RMS after 10 s against the published
    /// controller's 2.08 mm; lower u_max (12.5 N) or a = 0.3 rad/s leave slow transients of tens
    /// of mm, and omega_b >= 10 rad/s or omega_u = 200 rad/s make the well-conditioning stage
    /// fail to find a strict margin.
    fn default() -> Self {
        Self {
            plant: PlanarLoop::default(),
            ts: 0.01,
            integral_corner: 1.0,
            synthesis: LoopConfig {
                weights: LoopWeights {
                    sensitivity: SensitivityWeight {
                        omega_b: 5.0,
                        peak: 2.0,
                        eps: 1e-3,
                        order: 1,
                    },
                    control: ControlWeight {
                        u_max: vec![25.0, 125.0],
                        omega_u: 100.0,
                        low: 100.0,
                        eps_u: 0.1,
                    },
                },
                grid: Some(vec![DEFAULT_RHO.to_vec()]),
                pole_shift: 0.0,
                chordal_decomposition: None,
                // With the default R, S <= 1e4 I the SDP stops 7 % above the Riccati optimum
                // (frozen, pole_shift 5e-3: 1.041 against 0.973); 1e5 brings it within 1.1 %.
                lyap_bound: Some(1e5),
            },
        }
    }
}

/// The planar synthesis: the gridded report (its `controller` is the `planar_unicycle` object,
/// its `sampled` the sampled-data checks of that affine law) and the continuous design
/// controllers.
#[derive(Clone, Debug)]
pub struct PlanarReport {
    /// The synthesis report; its `controller` is the `planar_unicycle` object.
    pub report: Report,
    /// K at the two grid points, for the shaped plant (what the LMIs certified).
    pub design: GriddedController,
}

/// Discrete controller `(A, B, C, D)`.
type Discrete = [DMatrix<f64>; 4];

fn discretise(k: &StateSpace, ts: f64) -> Discrete {
    let (ad, bd) = k.zoh(ts);
    [ad, bd, k.c.clone(), k.d.clone()]
}

/// Spectral radius of plant `g` (continuous, ZOH at `ts`) in feedback with the discrete
/// controller `k` (input `e = -y`, output applied at the sample and held).
pub fn sampled_radius(g: &StateSpace, k: &Discrete, ts: f64) -> Result<f64, SynthError> {
    let (ap, bp) = g.zoh(ts);
    let [ak, bk, ck, dk] = k;
    let (n, nk) = (g.nx(), ak.nrows());
    let mut acl = DMatrix::zeros(n + nk, n + nk);
    acl.view_mut((0, 0), (n, n))
        .copy_from(&(&ap - &bp * dk * &g.c));
    acl.view_mut((0, n), (n, nk)).copy_from(&(&bp * ck));
    acl.view_mut((n, 0), (nk, n)).copy_from(&(-(bk * &g.c)));
    acl.view_mut((n, n), (nk, nk)).copy_from(ak);
    Ok(eigenvalues(&acl)?
        .iter()
        .map(|l| l.norm())
        .fold(0.0, f64::max))
}

/// Synthesises shoal's planar controller and returns it in the `planar_unicycle` layout.
pub fn synthesize(
    cfg: &PlanarConfig,
    opts: &SolverOptions,
    progress: &mut dyn FnMut(Progress),
) -> Result<PlanarReport, SynthError> {
    cfg.plant.check()?;
    if !(cfg.ts.is_finite() && cfg.ts > 0.0) {
        return Err(SynthError::Config(format!(
            "planar: ts must be > 0 s, got {}",
            cfg.ts
        )));
    }
    if !(cfg.integral_corner.is_finite() && cfg.integral_corner >= 0.0) {
        return Err(SynthError::Config(format!(
            "planar: integral_corner must be >= 0 rad/s, got {}",
            cfg.integral_corner
        )));
    }
    let axes = cfg
        .synthesis
        .grid
        .clone()
        .unwrap_or_else(|| vec![DEFAULT_RHO.to_vec()]);
    if axes.len() != 1 || axes[0].len() != 2 {
        return Err(SynthError::Config(format!(
            "planar: the grid must be one axis (rho = d omega) with exactly two points, the \
             endpoints of the affine law K0 + rho K1; got {axes:?}"
        )));
    }
    let grid = Grid::new(axes)?;
    let shaped = ShapedPlanar {
        plant: cfg.plant,
        integral_corner: cfg.integral_corner,
    };
    let mut report = synthesize_lpv("planar", &shaped, &grid, &cfg.synthesis, opts, progress)?;
    let design: GriddedController = serde_json::from_value(report.controller.clone())?;
    let (ra, rb) = (grid.axes[0][0], grid.axes[0][1]);
    let ka = discretise(&shaped.shipped(&design.system(0)?)?, cfg.ts);
    let kb = discretise(&shaped.shipped(&design.system(1)?)?, cfg.ts);
    // K(rho) = K0 + rho K1 through the two discretised endpoint controllers.
    let k1: Discrete = std::array::from_fn(|i| (&kb[i] - &ka[i]) / (rb - ra));
    let k0: Discrete = std::array::from_fn(|i| &ka[i] - &k1[i] * ra);
    let at = |rho: f64| -> Discrete { std::array::from_fn(|i| &k0[i] + &k1[i] * rho) };
    let mut sampled = Vec::new();
    for t in [0.0, 0.25, 0.5, 0.75, 1.0] {
        let rho = ra + t * (rb - ra);
        let radius = sampled_radius(&cfg.plant.at(&[rho])?, &at(rho), cfg.ts)?;
        if radius.is_nan() || radius >= 1.0 {
            return Err(SynthError::Numerical(format!(
                "the sampled-data loop with K0 + rho K1 at Ts = {} s is not stable at rho = \
                 {rho} (spectral radius {radius:.6}); likely cause: a closed-loop bandwidth too \
                 high for the sample rate (lower omega_b or omega_u)",
                cfg.ts
            )));
        }
        sampled.push(SampledCheck { rho, radius });
    }
    let w = &cfg.synthesis.weights;
    let about = format!(
        "shoal's planar controller (lpv-synth, `shoal synthesize --loop planar`): discrete-time \
         LPV K(rho) = K0 + rho K1 for the dynamic unicycle (handle point d ahead of the axle), \
         rho = d*omega; input R(phi)^T (ref - handle position) in the body frame, output [u1 \
         force, u2 torque]. Gridded LPV H-infinity synthesis (Wu form, constant X, Y) on the \
         body-frame error model at rho = {ra} and {rb}, S/KS weights omega_b = {} rad/s, peak {}, \
         eps {}, u_max {:?}, omega_u = {} rad/s, with the PI pre-compensator (s + {})/s per \
         input; gamma = {:.4}. K0, K1 are the affine interpolation of the two endpoint \
         controllers, each discretised exactly (ZOH) at Ts = {} s.",
        w.sensitivity.omega_b,
        w.sensitivity.peak,
        w.sensitivity.eps,
        w.control.u_max,
        w.control.omega_u,
        cfg.integral_corner,
        report.gamma,
        cfg.ts
    );
    let file = lpv_file::PlanarController::from_matrices(
        Some(about),
        cfg.ts,
        (cfg.plant.d, cfg.plant.m, cfg.plant.iz),
        &k0,
        &k1,
    );
    // What auv.fmu will do with it (the same reader): refuse nothing.
    file.validate("planar_unicycle")
        .map_err(|e| SynthError::Numerical(format!("auv.fmu's loader refuses the result: {e}")))?;
    let obj = serde_json::to_value(&file)?;
    report.controller = obj;
    // The shipped order (design K plus the pre-compensator's integrators).
    report.controller_order = ka[0].nrows();
    // Sampled-data closed loops with `K0 + rho K1`: endpoints, quarter points and midpoint.
    report.sampled = sampled;
    Ok(PlanarReport { report, design })
}
