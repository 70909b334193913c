//! The FMI 2.0 `fmiModelDescription` schema as typed Rust.
//!
//! Field order follows the XSD's element order (`fmi2ModelDescription.xsd`), because the XML is
//! written in declaration order and fmpy validates it against that schema. Attributes carry the `@`
//! prefix quick-xml's serde support uses; optional attributes and elements are skipped when absent,
//! so nothing empty is ever written.

use serde::{Deserialize, Serialize};

/// The root element.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename = "fmiModelDescription")]
pub struct ModelDescription {
    /// The `fmiVersion` attribute.
    #[serde(rename = "@fmiVersion")]
    pub fmi_version: String,
    /// The `modelName` attribute.
    #[serde(rename = "@modelName")]
    pub model_name: String,
    /// The `guid` attribute.
    #[serde(rename = "@guid")]
    pub guid: String,
    /// The `description` attribute.
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
    /// The `author` attribute.
    #[serde(rename = "@author", default, skip_serializing_if = "Option::is_none")]
    pub author: Option<String>,
    /// The `version` attribute.
    #[serde(rename = "@version", default, skip_serializing_if = "Option::is_none")]
    pub version: Option<String>,
    /// The `copyright` attribute.
    #[serde(
        rename = "@copyright",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub copyright: Option<String>,
    /// The `license` attribute.
    #[serde(rename = "@license", default, skip_serializing_if = "Option::is_none")]
    pub license: Option<String>,
    /// The `generationTool` attribute.
    #[serde(
        rename = "@generationTool",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub generation_tool: Option<String>,
    /// The `generationDateAndTime` attribute.
    #[serde(
        rename = "@generationDateAndTime",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub generation_date_and_time: Option<String>,
    /// The `variableNamingConvention` attribute.
    #[serde(
        rename = "@variableNamingConvention",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub variable_naming_convention: Option<NamingConvention>,
    /// The `numberOfEventIndicators` attribute.
    #[serde(
        rename = "@numberOfEventIndicators",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub number_of_event_indicators: Option<u32>,

    /// The `<ModelExchange>` element.
    #[serde(
        rename = "ModelExchange",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub model_exchange: Option<ModelExchange>,
    /// The `<CoSimulation>` element.
    #[serde(
        rename = "CoSimulation",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub co_simulation: Option<CoSimulation>,
    /// The `<UnitDefinitions>` element.
    #[serde(
        rename = "UnitDefinitions",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub unit_definitions: Option<UnitDefinitions>,
    /// The `<TypeDefinitions>` element.
    #[serde(
        rename = "TypeDefinitions",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub type_definitions: Option<TypeDefinitions>,
    /// The `<LogCategories>` element.
    #[serde(
        rename = "LogCategories",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub log_categories: Option<LogCategories>,
    /// The `<DefaultExperiment>` element.
    #[serde(
        rename = "DefaultExperiment",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub default_experiment: Option<DefaultExperiment>,
    /// The `<VendorAnnotations>` element.
    #[serde(
        rename = "VendorAnnotations",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub vendor_annotations: Option<VendorAnnotations>,
    /// The `<ModelVariables>` element.
    #[serde(rename = "ModelVariables")]
    pub model_variables: ModelVariables,
    /// The `<ModelStructure>` element.
    #[serde(rename = "ModelStructure")]
    pub model_structure: ModelStructure,
}

/// The values of the `namingConvention` attribute.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "camelCase")]
pub enum NamingConvention {
    /// `flat`.
    Flat,
    /// `structured`.
    Structured,
}

/// The model-exchange interface of a foreign FMU. shoal's FMUs are Co-Simulation only, so only
/// the identifier is kept; the other attributes are read and ignored.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ModelExchange {
    /// The `modelIdentifier` attribute.
    #[serde(rename = "@modelIdentifier")]
    pub model_identifier: String,
}

