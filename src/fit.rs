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
use crate::master::System;
use crate::models;
use crate::models::FmuPaths;
use crate::scenario::Loaded;

/// Refuses the first FMU of `paths` that the scenario uses and that does not fit it.
pub fn check(loaded: &Loaded, system: &System, paths: &FmuPaths) -> CliResult<()> {
    let opts = loaded.export_options(Path::new("."), None);
    for model in &models::MODELS {
        let Some(fit) = model.fit(loaded) else {
            continue;
        };
        let want = model.config_json(&opts)?;
        let ignore: BTreeSet<&str> = fit.ignore.iter().copied().collect();
        let set: BTreeSet<&str> = system
            .components
            .iter()
            .filter(|c| c.name == fit.component)
            .flat_map(|c| c.params.iter().map(|(n, _)| n.as_str()))
            .collect();
        let fmu = paths.get(model.identifier());
        let found = read_config(&fmu)?;
        compare(&fmu, &found, &want, &ignore, &set)?;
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
