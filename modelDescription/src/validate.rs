//! The rules of FMI 2.0 that a model description must satisfy, each citing the section of the
//! standard that states it. What the standard states is a problem; what shoal checks beyond
//! the letter of the standard (a rule tools rely on, or one the standards disagree on) is a
//! [`Severity::Warning`], which does not make the description invalid for `shoal check`.
//! Each finding names the rule and, where there is one, the variable.

// Sets of variable indices are ordered so that problems are reported in index order, the same
// in every run (`shoal check` prints them in this order).
use std::collections::{BTreeMap, BTreeSet, HashMap, HashSet};
use std::fmt;

use crate::fmi2::*;

/// The sections of the standards the rules cite, each named once. FMI 2.0 numbers are those of
/// FMI 2.0 to 2.0.5 (unchanged across them), FMI 3.0 numbers those of FMI 3.0 to 3.0.2.
pub mod section {
    /// FMI 2.0 `fmiModelDescription`: its attributes and interfaces.
    pub const FMI2_MODEL_DESCRIPTION: &str = "FMI 2.0 §2.2.1";
    /// FMI 2.0 `UnitDefinitions`.
    pub const FMI2_UNITS: &str = "FMI 2.0 §2.2.2";
    /// FMI 2.0 `TypeDefinitions` and the type attributes variables share (unit, min, max).
    pub const FMI2_TYPES: &str = "FMI 2.0 §2.2.3";
    /// FMI 2.0 `LogCategories`.
    pub const FMI2_LOG_CATEGORIES: &str = "FMI 2.0 §2.2.4";
    /// FMI 2.0 `DefaultExperiment`.
    pub const FMI2_DEFAULT_EXPERIMENT: &str = "FMI 2.0 §2.2.5";
    /// FMI 2.0 `ModelVariables`: names, value references, causality, variability, initial.
    pub const FMI2_MODEL_VARIABLES: &str = "FMI 2.0 §2.2.7";
    /// FMI 2.0 `ModelStructure`: outputs, derivatives, initial unknowns, dependencies.
    pub const FMI2_MODEL_STRUCTURE: &str = "FMI 2.0 §2.2.8";
    /// FMI 2.0 `variableNamingConvention`.
    pub const FMI2_NAMING: &str = "FMI 2.0 §2.2.9";
    /// FMI 2.0 `<ModelExchange>` and its `modelIdentifier`.
    pub const FMI2_MODEL_EXCHANGE: &str = "FMI 2.0 §3.3.1";
    /// FMI 2.0 `<CoSimulation>` and its `modelIdentifier`.
    pub const FMI2_CO_SIMULATION: &str = "FMI 2.0 §4.3.1";
    /// FMI 2.0 `fmi2TypesPlatform` ("default" is recommended, not required; `fmi2Real` is a
    /// double).
    pub const FMI2_TYPES_PLATFORM: &str = "FMI 2.0 §2.1.2";
    /// FMI 2.0 `fmi2Instantiate`.
    pub const FMI2_INSTANTIATE: &str = "FMI 2.0 §2.1.5";
    /// FMI 2.0 status codes (`fmi2Error`: the FMU failed).
    pub const FMI2_STATUS: &str = "FMI 2.0 §2.1.3";
    /// FMI 2.0 `fmi2GetVersion`, `fmi2GetTypesPlatform`.
    pub const FMI2_VERSION: &str = "FMI 2.0 §2.1.4";
    /// FMI 2.0 description schema (`fmi2ModelDescription.xsd`).
    pub const FMI2_SCHEMA: &str = "FMI 2.0 §2.2";
    /// FMI 2.0 FMU distribution: the archive, its binaries, the functions they implement.
    pub const FMI2_DISTRIBUTION: &str = "FMI 2.0 §2.3";
    /// FMI 2.0 `fmi2DoStep`.
    pub const FMI2_DO_STEP: &str = "FMI 2.0 §4.2.2";
    /// FMI 3.0 platform types (`fmi3Float64` is an IEEE 754 double: infinities and NaN too).
    pub const FMI3_PLATFORM_TYPES: &str = "FMI 3.0 §2.2.3";
    /// FMI 3.0 status codes.
    pub const FMI3_STATUS: &str = "FMI 3.0 §2.2.4";
    /// FMI 3.0 `fmi3Instantiate...` (the FMU State Settable super state).
    pub const FMI3_INSTANTIATE: &str = "FMI 3.0 §2.3.1";
    /// FMI 3.0 `fmi3GetVersion`.
    pub const FMI3_VERSION: &str = "FMI 3.0 §2.2.5";
    /// FMI 3.0 description schema (`fmi3ModelDescription.xsd`).
    pub const FMI3_SCHEMA: &str = "FMI 3.0 §2.4";
    /// FMI 3.0 FMU distribution: the archive and the functions its binaries implement.
    pub const FMI3_DISTRIBUTION: &str = "FMI 3.0 §2.5.1";
    /// FMI 3.0 `binaries/<platformTuple>`.
    pub const FMI3_BINARIES: &str = "FMI 3.0 §2.5.1.4";
    /// FMI 3.0 Step Mode: `fmi3DoStep` and what it may signal.
    pub const FMI3_STEP_MODE: &str = "FMI 3.0 §4.2.1";
    /// FMI 3.0 `fmiModelDescription`: its attributes, interfaces and non-empty lists.
    pub const FMI3_MODEL_DESCRIPTION: &str = "FMI 3.0 §2.4.1";
    /// FMI 3.0 interface attributes (`modelIdentifier`).
    pub const FMI3_INTERFACES: &str = "FMI 3.0 §2.4.2";
    /// FMI 3.0 `TypeDefinitions`.
    pub const FMI3_TYPES: &str = "FMI 3.0 §2.4.4";
    /// FMI 3.0 `DefaultExperiment`.
    pub const FMI3_DEFAULT_EXPERIMENT: &str = "FMI 3.0 §2.4.6";
    /// FMI 3.0 array variables and structural parameters (`<Dimension>`).
    pub const FMI3_ARRAYS: &str = "FMI 3.0 §2.4.7.2";
    /// FMI 3.0 variable attributes: name, value reference, causality, variability.
    pub const FMI3_VARIABLE_ATTRIBUTES: &str = "FMI 3.0 §2.4.7.4";
    /// FMI 3.0 type-specific attributes: declaredType, unit, initial, start, derivative.
    pub const FMI3_TYPE_ATTRIBUTES: &str = "FMI 3.0 §2.4.7.5";
    /// FMI 3.0 variable naming conventions.
    pub const FMI3_NAMING: &str = "FMI 3.0 §2.4.7.5.1";
    /// FMI 3.0 `ModelStructure`.
    pub const FMI3_MODEL_STRUCTURE: &str = "FMI 3.0 §2.4.8";
}

