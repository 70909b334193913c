//! The scenario file's schema: the serde types of its tables. Every table refuses unknown keys.

use std::collections::BTreeMap;
use std::path::PathBuf;

use fmu_current::{Current, CurrentKind};
use serde::Deserialize;

use crate::fmi_version::FmiVersion;
use crate::master::{Coupling, Experiment, InitialInputs};

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
/// A scenario file (`examples/scenarios/*.toml`).
pub struct Scenario {
    /// Name (results and plots carry it).
    pub name: String,
    #[serde(default)]
    /// One line about it.
    pub description: String,
    /// Number of agents N.
    pub agents: usize,
    /// 3, or 2 for planar scenarios (vehicles in the plane z = `initial.plane_z`).
    #[serde(default = "three")]
    pub dim: usize,
    /// Start, stop, step and coupling.
    pub experiment: ExperimentCfg,
    /// Absent for scenarios whose reference is not the flock (the helix).
    pub field: Option<FieldCfg>,
    /// The flock's parameters.
    pub flock: Option<FlockCfg>,
    /// The vehicles.
    pub vehicles: VehiclesCfg,
    /// The initial positions.
    pub initial: InitialCfg,
    /// The helix reference for a single vehicle (instead of field + flock).
    pub helix: Option<HelixCfg>,
    /// The ocean current around the vehicles (current.fmu); absent: still water.
    pub current: Option<CurrentCfg>,
    /// How `shoal simulate` exports the scenario's FMUs (`[export]`); absent: FMI 2.0.
    #[serde(default)]
    pub export: ExportCfg,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
/// The `[export]` table: the FMUs `shoal simulate` exports for the scenario.
pub struct ExportCfg {
    /// The FMI standard: 2 (FMI 2.0, the default) or 3 (FMI 3.0, array variables). The
    /// master runs either; the results are the same doubles.
    #[serde(default, deserialize_with = "fmi_version")]
    pub fmi: FmiVersion,
}

/// `fmi = 3` (also 3.0 or "3.0"), with `shoal export --fmi`'s parser and message.
fn fmi_version<'de, D: serde::Deserializer<'de>>(d: D) -> Result<FmiVersion, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Given {
        Integer(i64),
        Float(f64),
        Text(String),
    }
    let text = match Given::deserialize(d)? {
        Given::Integer(i) => i.to_string(),
        Given::Float(x) => format!("{x:?}"),
        Given::Text(s) => s,
    };
    FmiVersion::parse(&text).map_err(serde::de::Error::custom)
}