/// The `<CoSimulation>` element.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct CoSimulation {
    /// The `modelIdentifier` attribute.
    #[serde(rename = "@modelIdentifier")]
    pub model_identifier: String,
    /// The `needsExecutionTool` attribute.
    #[serde(
        rename = "@needsExecutionTool",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub needs_execution_tool: Option<bool>,
    /// The `canHandleVariableCommunicationStepSize` attribute.
    #[serde(
        rename = "@canHandleVariableCommunicationStepSize",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_handle_variable_communication_step_size: Option<bool>,
    /// The `canInterpolateInputs` attribute.
    #[serde(
        rename = "@canInterpolateInputs",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_interpolate_inputs: Option<bool>,
    /// The `maxOutputDerivativeOrder` attribute.
    #[serde(
        rename = "@maxOutputDerivativeOrder",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub max_output_derivative_order: Option<u32>,
    /// The `canRunAsynchronuously` attribute.
    #[serde(
        rename = "@canRunAsynchronuously",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_run_asynchronuously: Option<bool>,
    /// The `canBeInstantiatedOnlyOncePerProcess` attribute.
    #[serde(
        rename = "@canBeInstantiatedOnlyOncePerProcess",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_be_instantiated_only_once_per_process: Option<bool>,
    /// The `canNotUseMemoryManagementFunctions` attribute.
    #[serde(
        rename = "@canNotUseMemoryManagementFunctions",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_not_use_memory_management_functions: Option<bool>,
    /// The `canGetAndSetFMUstate` attribute.
    #[serde(
        rename = "@canGetAndSetFMUstate",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_get_and_set_fmu_state: Option<bool>,
    /// The `canSerializeFMUstate` attribute.
    #[serde(
        rename = "@canSerializeFMUstate",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_serialize_fmu_state: Option<bool>,
    /// The `providesDirectionalDerivative` attribute.
    #[serde(
        rename = "@providesDirectionalDerivative",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub provides_directional_derivative: Option<bool>,
    /// The `<SourceFiles>` element.
    #[serde(
        rename = "SourceFiles",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub source_files: Option<SourceFiles>,
}

/// The `<SourceFiles>` element.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SourceFiles {
    /// The `<File>` elements.
    #[serde(rename = "File", default)]
    pub files: Vec<SourceFile>,
}

/// The `<SourceFile>` element.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SourceFile {
    /// The `name` attribute.
    #[serde(rename = "@name")]
    pub name: String,
}

/// The `<UnitDefinitions>` element.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct UnitDefinitions {
    /// The `<Unit>` elements.
    #[serde(rename = "Unit", default)]
    pub units: Vec<Unit>,
}

/// The `<Unit>` element.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Unit {
    /// The `name` attribute.
    #[serde(rename = "@name")]
    pub name: String,
    /// The `<BaseUnit>` element.
    #[serde(rename = "BaseUnit", default, skip_serializing_if = "Option::is_none")]
    pub base_unit: Option<BaseUnit>,
    /// The `<DisplayUnit>` elements.
    #[serde(rename = "DisplayUnit", default, skip_serializing_if = "Vec::is_empty")]
    pub display_units: Vec<DisplayUnit>,
}

/// SI exponents of a unit (kg m s A K mol cd rad), plus factor and offset.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct BaseUnit {
    /// The `kg` attribute.
    #[serde(rename = "@kg", default, skip_serializing_if = "Option::is_none")]
    pub kg: Option<i32>,
    /// The `m` attribute.
    #[serde(rename = "@m", default, skip_serializing_if = "Option::is_none")]
    pub m: Option<i32>,
    /// The `s` attribute.
    #[serde(rename = "@s", default, skip_serializing_if = "Option::is_none")]
    pub s: Option<i32>,
    /// The `A` attribute.
    #[serde(rename = "@A", default, skip_serializing_if = "Option::is_none")]
    pub a: Option<i32>,
    /// The `K` attribute.
    #[serde(rename = "@K", default, skip_serializing_if = "Option::is_none")]
    pub k: Option<i32>,
    /// The `mol` attribute.
    #[serde(rename = "@mol", default, skip_serializing_if = "Option::is_none")]
    pub mol: Option<i32>,
    /// The `cd` attribute.
    #[serde(rename = "@cd", default, skip_serializing_if = "Option::is_none")]
    pub cd: Option<i32>,
    /// The `rad` attribute.
    #[serde(rename = "@rad", default, skip_serializing_if = "Option::is_none")]
    pub rad: Option<i32>,
    /// The `factor` attribute.
    #[serde(rename = "@factor", default, skip_serializing_if = "Option::is_none")]
    pub factor: Option<f64>,
    /// The `offset` attribute.
    #[serde(rename = "@offset", default, skip_serializing_if = "Option::is_none")]
    pub offset: Option<f64>,
}