/// The rule a [`Problem`] breaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Rule {
    /// `fmiVersion` must be the standard's: "2.0" (or "3.0" for [`crate::validate3`]).
    FmiVersion,
    /// `modelName`, `guid` and each `modelIdentifier`; at least one interface.
    Header,
    /// Variable names are unique.
    UniqueName,
    /// Value references are unique (FMI 3.0), or shared only by aliases (FMI 2.0).
    UniqueValueReference,
    /// Names follow the structured naming convention when it is declared.
    StructuredName,
    /// Only floating-point variables may be continuous.
    ContinuousNonReal,
    /// The causality/variability/initial combination is one the standard allows.
    CausalityVariability,
    /// A start value is required (initial exact or approx, causality input or parameter...).
    StartRequired,
    /// A start value is forbidden (initial calculated, or causality independent).
    StartForbidden,
    /// Units and display units are defined in `UnitDefinitions`.
    UnitDefined,
    /// `declaredType` names a type of the same kind.
    DeclaredType,
    /// min <= max, and min <= start <= max; an enumeration start is one of its items.
    Range,
    /// `ModelStructure/Outputs` lists exactly the outputs.
    Outputs,
    /// `ModelStructure/Derivatives` refers to variables with a `derivative` attribute.
    Derivatives,
    /// `ModelStructure/InitialUnknowns` lists exactly the variables the standard requires.
    InitialUnknowns,
    /// Indices and dependencies refer to existing variables of a legal kind.
    Dependencies,
    /// `Outputs`, `Derivatives`, `InitialUnknowns` and list elements must not be empty.
    EmptyElement,
    /// `DefaultExperiment` is consistent (start < stop, step > 0, tolerance > 0).
    DefaultExperiment,
    /// At most one independent variable, of type Real (FMI 3.0: exactly one, floating point).
    Independent,
    /// FMI 3.0 arrays: each `<Dimension>` has one positive size, and a start list has one value
    /// or one per element.
    Dimensions,
}

/// How much a finding weighs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Severity {
    /// The description breaks a rule the standard states: it is invalid.
    Problem,
    /// Something the standard does not forbid but a tool may trip over (or the standards
    /// disagree): the description is valid.
    Warning,
}

