//! Scenarios (`examples/scenarios/*.toml`): what to simulate, turned into a master [`System`].
//!
//! A scenario names the number of agents, the field, the flock's gains, the vehicles and
//! their initial positions (explicit, or uniformly random in a box from a seed, at least
//! `min_separation` apart), and the experiment. Every table refuses unknown keys; an error
//! names the file, the line and the key. `set` tables pass any further parameter to an FMU by
//! its modelDescription name (checked against the FMU when the system is set up).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::export::ExportOptions;
use crate::master::{
    ComponentSpec, Connection, Coupling, Experiment, InitialInputs, ParamValue, Signal, SignalKind,
    System, VarRef,
};
use crate::toml_lines::TomlLines;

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

#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum CouplingCfg {
    Jacobi,
    GaussSeidel,
}

#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum InitialInputsCfg {
    /// Inputs start at the connected outputs' initial values (libcosim's convention).
    Outputs,
    /// Inputs are 0.0 in the first step (fmpy's simulate_ssp convention).
    Zero,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentCfg {
    #[serde(default)]
    pub start: f64,
    pub stop: f64,
    pub step: f64,
    #[serde(default = "jacobi")]
    pub coupling: CouplingCfg,
    #[serde(default = "outputs")]
    pub initial_inputs: InitialInputsCfg,
}

fn jacobi() -> CouplingCfg {
    CouplingCfg::Jacobi
}
fn outputs() -> InitialInputsCfg {
    InitialInputsCfg::Outputs
}

/// field.fmu's `kind`; a scenario names it by its item name (`kind = "gaussian"`).
pub use fmu_field::FieldKind;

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

/// A scenario file, read and checked.
#[derive(Debug, Clone)]
pub struct Loaded {
    pub path: PathBuf,
    pub scenario: Scenario,
    /// Initial positions of the agents.
    pub positions: Vec<[f64; 3]>,
}

/// Most steps a run may take unless `--max-steps` says otherwise: 1e7 steps of 20 agents
/// already write about 40 GB of CSV.
pub const MAX_STEPS: u64 = 10_000_000;

/// What the command line changes in, or allows beyond, a file's experiment.
#[derive(Debug, Clone, Copy)]
pub struct RunLimits {
    /// `--stop` [s], instead of the file's.
    pub stop: Option<f64>,
    /// `--max-steps`.
    pub max_steps: u64,
}

impl Default for RunLimits {
    fn default() -> Self {
        RunLimits {
            stop: None,
            max_steps: MAX_STEPS,
        }
    }
}

/// The one validation of an experiment, for scenarios and system files alike: finite start,
/// stop > start, step > 0 and at least 1e-6 of the span, at most `max_steps` steps. Applies
/// `--stop`. Errors name the file, the line and the key.
fn check_experiment(
    file: &Path,
    lines: &TomlLines,
    e: &mut ExperimentCfg,
    limits: &RunLimits,
) -> Result<(), String> {
    let stop_key = match limits.stop {
        Some(stop) => {
            e.stop = stop;
            "experiment.stop (--stop)".to_string()
        }
        None => lines.at("experiment.stop"),
    };
    let bad = |key: String, why: String| Err(format!("{}: {key}: {why}", file.display()));
    if !e.start.is_finite() || e.start.abs() > 1e15 {
        return bad(
            lines.at("experiment.start"),
            format!("{} s must be finite and within 1e15 s", e.start),
        );
    }
    if !(e.stop.is_finite() && e.stop > e.start) {
        return bad(
            stop_key,
            format!(
                "{} s must be finite and after start = {} s",
                e.stop, e.start
            ),
        );
    }
    let span = e.stop - e.start;
    // A step below 1e-6 of the span is a typo (1e-300), unless --max-steps was raised to ask
    // for that many steps.
    let min_ratio = if limits.max_steps > MAX_STEPS {
        1.0 / limits.max_steps as f64
    } else {
        1e-6
    };
    if !(e.step.is_finite() && e.step > 0.0 && e.step >= min_ratio * span) {
        return bad(
            lines.at("experiment.step"),
            format!(
                "step = {} s must be > 0 and at least {min_ratio:e} of stop - start = {span} s \
                 (more steps need --max-steps)",
                e.step
            ),
        );
    }
    let steps = (span / e.step).ceil();
    if steps > limits.max_steps as f64 {
        return bad(
            lines.at("experiment.step"),
            format!(
                "{span} s in steps of {} s is {steps} steps, more than --max-steps {}",
                e.step, limits.max_steps
            ),
        );
    }
    Ok(())
}

