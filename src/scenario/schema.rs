//! The scenario file's schema: the serde types of its tables. Every table refuses unknown keys.

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::Deserialize;

use crate::master::{Coupling, InitialInputs};

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    pub name: String,
    #[serde(default)]
    pub description: String,
    pub agents: usize,
    /// 3, or 2 for planar scenarios (vehicles in the plane z = `initial.plane_z`).
    #[serde(default = "three")]
    pub dim: usize,
    pub experiment: ExperimentCfg,
    /// Absent for scenarios whose reference is not the flock (the helix).
    pub field: Option<FieldCfg>,
    pub flock: Option<FlockCfg>,
    pub vehicles: VehiclesCfg,
    pub initial: InitialCfg,
    /// The helix reference for a single vehicle (instead of field + flock).
    pub helix: Option<HelixCfg>,
}

fn three() -> usize {
    3
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentCfg {
    #[serde(default)]
    pub start: f64,
    pub stop: f64,
    pub step: f64,
    #[serde(default)]
    pub coupling: Coupling,
    #[serde(default)]
    pub initial_inputs: InitialInputs,
}

#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
#[value(rename_all = "snake_case")]
pub enum FieldKind {
    Quadratic,
    Gaussian,
    TimeVarying,
}

impl FieldKind {
    pub fn item(self) -> &'static str {
        match self {
            FieldKind::Quadratic => "quadratic",
            FieldKind::Gaussian => "gaussian",
            FieldKind::TimeVarying => "time_varying",
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FieldCfg {
    pub kind: FieldKind,
    /// Quadratic field: source and diagonal weights (F = sum_k w_k (x_k - s_k)^2).
    pub centre: Option<[f64; 3]>,
    pub weight: Option<[f64; 3]>,
    /// Gaussian sources (gaussian and time_varying kinds).
    #[serde(default)]
    pub sources: Vec<SourceCfg>,
    /// Lipschitz constant of grad F, for the Theorem 2 margin.
    pub c_f: f64,
    #[serde(default)]
    pub set: BTreeMap<String, toml::Value>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SourceCfg {
    pub centre: [f64; 3],
    pub width: [f64; 3],
    #[serde(default = "one")]
    pub amplitude: f64,
    #[serde(default)]
    pub velocity: [f64; 3],
}

fn one() -> f64 {
    1.0
}

/// The flock's parameters (absent ones keep flock.fmu's defaults: the paper's values).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlockCfg {
    pub d: Option<f64>,
    pub r: Option<f64>,
    pub epsilon: Option<f64>,
    pub a: Option<f64>,
    pub b: Option<f64>,
    pub h: Option<f64>,
    pub c: Option<f64>,
    pub k1: Option<f64>,
    pub k2: Option<f64>,
    /// Reference speed limits [m/s] for vehicles slower than the paper's filter (flock.fmu's
    /// `v_max`, `vz_max`; absent = no limit).
    pub v_max: Option<f64>,
    pub vz_max: Option<f64>,
    /// Tethers [1/s] of the references to the measured positions and velocities (flock.fmu's
    /// `tether_q`, `tether_p`; absent = none, the paper's filter).
    pub tether_q: Option<f64>,
    pub tether_p: Option<f64>,
    /// flock.fmu's `coupling` item, `"measured"` (eq. 9) or `"reference"`, and the dead-zone
    /// radius `delta` [m] of the reference coupling's tethers (absent: the FMU's defaults).
    pub coupling: Option<String>,
    pub delta: Option<f64>,
    /// Tracking performance of the vehicles, for the Theorem 2 margin (paper: 4.06).
    pub gamma_out: Option<f64>,
    #[serde(default)]
    pub set: BTreeMap<String, toml::Value>,
}

#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum VehicleModel {
    /// No vehicle FMU: the measured state is the reference (x = q_ref, v = p_ref).
    Perfect,
    Hippocampus,
    Unicycle,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehiclesCfg {
    pub model: VehicleModel,
    /// Controller file exported into auv.fmu (relative to the scenario file); default: the
    /// export's own.
    pub controller: Option<PathBuf>,
    #[serde(default)]
    pub set: BTreeMap<String, toml::Value>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialCfg {
    /// Explicit positions (one per agent), or a random draw:
    pub positions: Option<Vec<[f64; 3]>>,
    #[serde(default)]
    pub seed: u64,
    pub min: Option<[f64; 3]>,
    pub max: Option<[f64; 3]>,
    #[serde(default)]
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
    pub radius: f64,
    pub omega: f64,
    pub climb: f64,
    /// [rad]
    #[serde(default)]
    pub phase: f64,
    #[serde(default)]
    pub centre: [f64; 3],
}