/// One finding of [`validate`] (or [`crate::validate3`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// The rule broken.
    pub rule: Rule,
    /// A problem or a warning.
    pub severity: Severity,
    /// The section of the standard the rule is read from (one of [`section`]'s).
    pub section: &'static str,
    /// The variable concerned, if any.
    pub variable: Option<String>,
    /// What is wrong, naming the value.
    pub message: String,
}

impl Problem {
    /// Whether it is only a warning.
    pub fn is_warning(&self) -> bool {
        self.severity == Severity::Warning
    }
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_warning() {
            f.write_str("warning: ")?;
        }
        write!(f, "[{:?}] ", self.rule)?;
        if let Some(v) = &self.variable {
            write!(f, "variable \"{v}\": ")?;
        }
        write!(f, "{} ({})", self.message, self.section)
    }
}

/// A validation under way: the description checked and the problems found so far; FMI 2.0
/// (here) and FMI 3.0 ([`crate::validate3`]) each name it for their own description type.
pub(crate) struct Checks<'a, M> {
    pub(crate) md: &'a M,
    pub(crate) problems: Vec<Problem>,
}

type Checker<'a> = Checks<'a, ModelDescription>;

impl<M> Checks<'_, M> {
    /// Records a problem: `rule`, stated in `section`, broken (by `variable`).
    pub(crate) fn report(
        &mut self,
        rule: Rule,
        section: &'static str,
        variable: Option<&str>,
        message: impl Into<String>,
    ) {
        self.push(Severity::Problem, rule, section, variable, message.into());
    }

    /// Records a warning: what `section` does not forbid but `rule` looks at.
    pub(crate) fn warn(
        &mut self,
        rule: Rule,
        section: &'static str,
        variable: Option<&str>,
        message: impl Into<String>,
    ) {
        self.push(Severity::Warning, rule, section, variable, message.into());
    }

    fn push(
        &mut self,
        severity: Severity,
        rule: Rule,
        section: &'static str,
        variable: Option<&str>,
        message: String,
    ) {
        self.problems.push(Problem {
            rule,
            severity,
            section,
            variable: variable.map(str::to_owned),
            message,
        });
    }
}

/// Checks a model description; an empty list means it is valid and draws no warning (a list
/// of warnings only, see [`Problem::is_warning`], means it is valid).
pub fn validate(md: &ModelDescription) -> Vec<Problem> {
    let mut c = Checker {
        md,
        problems: Vec::new(),
    };
    header(&mut c);
    variables(&mut c);
    model_structure(&mut c);
    c.problems
}

use section::*;

fn header(c: &mut Checker) {
    let md = c.md;
    if md.fmi_version != "2.0" {
        c.report(
            Rule::FmiVersion,
            FMI2_MODEL_DESCRIPTION,
            None,
            format!("fmiVersion is \"{}\", expected \"2.0\"", md.fmi_version),
        );
    }
    // The standard requires the attributes, not that they say something.
    if md.model_name.trim().is_empty() {
        c.warn(
            Rule::Header,
            FMI2_MODEL_DESCRIPTION,
            None,
            "modelName is empty",
        );
    }
    if md.guid.trim().is_empty() {
        c.warn(
            Rule::Header,
            FMI2_MODEL_DESCRIPTION,
            None,
            "guid is empty: it cannot tell this description from another's",
        );
    }
    let identifiers: Vec<(&str, &'static str, &str)> = md
        .co_simulation
        .iter()
        .map(|cs| {
            (
                "CoSimulation",
                FMI2_CO_SIMULATION,
                cs.model_identifier.as_str(),
            )
        })
        .chain(md.model_exchange.iter().map(|me| {
            (
                "ModelExchange",
                FMI2_MODEL_EXCHANGE,
                me.model_identifier.as_str(),
            )
        }))
        .collect();
    if identifiers.is_empty() {
        c.report(
            Rule::Header,
            FMI2_MODEL_DESCRIPTION,
            None,
            "neither CoSimulation nor ModelExchange is declared",
        );
    }
    for (element, section, id) in identifiers {
        if !is_c_identifier(id) {
            c.report(
                Rule::Header,
                section,
                None,
                format!("{element} modelIdentifier \"{id}\" is not a legal C identifier"),
            );
        }
    }
    // The schema's lists have at least one element (FMI 2.0 §2.2.1).
    for (empty, what, section) in [
        (
            md.unit_definitions
                .as_ref()
                .is_some_and(|l| l.units.is_empty()),
            "UnitDefinitions has no Unit",
            FMI2_UNITS,
        ),
        (
            md.type_definitions
                .as_ref()
                .is_some_and(|l| l.simple_types.is_empty()),
            "TypeDefinitions has no SimpleType",
            FMI2_TYPES,
        ),
        (
            md.log_categories
                .as_ref()
                .is_some_and(|l| l.categories.is_empty()),
            "LogCategories has no Category",
            FMI2_LOG_CATEGORIES,
        ),
    ] {
        if empty {
            c.report(Rule::EmptyElement, section, None, what);
        }
    }
    if let Some(de) = &md.default_experiment {
        default_experiment(
            c,
            FMI2_DEFAULT_EXPERIMENT,
            [de.start_time, de.stop_time, de.step_size, de.tolerance],
        );
    }
}

/// The DefaultExperiment's consistency, for both standards: neither states a rule on the
/// values ("a tool may ignore this information"), so what looks wrong is a warning.
pub(crate) fn default_experiment(
    c: &mut Checks<'_, impl Sized>,
    section: &'static str,
    [start, stop, step, tolerance]: [Option<f64>; 4],
) {
    if let (Some(t0), Some(t1)) = (start, stop)
        && t1 <= t0
    {
        c.warn(
            Rule::DefaultExperiment,
            section,
            None,
            format!("stopTime {t1} s is not after startTime {t0} s"),
        );
    }
    for (what, value, unit) in [("stepSize", step, " s"), ("tolerance", tolerance, "")] {
        if let Some(x) = value
            && x.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
        {
            c.warn(
                Rule::DefaultExperiment,
                section,
                None,
                format!("{what} {x}{unit} is not positive"),
            );
        }
    }
}

/// Whether `id` is a legal C identifier (a `modelIdentifier` names the binary and prefixes its
/// symbols).
pub(crate) fn is_c_identifier(id: &str) -> bool {
    id.chars()
        .next()
        .is_some_and(|ch| ch == '_' || ch.is_ascii_alphabetic())
        && id.chars().all(|ch| ch == '_' || ch.is_ascii_alphanumeric())
}

/// The value-reference space of a kind: Enumeration values travel through fmi2Get/SetInteger.
fn vr_space(kind: &VariableKind) -> &'static str {
    match kind {
        VariableKind::Real(_) => "Real",
        VariableKind::Integer(_) | VariableKind::Enumeration(_) => "Integer",
        VariableKind::Boolean(_) => "Boolean",
        VariableKind::String(_) => "String",
    }
}

