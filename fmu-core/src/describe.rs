//! modelDescription.xml from a model's variable table.

use std::collections::BTreeSet;

use model_description as md;
use model_description::{Causality, Initial};

use crate::config::ExportConfig;
use crate::model::Model;
use crate::table::{Kind, Table, TableError};

/// The table of `M` for `config`, and the model description written from it.
pub fn model_description<M: Model>(
    config: &ExportConfig<M>,
) -> Result<(md::ModelDescription, Table), TableError> {
    let (table, _) = config.declare()?;
    Ok((describe::<M>(config, &table)?, table))
}

/// The model description of an already-declared table.
pub fn describe<M: Model>(
    config: &ExportConfig<M>,
    table: &Table,
) -> Result<md::ModelDescription, TableError> {
    let info = M::INFO;
    let mut variables = Vec::with_capacity(table.variable_count() as usize);
    let mut units = BTreeSet::new();
    let mut outputs = Vec::new();
    let mut initial_unknowns = Vec::new();
    table.check_dependencies()?;
    for (b, block) in table.blocks.iter().enumerate() {
        for j in 0..block.len() {
            let vr = block.first_vr + j as u32;
            let index = vr + 1;
            let kind = match &block.kind {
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
                                variable: block.name(j),
                                unit: (*u).into(),
                            });
                        }
                        units.insert(*u);
                    }
                    md::VariableKind::Real(md::RealVariable {
                        unit: unit.map(str::to_owned),
                        min: *min,
                        max: *max,
                        nominal: *nominal,
                        start: pick(start, j),
                        ..Default::default()
                    })
                }
                Kind::Integer { min, max, start } => {
                    md::VariableKind::Integer(md::IntegerVariable {
                        min: *min,
                        max: *max,
                        start: pick(start, j),
                        ..Default::default()
                    })
                }
                Kind::Boolean { start } => md::VariableKind::Boolean(md::BooleanVariable {
                    start: pick(start, j),
                    ..Default::default()
                }),
                Kind::String { start } => md::VariableKind::String(md::StringVariable {
                    start: pick(start, j),
                    ..Default::default()
                }),
                Kind::Enumeration { enumeration, start } => {
                    md::VariableKind::Enumeration(md::EnumerationVariable {
                        declared_type: table.enumerations[*enumeration].name.to_owned(),
                        start: pick(start, j),
                        ..Default::default()
                    })
                }
            };
            variables.push(md::ScalarVariable {
                name: block.name(j),
                value_reference: vr,
                description: (!block.description.is_empty()).then(|| block.description.clone()),
                causality: Some(block.causality),
                variability: Some(block.variability),
                initial: block.initial,
                can_handle_multiple_set_per_time_instant: None,
                kind,
                annotations: None,
            });
            if block.causality == Causality::Output {
                // Indices are value references + 1 (crate::table).
                let indices = |vrs: Vec<u32>| Some(vrs.into_iter().map(|vr| vr + 1).collect());
                outputs.push(md::Unknown {
                    index,
                    dependencies: indices(table.step_dependencies(b, j)),
                    dependencies_kind: None,
                });
                if matches!(block.initial, Some(Initial::Calculated | Initial::Approx)) {
                    initial_unknowns.push(md::Unknown {
                        index,
                        dependencies: indices(table.initial_dependencies(b, j)),
                        dependencies_kind: None,
                    });
                }
            }
        }
    }
    let non_empty = |v: Vec<md::Unknown>| (!v.is_empty()).then_some(md::Unknowns { unknowns: v });
    let (start, stop, step) = info.default_experiment;
    Ok(md::ModelDescription {
        fmi_version: "2.0".into(),
        model_name: info.name.into(),
        guid: crate::guid::guid::<M>(config, table),
        description: Some(info.description.into()),
        author: Some("shoal developers".into()),
        version: Some(env!("CARGO_PKG_VERSION").into()),
        copyright: None,
        license: Some("MIT OR Apache-2.0".into()),
        generation_tool: Some(format!("shoal {}", env!("CARGO_PKG_VERSION"))),
        generation_date_and_time: None,
        variable_naming_convention: Some(md::NamingConvention::Structured),
        number_of_event_indicators: Some(0),
        model_exchange: None,
        co_simulation: Some(md::CoSimulation {
            model_identifier: info.identifier.into(),
            needs_execution_tool: Some(false),
            can_handle_variable_communication_step_size: Some(true),
            can_interpolate_inputs: Some(false),
            max_output_derivative_order: Some(0),
            can_run_asynchronuously: Some(false),
            can_be_instantiated_only_once_per_process: Some(false),
            can_not_use_memory_management_functions: Some(true),
            can_get_and_set_fmu_state: Some(true),
            can_serialize_fmu_state: Some(true),
            provides_directional_derivative: Some(false),
            source_files: None,
        }),
        unit_definitions: (!units.is_empty()).then(|| md::UnitDefinitions {
            units: units
                .iter()
                .map(|u| md::Unit {
                    name: (*u).into(),
                    base_unit: crate::units::base_unit(u),
                    display_units: vec![],
                })
                .collect(),
        }),
        type_definitions: (!table.enumerations.is_empty()).then(|| md::TypeDefinitions {
            simple_types: table
                .enumerations
                .iter()
                .map(|e| md::SimpleType {
                    name: e.name.into(),
                    description: Some(e.description.into()),
                    kind: md::SimpleTypeKind::Enumeration(md::EnumerationType {
                        quantity: None,
                        items: e
                            .items
                            .iter()
                            .enumerate()
                            .map(|(i, (name, description))| md::Item {
                                name: (*name).into(),
                                value: i as i32 + 1,
                                description: Some((*description).into()),
                            })
                            .collect(),
                    }),
                })
                .collect(),
        }),
        log_categories: Some(md::LogCategories {
            categories: crate::log::CATEGORIES
                .iter()
                .map(|(name, description)| md::Category {
                    name: (*name).into(),
                    description: Some((*description).into()),
                })
                .collect(),
        }),
        default_experiment: Some(md::DefaultExperiment {
            start_time: Some(start),
            stop_time: Some(stop),
            tolerance: None,
            step_size: Some(step),
        }),
        vendor_annotations: None,
        model_variables: md::ModelVariables { variables },
        model_structure: md::ModelStructure {
            outputs: non_empty(outputs),
            derivatives: None,
            initial_unknowns: non_empty(initial_unknowns),
        },
    })
}

fn pick<T: Clone>(start: &Option<Vec<T>>, j: usize) -> Option<T> {
    start.as_ref().map(|s| {
        if s.len() == 1 {
            s[0].clone()
        } else {
            s[j].clone()
        }
    })
}
