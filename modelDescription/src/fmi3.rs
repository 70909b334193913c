//! The FMI 3.0 `fmiModelDescription` schema, the part shoal writes and reads, as typed Rust.
//!
//! Why not `fmi-schema` 0.8 (rust-fmi's XML crate, which the master's FMI 3 import parses
//! with)? Evaluated for writing, it cannot express shoal's descriptions: its `Float64` has no
//! `unit`, `nominal` or `quantity` attribute (and, being strict, refuses them when reading), and
//! its `ModelVariables` has no `Enumeration` variable (an `<Enumeration>` is skipped on reading).
//! So shoal keeps its one home of XML contracts here, in the style of [`crate::fmi2`] (serde +
//! quick-xml), and writes what `fmi-schema` can read: a variable's unit and nominal live in a
//! `Float64Type` of `TypeDefinitions` that the variable names by `declaredType` (FMI 3.0
//! §2.4.4: the type's attributes are the variable's defaults). The tests read every description
//! shoal writes through `fmi-schema` too.
//!
//! Field order follows `fmi3ModelDescription.xsd`'s element order, because the XML is written
//! in declaration order and fmpy validates it against that schema. Units, log categories and the
//! default experiment have the same XML in FMI 2.0 and 3.0 and reuse the [`crate::fmi2`] types;
//! so do the causality, variability and initial keywords (FMI 3.0's `structuralParameter` is
//! among them for reading; FMI 2.0's rules refuse it).
//!
//! shoal writes Float64, Int32, Boolean, String and Enumeration variables; it reads every
//! variable type of FMI 3.0 §2.4.7 (Float32/64, Int8-64, UInt8-64, Boolean, String, Binary,
//! Enumeration, Clock) and every type definition of §2.4.4, so that `shoal check` can apply the
//! rules to any FMU. Attributes no rule needs (aliases, clock timing, intermediateUpdate...) are
//! skipped on reading.

use serde::{Deserialize, Serialize};

pub use crate::fmi2::{
    BaseUnit, Category, Causality, DefaultExperiment, Initial, LogCategories, NamingConvention,
    Unit, UnitDefinitions, Variability,
};

/// The root element.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename = "fmiModelDescription")]
pub struct ModelDescription {
    /// The `fmiVersion` attribute ("3.0").
    #[serde(rename = "@fmiVersion")]
    pub fmi_version: String,
    /// The `modelName` attribute.
    #[serde(rename = "@modelName")]
    pub model_name: String,
    /// The `instantiationToken` attribute (FMI 2.0's `guid`).
    #[serde(rename = "@instantiationToken")]
    pub instantiation_token: String,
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

    /// The `<ModelExchange>` element of a foreign FMU (shoal's are Co-Simulation only).
    #[serde(
        rename = "ModelExchange",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub model_exchange: Option<OtherInterface>,
    /// The `<CoSimulation>` element.
    #[serde(
        rename = "CoSimulation",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub co_simulation: Option<CoSimulation>,
    /// The `<ScheduledExecution>` element of a foreign FMU.
    #[serde(
        rename = "ScheduledExecution",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub scheduled_execution: Option<OtherInterface>,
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
    /// The `<ModelVariables>` element.
    #[serde(rename = "ModelVariables")]
    pub model_variables: ModelVariables,
    /// The `<ModelStructure>` element.
    #[serde(rename = "ModelStructure")]
    pub model_structure: ModelStructure,
}

/// `<ModelExchange>` or `<ScheduledExecution>` of a foreign FMU: only the identifier is kept.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct OtherInterface {
    /// The `modelIdentifier` attribute.
    #[serde(rename = "@modelIdentifier")]
    pub model_identifier: String,
}