/// Whether FMI 2.0 §2.2.7's tables allow the causality/variability pair with this `initial`
/// (explicit or default).
pub(crate) fn legal_combination(
    causality: Causality,
    variability: Variability,
    initial: Option<Initial>,
) -> bool {
    use Causality as C;
    use Initial as I;
    use Variability as V;
    matches!(
        (causality, variability, initial),
        (C::Parameter, V::Fixed | V::Tunable, Some(I::Exact))
            | (
                C::CalculatedParameter,
                V::Fixed | V::Tunable,
                Some(I::Calculated | I::Approx)
            )
            | (C::Input, V::Discrete | V::Continuous, None)
            | (C::Output, V::Constant, Some(I::Exact))
            | (C::Output, V::Discrete | V::Continuous, Some(_))
            | (C::Local, V::Constant, Some(I::Exact))
            | (
                C::Local,
                V::Fixed | V::Tunable,
                Some(I::Calculated | I::Approx)
            )
            | (C::Local, V::Discrete | V::Continuous, Some(_))
            | (C::Independent, V::Continuous, None)
    )
}

fn variables(c: &mut Checker) {
    let md = c.md;
    let structured = md.variable_naming_convention == Some(NamingConvention::Structured);
    let units: HashMap<&str, HashSet<&str>> = md
        .unit_definitions
        .iter()
        .flat_map(|u| &u.units)
        .map(|u| {
            (
                u.name.as_str(),
                u.display_units.iter().map(|d| d.name.as_str()).collect(),
            )
        })
        .collect();
    let types: HashMap<&str, &SimpleType> = md
        .type_definitions
        .iter()
        .flat_map(|t| &t.simple_types)
        .map(|t| (t.name.as_str(), t))
        .collect();

    let mut names = HashSet::new();
    let mut aliases: BTreeMap<(&str, u32), Vec<&ScalarVariable>> = BTreeMap::new();
    let mut independents = 0;
    for v in &md.model_variables.variables {
        let name = Some(v.name.as_str());
        if !names.insert(v.name.as_str()) {
            c.report(
                Rule::UniqueName,
                FMI2_MODEL_VARIABLES,
                name,
                "the name is used more than once",
            );
        }
        if structured && !is_structured(&v.name) {
            c.report(
                Rule::StructuredName,
                FMI2_NAMING,
                name,
                "not a legal name under variableNamingConvention=\"structured\"",
            );
        }
        if !structured && v.name.contains(['\r', '\n', '\t']) {
            c.report(
                Rule::StructuredName,
                FMI2_NAMING,
                name,
                "a flat name must not contain CR, LF or TAB",
            );
        }
        aliases
            .entry((vr_space(&v.kind), v.value_reference))
            .or_default()
            .push(v);

        let causality = v.causality();
        let variability = v.variability();
        if variability == Variability::Continuous && !matches!(v.kind, VariableKind::Real(_)) {
            c.report(
                Rule::ContinuousNonReal,
                FMI2_MODEL_VARIABLES,
                name,
                format!(
                    "a {} variable must declare a variability other than \"continuous\"",
                    v.kind.type_name()
                ),
            );
        }
        if matches!(causality, Causality::Input | Causality::Independent) && v.initial.is_some() {
            c.report(
                Rule::CausalityVariability,
                FMI2_MODEL_VARIABLES,
                name,
                format!("causality=\"{causality}\" must not have an initial attribute"),
            );
        }
        let initial = v.initial();
        if !legal_combination(causality, variability, initial) {
            let shown = initial.map_or("(none)", Initial::as_str);
            c.report(
                Rule::CausalityVariability,
                FMI2_MODEL_VARIABLES,
                name,
                format!(
                    "causality=\"{causality}\", variability=\"{variability}\", initial=\"{shown}\" is not a combination FMI 2.0 allows"
                ),
            );
        }
        let needs_start = matches!(initial, Some(Initial::Exact | Initial::Approx))
            || causality == Causality::Input;
        let forbids_start =
            initial == Some(Initial::Calculated) || causality == Causality::Independent;
        if needs_start && !v.kind.has_start() {
            c.report(
                Rule::StartRequired,
                FMI2_MODEL_VARIABLES,
                name,
                "a start value is required (initial exact/approx or causality input)",
            );
        }
        if forbids_start && v.kind.has_start() {
            c.report(
                Rule::StartForbidden,
                FMI2_MODEL_VARIABLES,
                name,
                "a start value is not allowed (initial calculated or causality independent)",
            );
        }
        if causality == Causality::Independent {
            independents += 1;
            if !matches!(v.kind, VariableKind::Real(_)) {
                c.report(
                    Rule::Independent,
                    FMI2_MODEL_VARIABLES,
                    name,
                    "the independent variable must be Real",
                );
            }
        }
        if let VariableKind::Real(RealVariable {
            derivative: Some(of),
            ..
        }) = v.kind
            && md.variable_at(of).is_none()
        {
            c.report(
                Rule::Derivatives,
                FMI2_MODEL_VARIABLES,
                name,
                format!(
                    "derivative {of} is not a variable index (1..={})",
                    md.model_variables.variables.len()
                ),
            );
        }
        kind_rules(c, v, &units, &types);
    }
    if independents > 1 {
        c.report(
            Rule::Independent,
            FMI2_MODEL_VARIABLES,
            None,
            format!("{independents} variables have causality=\"independent\"; at most one may"),
        );
    }
    for ((space, vr), set) in aliases {
        if set.len() > 1 {
            alias_set(c, space, vr, &set);
        }
    }
}

