//! field.fmu in the registry: the scalar field, one query point per agent.

use fmu_field::fmu::VarNames;
use fmu_field::{FieldConfig, FieldFmu};

use super::entry::{Entry, no_resources};
use crate::export_options::ExportOptions;
use fmu_core::ExportConfig;

/// field.fmu.
pub static FIELD: Entry<FieldFmu> = Entry {
    crate_name: fmu_field::CRATE,
    config: field_config,
    resources: no_resources,
    #[cfg(feature = "simulate")]
    fit: scenario::fit,
    #[cfg(feature = "simulate")]
    wire: scenario::wire,
};

/// What field.fmu's `resources/config.json` holds for `opts`.
pub fn field_config(opts: &ExportOptions) -> ExportConfig<FieldFmu> {
    let mut field = ExportConfig::<FieldFmu> {
        model: FieldConfig {
            agents: opts.agents,
            sources: opts.sources,
        },
        start: opts.starts_of(FIELD_ID),
    };
    if let Some(kind) = &opts.field_kind {
        field.start.insert(
            VarNames::declared().kind.scalar().into(),
            serde_json::Value::String(fmu_core::Item::name(*kind).into()),
        );
    }
    field
}

/// The model identifier, also the name of its one component in a scenario's system.
pub const FIELD_ID: &str = <FieldFmu as fmu_core::Model>::INFO.identifier;

/// The scenario side: the fit check and the wiring.
#[cfg(feature = "simulate")]
mod scenario {
    use super::*;
    use crate::master::{ComponentSpec, ParamValue, System};
    use crate::models::entry::{Fit, FmuPaths};
    use crate::scenario::{Loaded, ScenarioError};
    use fmu_field::FieldKind;

    pub(super) fn fit(loaded: &Loaded) -> Option<Fit> {
        let field = loaded.scenario.field.as_ref()?;
        Some(Fit {
            component: FIELD_ID.into(),
            // Gaussian sources are parameters of every kind, but only the Gaussian kinds add
            // them to the field: a quadratic scenario runs on a field.fmu of any number of sources.
            ignore: if field.kind == FieldKind::Quadratic {
                &["sources"]
            } else {
                &[]
            },
        })
    }

    /// The field component, with the scenario's field as its parameters.
    pub(super) fn wire(
        loaded: &Loaded,
        fmus: &FmuPaths,
        system: &mut System,
    ) -> Result<(), ScenarioError> {
        let Some(field) = &loaded.scenario.field else {
            return Ok(());
        };
        let v = VarNames::declared();
        let mut fp = vec![(
            v.kind.scalar().to_string(),
            ParamValue::String(fmu_core::Item::name(field.kind).into()),
        )];
        if let Some(c) = field.centre {
            for (k, x) in c.iter().enumerate() {
                fp.push((v.q_centre.at(&[k + 1]), ParamValue::Real(*x)));
            }
        }
        if let Some(w) = field.weight {
            for (k, x) in w.iter().enumerate() {
                fp.push((v.q_weight.at(&[k + 1]), ParamValue::Real(*x)));
            }
        }
        for (j, src) in field.sources.iter().enumerate() {
            let j = j + 1;
            fp.push((v.amplitude.at(&[j]), ParamValue::Real(src.amplitude)));
            for k in 0..3 {
                let kk = k + 1;
                fp.push((v.centre.at(&[j, kk]), ParamValue::Real(src.centre[k])));
                fp.push((v.width.at(&[j, kk]), ParamValue::Real(src.width[k])));
                fp.push((v.velocity.at(&[j, kk]), ParamValue::Real(src.velocity[k])));
            }
        }
        if let Some(noise) = field.sensor_noise {
            fp.push((v.sensor_noise.scalar().into(), ParamValue::Real(noise)));
        }
        if let Some(seed) = field.sensor_seed {
            fp.push((
                v.sensor_seed.scalar().into(),
                ParamValue::Integer(seed.into()),
            ));
        }
        loaded.set_params(&field.set, "field", &mut fp)?;
        system.components.push(ComponentSpec {
            name: FIELD_ID.into(),
            fmu: fmus.get(FIELD_ID),
            params: fp,
        });
        Ok(())
    }
}