/// The `<CoSimulation>` element, with the attributes shoal states (the others take the
/// standard's defaults, which are shoal's too: no event mode, no intermediate update, no early
/// return, no derivatives).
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
    /// The `canBeInstantiatedOnlyOncePerProcess` attribute.
    #[serde(
        rename = "@canBeInstantiatedOnlyOncePerProcess",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_be_instantiated_only_once_per_process: Option<bool>,
    /// The `canGetAndSetFMUState` attribute.
    #[serde(
        rename = "@canGetAndSetFMUState",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_get_and_set_fmu_state: Option<bool>,
    /// The `canSerializeFMUState` attribute.
    #[serde(
        rename = "@canSerializeFMUState",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_serialize_fmu_state: Option<bool>,
    /// The `providesDirectionalDerivatives` attribute.
    #[serde(
        rename = "@providesDirectionalDerivatives",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub provides_directional_derivatives: Option<bool>,
    /// The `providesAdjointDerivatives` attribute.
    #[serde(
        rename = "@providesAdjointDerivatives",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub provides_adjoint_derivatives: Option<bool>,
    /// The `canHandleVariableCommunicationStepSize` attribute.
    #[serde(
        rename = "@canHandleVariableCommunicationStepSize",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_handle_variable_communication_step_size: Option<bool>,
    /// The `maxOutputDerivativeOrder` attribute.
    #[serde(
        rename = "@maxOutputDerivativeOrder",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub max_output_derivative_order: Option<u32>,
    /// The `providesIntermediateUpdate` attribute.
    #[serde(
        rename = "@providesIntermediateUpdate",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub provides_intermediate_update: Option<bool>,
    /// The `mightReturnEarlyFromDoStep` attribute.
    #[serde(
        rename = "@mightReturnEarlyFromDoStep",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub might_return_early_from_do_step: Option<bool>,
    /// The `hasEventMode` attribute.
    #[serde(
        rename = "@hasEventMode",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub has_event_mode: Option<bool>,
}

/// The `<TypeDefinitions>` element.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TypeDefinitions {
    /// The type definitions, in document order.
    #[serde(rename = "$value", default)]
    pub types: Vec<TypeDefinition>,
}

/// One type definition.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum TypeDefinition {
    /// `<Float32Type>`.
    Float32Type(Float32Type),
    /// `<Float64Type>`.
    Float64Type(Float64Type),
    /// `<Int8Type>`.
    Int8Type(Int8Type),
    /// `<UInt8Type>`.
    UInt8Type(UInt8Type),
    /// `<Int16Type>`.
    Int16Type(Int16Type),
    /// `<UInt16Type>`.
    UInt16Type(UInt16Type),
    /// `<Int32Type>`.
    Int32Type(Int32Type),
    /// `<UInt32Type>`.
    UInt32Type(UInt32Type),
    /// `<Int64Type>`.
    Int64Type(Int64Type),
    /// `<UInt64Type>`.
    UInt64Type(UInt64Type),
    /// `<BooleanType>`.
    BooleanType(NamedType),
    /// `<StringType>`.
    StringType(NamedType),
    /// `<BinaryType>`.
    BinaryType(NamedType),
    /// `<EnumerationType>`.
    EnumerationType(EnumerationType),
    /// `<ClockType>`.
    ClockType(NamedType),
}

impl TypeDefinition {
    /// The `name` attribute.
    pub fn name(&self) -> &str {
        self.bounds().name
    }

    /// The element name: `Float64Type`, `EnumerationType`, ...
    pub fn element_name(&self) -> &'static str {
        match self {
            TypeDefinition::Float32Type(_) => "Float32Type",
            TypeDefinition::Float64Type(_) => "Float64Type",
            TypeDefinition::Int8Type(_) => "Int8Type",
            TypeDefinition::UInt8Type(_) => "UInt8Type",
            TypeDefinition::Int16Type(_) => "Int16Type",
            TypeDefinition::UInt16Type(_) => "UInt16Type",
            TypeDefinition::Int32Type(_) => "Int32Type",
            TypeDefinition::UInt32Type(_) => "UInt32Type",
            TypeDefinition::Int64Type(_) => "Int64Type",
            TypeDefinition::UInt64Type(_) => "UInt64Type",
            TypeDefinition::BooleanType(_) => "BooleanType",
            TypeDefinition::StringType(_) => "StringType",
            TypeDefinition::BinaryType(_) => "BinaryType",
            TypeDefinition::EnumerationType(_) => "EnumerationType",
            TypeDefinition::ClockType(_) => "ClockType",
        }
    }

    /// The name, unit and range every type has or lacks (min/max as `f64`: every integer type's
    /// order survives the conversion, so comparisons made on it are right).
    #[allow(clippy::unnecessary_cast)]
    pub fn bounds(&self) -> TypeBounds<'_> {
        macro_rules! numeric {
            ($t:expr, $unit:expr) => {
                TypeBounds {
                    name: &$t.name,
                    unit: $unit,
                    min: $t.min.map(|x| x as f64),
                    max: $t.max.map(|x| x as f64),
                }
            };
        }
        let plain = |name| TypeBounds {
            name,
            unit: None,
            min: None,
            max: None,
        };
        match self {
            TypeDefinition::Float32Type(t) => numeric!(t, t.unit.as_deref()),
            TypeDefinition::Float64Type(t) => numeric!(t, t.unit.as_deref()),
            TypeDefinition::Int8Type(t) => numeric!(t, None),
            TypeDefinition::UInt8Type(t) => numeric!(t, None),
            TypeDefinition::Int16Type(t) => numeric!(t, None),
            TypeDefinition::UInt16Type(t) => numeric!(t, None),
            TypeDefinition::Int32Type(t) => numeric!(t, None),
            TypeDefinition::UInt32Type(t) => numeric!(t, None),
            TypeDefinition::Int64Type(t) => numeric!(t, None),
            TypeDefinition::UInt64Type(t) => numeric!(t, None),
            TypeDefinition::EnumerationType(t) => plain(&t.name),
            TypeDefinition::BooleanType(t)
            | TypeDefinition::StringType(t)
            | TypeDefinition::BinaryType(t)
            | TypeDefinition::ClockType(t) => plain(&t.name),
        }
    }
}

