//! The Hippocampus loops of the paper (§3.2, §5.1) as LPV plants for the synthesis, from the
//! quasi-LPV models of `fmu-auv` (one source of truth for the physics), and the default weights
//! at the paper's bandwidths.

use fmu_auv::lpv_model::{
    BODY_SCHEDULING, BodyLoopModel, INNER_GRID, INNER_SCHEDULING, OUTER_SCHEDULING,
    body_plant_with, inner_plant_with, outer_plant_with,
};
use fmu_auv::params::HippoParams;

use lpv_synth::LoopConfig;
use lpv_synth::LpvPlant;
use lpv_synth::StateSpace;
use lpv_synth::SynthError;
use lpv_synth::weights::{ControlWeight, LoopWeights, SensitivityWeight};

/// fmu-auv's models are the shared `StateSpace` already; this checks their sizes.
fn convert(s: StateSpace) -> Result<StateSpace, SynthError> {
    Ok(StateSpace::new(s.a, s.b, s.c, s.d)?)
}

fn fixed<const N: usize>(rho: &[f64]) -> Result<[f64; N], SynthError> {
    rho.try_into().map_err(|_| {
        SynthError::Dimension(format!(
            "{} scheduling values, the model has {N}",
            rho.len()
        ))
    })
}

/// G_in: attitude subsystem, states [phi theta psi p q r], inputs tau, scheduling theta p q r.
#[derive(Clone, Debug, Default)]
pub struct InnerLoop {
    /// Vehicle parameters (Table 1 by default).
    pub params: HippoParams,
}

impl LpvPlant for InnerLoop {
    fn scheduling(&self) -> Vec<String> {
        INNER_SCHEDULING.iter().map(|s| s.to_string()).collect()
    }
    fn error_names(&self) -> Vec<String> {
        ["phi_ref - phi", "theta_ref - theta", "psi_ref - psi"]
            .map(String::from)
            .to_vec()
    }
    fn input_names(&self) -> Vec<String> {
        ["tau_phi", "tau_theta", "tau_psi"]
            .map(String::from)
            .to_vec()
    }
    fn at(&self, rho: &[f64]) -> Result<StateSpace, SynthError> {
        convert(inner_plant_with(&self.params, &fixed::<4>(rho)?))
    }
}

/// G_out: position subsystem, states [N E D u v w], inputs [f theta psi], scheduling
/// theta psi u v w.
#[derive(Clone, Debug, Default)]
pub struct OuterLoop {
    /// Vehicle parameters (Table 1 by default).
    pub params: HippoParams,
}

impl LpvPlant for OuterLoop {
    fn scheduling(&self) -> Vec<String> {
        OUTER_SCHEDULING.iter().map(|s| s.to_string()).collect()
    }
    fn error_names(&self) -> Vec<String> {
        ["N_ref - N", "E_ref - E", "D_ref - D"]
            .map(String::from)
            .to_vec()
    }
    fn input_names(&self) -> Vec<String> {
        ["f", "theta_ref", "psi_ref"].map(String::from).to_vec()
    }
    fn at(&self, rho: &[f64]) -> Result<StateSpace, SynthError> {
        convert(outer_plant_with(&self.params, &fixed::<5>(rho)?))
    }
}

/// shoal's outer loop: the body-frame handle-point model of `fmu_auv::lpv_model::body_plant_with`,
/// states [y u v w], inputs [f q r], scheduling u. This is the loop `shoal synthesize --loop
/// outer` designs and auv.fmu ships; [`OuterLoop`] is the paper's world-frame G_out.
#[derive(Clone, Debug, Default)]
pub struct BodyLoop {
    /// Vehicle parameters (Table 1 by default).
    pub params: HippoParams,
    /// The body-frame model constants (handle distance, drag linearisation floor).
    pub model: BodyLoopModel,
}

impl LpvPlant for BodyLoop {
    fn scheduling(&self) -> Vec<String> {
        BODY_SCHEDULING.iter().map(|s| s.to_string()).collect()
    }
    fn error_names(&self) -> Vec<String> {
        [
            "handle error x (body)",
            "handle error y (body)",
            "handle error z (body)",
        ]
        .map(String::from)
        .to_vec()
    }
    fn input_names(&self) -> Vec<String> {
        ["f", "q_ref", "r_ref"].map(String::from).to_vec()
    }
    fn at(&self, rho: &[f64]) -> Result<StateSpace, SynthError> {
        let [u] = fixed::<1>(rho)?;
        convert(body_plant_with(&self.params, &self.model, u))
    }
}

/// The body loop's design point: one surge speed, 0.4 m/s. One point, not a grid: with one
/// Lyapunov pair over a range of speeds the problem is far more conservative than the frozen
/// designs (first-order weights: gamma 1.5 at 0.25 m/s alone, 5.7 over {0.25, 0.5}, 1054 over
/// {0.25, 1.0}; with the second-order weight clarabel stops on numerical trouble already over
/// {0.2, 0.3}), while this frozen design keeps every frozen plant from rest to 1.5 m/s (beyond
/// the terminal speed at full thrust, 1.44 m/s) stable: tests/auv_loops.rs checks 200 random
/// speeds and reports the worst norm. Measured trade-off with the handle distance (frozen
/// designs, `examples/speed_scan`, `examples/helix`): l = 0.1 m at 0.25 m/s tracks the helix
/// with 2.6 cm RMS but loses stability above 0.85 m/s; l = 0.2 m at 0.4 m/s is stable at every
/// speed and tracks it with about 5 cm. With psi out of the model the speed is the only thing left
/// to schedule on, and a robust point design does not need to.
pub fn body_grid() -> Vec<Vec<f64>> {
    vec![vec![0.4]]
}