/// FMI 2.0 §2.2.7 allows variables of one base type to share a value reference (aliases, whose
/// values are always equal) under conditions; a legal alias set is still worth a warning, since
/// an importer that keys variables by reference sees one of them.
fn alias_set(c: &mut Checker, space: &str, vr: u32, set: &[&ScalarVariable]) {
    let first = set[0].name.as_str();
    let constant = |v: &&&ScalarVariable| v.variability() == Variability::Constant;
    let constants = set.iter().filter(constant).count();
    let with_start = set
        .iter()
        .filter(|v| !constant(v) && v.kind.has_start())
        .count();
    for v in &set[1..] {
        let name = Some(v.name.as_str());
        if constants > 0 && constants < set.len() {
            c.report(
                Rule::UniqueValueReference,
                FMI2_MODEL_VARIABLES,
                name,
                format!(
                    "{space} valueReference {vr} is also used by \"{first}\": a constant can \
                     only be an alias of constants"
                ),
            );
        } else if with_start > 1 {
            c.report(
                Rule::UniqueValueReference,
                FMI2_MODEL_VARIABLES,
                name,
                format!(
                    "{space} valueReference {vr} is also used by \"{first}\": at most one \
                     variable of an alias set that is not constant may have a start value \
                     ({with_start} have)"
                ),
            );
        } else {
            c.warn(
                Rule::UniqueValueReference,
                FMI2_MODEL_VARIABLES,
                name,
                format!(
                    "{space} valueReference {vr} is also used by \"{first}\": an alias (the \
                     two always have the same value)"
                ),
            );
        }
    }
}