/// What [`TypeDefinition::bounds`] reads of a type: the defaults a variable of it takes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TypeBounds<'a> {
    /// The `name` attribute.
    pub name: &'a str,
    /// The `unit` attribute (floating-point types only).
    pub unit: Option<&'a str>,
    /// The `min` attribute, as `f64`.
    pub min: Option<f64>,
    /// The `max` attribute, as `f64`.
    pub max: Option<f64>,
}

/// A type definition of which the rules read only the name (`BooleanType`, `StringType`,
/// `BinaryType`, `ClockType`: their other attributes are skipped on reading).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct NamedType {
    /// The `name` attribute.
    #[serde(rename = "@name")]
    pub name: String,
}

/// The `<Float32Type>` element.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Float32Type {
    /// The `name` attribute.
    #[serde(rename = "@name")]
    pub name: String,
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
    pub min: Option<f32>,
    /// The `max` attribute.
    #[serde(rename = "@max", default, skip_serializing_if = "Option::is_none")]
    pub max: Option<f32>,
}

/// The integer type definitions (`<Int8Type>` ... `<UInt64Type>`): a name and a range of their
/// own type.
macro_rules! integer_type {
    ($($(#[$doc:meta])* $name:ident: $ty:ty;)*) => {$(
        $(#[$doc])*
        #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
        pub struct $name {
            /// The `name` attribute.
            #[serde(rename = "@name")]
            pub name: String,
            /// The `min` attribute.
            #[serde(rename = "@min", default, skip_serializing_if = "Option::is_none")]
            pub min: Option<$ty>,
            /// The `max` attribute.
            #[serde(rename = "@max", default, skip_serializing_if = "Option::is_none")]
            pub max: Option<$ty>,
        }
    )*};
}

integer_type! {
    /// The `<Int8Type>` element.
    Int8Type: i8;
    /// The `<UInt8Type>` element.
    UInt8Type: u8;
    /// The `<Int16Type>` element.
    Int16Type: i16;
    /// The `<UInt16Type>` element.
    UInt16Type: u16;
    /// The `<Int32Type>` element.
    Int32Type: i32;
    /// The `<UInt32Type>` element.
    UInt32Type: u32;
    /// The `<Int64Type>` element.
    Int64Type: i64;
    /// The `<UInt64Type>` element.
    UInt64Type: u64;
}

/// The `<Float64Type>` element.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Float64Type {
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
    /// The `quantity` attribute.
    #[serde(rename = "@quantity", default, skip_serializing_if = "Option::is_none")]
    pub quantity: Option<String>,
    /// The `unit` attribute.
    #[serde(rename = "@unit", default, skip_serializing_if = "Option::is_none")]
    pub unit: Option<String>,
    /// The `displayUnit` attribute (shoal writes none).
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

/// The `<EnumerationType>` element.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct EnumerationType {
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
    /// The `quantity` attribute.
    #[serde(rename = "@quantity", default, skip_serializing_if = "Option::is_none")]
    pub quantity: Option<String>,
    /// The `<Item>` elements.
    #[serde(rename = "Item", default)]
    pub items: Vec<Item>,
}

/// The `<Item>` element of an `EnumerationType` (its value is an `Int64` in FMI 3.0).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Item {
    /// The `name` attribute.
    #[serde(rename = "@name")]
    pub name: String,
    /// The `value` attribute.
    #[serde(rename = "@value")]
    pub value: i64,
    /// The `description` attribute.
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
}