fn three() -> usize {
    3
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
/// The `[experiment]` table.
pub struct ExperimentCfg {
    #[serde(default)]
    /// Start time (s).
    pub start: f64,
    /// Stop time (s).
    pub stop: f64,
    /// Macro step (s).
    pub step: f64,
    #[serde(default)]
    /// jacobi (default), gauss-seidel or step-then-propagate (OMSimulator's order).
    pub coupling: Coupling,
    #[serde(default)]
    /// outputs (default) or zero.
    pub initial_inputs: InitialInputs,
}

impl ExperimentCfg {
    /// The master's experiment: start, stop and step of the table.
    pub fn experiment(&self) -> Experiment {
        Experiment {
            start: self.start,
            stop: self.stop,
            step: self.step,
        }
    }
}

/// field.fmu's `kind`; a scenario names it by its item name (`kind = "gaussian"`).
pub use fmu_field::FieldKind;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
/// The `[field]` table.
pub struct FieldCfg {
    /// Its kind.
    pub kind: FieldKind,
    /// Quadratic field: source and diagonal weights (F = sum_k w_k (x_k - s_k)^2).
    #[serde(default, deserialize_with = "three::option")]
    pub centre: Option<[f64; 3]>,
    /// Diagonal weights of the quadratic field (1/m^2).
    #[serde(default, deserialize_with = "three::option")]
    pub weight: Option<[f64; 3]>,
    /// Gaussian sources (gaussian and time_varying kinds).
    #[serde(default)]
    pub sources: Vec<SourceCfg>,
    /// Lipschitz constant of grad F, for the Theorem 2 margin.
    pub c_f: f64,
    /// Standard deviation of the concentration sensor's noise, in F's unit (field.fmu's
    /// `sensor_noise`; absent: 0).
    pub sensor_noise: Option<f64>,
    /// Seed of that noise (field.fmu's `sensor_seed`; absent: 1).
    pub sensor_seed: Option<i32>,
    #[serde(default)]
    /// Further field.fmu parameters by name.
    pub set: BTreeMap<String, toml::Value>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
/// One Gaussian source.
pub struct SourceCfg {
    /// Centre at t = 0 (m).
    #[serde(deserialize_with = "three::exactly")]
    pub centre: [f64; 3],
    /// Inverse squared widths c_k (1/m^2).
    #[serde(deserialize_with = "three::exactly")]
    pub width: [f64; 3],
    #[serde(default = "one")]
    /// Peak concentration (default 1).
    pub amplitude: f64,
    #[serde(default, deserialize_with = "three::exactly")]
    /// Drift of the centre (m/s; time_varying kind).
    pub velocity: [f64; 3],
}

fn one() -> f64 {
    1.0
}

/// The flock's parameters (absent ones keep flock.fmu's defaults: the paper's values).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlockCfg {
    /// Desired distance d (m).
    pub d: Option<f64>,
    /// Interaction range r (m).
    pub r: Option<f64>,
    /// sigma-norm parameter epsilon.
    pub epsilon: Option<f64>,
    /// Action function a.
    pub a: Option<f64>,
    /// Action function b.
    pub b: Option<f64>,
    /// Bump function h.
    pub h: Option<f64>,
    /// Gamma-agent gain c.
    pub c: Option<f64>,
    /// Velocity feedback k1.
    pub k1: Option<f64>,
    /// Newton step k2.
    pub k2: Option<f64>,
    /// Reference speed limits [m/s] for vehicles slower than the paper's filter (flock.fmu's
    /// `v_max`, `vz_max`; absent = no limit).
    pub v_max: Option<f64>,
    /// Vertical speed limit (m/s).
    pub vz_max: Option<f64>,
    /// Tethers [1/s] of the references to the measured positions and velocities (flock.fmu's
    /// `tether_q`, `tether_p`; absent = none, the paper's filter).
    pub tether_q: Option<f64>,
    /// Tether velocity gain (1/s).
    pub tether_p: Option<f64>,
    /// flock.fmu's `coupling` item, `"measured"` (eq. 9) or `"reference"`, and the dead-zone
    /// radius `delta` [m] of the reference coupling's tethers (absent: the FMU's defaults).
    pub coupling: Option<String>,
    /// Tether dead zone (m).
    pub delta: Option<f64>,
    /// The vehicles' safety distance [m] and the stiffness [1/s^2] of its repulsion
    /// (flock.fmu's `d_safe`, `k_safe`; absent: the FMU's defaults, 1 m and 1 1/s^2).
    pub d_safe: Option<f64>,
    /// Repulsion stiffness (1/s^2).
    pub k_safe: Option<f64>,
    /// Lag [m] beyond which a reference waits for its vehicle (flock.fmu's `reach`; absent:
    /// its default, 1 m).
    pub reach: Option<f64>,
    /// Tracking performance of the vehicles, for the Theorem 2 margin (paper: 4.06).
    pub gamma_out: Option<f64>,
    /// flock.fmu's `sensing` item: `"exact"` (the field's derivatives, the paper) or
    /// `"estimated"` (fitted to the concentration readings; absent: exact).
    pub sensing: Option<String>,
    /// Time constant [s] of an agent's own past readings in the fit (flock.fmu's
    /// `estimator.memory`; absent: its default, 2 s).
    pub memory: Option<f64>,
    #[serde(default)]
    /// Further flock.fmu parameters by name.
    pub set: BTreeMap<String, toml::Value>,
}

#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
/// The vehicle model of every agent.
pub enum VehicleModel {
    /// No vehicle FMU: the measured state is the reference (x = q_ref, v = p_ref).
    Perfect,
    /// The 6-DOF Hippocampus with its LPV loops (auv.fmu).
    Hippocampus,
    /// The planar dynamic unicycle (auv.fmu).
    Unicycle,
}

/// How a scenario's vehicles are packaged into FMUs.
#[derive(Debug, Clone, Copy, Default, Deserialize, PartialEq, Eq, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Packaging {
    /// One auv.fmu instance per vehicle (`auv01`, `auv02`, ...).
    #[default]
    Separate,
    /// One swarm.fmu instance holding every vehicle (`swarm`, its variables `vehicle[i].x[k]`).
    Swarm,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
/// The `[vehicles]` table.
pub struct VehiclesCfg {
    /// Their model.
    pub model: VehicleModel,
    /// Their packaging: separate auv.fmu instances or one swarm.fmu; the same results.
    #[serde(default)]
    pub packaging: Packaging,
    /// Controller file exported into auv.fmu (relative to the scenario file); default: the
    /// export's own.
    pub controller: Option<PathBuf>,
    #[serde(default)]
    /// Further auv.fmu parameters by name.
    pub set: BTreeMap<String, toml::Value>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
/// The `[initial]` table: explicit positions, or random ones in a box.
pub struct InitialCfg {
    /// Explicit positions (one per agent), or a random draw:
    #[serde(default, deserialize_with = "three::option_list")]
    pub positions: Option<Vec<[f64; 3]>>,
    #[serde(default)]
    /// Seed of the random positions.
    pub seed: u64,
    /// Lower corner of the box (m).
    #[serde(default, deserialize_with = "three::option")]
    pub min: Option<[f64; 3]>,
    /// Upper corner of the box (m).
    #[serde(default, deserialize_with = "three::option")]
    pub max: Option<[f64; 3]>,
    #[serde(default)]
    /// Least distance between two random positions (m).
    pub min_separation: f64,
    /// Planar scenarios: the depth of the plane.
    #[serde(default)]
    pub plane_z: f64,
}

/// Helix q(t) = centre + (R cos(w t + phase), R sin(w t + phase), climb t); a negative w turns
/// the other way round.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HelixCfg {
    /// Radius R (m).
    pub radius: f64,
    /// Angular rate w (rad/s).
    pub omega: f64,
    /// Climb rate (m/s).
    pub climb: f64,
    /// [rad]
    #[serde(default)]
    pub phase: f64,
    #[serde(default, deserialize_with = "three::exactly")]
    /// Centre c (m).
    pub centre: [f64; 3],
}

impl HelixCfg {
    /// The helix as reference.fmu's parameters.
    pub fn helix(&self) -> fmu_reference::Helix {
        fmu_reference::Helix {
            centre: self.centre,
            radius: self.radius,
            omega: self.omega,
            phase: self.phase,
            climb: self.climb,
        }
    }
}

/// A scenario's `[current]`: the water the vehicles move in (absent keys keep current.fmu's
/// start values: no current, an M2 tide of zero amplitude).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurrentCfg {
    /// `uniform` (steady) or `tidal`.
    pub kind: Option<CurrentKind>,
    /// Mean current at depth 0 (m/s, NED).
    #[serde(default, deserialize_with = "three::option")]
    pub velocity: Option<[f64; 3]>,
    /// Growth of each component per metre of depth (1/s).
    #[serde(default, deserialize_with = "three::option")]
    pub shear: Option<[f64; 3]>,
    /// The tide (`kind = "tidal"`).
    #[serde(default)]
    pub tide: TideCfg,
    /// Any other parameter of current.fmu by its variable name.
    #[serde(default)]
    pub set: BTreeMap<String, toml::Value>,
}