fn is_structured(name: &str) -> bool {
    crate::names::is_structured_name(name)
}

fn kind_rules(
    c: &mut Checker,
    v: &ScalarVariable,
    units: &HashMap<&str, HashSet<&str>>,
    types: &HashMap<&str, &SimpleType>,
) {
    let name = Some(v.name.as_str());
    let declared = v.kind.declared_type().map(|t| (t, types.get(t)));
    if let Some((t, found)) = declared {
        let matches = found.is_some_and(|st| {
            matches!(
                (&st.kind, &v.kind),
                (SimpleTypeKind::Real(_), VariableKind::Real(_))
                    | (SimpleTypeKind::Integer(_), VariableKind::Integer(_))
                    | (SimpleTypeKind::Boolean(_), VariableKind::Boolean(_))
                    | (SimpleTypeKind::String(_), VariableKind::String(_))
                    | (SimpleTypeKind::Enumeration(_), VariableKind::Enumeration(_))
            )
        });
        if !matches {
            c.report(
                Rule::DeclaredType,
                FMI2_MODEL_VARIABLES,
                name,
                format!(
                    "declaredType \"{t}\" is not a {} SimpleType of TypeDefinitions",
                    v.kind.type_name()
                ),
            );
        }
    }
    match &v.kind {
        VariableKind::Real(r) => {
            let type_unit = declared.and_then(|(_, st)| match st.map(|s| &s.kind) {
                Some(SimpleTypeKind::Real(rt)) => rt.unit.as_deref(),
                _ => None,
            });
            let unit = r.unit.as_deref().or(type_unit);
            if let Some(u) = unit {
                match units.get(u) {
                    None => c.report(
                        Rule::UnitDefined,
                        FMI2_TYPES,
                        name,
                        format!("unit \"{u}\" is not defined in UnitDefinitions"),
                    ),
                    Some(display) => {
                        if let Some(d) = r.display_unit.as_deref()
                            && !display.contains(d)
                        {
                            // "then displayUnit is ignored": allowed, but surely not meant.
                            c.warn(
                                Rule::UnitDefined,
                                FMI2_TYPES,
                                name,
                                format!(
                                    "displayUnit \"{d}\" is not a DisplayUnit of unit \"{u}\" \
                                     (importers ignore it)"
                                ),
                            );
                        }
                    }
                }
            } else if let Some(d) = r.display_unit.as_deref() {
                c.report(
                    Rule::UnitDefined,
                    FMI2_TYPES,
                    name,
                    format!("displayUnit \"{d}\" given without a unit"),
                );
            }
            range(c, name, r.min, r.max, r.start);
            if let Some(nominal) = r.nominal
                && !(nominal.is_finite() && nominal != 0.0)
            {
                // The standard only says that nominal defaults to 1; tolerances scale by it.
                c.warn(
                    Rule::Range,
                    FMI2_TYPES,
                    name,
                    format!("nominal {nominal} is not a finite, non-zero scale"),
                );
            }
        }
        VariableKind::Integer(i) => range(
            c,
            name,
            i.min.map(f64::from),
            i.max.map(f64::from),
            i.start.map(f64::from),
        ),
        VariableKind::Enumeration(e) => {
            range(
                c,
                name,
                e.min.map(f64::from),
                e.max.map(f64::from),
                e.start.map(f64::from),
            );
            if let (Some(start), Some(Some(st))) = (e.start, declared.map(|(_, st)| st))
                && let SimpleTypeKind::Enumeration(et) = &st.kind
                && !et.items.iter().any(|item| item.value == start)
            {
                c.report(
                    Rule::Range,
                    FMI2_TYPES,
                    name,
                    format!(
                        "start {start} is not the value of an item of \"{}\"",
                        st.name
                    ),
                );
            }
        }
        VariableKind::Boolean(_) | VariableKind::String(_) => {}
    }
}

/// min <= max and min <= start <= max: FMI 2.0 §2.2.3 defines min and max as bounds of the
/// variable's value.
fn range(
    c: &mut Checker,
    name: Option<&str>,
    min: Option<f64>,
    max: Option<f64>,
    start: Option<f64>,
) {
    if let (Some(lo), Some(hi)) = (min, max)
        && lo > hi
    {
        c.report(
            Rule::Range,
            FMI2_TYPES,
            name,
            format!("min {lo} is greater than max {hi}"),
        );
    }
    if let Some(s) = start {
        if let Some(lo) = min
            && s < lo
        {
            c.report(
                Rule::Range,
                FMI2_TYPES,
                name,
                format!("start {s} is below min {lo}"),
            );
        }
        if let Some(hi) = max
            && s > hi
        {
            c.report(
                Rule::Range,
                FMI2_TYPES,
                name,
                format!("start {s} is above max {hi}"),
            );
        }
    }
}