/// The `<ModelVariables>` element: the variables in document order.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ModelVariables {
    /// The variables (`<Float64>`, `<Int32>`, ...).
    #[serde(rename = "$value", default)]
    pub variables: Vec<Variable>,
}

/// One `<Dimension>` of an array variable.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Dimension {
    /// The `start` attribute: a fixed size.
    #[serde(rename = "@start", default, skip_serializing_if = "Option::is_none")]
    pub start: Option<u64>,
    /// The `valueReference` attribute: the size is that structural parameter's value.
    #[serde(
        rename = "@valueReference",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub value_reference: Option<u32>,
}

/// A `<Start value="..."/>` of a String variable (one per element of an array).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StringStart {
    /// The `value` attribute.
    #[serde(rename = "@value")]
    pub value: String,
}

/// Writes the attributes every variable element has, then the type's own, then the
/// `<Dimension>` children: one place for what FMI 3.0's `fmi3AbstractVariable` and
/// `fmi3ArrayableVariable` share.
macro_rules! variable_element {
    ($(#[$doc:meta])* $name:ident { $($(#[$fdoc:meta])* $field:ident: $ty:ty = $attr:literal,)* }
     $(attributes { $($(#[$adoc:meta])* $plain:ident: $pty:ty = $pattr:literal,)* })?
     $(children { $($(#[$cdoc:meta])* $child:ident: $cty:ty = $celem:literal,)* })?) => {
        $(#[$doc])*
        #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
        pub struct $name {
            /// The `name` attribute.
            #[serde(rename = "@name")]
            pub name: String,
            /// The `valueReference` attribute.
            #[serde(rename = "@valueReference")]
            pub value_reference: u32,
            /// The `description` attribute.
            #[serde(rename = "@description", default, skip_serializing_if = "Option::is_none")]
            pub description: Option<String>,
            /// The `causality` attribute.
            #[serde(rename = "@causality", default, skip_serializing_if = "Option::is_none")]
            pub causality: Option<Causality>,
            /// The `variability` attribute.
            #[serde(rename = "@variability", default, skip_serializing_if = "Option::is_none")]
            pub variability: Option<Variability>,
            /// The `declaredType` attribute.
            #[serde(rename = "@declaredType", default, skip_serializing_if = "Option::is_none")]
            pub declared_type: Option<String>,
            /// The `initial` attribute.
            #[serde(rename = "@initial", default, skip_serializing_if = "Option::is_none")]
            pub initial: Option<Initial>,
            /// The `clocks` attribute: the Clocks of a clocked variable (shoal writes none).
            #[serde(rename = "@clocks", default, skip_serializing_if = "Option::is_none", with = "space_list")]
            pub clocks: Option<Vec<u32>>,
            $($(#[$fdoc])*
            #[serde(rename = $attr, default, skip_serializing_if = "Option::is_none", with = "space_list")]
            pub $field: $ty,)*
            $($($(#[$adoc])*
            #[serde(rename = $pattr, default, skip_serializing_if = "Option::is_none")]
            pub $plain: $pty,)*)?
            /// The `<Dimension>` children, one per axis (none for a scalar).
            #[serde(rename = "Dimension", default, skip_serializing_if = "Vec::is_empty")]
            pub dimensions: Vec<Dimension>,
            $($($(#[$cdoc])*
            #[serde(rename = $celem, default, skip_serializing_if = "Vec::is_empty")]
            pub $child: $cty,)*)?
        }
    };
}

/// The floating-point elements (`<Float32>`, `<Float64>`): start, range, and the attributes a
/// foreign FMU may give its variable directly (shoal writes unit and nominal in the
/// `declaredType` instead, see the module documentation).
macro_rules! float_element {
    ($($(#[$doc:meta])* $name:ident: $ty:ty;)*) => {$(
        variable_element! {
            $(#[$doc])*
            $name {
                /// The `start` attribute: one value, or one per element in row-major order.
                start: Option<Vec<$ty>> = "@start",
                /// The `min` attribute.
                min: Option<Vec<$ty>> = "@min",
                /// The `max` attribute.
                max: Option<Vec<$ty>> = "@max",
            }
            attributes {
                /// The `unit` attribute (shoal writes none).
                unit: Option<String> = "@unit",
                /// The `displayUnit` attribute (shoal writes none).
                display_unit: Option<String> = "@displayUnit",
                /// The `derivative` attribute: the value reference of the variable this one is
                /// the derivative of (a continuous state's, FMI 3.0 §2.4.7.5).
                derivative: Option<u32> = "@derivative",
            }
        }
    )*};
}

float_element! {
    /// The `<Float32>` element.
    Float32: f32;
    /// The `<Float64>` element. Its `min`/`max` are its own; shoal's unit and nominal come from
    /// its `declaredType` (see the module documentation).
    Float64: f64;
}

/// The integer elements (`<Int8>` ... `<UInt64>`): start and range of their own type.
macro_rules! integer_element {
    ($($(#[$doc:meta])* $name:ident: $ty:ty;)*) => {$(
        variable_element! {
            $(#[$doc])*
            $name {
                /// The `start` attribute: one value, or one per element.
                start: Option<Vec<$ty>> = "@start",
                /// The `min` attribute.
                min: Option<Vec<$ty>> = "@min",
                /// The `max` attribute.
                max: Option<Vec<$ty>> = "@max",
            }
        }
    )*};
}

integer_element! {
    /// The `<Int8>` element.
    Int8: i8;
    /// The `<UInt8>` element.
    UInt8: u8;
    /// The `<Int16>` element.
    Int16: i16;
    /// The `<UInt16>` element.
    UInt16: u16;
    /// The `<Int32>` element.
    Int32: i32;
    /// The `<UInt32>` element.
    UInt32: u32;
    /// The `<Int64>` element.
    Int64: i64;
    /// The `<UInt64>` element (the type of structural parameters that size arrays).
    UInt64: u64;
}

variable_element! {
    /// The `<Boolean>` element.
    Boolean {
        /// The `start` attribute: one value, or one per element.
        start: Option<Vec<bool>> = "@start",
    }
}

variable_element! {
    /// The `<Enumeration>` element (transported as `Int64`); `declaredType` is required.
    Enumeration {
        /// The `start` attribute: one item value, or one per element.
        start: Option<Vec<i64>> = "@start",
        /// The `min` attribute (shoal writes none).
        min: Option<Vec<i64>> = "@min",
        /// The `max` attribute (shoal writes none).
        max: Option<Vec<i64>> = "@max",
    }
}

variable_element! {
    /// The `<String>` element; its start values are `<Start>` children.
    StringVariable {}
    children {
        /// The `<Start>` children: one, or one per element.
        start: Vec<StringStart> = "Start",
    }
}

variable_element! {
    /// The `<Binary>` element; its start values are `<Start>` children in hexadecimal
    /// (`xs:hexBinary`, checked by the rules, not on reading).
    Binary {}
    attributes {
        /// The `maxSize` attribute (bytes).
        max_size: Option<u64> = "@maxSize",
    }
    children {
        /// The `<Start>` children: one, or one per element.
        start: Vec<StringStart> = "Start",
    }
}

variable_element! {
    /// The `<Clock>` element (FMI 3.0 §2.2.8): never an array and without `initial` or start
    /// (the schema gives it neither; the rules refuse those read here).
    Clock {}
    attributes {
        /// The `intervalVariability` attribute (required by the schema).
        interval_variability: Option<String> = "@intervalVariability",
        /// The `intervalDecimal` attribute (s).
        interval_decimal: Option<f64> = "@intervalDecimal",
    }
}

/// One variable of `ModelVariables`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Variable {
    /// `<Float32>`.
    Float32(Float32),
    /// `<Float64>`.
    Float64(Float64),
    /// `<Int8>`.
    Int8(Int8),
    /// `<UInt8>`.
    UInt8(UInt8),
    /// `<Int16>`.
    Int16(Int16),
    /// `<UInt16>`.
    UInt16(UInt16),
    /// `<Int32>`.
    Int32(Int32),
    /// `<UInt32>`.
    UInt32(UInt32),
    /// `<Int64>`.
    Int64(Int64),
    /// `<UInt64>`.
    UInt64(UInt64),
    /// `<Boolean>`.
    Boolean(Boolean),
    /// `<String>`.
    String(StringVariable),
    /// `<Binary>`.
    Binary(Binary),
    /// `<Enumeration>`.
    Enumeration(Enumeration),
    /// `<Clock>`.
    Clock(Clock),
}

/// The attributes every variable has, whatever its type.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Common<'a> {
    /// The name.
    pub name: &'a str,
    /// The value reference.
    pub value_reference: u32,
    /// The causality, with the XSD default `local`.
    pub causality: Causality,
    /// The variability, with the default of FMI 3.0 §2.4.7.4 (see [`Variable::common`]).
    pub variability: Variability,
    /// The explicit `initial`, if any.
    pub initial: Option<Initial>,
    /// The `declaredType`, if any.
    pub declared_type: Option<&'a str>,
    /// The `<Dimension>` children.
    pub dimensions: &'a [Dimension],
    /// The number of start values given (0 if none).
    pub start_count: usize,
    /// Whether the variable is clocked (has a `clocks` attribute).
    pub clocked: bool,
}

/// `$body` with `$x` bound to the element of whichever variant `$v` is.
macro_rules! each_variable {
    ($v:expr, $x:ident => $body:expr) => {
        match $v {
            Variable::Float32($x) => $body,
            Variable::Float64($x) => $body,
            Variable::Int8($x) => $body,
            Variable::UInt8($x) => $body,
            Variable::Int16($x) => $body,
            Variable::UInt16($x) => $body,
            Variable::Int32($x) => $body,
            Variable::UInt32($x) => $body,
            Variable::Int64($x) => $body,
            Variable::UInt64($x) => $body,
            Variable::Boolean($x) => $body,
            Variable::String($x) => $body,
            Variable::Binary($x) => $body,
            Variable::Enumeration($x) => $body,
            Variable::Clock($x) => $body,
        }
    };
}

impl Variable {
    /// The element name: `Float64`, `Int32`, ...
    pub fn type_name(&self) -> &'static str {
        match self {
            Variable::Float32(_) => "Float32",
            Variable::Float64(_) => "Float64",
            Variable::Int8(_) => "Int8",
            Variable::UInt8(_) => "UInt8",
            Variable::Int16(_) => "Int16",
            Variable::UInt16(_) => "UInt16",
            Variable::Int32(_) => "Int32",
            Variable::UInt32(_) => "UInt32",
            Variable::Int64(_) => "Int64",
            Variable::UInt64(_) => "UInt64",
            Variable::Boolean(_) => "Boolean",
            Variable::String(_) => "String",
            Variable::Binary(_) => "Binary",
            Variable::Enumeration(_) => "Enumeration",
            Variable::Clock(_) => "Clock",
        }
    }

    /// Whether it is a floating-point variable (the only types that may be continuous).
    pub fn is_float(&self) -> bool {
        matches!(self, Variable::Float32(_) | Variable::Float64(_))
    }

    /// The `derivative` attribute of a floating-point variable.
    pub fn derivative(&self) -> Option<u32> {
        match self {
            Variable::Float32(f) => f.derivative,
            Variable::Float64(f) => f.derivative,
            _ => None,
        }
    }

    /// The attributes all types share. The default variability is FMI 3.0 §2.4.7.4's:
    /// `discrete` for a Clock, `fixed` for the three parameter causalities, else `continuous`
    /// for Float32/Float64 and `discrete` for the other types.
    pub fn common(&self) -> Common<'_> {
        fn n<T>(s: &Option<Vec<T>>) -> usize {
            s.as_ref().map_or(0, Vec::len)
        }
        let start_count = match self {
            Variable::Float32(v) => n(&v.start),
            Variable::Float64(v) => n(&v.start),
            Variable::Int8(v) => n(&v.start),
            Variable::UInt8(v) => n(&v.start),
            Variable::Int16(v) => n(&v.start),
            Variable::UInt16(v) => n(&v.start),
            Variable::Int32(v) => n(&v.start),
            Variable::UInt32(v) => n(&v.start),
            Variable::Int64(v) => n(&v.start),
            Variable::UInt64(v) => n(&v.start),
            Variable::Boolean(v) => n(&v.start),
            Variable::Enumeration(v) => n(&v.start),
            Variable::String(v) => v.start.len(),
            Variable::Binary(v) => v.start.len(),
            Variable::Clock(_) => 0,
        };
        let float = self.is_float();
        let clock = matches!(self, Variable::Clock(_));
        each_variable!(self, v => {
            let causality = v.causality.unwrap_or(Causality::Local);
            let default = match causality {
                // "The variability of Clocks must be discrete", whatever their causality.
                _ if clock => Variability::Discrete,
                Causality::Parameter
                | Causality::StructuralParameter
                | Causality::CalculatedParameter => Variability::Fixed,
                _ if float => Variability::Continuous,
                _ => Variability::Discrete,
            };
            Common {
                name: &v.name,
                value_reference: v.value_reference,
                causality,
                variability: v.variability.unwrap_or(default),
                initial: v.initial,
                declared_type: v.declared_type.as_deref(),
                dimensions: &v.dimensions,
                start_count,
                clocked: v.clocks.is_some(),
            }
        })
    }

    /// The number of scalar elements: the product of the fixed dimensions (1 for a scalar), or
    /// `None` if a dimension has no fixed size (see [`ModelDescription::element_count`] for
    /// sizes set by structural parameters).
    pub fn element_count(&self) -> Option<u64> {
        self.common()
            .dimensions
            .iter()
            .try_fold(1u64, |n, d| n.checked_mul(d.start?))
    }

    /// The `initial`, explicit or the default of FMI 3.0 §2.4.7.5 for the causality and
    /// variability ([`default_initial`]); a Clock has none.
    pub fn initial(&self) -> Option<Initial> {
        if matches!(self, Variable::Clock(_)) {
            return None;
        }
        let c = self.common();
        c.initial
            .or_else(|| default_initial(c.causality, c.variability))
    }
}

/// The default `initial` of FMI 3.0 §2.4.7.5 (table "Definition of initial"): FMI 2.0's
/// ([`crate::fmi2::default_initial`]) and `exact` for inputs and structural parameters, which
/// FMI 2.0 does not have.
pub fn default_initial(causality: Causality, variability: Variability) -> Option<Initial> {
    match (causality, variability) {
        (Causality::Input, Variability::Discrete | Variability::Continuous)
        | (Causality::StructuralParameter, Variability::Fixed | Variability::Tunable) => {
            Some(Initial::Exact)
        }
        _ => crate::fmi2::default_initial(causality, variability),
    }
}

/// The `<ModelStructure>` element (Co-Simulation without event mode: outputs and initial
/// unknowns; the other lists are read from foreign FMUs and never written by shoal).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ModelStructure {
    /// The `<Output>` elements.
    #[serde(rename = "Output", default, skip_serializing_if = "Vec::is_empty")]
    pub outputs: Vec<Unknown>,
    /// The `<ContinuousStateDerivative>` elements.
    #[serde(
        rename = "ContinuousStateDerivative",
        default,
        skip_serializing_if = "Vec::is_empty"
    )]
    pub continuous_state_derivatives: Vec<Unknown>,
    /// The `<ClockedState>` elements.
    #[serde(
        rename = "ClockedState",
        default,
        skip_serializing_if = "Vec::is_empty"
    )]
    pub clocked_states: Vec<Unknown>,
    /// The `<InitialUnknown>` elements.
    #[serde(
        rename = "InitialUnknown",
        default,
        skip_serializing_if = "Vec::is_empty"
    )]
    pub initial_unknowns: Vec<Unknown>,
    /// The `<EventIndicator>` elements.
    #[serde(
        rename = "EventIndicator",
        default,
        skip_serializing_if = "Vec::is_empty"
    )]
    pub event_indicators: Vec<Unknown>,
}

/// One unknown of `ModelStructure`: a whole variable (every element of an array), and the value
/// references of the whole variables it depends on. `dependencies: None` means "on all knowns"
/// (attribute absent); `Some(vec![])` means "on nothing" (`dependencies=""`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Unknown {
    /// The `valueReference` attribute.
    #[serde(rename = "@valueReference")]
    pub value_reference: u32,
    /// The `dependencies` attribute.
    #[serde(
        rename = "@dependencies",
        default,
        skip_serializing_if = "Option::is_none",
        with = "space_list"
    )]
    pub dependencies: Option<Vec<u32>>,
    /// The `dependenciesKind` attribute.
    #[serde(
        rename = "@dependenciesKind",
        default,
        skip_serializing_if = "Option::is_none",
        with = "space_list"
    )]
    pub dependencies_kind: Option<Vec<String>>,
}