/// The `<DisplayUnit>` element.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct DisplayUnit {
    /// The `name` attribute.
    #[serde(rename = "@name")]
    pub name: String,
    /// The `factor` attribute.
    #[serde(rename = "@factor", default, skip_serializing_if = "Option::is_none")]
    pub factor: Option<f64>,
    /// The `offset` attribute.
    #[serde(rename = "@offset", default, skip_serializing_if = "Option::is_none")]
    pub offset: Option<f64>,
}

/// The `<TypeDefinitions>` element.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TypeDefinitions {
    /// The `<SimpleType>` elements.
    #[serde(rename = "SimpleType", default)]
    pub simple_types: Vec<SimpleType>,
}

/// The `<SimpleType>` element.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimpleType {
    /// The `name` attribute.
    #[serde(rename = "@name")]
    pub name: String,
    /// The `description` attribute.
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
    /// The element's content.
    #[serde(rename = "$value")]
    pub kind: SimpleTypeKind,
}

/// The one child of a `SimpleType`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum SimpleTypeKind {
    /// `Real`.
    Real(RealType),
    /// `Integer`.
    Integer(IntegerType),
    /// `Boolean`.
    Boolean(Empty),
    /// `String`.
    String(Empty),
    /// `Enumeration`.
    Enumeration(EnumerationType),
}

/// The `<Empty>` element.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Empty {}

/// The `<RealType>` element.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RealType {
    /// The `quantity` attribute.
    #[serde(rename = "@quantity", default, skip_serializing_if = "Option::is_none")]
    pub quantity: Option<String>,
    /// The `unit` attribute.
    #[serde(rename = "@unit", default, skip_serializing_if = "Option::is_none")]
    pub unit: Option<String>,
    /// The `displayUnit` attribute.
    #[serde(
        rename = "@displayUnit",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub display_unit: Option<String>,
    /// The `min` attribute.
    #[serde(rename = "@min", default, skip_serializing_if = "Option::is_none")]
    pub min: Option<f64>,
    /// The `max` attribute.
    #[serde(rename = "@max", default, skip_serializing_if = "Option::is_none")]
    pub max: Option<f64>,
    /// The `nominal` attribute.
    #[serde(rename = "@nominal", default, skip_serializing_if = "Option::is_none")]
    pub nominal: Option<f64>,
}

/// The `<IntegerType>` element.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct IntegerType {
    /// The `quantity` attribute.
    #[serde(rename = "@quantity", default, skip_serializing_if = "Option::is_none")]
    pub quantity: Option<String>,
    /// The `min` attribute.
    #[serde(rename = "@min", default, skip_serializing_if = "Option::is_none")]
    pub min: Option<i32>,
    /// The `max` attribute.
    #[serde(rename = "@max", default, skip_serializing_if = "Option::is_none")]
    pub max: Option<i32>,
}

/// The `<EnumerationType>` element.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct EnumerationType {
    /// The `quantity` attribute.
    #[serde(rename = "@quantity", default, skip_serializing_if = "Option::is_none")]
    pub quantity: Option<String>,
    /// The `<Item>` elements.
    #[serde(rename = "Item", default)]
    pub items: Vec<Item>,
}

/// The `<Item>` element.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Item {
    /// The `name` attribute.
    #[serde(rename = "@name")]
    pub name: String,
    /// The `value` attribute.
    #[serde(rename = "@value")]
    pub value: i32,
    /// The `description` attribute.
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
}

/// The `<LogCategories>` element.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct LogCategories {
    /// The `<Category>` elements.
    #[serde(rename = "Category", default)]
    pub categories: Vec<Category>,
}

/// The `<Category>` element.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Category {
    /// The `name` attribute.
    #[serde(rename = "@name")]
    pub name: String,
    /// The `description` attribute.
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
}

/// The `<DefaultExperiment>` element.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct DefaultExperiment {
    /// The `startTime` attribute.
    #[serde(
        rename = "@startTime",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub start_time: Option<f64>,
    /// The `stopTime` attribute.
    #[serde(rename = "@stopTime", default, skip_serializing_if = "Option::is_none")]
    pub stop_time: Option<f64>,
    /// The `tolerance` attribute.
    #[serde(
        rename = "@tolerance",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub tolerance: Option<f64>,
    /// The `stepSize` attribute.
    #[serde(rename = "@stepSize", default, skip_serializing_if = "Option::is_none")]
    pub step_size: Option<f64>,
}

/// The `<VendorAnnotations>` element.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct VendorAnnotations {
    /// The `<Tool>` elements.
    #[serde(rename = "Tool", default)]
    pub tools: Vec<Tool>,
}