/// Refuses NaN and infinities anywhere in the file, naming the line and the key.
fn check_finite(file: &Path, lines: &TomlLines) -> Result<(), String> {
    match lines.first_non_finite() {
        Some((at, text)) => Err(format!(
            "{}: {at} = {text}: must be a finite number",
            file.display()
        )),
        None => Ok(()),
    }
}

/// The flock's gains as flock.fmu will check them (its own `Params::validate`, so the rules
/// are written once), but here, before any FMU runs, naming the line and the key.
fn check_flock(file: &Path, lines: &TomlLines, dim: usize, f: &FlockCfg) -> Result<(), String> {
    let mut p = fmu_flock::Params {
        dim,
        ..Default::default()
    };
    let fields: [(&str, Option<f64>, &mut f64); 13] = [
        ("d", f.d, &mut p.d),
        ("r", f.r, &mut p.r),
        ("epsilon", f.epsilon, &mut p.epsilon),
        ("a", f.a, &mut p.a),
        ("b", f.b, &mut p.b),
        ("h", f.h, &mut p.h),
        ("c", f.c, &mut p.c),
        ("k1", f.k1, &mut p.k1),
        ("k2", f.k2, &mut p.k2),
        ("v_max", f.v_max, &mut p.v_max),
        ("vz_max", f.vz_max, &mut p.vz_max),
        ("tether_q", f.tether_q, &mut p.tether_q),
        ("tether_p", f.tether_p, &mut p.tether_p),
    ];
    for (name, value, slot) in fields {
        // `[flock.set]` reaches the same parameter, after the named keys.
        let set = f.set.get(name).and_then(|v| match v {
            toml::Value::Float(x) => Some(*x),
            toml::Value::Integer(i) => Some(*i as f64),
            _ => None,
        });
        if let Some(v) = set.or(value) {
            *slot = v;
        }
    }
    match p.validate() {
        Err(fmu_flock::FlockError::InvalidParameter {
            name,
            value,
            reason,
        }) => {
            let key = if f.set.contains_key(name) {
                format!("flock.set.{name}")
            } else {
                format!("flock.{name}")
            };
            let origin = if lines.line(&key).is_some() {
                ""
            } else {
                " (flock.fmu's default)"
            };
            Err(format!(
                "{}: {}: {value}{origin} {reason}",
                file.display(),
                lines.at(&key)
            ))
        }
        Err(e) => Err(format!("{}: [flock]: {e}", file.display())),
        Ok(()) => Ok(()),
    }
}

pub fn load(path: &Path) -> Result<Loaded, String> {
    load_with(path, &RunLimits::default())
}