/// Space-separated lists (the XSD's `xs:list`), of numbers, booleans or words.
mod space_list {
    use std::fmt::Display;
    use std::str::FromStr;

    use serde::{Deserialize, Deserializer, Serializer, de::Error};

    pub fn serialize<T: Display, S: Serializer>(
        v: &Option<Vec<T>>,
        s: S,
    ) -> Result<S::Ok, S::Error> {
        let mut text = String::new();
        for (i, x) in v.as_deref().unwrap_or_default().iter().enumerate() {
            if i > 0 {
                text.push(' ');
            }
            text.push_str(&super::xml_number(x));
        }
        s.serialize_str(&text)
    }

    pub fn deserialize<'de, T: FromStr, D: Deserializer<'de>>(
        d: D,
    ) -> Result<Option<Vec<T>>, D::Error> {
        let text = String::deserialize(d)?;
        text.split_whitespace()
            .map(|w| {
                super::parse_xml_number(w)
                    .ok_or_else(|| D::Error::custom(format!("'{w}' is not a value of this type")))
            })
            .collect::<Result<Vec<_>, _>>()
            .map(Some)
    }
}

/// A value as the XSD writes it: Rust's shortest round-trip form, with `INF`/`-INF`/`NaN`
/// spelled as `xs:double` spells them.
fn xml_number<T: std::fmt::Display>(x: &T) -> String {
    match x.to_string().as_str() {
        "inf" => "INF".into(),
        "-inf" => "-INF".into(),
        other => other.into(),
    }
}