/// A vendor annotation. Its free-form content is kept as the tool's name only: shoal writes
/// annotations without content and ignores the content of foreign ones.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tool {
    /// The `name` attribute.
    #[serde(rename = "@name")]
    pub name: String,
}

/// Only `<ScalarVariable>` children: the FMI 2.0 schema allows nothing else here, and rust-fmi
/// (the master's importer) refuses anything else, so `check` must too.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelVariables {
    /// The `<ScalarVariable>` elements.
    #[serde(rename = "ScalarVariable", default)]
    pub variables: Vec<ScalarVariable>,
}

/// The values of the `causality` attribute.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "camelCase")]
pub enum Causality {
    /// `parameter`.
    Parameter,
    /// `calculatedParameter`.
    CalculatedParameter,
    /// `input`.
    Input,
    /// `output`.
    Output,
    /// `local`.
    Local,
    /// `independent`.
    Independent,
    /// `structuralParameter`: FMI 3.0 only (§2.4.7.4), a parameter that sizes arrays; FMI 2.0's
    /// rules refuse it.
    StructuralParameter,
}

/// The values of the `variability` attribute.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "camelCase")]
pub enum Variability {
    /// `constant`.
    Constant,
    /// `fixed`.
    Fixed,
    /// `tunable`.
    Tunable,
    /// `discrete`.
    Discrete,
    /// `continuous`.
    Continuous,
}

/// The values of the `initial` attribute.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "camelCase")]
pub enum Initial {
    /// `exact`.
    Exact,
    /// `approx`.
    Approx,
    /// `calculated`.
    Calculated,
}

macro_rules! keyword_names {
    ($($ty:ident { $($variant:ident => $text:literal),* })*) => {$(
        impl $ty {
            /// The attribute value as written in the XML.
            pub fn as_str(self) -> &'static str {
                match self { $($ty::$variant => $text),* }
            }
        }
        impl std::fmt::Display for $ty {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.as_str())
            }
        }
    )*};
}

keyword_names! {
    Causality {
        Parameter => "parameter", CalculatedParameter => "calculatedParameter", Input => "input",
        Output => "output", Local => "local", Independent => "independent",
        StructuralParameter => "structuralParameter"
    }
    Variability {
        Constant => "constant", Fixed => "fixed", Tunable => "tunable", Discrete => "discrete",
        Continuous => "continuous"
    }
    Initial { Exact => "exact", Approx => "approx", Calculated => "calculated" }
}

/// The `<ScalarVariable>` element.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScalarVariable {
    /// The `name` attribute.
    #[serde(rename = "@name")]
    pub name: String,
    /// The `valueReference` attribute.
    #[serde(rename = "@valueReference")]
    pub value_reference: u32,
    /// The `description` attribute.
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
    /// The `causality` attribute.
    #[serde(
        rename = "@causality",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub causality: Option<Causality>,
    /// The `variability` attribute.
    #[serde(
        rename = "@variability",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub variability: Option<Variability>,
    /// The `initial` attribute.
    #[serde(rename = "@initial", default, skip_serializing_if = "Option::is_none")]
    pub initial: Option<Initial>,
    /// The `canHandleMultipleSetPerTimeInstant` attribute.
    #[serde(
        rename = "@canHandleMultipleSetPerTimeInstant",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_handle_multiple_set_per_time_instant: Option<bool>,
    /// The element's content.
    #[serde(rename = "$value")]
    pub kind: VariableKind,
    /// Tool-specific annotations of the variable; their content is not interpreted.
    #[serde(
        rename = "Annotations",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub annotations: Option<VendorAnnotations>,
}

/// The typed child element of a `ScalarVariable`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum VariableKind {
    /// `Real`.
    Real(RealVariable),
    /// `Integer`.
    Integer(IntegerVariable),
    /// `Boolean`.
    Boolean(BooleanVariable),
    /// `String`.
    String(StringVariable),
    /// `Enumeration`.
    Enumeration(EnumerationVariable),
}

