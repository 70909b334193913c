//! The FMI 3.0 modelDescription.xml of a model's variable table (the FMI 3.0 contract shared
//! with the fmi3* functions of [`crate::export_fmu!`]).
//!
//! One FMI 3.0 variable per table [`Block`]: its name is the block pattern without its `[{}]`
//! (`agent[{}].x[{}]` -> `agent.x`), its value reference the block's `first_vr` (the FMI 2.0
//! reference of its first element, so the two standards never disagree), one `<Dimension>` per
//! axis, values in row-major order (the order of the FMI 2.0 scalars). The independent variable
//! `time`, which FMI 3.0 requires and the table does not declare, takes the first value
//! reference after the table's.

use std::collections::{BTreeMap, BTreeSet};

use model_description::fmi3 as md3;
use model_description::{Causality, Initial, Variability};

use crate::config::ExportConfig;
use crate::fmi3::{TIME, time_value_reference};
use crate::model::Model;
use crate::table::{Block, Kind, Table, TableError};

/// The FMI 3.0 name of a block ([`crate::fmi3::variable_name`]), refused if a `{}` is left
/// (a placeholder outside brackets would make names collide or lose their axis).
pub fn array_name(block: &Block) -> Result<String, TableError> {
    let name = crate::fmi3::variable_name(block);
    if name.contains("{}") {
        return Err(TableError::ArrayName {
            pattern: block.pattern.clone(),
        });
    }
    Ok(name)
}

/// The table of `M` for `config`, and its FMI 3.0 model description.
pub fn model_description3<M: Model>(
    config: &ExportConfig<M>,
) -> Result<(md3::ModelDescription, Table), TableError> {
    let (table, _) = config.declare()?;
    Ok((describe3::<M>(config, &table)?, table))
}