fn parse_xml_number<T: std::str::FromStr>(w: &str) -> Option<T> {
    w.parse().ok().or_else(|| {
        // The XSD spellings Rust's parsers do not take: xs:double's infinities, xs:boolean's
        // digits.
        let rust = match w {
            "INF" => "inf",
            "-INF" => "-inf",
            "1" => "true",
            "0" => "false",
            _ => return None,
        };
        rust.parse().ok()
    })
}

impl ModelDescription {
    /// The XML text, indented, with the XML declaration.
    pub fn to_xml(&self) -> Result<String, crate::Error> {
        let mut xml = String::from(crate::XML_DECLARATION);
        let mut ser = quick_xml::se::Serializer::new(&mut xml);
        ser.indent(' ', 2);
        serde::Serialize::serialize(self, ser)?;
        xml.push('\n');
        Ok(xml)
    }

    /// Parses the XML text of an FMI 3.0 model description.
    pub fn from_xml(xml: &str) -> Result<Self, crate::Error> {
        Ok(quick_xml::de::from_str(xml)?)
    }

    /// The variable with value reference `vr`, if any.
    pub fn variable(&self, vr: u32) -> Option<&Variable> {
        self.model_variables
            .variables
            .iter()
            .find(|v| v.common().value_reference == vr)
    }