impl VariableKind {
    /// The element name: `Real`, `Integer`, ...
    pub fn type_name(&self) -> &'static str {
        match self {
            VariableKind::Real(_) => "Real",
            VariableKind::Integer(_) => "Integer",
            VariableKind::Boolean(_) => "Boolean",
            VariableKind::String(_) => "String",
            VariableKind::Enumeration(_) => "Enumeration",
        }
    }

    /// The `declaredType` attribute, whatever the kind.
    pub fn declared_type(&self) -> Option<&str> {
        match self {
            VariableKind::Real(v) => v.declared_type.as_deref(),
            VariableKind::Integer(v) => v.declared_type.as_deref(),
            VariableKind::Boolean(v) => v.declared_type.as_deref(),
            VariableKind::String(v) => v.declared_type.as_deref(),
            VariableKind::Enumeration(v) => Some(&v.declared_type),
        }
    }

    /// Whether a `start` attribute is present.
    pub fn has_start(&self) -> bool {
        match self {
            VariableKind::Real(v) => v.start.is_some(),
            VariableKind::Integer(v) => v.start.is_some(),
            VariableKind::Boolean(v) => v.start.is_some(),
            VariableKind::String(v) => v.start.is_some(),
            VariableKind::Enumeration(v) => v.start.is_some(),
        }
    }
}

/// The `<RealVariable>` element.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RealVariable {
    /// The `declaredType` attribute.
    #[serde(
        rename = "@declaredType",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub declared_type: Option<String>,
    /// The `quantity` attribute.
    #[serde(rename = "@quantity", default, skip_serializing_if = "Option::is_none")]
    pub quantity: Option<String>,
    /// The `unit` attribute.
    #[serde(rename = "@unit", default, skip_serializing_if = "Option::is_none")]
    pub unit: Option<String>,
    /// The `displayUnit` attribute.
    #[serde(
        rename = "@displayUnit",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub display_unit: Option<String>,
    /// The `relativeQuantity` attribute.
    #[serde(
        rename = "@relativeQuantity",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub relative_quantity: Option<bool>,
    /// The `min` attribute.
    #[serde(rename = "@min", default, skip_serializing_if = "Option::is_none")]
    pub min: Option<f64>,
    /// The `max` attribute.
    #[serde(rename = "@max", default, skip_serializing_if = "Option::is_none")]
    pub max: Option<f64>,
    /// The `nominal` attribute.
    #[serde(rename = "@nominal", default, skip_serializing_if = "Option::is_none")]
    pub nominal: Option<f64>,
    /// The `unbounded` attribute.
    #[serde(
        rename = "@unbounded",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub unbounded: Option<bool>,
    /// The `start` attribute.
    #[serde(rename = "@start", default, skip_serializing_if = "Option::is_none")]
    pub start: Option<f64>,
    /// The `derivative` attribute.
    #[serde(
        rename = "@derivative",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub derivative: Option<u32>,
    /// The `reinit` attribute.
    #[serde(rename = "@reinit", default, skip_serializing_if = "Option::is_none")]
    pub reinit: Option<bool>,
}

/// The `<IntegerVariable>` element.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct IntegerVariable {
    /// The `declaredType` attribute.
    #[serde(
        rename = "@declaredType",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub declared_type: Option<String>,
    /// The `quantity` attribute.
    #[serde(rename = "@quantity", default, skip_serializing_if = "Option::is_none")]
    pub quantity: Option<String>,
    /// The `min` attribute.
    #[serde(rename = "@min", default, skip_serializing_if = "Option::is_none")]
    pub min: Option<i32>,
    /// The `max` attribute.
    #[serde(rename = "@max", default, skip_serializing_if = "Option::is_none")]
    pub max: Option<i32>,
    /// The `start` attribute.
    #[serde(rename = "@start", default, skip_serializing_if = "Option::is_none")]
    pub start: Option<i32>,
}

/// The `<BooleanVariable>` element.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct BooleanVariable {
    /// The `declaredType` attribute.
    #[serde(
        rename = "@declaredType",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub declared_type: Option<String>,
    /// The `start` attribute.
    #[serde(rename = "@start", default, skip_serializing_if = "Option::is_none")]
    pub start: Option<bool>,
}

/// The `<StringVariable>` element.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct StringVariable {
    /// The `declaredType` attribute.
    #[serde(
        rename = "@declaredType",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub declared_type: Option<String>,
    /// The `start` attribute.
    #[serde(rename = "@start", default, skip_serializing_if = "Option::is_none")]
    pub start: Option<String>,
}