/// The FMI 3.0 model description of an already-declared table.
pub fn describe3<M: Model>(
    config: &ExportConfig<M>,
    table: &Table,
) -> Result<md3::ModelDescription, TableError> {
    let info = M::INFO;
    table.check_dependencies()?;
    let mut names: BTreeMap<String, &str> = BTreeMap::new();
    names.insert(TIME.into(), "the independent variable");
    let mut units = BTreeSet::new();
    // Unit and nominal travel in a Float64Type the variable names (see model_description::fmi3
    // for why not as the variable's own attributes), one type per (unit, nominal) pair.
    let mut float_types: BTreeMap<String, md3::Float64Type> = BTreeMap::new();
    let mut variables = Vec::with_capacity(table.blocks.len() + 1);
    variables.push(md3::Variable::Float64(md3::Float64 {
        name: TIME.into(),
        value_reference: time_value_reference(table),
        description: Some("Simulation time".into()),
        causality: Some(Causality::Independent),
        variability: Some(Variability::Continuous),
        ..Default::default()
    }));
    let mut outputs = Vec::new();
    let mut initial_unknowns = Vec::new();
    for (b, block) in table.blocks.iter().enumerate() {
        // A block with no element (an axis of length 0) shares its first_vr with the next
        // block: in FMI 3.0 it would be a second variable with that reference, so it is left out.
        if block.is_empty() {
            continue;
        }
        let name = array_name(block)?;
        if let Some(other) = names.insert(name.clone(), &block.pattern) {
            return Err(TableError::SameName {
                pattern: block.pattern.clone(),
                name,
                other: other.to_owned(),
            });
        }
        let dimensions: Vec<md3::Dimension> = block
            .shape
            .iter()
            .map(|&n| md3::Dimension {
                start: Some(n as u64),
                value_reference: None,
            })
            .collect();
        let description = (!block.description.is_empty()).then(|| block.description.clone());
        let (causality, variability, initial) = (
            Some(block.causality),
            Some(block.variability),
            block.initial,
        );
        let value_reference = block.first_vr;
        macro_rules! element {
            ($variant:ident, $ty:ident { $($field:ident: $value:expr),* $(,)? }) => {
                md3::Variable::$variant(md3::$ty {
                    name,
                    value_reference,
                    description,
                    causality,
                    variability,
                    initial,
                    dimensions,
                    $($field: $value,)*
                    ..Default::default()
                })
            };
        }
        // One macro for all five elements: for some every field is given, for others not.
        #[allow(clippy::needless_update)]
        let variable = match &block.kind {
            Kind::Real {
                unit,
                min,
                max,
                nominal,
                start,
            } => {
                if let Some(u) = unit {
                    if !crate::units::is_known(u) {
                        return Err(TableError::UnknownUnit {
                            variable: name,
                            unit: (*u).into(),
                        });
                    }
                    units.insert(*u);
                }
                let declared_type = (unit.is_some() || nominal.is_some()).then(|| {
                    let type_name = match (unit, nominal) {
                        (Some(u), None) => (*u).to_owned(),
                        (Some(u), Some(n)) => format!("{u}, nominal {n}"),
                        (None, n) => format!("nominal {}", n.unwrap_or_default()),
                    };
                    float_types
                        .entry(type_name.clone())
                        .or_insert_with(|| md3::Float64Type {
                            name: type_name.clone(),
                            unit: unit.map(str::to_owned),
                            nominal: *nominal,
                            ..Default::default()
                        });
                    type_name
                });
                element!(
                    Float64,
                    Float64 {
                        declared_type: declared_type,
                        min: min.map(|m| vec![m]),
                        max: max.map(|m| vec![m]),
                        start: start.clone(),
                    }
                )
            }
            Kind::Integer { min, max, start } => element!(
                Int32,
                Int32 {
                    min: min.map(|m| vec![m]),
                    max: max.map(|m| vec![m]),
                    start: start.clone(),
                }
            ),
            Kind::Boolean { start } => element!(
                Boolean,
                Boolean {
                    start: start.clone()
                }
            ),
            Kind::String { start } => element!(
                String,
                StringVariable {
                    start: start
                        .iter()
                        .flatten()
                        .map(|value| md3::StringStart {
                            value: value.clone()
                        })
                        .collect(),
                }
            ),
            Kind::Enumeration { enumeration, start } => element!(
                Enumeration,
                Enumeration {
                    declared_type: Some(table.enumerations[*enumeration].name.to_owned()),
                    start: start
                        .as_ref()
                        .map(|s| s.iter().map(|&v| i64::from(v)).collect()),
                }
            ),
        };
        variables.push(variable);
        if block.causality == Causality::Output {
            // FMI 3.0 dependencies are between whole variables: an array output depends on
            // each input block any of its rows depends on (element-wise rows need
            // providesPerElementDependencies, which shoal does not claim).
            let dependencies = table.block_dependencies(b, false);
            outputs.push(md3::Unknown {
                value_reference,
                dependencies: Some(dependencies),
                dependencies_kind: None,
            });
            if matches!(block.initial, Some(Initial::Calculated | Initial::Approx)) {
                initial_unknowns.push(md3::Unknown {
                    value_reference,
                    dependencies: Some(table.block_dependencies(b, true)),
                    dependencies_kind: None,
                });
            }
        }
    }
    let mut types: Vec<md3::TypeDefinition> = float_types
        .into_values()
        .map(md3::TypeDefinition::Float64Type)
        .collect();
    types.extend(table.enumerations.iter().map(|e| {
        md3::TypeDefinition::EnumerationType(md3::EnumerationType {
            name: e.name.into(),
            description: Some(e.description.into()),
            quantity: None,
            items: e
                .items
                .iter()
                .enumerate()
                .map(|(i, (name, description))| md3::Item {
                    name: (*name).into(),
                    value: i as i64 + 1,
                    description: Some((*description).into()),
                })
                .collect(),
        })
    }));
    let (start, stop, step) = info.default_experiment;
    Ok(md3::ModelDescription {
        fmi_version: "3.0".into(),
        model_name: info.name.into(),
        instantiation_token: crate::guid::guid::<M>(config, table),
        description: Some(info.description.into()),
        author: Some("shoal developers".into()),
        version: Some(env!("CARGO_PKG_VERSION").into()),
        copyright: None,
        license: Some("MIT OR Apache-2.0".into()),
        generation_tool: Some(format!("shoal {}", env!("CARGO_PKG_VERSION"))),
        generation_date_and_time: None,
        variable_naming_convention: Some(md3::NamingConvention::Structured),
        model_exchange: None,
        // The promises of the FMI 2.0 export, translated (FMI 3.0 contract item 5).
        co_simulation: Some(md3::CoSimulation {
            model_identifier: info.identifier.into(),
            needs_execution_tool: Some(false),
            can_be_instantiated_only_once_per_process: Some(false),
            can_get_and_set_fmu_state: Some(true),
            can_serialize_fmu_state: Some(true),
            provides_directional_derivatives: Some(false),
            provides_adjoint_derivatives: Some(false),
            can_handle_variable_communication_step_size: Some(true),
            max_output_derivative_order: Some(0),
            provides_intermediate_update: Some(false),
            might_return_early_from_do_step: Some(false),
            has_event_mode: Some(false),
        }),
        scheduled_execution: None,
        unit_definitions: (!units.is_empty()).then(|| md3::UnitDefinitions {
            units: units
                .iter()
                .map(|u| md3::Unit {
                    name: (*u).into(),
                    base_unit: crate::units::base_unit(u),
                    display_units: vec![],
                })
                .collect(),
        }),
        type_definitions: (!types.is_empty()).then_some(md3::TypeDefinitions { types }),
        log_categories: Some(md3::LogCategories {
            categories: crate::log::CATEGORIES
                .iter()
                .map(|(name, description)| md3::Category {
                    name: (*name).into(),
                    description: Some((*description).into()),
                })
                .collect(),
        }),
        default_experiment: Some(md3::DefaultExperiment {
            start_time: Some(start),
            stop_time: Some(stop),
            tolerance: None,
            step_size: Some(step),
        }),
        model_variables: md3::ModelVariables { variables },
        model_structure: md3::ModelStructure {
            outputs,
            initial_unknowns,
            ..Default::default()
        },
    })
}