/// `[current.tide]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TideCfg {
    /// Amplitude of each NED component (m/s).
    #[serde(default, deserialize_with = "three::option")]
    pub amplitude: Option<[f64; 3]>,
    /// Period (s), > 0.
    pub period: Option<f64>,
    /// Phase at t = 0 (rad).
    pub phase: Option<f64>,
}

impl CurrentCfg {
    /// The current as current.fmu's parameters.
    pub fn current(&self) -> Current {
        let mut c = Current::default();
        c.kind = self.kind.unwrap_or(c.kind);
        c.velocity = self.velocity.unwrap_or(c.velocity);
        c.shear = self.shear.unwrap_or(c.shear);
        c.tide.amplitude = self.tide.amplitude.unwrap_or(c.tide.amplitude);
        c.tide.period = self.tide.period.unwrap_or(c.tide.period);
        c.tide.phase = self.tide.phase.unwrap_or(c.tide.phase);
        c
    }
}

/// Triples (`[x, y, z]`) of exactly three numbers: serde's fixed-size arrays take the first three
/// of a longer TOML array and drop the rest without a word, so a fourth value a user wrote would
/// be lost. These read the whole array and refuse any other length (the TOML error names the
/// line and key).
mod three {
    use serde::de::{Deserialize, Deserializer, Error};

    fn triple<E: Error>(v: Vec<f64>) -> Result<[f64; 3], E> {
        <[f64; 3]>::try_from(v.as_slice())
            .map_err(|_| E::invalid_length(v.len(), &"exactly 3 numbers [x, y, z]"))
    }

    pub fn exactly<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 3], D::Error> {
        triple(Vec::<f64>::deserialize(d)?)
    }

    pub fn option<'de, D: Deserializer<'de>>(d: D) -> Result<Option<[f64; 3]>, D::Error> {
        Option::<Vec<f64>>::deserialize(d)?.map(triple).transpose()
    }

    pub fn option_list<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<[f64; 3]>>, D::Error> {
        Option::<Vec<Vec<f64>>>::deserialize(d)?
            .map(|list| list.into_iter().map(triple).collect())
            .transpose()
    }
}