/// The `<EnumerationVariable>` element.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct EnumerationVariable {
    /// The `declaredType` attribute.
    #[serde(rename = "@declaredType")]
    pub declared_type: String,
    /// The `quantity` attribute.
    #[serde(rename = "@quantity", default, skip_serializing_if = "Option::is_none")]
    pub quantity: Option<String>,
    /// The `min` attribute.
    #[serde(rename = "@min", default, skip_serializing_if = "Option::is_none")]
    pub min: Option<i32>,
    /// The `max` attribute.
    #[serde(rename = "@max", default, skip_serializing_if = "Option::is_none")]
    pub max: Option<i32>,
    /// The `start` attribute.
    #[serde(rename = "@start", default, skip_serializing_if = "Option::is_none")]
    pub start: Option<i32>,
}

/// The `<ModelStructure>` element.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ModelStructure {
    /// The `<Outputs>` element.
    #[serde(rename = "Outputs", default, skip_serializing_if = "Option::is_none")]
    pub outputs: Option<Unknowns>,
    /// The `<Derivatives>` element.
    #[serde(
        rename = "Derivatives",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub derivatives: Option<Unknowns>,
    /// The `<InitialUnknowns>` element.
    #[serde(
        rename = "InitialUnknowns",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub initial_unknowns: Option<Unknowns>,
}

/// The `<Unknowns>` element.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Unknowns {
    /// The `<Unknown>` elements.
    #[serde(rename = "Unknown", default)]
    pub unknowns: Vec<Unknown>,
}

/// One `Unknown`: `index` and `dependencies` are 1-based indices into `ModelVariables`.
/// `dependencies: None` means "depends on all knowns" (attribute absent); `Some(vec![])` means
/// "depends on nothing" (`dependencies=""`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Unknown {
    /// The `index` attribute.
    #[serde(rename = "@index")]
    pub index: u32,
    /// The `dependencies` attribute.
    #[serde(
        rename = "@dependencies",
        default,
        skip_serializing_if = "Option::is_none",
        with = "index_list"
    )]
    pub dependencies: Option<Vec<u32>>,
    /// The `dependenciesKind` attribute.
    #[serde(
        rename = "@dependenciesKind",
        default,
        skip_serializing_if = "Option::is_none",
        with = "word_list"
    )]
    pub dependencies_kind: Option<Vec<String>>,
}

/// Space-separated integer lists, as the XSD's `xs:list` of `xs:unsignedInt`.
mod index_list {
    use serde::{Deserialize, Deserializer, Serializer, de::Error};

    pub fn serialize<S: Serializer>(v: &Option<Vec<u32>>, s: S) -> Result<S::Ok, S::Error> {
        let text = v
            .as_deref()
            .unwrap_or_default()
            .iter()
            .map(u32::to_string)
            .collect::<Vec<_>>()
            .join(" ");
        s.serialize_str(&text)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<u32>>, D::Error> {
        let text = String::deserialize(d)?;
        text.split_whitespace()
            .map(|w| {
                w.parse::<u32>()
                    .map_err(|_| D::Error::custom(format!("'{w}' is not an unsigned index")))
            })
            .collect::<Result<Vec<_>, _>>()
            .map(Some)
    }
}

mod word_list {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &Option<Vec<String>>, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&v.as_deref().unwrap_or_default().join(" "))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<String>>, D::Error> {
        let text = String::deserialize(d)?;
        Ok(Some(text.split_whitespace().map(str::to_owned).collect()))
    }
}

/// The default `initial` of FMI 2.0 Table 2 (section 2.2.7) for a causality/variability pair, or
/// `None` when the pair has no default (either illegal or `independent`).
pub fn default_initial(causality: Causality, variability: Variability) -> Option<Initial> {
    use Causality as C;
    use Initial as I;
    use Variability as V;
    match (variability, causality) {
        (V::Constant, C::Output | C::Local) => Some(I::Exact),
        (V::Fixed | V::Tunable, C::Parameter) => Some(I::Exact),
        (V::Fixed | V::Tunable, C::CalculatedParameter | C::Local) => Some(I::Calculated),
        (V::Discrete | V::Continuous, C::Output | C::Local) => Some(I::Calculated),
        _ => None,
    }
}

impl ScalarVariable {
    /// The causality, with the XSD default `local`.
    pub fn causality(&self) -> Causality {
        self.causality.unwrap_or(Causality::Local)
    }

    /// The variability, with the XSD default `continuous`.
    pub fn variability(&self) -> Variability {
        self.variability.unwrap_or(Variability::Continuous)
    }

    /// The `initial`, explicit or the standard's default for the causality/variability pair.
    pub fn initial(&self) -> Option<Initial> {
        self.initial
            .or_else(|| default_initial(self.causality(), self.variability()))
    }
}
