//! auv.fmu in the registry: one instance per vehicle, its controllers packed as a resource.

use std::path::Path;

use fmu_auv::fmu::{AuvConfig, AuvFmu, CONTROLLER_FILE};
use fmu_core::ExportConfig;

use super::entry::{Entry, Resources};
use crate::error::{CliError, CliResult};
use crate::export_options::ExportOptions;

/// auv.fmu.
pub static AUV: Entry<AuvFmu> = Entry {
    crate_name: fmu_auv::CRATE,
    config: auv_config,
    resources: controllers,
    #[cfg(feature = "simulate")]
    fit: scenario::fit,
    #[cfg(feature = "simulate")]
    wire: scenario::wire,
};

/// The model identifier (each vehicle is its own component, `auv01`..).
pub const AUV_ID: &str = <AuvFmu as fmu_core::Model>::INFO.identifier;

/// What auv.fmu's `resources/config.json` holds for `opts`.
pub fn auv_config(opts: &ExportOptions) -> ExportConfig<AuvFmu> {
    ExportConfig::<AuvFmu> {
        model: AuvConfig {},
        start: opts.starts_of(AUV_ID),
    }
}

/// The controller file packed as `resources/controller.json`: `--controller`'s, or shoal's own
/// (auv.fmu's and swarm.fmu's).
pub(super) fn controllers(opts: &ExportOptions) -> CliResult<Resources> {
    let controller = match &opts.controller {
        Some(path) => read_controller(path)?,
        None => default_controllers()?,
    };
    Ok(vec![(CONTROLLER_FILE.to_owned(), controller)])
}

/// Reads and validates a controller file; the error names the file and what is wrong in it.
fn read_controller(path: &Path) -> CliResult<Vec<u8>> {
    let bad = |e: &dyn std::fmt::Display| CliError::Input {
        file: path.to_owned(),
        message: format!("--controller {}: {e}", path.display()),
    };
    let bytes = crate::regular_file::read(path).map_err(|e| bad(&e))?;
    let text = std::str::from_utf8(&bytes).map_err(|_| bad(&"not UTF-8 text"))?;
    fmu_auv::vehicle::ControllerSet::at_default_periods(text).map_err(|e| bad(&e))?;
    Ok(bytes)
}

/// shoal's own controllers, the output of `shoal synthesize --loop inner|outer|planar` with the
/// defaults as committed in `controllers/` (tests/python/test_controller_behaviour.py synthesises
/// them again and compares what they do), in the layout of the reference file.
pub fn default_controllers() -> CliResult<Vec<u8>> {
    let part = |name: &str, text: &str| -> CliResult<serde_json::Value> {
        serde_json::from_str(text).map_err(|source| CliError::BuiltInJson {
            name: name.into(),
            source,
        })
    };
    let doc = serde_json::json!({
        "about": "shoal's own controllers (lpv-synth, `shoal synthesize` with the default configuration): inner = gridded LPV attitude loop over theta, p, q, r; outer = body-axes handle-point position loop (frame body); planar_unicycle = affine discrete LPV K0 + rho K1",
        "inner": part("inner", fmu_auv::shipped::INNER)?,
        "outer": part("outer", fmu_auv::shipped::OUTER)?,
        "planar_unicycle": part("planar", fmu_auv::shipped::PLANAR)?,
    });
    let text = serde_json::to_string_pretty(&doc).map_err(|source| CliError::Json {
        what: "controller JSON".into(),
        source,
    })?;
    fmu_auv::vehicle::ControllerSet::at_default_periods(&text).map_err(CliError::BuiltIn)?;
    Ok(text.into_bytes())
}

/// The scenario side: the fit check and the wiring.
#[cfg(feature = "simulate")]
pub(super) mod scenario {
    use super::*;
    use crate::master::{ComponentSpec, ParamValue, System, VarRef};
    use crate::models::entry::{Fit, FmuPaths};
    use crate::scenario::{Loaded, Packaging, ScenarioError, VehicleModel, connect};
    use fmu_auv::fmu::VarNames;
    use fmu_auv::vehicle::ModelKind;

    // The other models' identifiers, as their crates declare them.
    const FIELD_ID: &str = <fmu_field::FieldFmu as fmu_core::Model>::INFO.identifier;
    const FLOCK_ID: &str = <fmu_flock::FlockFmu as fmu_core::Model>::INFO.identifier;