    /// The number of scalar elements of `v`: the product of its dimensions, each a fixed
    /// `start` or the start of the `UInt64` structural parameter or constant its
    /// `valueReference` names (FMI 3.0 §2.4.7.2); `None` if a size cannot be read so, or the
    /// product overflows `u64`.
    pub fn element_count(&self, v: &Variable) -> Option<u64> {
        v.common()
            .dimensions
            .iter()
            .try_fold(1u64, |n, d| n.checked_mul(self.dimension_size(d)?))
    }

    /// The size of dimension `d`: its fixed `start`, or the start of the `UInt64` structural
    /// parameter or constant its `valueReference` names (FMI 3.0 §2.4.7.2); `None` if it cannot
    /// be read so.
    pub fn dimension_size(&self, d: &Dimension) -> Option<u64> {
        match (d.start, d.value_reference) {
            (Some(size), None) => Some(size),
            (None, Some(vr)) => match self.variable(vr)? {
                Variable::UInt64(p) => match p.start.as_deref()? {
                    [size] => Some(*size),
                    _ => None,
                },
                _ => None,
            },
            _ => None,
        }
    }

    /// The type definition named `name`, if any.
    pub fn type_definition(&self, name: &str) -> Option<&TypeDefinition> {
        self.type_definitions
            .as_ref()?
            .types
            .iter()
            .find(|t| t.name() == name)
    }
}

/// The `fmiVersion` attribute of a model description, read without knowing its version: which
/// of [`crate::ModelDescription`] and [`ModelDescription`] parses it.
pub fn fmi_version(xml: &str) -> Option<String> {
    #[derive(Deserialize)]
    struct Root {
        #[serde(rename = "@fmiVersion")]
        fmi_version: String,
    }
    quick_xml::de::from_str::<Root>(xml)
        .ok()
        .map(|r| r.fmi_version)
}