pub fn load_with(path: &Path, limits: &RunLimits) -> Result<Loaded, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    let mut scenario: Scenario =
        toml::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    let lines = TomlLines::new(&text);
    check_finite(path, &lines)?;
    check_experiment(path, &lines, &mut scenario.experiment, limits)?;
    let bad = |key: &str, why: String| format!("{}: {}: {why}", path.display(), lines.at(key));
    let s = &scenario;
    if s.agents == 0 || s.agents > 10_000 {
        return Err(bad("agents", format!("{} must be 1..=10000", s.agents)));
    }
    if s.dim != 2 && s.dim != 3 {
        return Err(bad("dim", format!("{} must be 2 or 3", s.dim)));
    }
    match (&s.helix, &s.field, &s.flock) {
        (Some(_), None, None) => {
            if s.agents != 1 || s.vehicles.model == VehicleModel::Perfect {
                return Err(bad(
                    "helix",
                    "a helix scenario has one real vehicle (agents = 1, model hippocampus)".into(),
                ));
            }
        }
        (None, Some(f), Some(flock)) => {
            check_flock(path, &lines, s.dim, flock)?;
            // NaN and infinities were refused above (check_finite): plain comparisons suffice.
            if f.c_f < 0.0 {
                return Err(bad("field.c_f", format!("{} must be >= 0", f.c_f)));
            }
            for (j, src) in f.sources.iter().enumerate() {
                // 0 is a flat axis (the planar field); a negative width grows without bound.
                if src.width.iter().any(|w| *w < 0.0) {
                    return Err(bad(
                        "field.sources",
                        format!(
                            "source {}: width {:?} [1/m^2] must be >= 0",
                            j + 1,
                            src.width
                        ),
                    ));
                }
            }
            if f.kind != FieldKind::Quadratic && f.sources.is_empty() {
                return Err(bad(
                    "field.sources",
                    format!(
                        "kind {} needs at least one source",
                        fmu_core::Item::name(f.kind)
                    ),
                ));
            }
            if f.kind == FieldKind::Quadratic && !f.sources.is_empty() {
                return Err(bad(
                    "field.sources",
                    "a quadratic field has no Gaussian sources (use centre, weight)".into(),
                ));
            }
        }
        _ => {
            return Err(bad(
                "helix / field / flock",
                "give either [helix], or both [field] and [flock]".into(),
            ));
        }
    }
    if s.initial.min_separation < 0.0 {
        return Err(bad(
            "initial.min_separation",
            format!("{} m must be >= 0", s.initial.min_separation),
        ));
    }
    let positions = initial_positions(s).map_err(|why| bad("initial", why))?;
    if let Some(c) = &scenario.vehicles.controller {
        scenario.vehicles.controller = Some(path.parent().unwrap_or(Path::new(".")).join(c));
    }
    Ok(Loaded {
        path: path.to_owned(),
        scenario,
        positions,
    })
}

/// SplitMix64: a documented, version-independent generator, so a seed means the same
/// positions in every build of shoal.
struct SplitMix(u64);