/// Default weights of the body loop: bandwidth 1 rad/s (paper §5.1) with the second-order
/// sensitivity weight, since along a path the handle reference is a ramp in body axes (a first
/// order weight leaves a steady lag: 4 cm on the helix); the rate inputs are scaled by 1 rad/s,
/// the thrust by the rotor limits.
pub fn default_body(p: &HippoParams) -> LoopConfig {
    LoopConfig {
        weights: LoopWeights {
            sensitivity: SensitivityWeight {
                omega_b: 1.0,
                peak: 2.0,
                // 3e-3, not the 1e-3 of the other loops: with 1e-3 the double pole of the
                // second-order weight sits at 0.03 rad/s and the SDP is on a knife edge (gamma
                // 1.73 or 73 depending on OpenBLAS's threading); at 3e-3 both give 1.78.
                eps: 3e-3,
                order: 2,
            },
            control: ControlWeight {
                u_max: vec![4.0 * p.rotor_max, 1.0, 1.0],
                omega_u: 10.0,
                low: 100.0,
                eps_u: 0.1,
            },
        },
        grid: Some(body_grid()),
        pole_shift: 0.0,
        // Without the decomposition the SDP ends nearer the optimum for this loop.
        chordal_decomposition: Some(false),
        // The shipped design's bound: R, S <= 1e3 I costs gamma (gamma_opt 1.783 against 1.660
        // at 1e5; the frozen Riccati optimum at 0.4 m/s is 1.652), but it is the controller the
        // vehicle-level tuning was made with (turn feedforward, curve tracking, station keeping;
        // the 3D scenarios' pair distances). The 1e5 design (gamma 1.83, no unstable controller
        // modes) tracks the helix with 0.86 cm RMS against 0.64 cm and brings two vehicles of the
        // 3D scenario to 3.43 m (< 0.6 d). Before issue 21 the synthesis reached 1e3 only after
        // two stalled attempts at 1e5 and 1e4 (which the BLAS kernel decided); the
        // crosscheck (examples/crosscheck.rs) checks the LMI machinery at 1e5.
        lyap_bound: Some(1e3),
    }
}

/// The inner loop's default grid (fmu-auv's `INNER_GRID`).
pub fn inner_grid() -> Vec<Vec<f64>> {
    INNER_GRID.iter().map(|a| a.to_vec()).collect()
}

/// Actuator scales from the rotor limits (docs/design.md §4): |tau_phi| <= 4 Cd f_max,
/// |tau_theta|, |tau_psi| <= 4 h f_max, |f| <= 4 f_max.
fn torque_limits(p: &HippoParams) -> [f64; 3] {
    let f4 = 4.0 * p.rotor_max;
    [f4 * p.c_d, f4 * p.arm, f4 * p.arm]
}

/// Default inner-loop weights: bandwidth 100 rad/s (paper §5.1).
pub fn default_inner(p: &HippoParams) -> LoopConfig {
    LoopConfig {
        weights: LoopWeights {
            sensitivity: SensitivityWeight {
                omega_b: 100.0,
                peak: 2.0,
                eps: 1e-3,
                order: 1,
            },
            control: ControlWeight {
                u_max: torque_limits(p).to_vec(),
                omega_u: 1000.0,
                low: 100.0,
                eps_u: 0.1,
            },
        },
        grid: None,
        pole_shift: 0.0,
        chordal_decomposition: None,
        lyap_bound: None,
    }
}

/// The default outer envelope. Not fmu-auv's `OUTER_GRID` (the reference file's 675 points): G_out
/// has no input acting on sway and heave and no lateral authority at zero surge, so at every grid
/// point with `v = 0` or `w = 0` an undamped, unreachable mode sits at s = 0 and no controller
/// exists there (the synthesis says so, naming the point). With `|v|, |w| >= 0.2` those modes are
/// damped by the scheduled quadratic drag, and with `u >= 0.2` the attitude inputs reach N, E, D.
/// Angles stay where the second-order Taylor model is accurate (fmu-auv's `OUTER_ERROR_BOUND`).
/// Outside the box the FMU clamps the scheduling to the grid edge.
pub fn default_outer_grid() -> Vec<Vec<f64>> {
    vec![
        vec![-0.3, 0.0, 0.3],
        vec![-0.5, 0.0, 0.5],
        vec![0.2, 0.6, 1.0],
        vec![-0.2, 0.2],
        vec![-0.2, 0.2],
    ]
}

/// Default outer-loop weights: bandwidth 1 rad/s (paper §5.1). The outer "inputs" theta and psi
/// are attitude references, scaled by an angle regarded as large (0.5 rad).
pub fn default_outer(p: &HippoParams) -> LoopConfig {
    LoopConfig {
        weights: LoopWeights {
            sensitivity: SensitivityWeight {
                omega_b: 1.0,
                peak: 2.0,
                eps: 1e-3,
                order: 1,
            },
            control: ControlWeight {
                u_max: vec![4.0 * p.rotor_max, 0.5, 0.5],
                omega_u: 10.0,
                low: 100.0,
                eps_u: 0.1,
            },
        },
        grid: Some(default_outer_grid()),
        pole_shift: 0.0,
        chordal_decomposition: None,
        lyap_bound: None,
    }
}