    /// The first vehicle stands for all: they share one FMU and its configuration.
    pub(super) fn fit(loaded: &Loaded) -> Option<Fit> {
        if loaded.scenario.vehicles.model == VehicleModel::Perfect
            || loaded.scenario.vehicles.packaging != Packaging::Separate
        {
            return None;
        }
        Some(Fit {
            component: loaded.vehicle_names().into_iter().next()?,
            ignore: &[],
        })
    }

    /// The vehicles packaged separately, one auv.fmu each (none under perfect tracking, where
    /// the flock's references stand in for them), and what connects them to the field and the
    /// flock.
    pub(super) fn wire(
        loaded: &Loaded,
        fmus: &FmuPaths,
        system: &mut System,
    ) -> Result<(), ScenarioError> {
        let s = &loaded.scenario;
        if s.vehicles.packaging != Packaging::Separate && s.vehicles.model != VehicleModel::Perfect
        {
            return Ok(());
        }
        let v = VarNames::declared();
        if s.vehicles.model != VehicleModel::Perfect {
            for (i, name) in loaded.vehicle_names().iter().enumerate() {
                let mut vp = vec![vehicle_model(loaded, v)];
                for k in 0..3 {
                    vp.push((v.x0.at(&[k + 1]), ParamValue::Real(loaded.positions[i][k])));
                }
                loaded.set_params(&s.vehicles.set, "vehicles", &mut vp)?;
                system.components.push(ComponentSpec {
                    name: name.clone(),
                    fmu: fmus.get(AUV_ID),
                    params: vp,
                });
                system
                    .record
                    .push(VarRef::new(name, v.track_error.scalar()));
            }
        }
        wire_to_flock(loaded, system);
        Ok(())
    }

    /// The `model` parameter of every vehicle: hippocampus or unicycle.
    pub(crate) fn vehicle_model(loaded: &Loaded, v: VarNames) -> (String, ParamValue) {
        let kind = match loaded.scenario.vehicles.model {
            VehicleModel::Unicycle => ModelKind::Unicycle,
            _ => ModelKind::Hippocampus,
        };
        (
            v.model.scalar().to_string(),
            ParamValue::String(fmu_core::Item::name(kind).into()),
        )
    }

    /// What connects the vehicles to the field and the flock, whatever their packaging: their
    /// measured positions and velocities in, the flock's references out (under perfect
    /// tracking, the flock's references stand in for the measured states).
    pub(crate) fn wire_to_flock(loaded: &Loaded, system: &mut System) {
        if loaded.scenario.flock.is_none() {
            return;
        }
        let perfect = loaded.scenario.vehicles.model == VehicleModel::Perfect;
        let v = VarNames::declared();
        let f = fmu_field::fmu::VarNames::declared();
        let q = fmu_flock::fmu::VarNames::declared();
        for i in 0..loaded.scenario.agents {
            let a = i + 1;
            for k in 1..=3 {
                let ((from, x), (_, vel)) = if perfect {
                    (
                        (FLOCK_ID.to_owned(), q.q_ref.at(&[a, k])),
                        (FLOCK_ID.to_owned(), q.p_ref.at(&[a, k])),
                    )
                } else {
                    (
                        loaded.vehicle_var(i, v.x, &[k]),
                        loaded.vehicle_var(i, v.v, &[k]),
                    )
                };
                let c = &mut system.connections;
                c.push(connect(&from, x.clone(), FIELD_ID, f.x.at(&[a, k])));
                c.push(connect(&from, x, FLOCK_ID, q.x.at(&[a, k])));
                c.push(connect(&from, vel, FLOCK_ID, q.v.at(&[a, k])));
                if !perfect {
                    let (vehicle, q_ref) = loaded.vehicle_var(i, v.q_ref, &[k]);
                    c.push(connect(FLOCK_ID, q.q_ref.at(&[a, k]), &vehicle, q_ref));
                    let (vehicle, p_ref) = loaded.vehicle_var(i, v.p_ref, &[k]);
                    c.push(connect(FLOCK_ID, q.p_ref.at(&[a, k]), &vehicle, p_ref));
                }
            }
        }
    }
}