impl SplitMix {
    fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn initial_positions(s: &Scenario) -> Result<Vec<[f64; 3]>, String> {
    let i = &s.initial;
    if let Some(p) = &i.positions {
        if p.len() != s.agents {
            return Err(format!(
                "positions has {} entries for {} agents",
                p.len(),
                s.agents
            ));
        }
        return Ok(p.clone());
    }
    let (Some(lo), Some(hi)) = (i.min, i.max) else {
        return Err("give positions, or min and max of the box to draw them from".into());
    };
    let dims = if s.dim == 2 { 2 } else { 3 };
    if (0..dims).any(|k| hi[k] <= lo[k] || hi[k].is_nan() || lo[k].is_nan()) {
        return Err(format!("max {hi:?} must exceed min {lo:?}"));
    }
    let mut rng = SplitMix(i.seed);
    let mut out: Vec<[f64; 3]> = Vec::with_capacity(s.agents);
    let mut tries = 0u64;
    while out.len() < s.agents {
        tries += 1;
        if tries > 1_000_000 {
            return Err(format!(
                "cannot place {} agents {} m apart in the box {lo:?}..{hi:?}",
                s.agents, i.min_separation
            ));
        }
        let mut p = [0.0; 3];
        for k in 0..3 {
            p[k] = lo[k] + (hi[k] - lo[k]) * rng.next_f64();
        }
        if s.dim == 2 {
            p[2] = i.plane_z;
        }
        let far = out.iter().all(|q| {
            let d2: f64 = (0..dims).map(|k| (p[k] - q[k]).powi(2)).sum();
            d2 >= i.min_separation * i.min_separation
        });
        if far {
            out.push(p);
        }
    }
    Ok(out)
}

fn param(v: &toml::Value, file: &Path, key: &str) -> Result<ParamValue, String> {
    Ok(match v {
        toml::Value::Float(x) => ParamValue::Real(*x),
        toml::Value::Integer(i) => ParamValue::Integer(*i),
        toml::Value::Boolean(b) => ParamValue::Boolean(*b),
        toml::Value::String(s) => ParamValue::String(s.clone()),
        other => {
            return Err(format!(
                "{}: {key} = {other}: a parameter value is a number, boolean or string",
                file.display()
            ));
        }
    })
}

/// Zero-padded instance names (`auv01`..`auv20`): no name is a prefix of another, which
/// fmpy's parameter matching (by name prefix) needs.
pub fn vehicle_name(i: usize, n: usize) -> String {
    let width = n.to_string().len();
    format!("auv{:0width$}", i + 1)
}

/// Where the FMUs of a system are.
#[derive(Debug, Clone)]
pub struct FmuPaths {
    pub field: PathBuf,
    pub flock: PathBuf,
    pub auv: PathBuf,
}

impl FmuPaths {
    pub fn in_dir(dir: &Path) -> Self {
        FmuPaths {
            field: dir.join("field.fmu"),
            flock: dir.join("flock.fmu"),
            auv: dir.join("auv.fmu"),
        }
    }
}

impl Loaded {
    /// The export this scenario needs (what `shoal simulate` writes into OUT/fmu, and what
    /// `--fmus DIR` must match).
    pub fn export_options(&self, out: &Path, binaries: Option<&Path>) -> ExportOptions {
        let s = &self.scenario;
        ExportOptions {
            out: out.to_owned(),
            agents: s.agents,
            field_kind: s
                .field
                .as_ref()
                .map(|f| fmu_core::Item::name(f.kind).to_string()),
            sources: self.field_sources(),
            dim: s.dim,
            starts: self.export_starts(),
            binaries: binaries.map(Path::to_owned),
            // Perfect tracking has no vehicles: no controller to validate and pack.
            controller: if s.vehicles.model == VehicleModel::Perfect {
                None
            } else {
                s.vehicles.controller.clone()
            },
        }
    }

    pub fn coupling(&self) -> Coupling {
        match self.scenario.experiment.coupling {
            CouplingCfg::Jacobi => Coupling::Jacobi,
            CouplingCfg::GaussSeidel => Coupling::GaussSeidel,
        }
    }

    pub fn initial_inputs(&self) -> InitialInputs {
        match self.scenario.experiment.initial_inputs {
            InitialInputsCfg::Outputs => InitialInputs::Outputs,
            InitialInputsCfg::Zero => InitialInputs::Zero,
        }
    }

    /// Start values an export for this scenario fixes: the flock's coupling, so that tools
    /// that ignore Enumeration parameters in an SSP (libcosim) still run the scenario's.
    pub fn export_starts(&self) -> BTreeMap<String, BTreeMap<String, serde_json::Value>> {
        let mut starts = BTreeMap::new();
        if let Some(c) = self
            .scenario
            .flock
            .as_ref()
            .and_then(|f| f.coupling.as_ref())
        {
            starts.insert(
                "flock".to_string(),
                BTreeMap::from([("coupling".to_string(), serde_json::Value::String(c.clone()))]),
            );
        }
        starts
    }

    /// Number of Gaussian sources field.fmu must be exported with.
    pub fn field_sources(&self) -> usize {
        self.scenario
            .field
            .as_ref()
            .map(|f| f.sources.len().max(1))
            .unwrap_or(1)
    }

    pub fn vehicle_names(&self) -> Vec<String> {
        let n = self.scenario.agents;
        (0..n).map(|i| vehicle_name(i, n)).collect()
    }

