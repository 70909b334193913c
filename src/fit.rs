//! `shoal simulate --fmus DIR`: do the FMUs fit the scenario? An export fixes the structure
//! (agents, sources, dimension, obstacles) and may fix start values; an FMU exported for
//! another scenario runs without complaint and gives a wrong answer (issue 11: the demo's
//! two-source field.fmu under the one-source time-varying scenario). Each FMU's
//! `resources/config.json` is compared with the export this scenario would write.

use std::collections::BTreeSet;
use std::path::Path;

use serde_json::Value;

use crate::archive::{Archive, MAX_CONFIG_BYTES};
use crate::error::{CliError, CliResult};
use crate::export::{auv_config, field_config, flock_config};
use crate::master::System;
use crate::scenario::{FieldKind, FmuPaths, Loaded, VehicleModel};

/// Refuses the first FMU of `paths` that the scenario uses and that does not fit it.
pub fn check(loaded: &Loaded, system: &System, paths: &FmuPaths) -> CliResult<()> {
    let s = &loaded.scenario;
    let opts = loaded.export_options(Path::new("."), None);
    let json = |v: Result<Value, serde_json::Error>| {
        v.map_err(|source| CliError::Json {
            what: "export configuration".into(),
            source,
        })
    };
    let mut wanted: Vec<(&Path, String, Value, BTreeSet<&str>)> = Vec::new();
    if let Some(field) = &s.field {
        // Gaussian sources are parameters of every kind, but only the Gaussian kinds add them
        // to the field: a quadratic scenario runs on a field.fmu of any number of sources.
        let mut ignore = BTreeSet::new();
        if field.kind == FieldKind::Quadratic {
            ignore.insert("sources");
        }
        wanted.push((
            &paths.field,
            "field".into(),
            json(serde_json::to_value(field_config(&opts)))?,
            ignore,
        ));
        wanted.push((
            &paths.flock,
            "flock".into(),
            json(serde_json::to_value(flock_config(&opts)))?,
            BTreeSet::new(),
        ));
    }
    if s.vehicles.model != VehicleModel::Perfect {
        let first = loaded
            .vehicle_names()
            .into_iter()
            .next()
            .unwrap_or_default();
        wanted.push((
            &paths.auv,
            first,
            json(serde_json::to_value(auv_config(&opts)))?,
            BTreeSet::new(),
        ));
    }
    for (fmu, component, want, ignore) in wanted {
        let set: BTreeSet<&str> = system
            .components
            .iter()
            .filter(|c| c.name == component)
            .flat_map(|c| c.params.iter().map(|(n, _)| n.as_str()))
            .collect();
        let found = read_config(fmu)?;
        compare(fmu, &found, &want, &ignore, &set)?;
    }
    Ok(())
}

fn read_config(fmu: &Path) -> CliResult<Value> {
    let file = format!("resources/{}", fmu_core::resources::CONFIG_FILE);
    let bytes = Archive::open(fmu)
        .and_then(|mut a| a.read(&file, MAX_CONFIG_BYTES))
        .map_err(CliError::from)?
        .ok_or_else(|| CliError::Input {
            file: fmu.to_owned(),
            message: format!(
                "{}: has no {file}: not exported by shoal, so it cannot be checked against the scenario",
                fmu.display()
            ),
        })?;
    serde_json::from_slice(&bytes).map_err(|e| CliError::Input {
        file: fmu.to_owned(),
        message: format!("{}: {file}: {e}", fmu.display()),
    })
}

/// `model.*` must match (but for `ignore`); `start.*` must match where the scenario does not
/// set the parameter itself (absent = the model's default).
fn compare(
    fmu: &Path,
    found: &Value,
    want: &Value,
    ignore: &BTreeSet<&str>,
    set: &BTreeSet<&str>,
) -> CliResult<()> {
    let absent = Value::String("(absent: the model's default)".into());
    for (section, skip) in [("model", ignore), ("start", set)] {
        let keys: BTreeSet<&String> = [found, want]
            .iter()
            .filter_map(|v| v.get(section).and_then(Value::as_object))
            .flat_map(|m| m.keys())
            .collect();
        for key in keys {
            if skip.contains(key.as_str()) {
                continue;
            }
            let f = found
                .get(section)
                .and_then(|m| m.get(key))
                .unwrap_or(&absent);
            let w = want
                .get(section)
                .and_then(|m| m.get(key))
                .unwrap_or(&absent);
            if f != w {
                return Err(CliError::Mismatch {
                    fmu: fmu.to_owned(),
                    file: "resources/config.json",
                    field: format!("{section}.{key}"),
                    found: f.to_string(),
                    wanted: w.to_string(),
                });
            }
        }
    }
    Ok(())
}
