//! The system builder: a loaded scenario turned into the master's [`System`] (components,
//! parameters, connections, recorded outputs, the helix signals), the export it needs, and the
//! field it describes as fmu-field models it.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::export::ExportOptions;
use crate::master::{
    ComponentSpec, Connection, Coupling, InitialInputs, ParamValue, Signal, System, VarRef,
};

use super::{HelixCfg, Loaded, VehicleModel, param, vehicle_name};

/// Where the FMUs of a system are.
#[derive(Debug, Clone)]
pub struct FmuPaths {
    /// field.fmu.
    pub field: PathBuf,
    /// flock.fmu.
    pub flock: PathBuf,
    /// auv.fmu.
    pub auv: PathBuf,
}

impl FmuPaths {
    /// The three FMUs as `shoal export` writes them into `dir`.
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
            field_kind: s.field.as_ref().map(|f| f.kind),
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
            fmi: s.export.fmi,
        }
    }

    /// The scenario's coupling.
    pub fn coupling(&self) -> Coupling {
        self.scenario.experiment.coupling
    }

    /// The scenario's initial inputs.
    pub fn initial_inputs(&self) -> InitialInputs {
        self.scenario.experiment.initial_inputs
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

    /// The vehicles' instance names (`auv01`..).
    pub fn vehicle_names(&self) -> Vec<String> {
        let n = self.scenario.agents;
        (0..n).map(|i| vehicle_name(i, n)).collect()
    }

    /// The components, connections and experiment of the scenario (docs/design.md §3 names).
    pub fn system(&self, fmus: &FmuPaths) -> Result<System, super::ScenarioError> {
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
         -> Result<(), super::ScenarioError> {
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
                ("d_safe", flock.d_safe),
                ("k_safe", flock.k_safe),
                ("reach", flock.reach),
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
                    let h = h.clone();
                    let axis = k - 1;
                    signals.push(Signal {
                        to: VarRef::new(&names[0], &format!("{var}[{k}]")),
                        at: std::sync::Arc::new(move |t| {
                            let (q, p) = Loaded::helix_at(&h, t);
                            if velocity { p[axis] } else { q[axis] }
                        }),
                    });
                }
            }
        }
        let e = &s.experiment;
        Ok(System {
            components,
            connections,
            experiment: e.experiment(),
            record,
            signals,
        })
    }

    /// The scenario's field as fmu-field models it (what field.fmu computes with these
    /// parameters; absent ones keep fmu-field's defaults, the paper's 3D field); None without a
    /// `[field]`.
    pub fn field(&self) -> Option<fmu_field::Field> {
        let f = self.scenario.field.as_ref()?;
        let paper = fmu_field::Field::paper_3d();
        Some(fmu_field::Field {
            kind: f.kind,
            quadratic: fmu_field::Quadratic::new(
                f.centre.unwrap_or(paper.quadratic.centre),
                f.weight.unwrap_or([
                    paper.quadratic.p[0][0],
                    paper.quadratic.p[1][1],
                    paper.quadratic.p[2][2],
                ]),
                [0.0; 3],
            ),
            sources: f
                .sources
                .iter()
                .map(|s| fmu_field::Source {
                    amplitude: s.amplitude,
                    centre: s.centre,
                    width: s.width,
                    velocity: s.velocity,
                    amplitude_rate: 0.0,
                })
                .collect(),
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