    /// The components, connections and experiment of the scenario (docs/design.md §3 names).
    pub fn system(&self, fmus: &FmuPaths) -> Result<System, String> {
        let s = &self.scenario;
        let n = s.agents;
        let mut components = Vec::new();
        let mut connections = Vec::new();
        let mut record = Vec::new();
        let conn = |a: &str, av: String, b: &str, bv: String| Connection {
            from: VarRef::new(a, &av),
            to: VarRef::new(b, &bv),
        };
        let set_params = |set: &BTreeMap<String, toml::Value>,
                          table: &str,
                          params: &mut Vec<(String, ParamValue)>|
         -> Result<(), String> {
            for (k, v) in set {
                params.push((
                    k.clone(),
                    param(v, &self.path, &format!("{table}.set.{k}"))?,
                ));
            }
            Ok(())
        };
        if let (Some(field), Some(flock)) = (&s.field, &s.flock) {
            let mut fp = vec![(
                "kind".to_string(),
                ParamValue::String(fmu_core::Item::name(field.kind).into()),
            )];
            if let Some(c) = field.centre {
                for (k, x) in c.iter().enumerate() {
                    fp.push((format!("quadratic.centre[{}]", k + 1), ParamValue::Real(*x)));
                }
            }
            if let Some(w) = field.weight {
                for (k, x) in w.iter().enumerate() {
                    fp.push((format!("quadratic.weight[{}]", k + 1), ParamValue::Real(*x)));
                }
            }
            for (j, src) in field.sources.iter().enumerate() {
                let j = j + 1;
                fp.push((
                    format!("source[{j}].amplitude"),
                    ParamValue::Real(src.amplitude),
                ));
                for k in 0..3 {
                    let kk = k + 1;
                    fp.push((
                        format!("source[{j}].centre[{kk}]"),
                        ParamValue::Real(src.centre[k]),
                    ));
                    fp.push((
                        format!("source[{j}].width[{kk}]"),
                        ParamValue::Real(src.width[k]),
                    ));
                    fp.push((
                        format!("source[{j}].velocity[{kk}]"),
                        ParamValue::Real(src.velocity[k]),
                    ));
                }
            }
            set_params(&field.set, "field", &mut fp)?;
            components.push(ComponentSpec {
                name: "field".into(),
                fmu: fmus.field.clone(),
                params: fp,
            });
            let mut qp = Vec::new();
            for (name, v) in [
                ("d", flock.d),
                ("r", flock.r),
                ("epsilon", flock.epsilon),
                ("a", flock.a),
                ("b", flock.b),
                ("h", flock.h),
                ("c", flock.c),
                ("k1", flock.k1),
                ("k2", flock.k2),
                ("v_max", flock.v_max),
                ("vz_max", flock.vz_max),
                ("tether_q", flock.tether_q),
                ("tether_p", flock.tether_p),
                ("delta", flock.delta),
                ("theorem2.gamma_out", flock.gamma_out),
                ("theorem2.c_F", Some(field.c_f)),
            ] {
                if let Some(v) = v {
                    qp.push((name.to_string(), ParamValue::Real(v)));
                }
            }
            if let Some(c) = &flock.coupling {
                // The FMU checks the item name (and the error names the variable and value).
                qp.push(("coupling".into(), ParamValue::String(c.clone())));
            }
            for (i, p) in self.positions.iter().enumerate() {
                for (k, x) in p.iter().enumerate() {
                    qp.push((
                        format!("agent[{}].q0[{}]", i + 1, k + 1),
                        ParamValue::Real(*x),
                    ));
                }
            }
            set_params(&flock.set, "flock", &mut qp)?;
            components.push(ComponentSpec {
                name: "flock".into(),
                fmu: fmus.flock.clone(),
                params: qp,
            });
            for v in ["lambda2", "links", "energy", "min_distance"] {
                record.push(VarRef::new("flock", v));
            }
            for i in 1..=n {
                for k in 1..=3 {
                    connections.push(conn(
                        "field",
                        format!("agent[{i}].grad[{k}]"),
                        "flock",
                        format!("agent[{i}].grad[{k}]"),
                    ));
                }
                for k in 1..=6 {
                    connections.push(conn(
                        "field",
                        format!("agent[{i}].hess[{k}]"),
                        "flock",
                        format!("agent[{i}].hess[{k}]"),
                    ));
                }
                connections.push(conn(
                    "field",
                    format!("agent[{i}].F"),
                    "flock",
                    format!("agent[{i}].F"),
                ));
            }
        }
        let names = self.vehicle_names();
        if s.vehicles.model != VehicleModel::Perfect {
            for (i, name) in names.iter().enumerate() {
                let mut vp = vec![(
                    "model".to_string(),
                    ParamValue::String(
                        match s.vehicles.model {
                            VehicleModel::Unicycle => "unicycle",
                            _ => "hippocampus",
                        }
                        .into(),
                    ),
                )];
                for k in 0..3 {
                    vp.push((
                        format!("x0[{}]", k + 1),
                        ParamValue::Real(self.positions[i][k]),
                    ));
                }
                set_params(&s.vehicles.set, "vehicles", &mut vp)?;
                components.push(ComponentSpec {
                    name: name.clone(),
                    fmu: fmus.auv.clone(),
                    params: vp,
                });
                record.push(VarRef::new(name, "track_error"));
            }
        }
        if s.flock.is_some() {
            for (i, name) in names.iter().enumerate() {
                let a = i + 1;
                for k in 1..=3 {
                    let (xs, xv, vv) = if s.vehicles.model == VehicleModel::Perfect {
                        (
                            "flock",
                            format!("agent[{a}].q_ref[{k}]"),
                            format!("agent[{a}].p_ref[{k}]"),
                        )
                    } else {
                        (name.as_str(), format!("x[{k}]"), format!("v[{k}]"))
                    };
                    connections.push(conn(xs, xv.clone(), "field", format!("agent[{a}].x[{k}]")));
                    connections.push(conn(xs, xv, "flock", format!("agent[{a}].x[{k}]")));
                    connections.push(conn(xs, vv, "flock", format!("agent[{a}].v[{k}]")));
                    if s.vehicles.model != VehicleModel::Perfect {
                        connections.push(conn(
                            "flock",
                            format!("agent[{a}].q_ref[{k}]"),
                            name,
                            format!("q_ref[{k}]"),
                        ));
                        connections.push(conn(
                            "flock",
                            format!("agent[{a}].p_ref[{k}]"),
                            name,
                            format!("p_ref[{k}]"),
                        ));
                    }
                }
            }
        }
        let mut signals = Vec::new();
        if let Some(h) = &s.helix {
            for k in 1..=3 {
                record.push(VarRef::new(&names[0], &format!("x[{k}]")));
                for (var, velocity) in [("q_ref", false), ("p_ref", true)] {
                    signals.push(Signal {
                        to: VarRef::new(&names[0], &format!("{var}[{k}]")),
                        kind: SignalKind::Helix {
                            radius: h.radius,
                            omega: h.omega,
                            phase: h.phase,
                            climb: h.climb,
                            centre: h.centre,
                            axis: k - 1,
                            velocity,
                        },
                    });
                }
            }
        }
        let e = &s.experiment;
        Ok(System {
            components,
            connections,
            experiment: Experiment {
                start: e.start,
                stop: e.stop,
                step: e.step,
            },
            record,
            signals,
        })
    }