/// What a dependency of an unknown is, by the standard's lists of knowns (FMI 2.0 §2.2.8 here,
/// FMI 3.0 §2.4.8 in [`crate::validate3`]).
pub(crate) enum Known {
    /// A known the section lists.
    Yes,
    /// Not in the section's list, but a value the section cannot mean to refuse (why: by FMI
    /// 3.0, by the section's intent, or because the description cannot say); no other tool
    /// refuses it: a warning.
    Arguably(&'static str),
    /// Not a known: the knowns are these.
    No(&'static str),
}

fn known(states: &HashSet<u32>, list: &str, d: u32, dep: &ScalarVariable) -> Known {
    let causality = dep.causality();
    if matches!(causality, Causality::Input | Causality::Independent) {
        return Known::Yes;
    }
    if list == "InitialUnknowns" {
        return match dep.initial() {
            Some(Initial::Exact) => Known::Yes,
            Some(Initial::Approx) => Known::Arguably(APPROX_IS_NO_KNOWN),
            _ => Known::No(KNOWNS_AT_INITIALISATION),
        };
    }
    if states.contains(&d) {
        Known::Yes
    } else if causality == Causality::Parameter {
        Known::Arguably(
            "FMI 2.0 lists inputs, continuous-time states and the independent variable as the \
             knowns of Outputs and Derivatives; FMI 3.0 §2.4.8 adds parameters, and importers \
             accept them",
        )
    } else {
        Known::No("an input, a continuous-time state or the independent variable")
    }
}

/// The knowns of Initialization Mode, the same in both standards.
pub(crate) const KNOWNS_AT_INITIALISATION: &str =
    "an input, an initial=\"exact\" variable or the independent variable";

/// Why an `initial="approx"` dependency at initialisation is only a warning.
pub(crate) const APPROX_IS_NO_KNOWN: &str = "an initial=\"approx\" variable is an iteration \
    variable, not among the knowns of Initialization Mode (inputs, initial=\"exact\" variables, \
    the independent variable)";

fn model_structure(c: &mut Checker) {
    let md = c.md;
    let vars = &md.model_variables.variables;
    let ms = &md.model_structure;
    for (label, list) in [
        ("Outputs", &ms.outputs),
        ("Derivatives", &ms.derivatives),
        ("InitialUnknowns", &ms.initial_unknowns),
    ] {
        if let Some(l) = list
            && l.unknowns.is_empty()
        {
            c.report(
                Rule::EmptyElement,
                FMI2_MODEL_STRUCTURE,
                None,
                format!("ModelStructure/{label} is present but has no Unknown (omit the element instead)"),
            );
        }
    }

    let listed = |list: &Option<Unknowns>| -> Vec<u32> {
        list.iter()
            .flat_map(|l| &l.unknowns)
            .map(|u| u.index)
            .collect()
    };
    let name_of = |index: u32| md.variable_at(index).map(|v| v.name.clone());
    // The continuous-time states: the variables a `derivative` attribute names.
    let states: HashSet<u32> = vars
        .iter()
        .filter_map(|v| match &v.kind {
            VariableKind::Real(r) => r.derivative,
            _ => None,
        })
        .collect();

    // Every index and dependency must exist, and dependencies must be knowns.
    for (label, list) in [
        ("Outputs", &ms.outputs),
        ("Derivatives", &ms.derivatives),
        ("InitialUnknowns", &ms.initial_unknowns),
    ] {
        for u in list.iter().flat_map(|l| &l.unknowns) {
            let Some(var) = md.variable_at(u.index) else {
                c.report(
                    Rule::Dependencies,
                    FMI2_MODEL_STRUCTURE,
                    None,
                    format!(
                        "{label}: Unknown index {} is not a variable index (1..={})",
                        u.index,
                        vars.len()
                    ),
                );
                continue;
            };
            let unknown_name = Some(var.name.as_str());
            if let (Some(deps), Some(kinds)) = (&u.dependencies, &u.dependencies_kind)
                && deps.len() != kinds.len()
            {
                c.report(
                    Rule::Dependencies,
                    FMI2_MODEL_STRUCTURE,
                    unknown_name,
                    format!(
                        "{label}: {} dependencies but {} dependenciesKind",
                        deps.len(),
                        kinds.len()
                    ),
                );
            }
            if u.dependencies.is_none() && u.dependencies_kind.is_some() {
                c.report(
                    Rule::Dependencies,
                    FMI2_MODEL_STRUCTURE,
                    unknown_name,
                    format!("{label}: dependenciesKind without dependencies"),
                );
            }
            for &d in u.dependencies.iter().flatten() {
                let Some(dep) = md.variable_at(d) else {
                    c.report(
                        Rule::Dependencies,
                        FMI2_MODEL_STRUCTURE,
                        unknown_name,
                        format!(
                            "{label}: dependency {d} is not a variable index (1..={})",
                            vars.len()
                        ),
                    );
                    continue;
                };
                match known(&states, label, d, dep) {
                    Known::Yes => {}
                    Known::Arguably(why) => c.warn(
                        Rule::Dependencies,
                        FMI2_MODEL_STRUCTURE,
                        unknown_name,
                        format!(
                            "{label}: dependency \"{}\" (causality {}): {why}",
                            dep.name,
                            dep.causality()
                        ),
                    ),
                    Known::No(knowns) => c.report(
                        Rule::Dependencies,
                        FMI2_MODEL_STRUCTURE,
                        unknown_name,
                        format!(
                            "{label}: dependency \"{}\" (causality {}) is not a known ({knowns})",
                            dep.name,
                            dep.causality(),
                        ),
                    ),
                }
            }
        }
    }

    let outputs: BTreeSet<u32> = listed(&ms.outputs).into_iter().collect();
    let expected_outputs: BTreeSet<u32> = (1..=vars.len() as u32)
        .filter(|&i| vars[i as usize - 1].causality() == Causality::Output)
        .collect();
    for &i in expected_outputs.difference(&outputs) {
        c.report(
            Rule::Outputs,
            FMI2_MODEL_STRUCTURE,
            name_of(i).as_deref(),
            "causality=\"output\" but not listed in ModelStructure/Outputs",
        );
    }
    for &i in outputs.difference(&expected_outputs) {
        c.report(
            Rule::Outputs,
            FMI2_MODEL_STRUCTURE,
            name_of(i).as_deref(),
            "listed in ModelStructure/Outputs but causality is not \"output\"",
        );
    }
    if listed(&ms.outputs).len() != outputs.len() {
        c.report(
            Rule::Outputs,
            FMI2_MODEL_STRUCTURE,
            None,
            "ModelStructure/Outputs lists a variable twice",
        );
    }

    let mut expected_initial: BTreeSet<u32> = BTreeSet::new();
    for (k, v) in vars.iter().enumerate() {
        let index = k as u32 + 1;
        let init = v.initial();
        if v.causality() == Causality::Output
            && matches!(init, Some(Initial::Approx | Initial::Calculated))
        {
            expected_initial.insert(index);
        }
        if v.causality() == Causality::CalculatedParameter {
            expected_initial.insert(index);
        }
    }
    for d in listed(&ms.derivatives) {
        let Some(v) = md.variable_at(d) else { continue };
        let state = match &v.kind {
            VariableKind::Real(r) => r.derivative,
            _ => None,
        };
        match state {
            Some(state) => {
                for i in [d, state] {
                    if md.variable_at(i).is_some_and(|v| {
                        matches!(v.initial(), Some(Initial::Approx | Initial::Calculated))
                    }) {
                        expected_initial.insert(i);
                    }
                }
            }
            None => c.report(
                Rule::Derivatives,
                FMI2_MODEL_STRUCTURE,
                Some(&v.name),
                "listed in ModelStructure/Derivatives but has no derivative attribute",
            ),
        }
    }
    let initial: BTreeSet<u32> = listed(&ms.initial_unknowns).into_iter().collect();
    for &i in expected_initial.difference(&initial) {
        c.report(
            Rule::InitialUnknowns,
            FMI2_MODEL_STRUCTURE,
            name_of(i).as_deref(),
            "must be listed in ModelStructure/InitialUnknowns (output or state with initial approx/calculated, or calculatedParameter)",
        );
    }
    for &i in initial.difference(&expected_initial) {
        c.report(
            Rule::InitialUnknowns,
            FMI2_MODEL_STRUCTURE,
            name_of(i).as_deref(),
            "listed in ModelStructure/InitialUnknowns but is not an initial unknown",
        );
    }
    let sorted = listed(&ms.initial_unknowns);
    if sorted.windows(2).any(|w| w[0] >= w[1]) {
        c.report(
            Rule::InitialUnknowns,
            FMI2_MODEL_STRUCTURE,
            None,
            "ModelStructure/InitialUnknowns must be in ascending index order without repetition",
        );
    }
}