    /// The helix reference at t: (q, p).
    pub fn helix_at(h: &HelixCfg, t: f64) -> ([f64; 3], [f64; 3]) {
        let (s, c) = (h.omega * t + h.phase).sin_cos();
        (
            [
                h.centre[0] + h.radius * c,
                h.centre[1] + h.radius * s,
                h.centre[2] + h.climb * t,
            ],
            [-h.radius * h.omega * s, h.radius * h.omega * c, h.climb],
        )
    }
}

/// A generic system file: any FMUs, connected by name (`[[component]]`, `[[connection]]`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SystemFile {
    pub name: String,
    pub experiment: ExperimentCfg,
    pub component: Vec<ComponentCfg>,
    #[serde(default)]
    pub connection: Vec<ConnectionCfg>,
    /// Outputs to record besides the connected ones, as `component.variable`.
    #[serde(default)]
    pub record: Vec<String>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ComponentCfg {
    pub name: String,
    /// The FMU, relative to the system file's folder.
    pub fmu: PathBuf,
    /// Copies of this component (`name1`..`nameK`, zero-padded): e.g. many vehicles.
    pub copies: Option<usize>,
    #[serde(default)]
    pub params: BTreeMap<String, toml::Value>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConnectionCfg {
    pub from: String,
    pub to: String,
}

/// True when the TOML text is a generic system file (it has `[[component]]` tables).
pub fn is_system_file(text: &str) -> bool {
    text.parse::<toml::Table>()
        .map(|t| t.contains_key("component"))
        .unwrap_or(false)
}

fn split_ref(s: &str, file: &Path, key: &str) -> Result<VarRef, String> {
    s.split_once('.')
        .map(|(c, v)| VarRef::new(c, v))
        .ok_or_else(|| {
            format!(
                "{}: {key} = {s:?}: expected component.variable",
                file.display()
            )
        })
}

/// A loaded system file.
#[derive(Debug, Clone)]
pub struct LoadedSystem {
    pub name: String,
    pub system: System,
    pub coupling: Coupling,
    pub initial: InitialInputs,
}

pub fn load_system(path: &Path) -> Result<LoadedSystem, String> {
    load_system_with(path, &RunLimits::default())
}

pub fn load_system_with(path: &Path, limits: &RunLimits) -> Result<LoadedSystem, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    let mut f: SystemFile =
        toml::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    let lines = TomlLines::new(&text);
    check_finite(path, &lines)?;
    check_experiment(path, &lines, &mut f.experiment, limits)?;
    let base = path.parent().unwrap_or(Path::new("."));
    let mut components = Vec::new();
    for c in &f.component {
        let mut params = Vec::new();
        for (k, v) in &c.params {
            params.push((
                k.clone(),
                param(v, path, &format!("component {}.params.{k}", c.name))?,
            ));
        }
        let fmu = base.join(&c.fmu);
        match c.copies {
            None => components.push(ComponentSpec {
                name: c.name.clone(),
                fmu,
                params,
            }),
            Some(0) => {
                return Err(format!(
                    "{}: component {}: copies = 0",
                    path.display(),
                    c.name
                ));
            }
            Some(k) => {
                let width = k.to_string().len();
                for i in 1..=k {
                    components.push(ComponentSpec {
                        name: format!("{}{i:0width$}", c.name),
                        fmu: fmu.clone(),
                        params: params.clone(),
                    });
                }
            }
        }
    }
    let connections = f
        .connection
        .iter()
        .map(|c| {
            Ok(Connection {
                from: split_ref(&c.from, path, "connection.from")?,
                to: split_ref(&c.to, path, "connection.to")?,
            })
        })
        .collect::<Result<Vec<_>, String>>()?;
    let record = f
        .record
        .iter()
        .map(|r| split_ref(r, path, "record"))
        .collect::<Result<Vec<_>, _>>()?;
    let e = &f.experiment;
    Ok(LoadedSystem {
        name: f.name.clone(),
        system: System {
            components,
            connections,
            experiment: Experiment {
                start: e.start,
                stop: e.stop,
                step: e.step,
            },
            record,
            signals: Vec::new(),
        },
        coupling: match e.coupling {
            CouplingCfg::Jacobi => Coupling::Jacobi,
            CouplingCfg::GaussSeidel => Coupling::GaussSeidel,
        },
        initial: match e.initial_inputs {
            InitialInputsCfg::Outputs => InitialInputs::Outputs,
            InitialInputsCfg::Zero => InitialInputs::Zero,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    const MINIMAL: &str = r#"
name = "t"
agents = 4
[experiment]
stop = 1.0
step = 0.1
[field]
kind = "quadratic"
c_f = 4.0
[flock]
k2 = 0.1
[vehicles]
model = "perfect"
[initial]
seed = 3
min = [0.0, 0.0, 0.0]
max = [30.0, 30.0, 30.0]
min_separation = 5.0
"#;

    #[test]
    fn unknown_key_names_file_line_and_key() {
        let d = tempfile::tempdir().unwrap();
        let p = write(
            d.path(),
            "s.toml",
            &MINIMAL.replace("k2 = 0.1", "k2 = 0.1\nkk = 1"),
        );
        let e = load(&p).unwrap_err();
        assert!(
            e.contains("s.toml") && e.contains("line 12") && e.contains("kk"),
            "{e}"
        );
    }

    #[test]
    fn bad_values_are_named() {
        let d = tempfile::tempdir().unwrap();
        let p = write(
            d.path(),
            "s.toml",
            &MINIMAL.replace("agents = 4", "agents = 0"),
        );
        let e = load(&p).unwrap_err();
        assert!(e.contains("agents") && e.contains('0'), "{e}");
        let p = write(
            d.path(),
            "s.toml",
            &MINIMAL.replace("step = 0.1", "step = -0.1"),
        );
        assert!(load(&p).unwrap_err().contains("step = -0.1"));
        let p = write(
            d.path(),
            "s.toml",
            &MINIMAL.replace("\"perfect\"", "\"boat\""),
        );
        let e = load(&p).unwrap_err();
        assert!(e.contains("boat") && e.contains("line"), "{e}");
    }

    #[test]
    fn seeded_positions_are_reproducible_and_separated() {
        let d = tempfile::tempdir().unwrap();
        let p = write(d.path(), "s.toml", MINIMAL);
        let a = load(&p).unwrap().positions;
        let b = load(&p).unwrap().positions;
        assert_eq!(a, b);
        assert_eq!(a.len(), 4);
        for i in 0..4 {
            for j in i + 1..4 {
                let d2: f64 = (0..3).map(|k| (a[i][k] - a[j][k]).powi(2)).sum();
                assert!(d2.sqrt() >= 5.0);
            }
            assert!(a[i].iter().all(|x| (0.0..30.0).contains(x)));
        }
        let other = write(d.path(), "o.toml", &MINIMAL.replace("seed = 3", "seed = 4"));
        assert_ne!(load(&other).unwrap().positions, a);
    }

    #[test]
    fn perfect_tracking_system_connects_flock_to_itself_and_the_field() {
        let d = tempfile::tempdir().unwrap();
        let p = write(d.path(), "s.toml", MINIMAL);
        let l = load(&p).unwrap();
        let sys = l.system(&FmuPaths::in_dir(d.path())).unwrap();
        assert_eq!(sys.components.len(), 2);
        // Per agent: field -> flock 10, flock -> field x 3, flock -> flock x 3 and v 3.
        assert_eq!(sys.connections.len(), 4 * 19);
        let q0 = sys.components[1]
            .params
            .iter()
            .find(|(n, _)| n == "agent[4].q0[3]")
            .unwrap();
        assert_eq!(q0.1, ParamValue::Real(l.positions[3][2]));
    }

    #[test]
    fn vehicle_names_are_prefix_free() {
        let names: Vec<String> = (0..20).map(|i| vehicle_name(i, 20)).collect();
        assert_eq!(names[0], "auv01");
        for a in &names {
            for b in &names {
                assert!(a == b || !b.starts_with(a.as_str()));
            }
        }
    }
}
