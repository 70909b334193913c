//! The rules of FMI 3.0 that a model description must satisfy, each citing its section of the
//! standard (the [`crate::validate`] conventions: what the standard states is a problem, what
//! it does not is at most a warning). Every variable type of FMI 3.0 is read ([`crate::fmi3`]),
//! arrays included, with their sizes fixed or set by structural parameters. Problems use the
//! [`Rule`]s of FMI 2.0 where the rule is the same.

// Ordered sets: problems come in document order, the same in every run.
use std::collections::{BTreeMap, BTreeSet};

use crate::fmi3::*;
use crate::validate::section::*;
use crate::validate::{
    APPROX_IS_NO_KNOWN, KNOWNS_AT_INITIALISATION, Known, default_experiment, is_c_identifier,
    legal_combination,
};
use crate::{Problem, Rule};

type Checker<'a> = crate::validate::Checks<'a, ModelDescription>;

/// Checks an FMI 3.0 model description; an empty list means it is valid and draws no warning.
pub fn validate(md: &ModelDescription) -> Vec<Problem> {
    let mut c = Checker {
        md,
        problems: Vec::new(),
    };
    header(&mut c);
    types(&mut c);
    variables(&mut c);
    model_structure(&mut c);
    c.problems
}

/// Whether `v` is an `fmiVersion` the FMI 3.0 schema allows: `3.<minor>[.<patch>][-<suffix>]`,
/// numbers without leading zeros.
fn is_fmi3_version(v: &str) -> bool {
    let number = |n: &str| {
        !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()) && (n == "0" || !n.starts_with('0'))
    };
    let (numbers, suffix) = match v.split_once('-') {
        Some((n, s)) => (n, Some(s)),
        None => (v, None),
    };
    let parts: Vec<&str> = numbers.split('.').collect();
    parts.first() == Some(&"3")
        && (2..=3).contains(&parts.len())
        && parts[1..].iter().all(|n| number(n))
        && suffix.is_none_or(|s| !s.is_empty())
}

fn header(c: &mut Checker) {
    let md = c.md;
    if !is_fmi3_version(&md.fmi_version) {
        c.report(
            Rule::FmiVersion,
            FMI3_MODEL_DESCRIPTION,
            None,
            format!(
                "fmiVersion is \"{}\", expected \"3.0\" (3.<minor>[.<patch>])",
                md.fmi_version
            ),
        );
    }
    // The standard requires the attributes, not that they say something.
    if md.model_name.trim().is_empty() {
        c.warn(
            Rule::Header,
            FMI3_MODEL_DESCRIPTION,
            None,
            "modelName is empty",
        );
    }
    if md.instantiation_token.trim().is_empty() {
        c.warn(
            Rule::Header,
            FMI3_MODEL_DESCRIPTION,
            None,
            "instantiationToken is empty: it cannot tell this description from another's",
        );
    }
    let identifiers: Vec<(&str, &str)> = [
        (
            "ModelExchange",
            md.model_exchange.as_ref().map(|i| &i.model_identifier),
        ),
        (
            "CoSimulation",
            md.co_simulation.as_ref().map(|i| &i.model_identifier),
        ),
        (
            "ScheduledExecution",
            md.scheduled_execution.as_ref().map(|i| &i.model_identifier),
        ),
    ]
    .into_iter()
    .filter_map(|(element, id)| Some((element, id?.as_str())))
    .collect();
    if identifiers.is_empty() {
        c.report(
            Rule::Header,
            FMI3_MODEL_DESCRIPTION,
            None,
            "none of ModelExchange, CoSimulation and ScheduledExecution is declared",
        );
    }
    for (element, id) in identifiers {
        if !is_c_identifier(id) {
            c.report(
                Rule::Header,
                FMI3_INTERFACES,
                None,
                format!("{element} modelIdentifier \"{id}\" is not a legal C identifier"),
            );
        }
    }
    // "If an optional element is present and defines a list, the list must have at least one
    // element."
    for (empty, what) in [
        (
            md.unit_definitions
                .as_ref()
                .is_some_and(|u| u.units.is_empty()),
            "UnitDefinitions has no Unit",
        ),
        (
            md.type_definitions
                .as_ref()
                .is_some_and(|t| t.types.is_empty()),
            "TypeDefinitions has no type",
        ),
        (
            md.log_categories
                .as_ref()
                .is_some_and(|l| l.categories.is_empty()),
            "LogCategories has no Category",
        ),
    ] {
        if empty {
            c.report(Rule::EmptyElement, FMI3_MODEL_DESCRIPTION, None, what);
        }
    }
    if let Some(de) = &md.default_experiment {
        default_experiment(
            c,
            FMI3_DEFAULT_EXPERIMENT,
            [de.start_time, de.stop_time, de.step_size, de.tolerance],
        );
    }
}

/// The display units of `unit` in UnitDefinitions, or `None` if it is not defined there.
fn display_units<'a>(md: &'a ModelDescription, unit: &str) -> Option<Vec<&'a str>> {
    md.unit_definitions
        .as_ref()?
        .units
        .iter()
        .find(|d| d.name == unit)
        .map(|d| d.display_units.iter().map(|u| u.name.as_str()).collect())
}

/// A unit and display unit (of a variable, or of a type when `variable` is `None`): "which
/// must exist" in UnitDefinitions, and a display unit needs a unit.
fn unit_rules(
    c: &mut Checker,
    section: &'static str,
    variable: Option<&str>,
    owner: &str,
    unit: Option<&str>,
    display_unit: Option<&str>,
) {
    match (unit, display_unit) {
        (Some(u), d) => match display_units(c.md, u) {
            None => c.report(
                Rule::UnitDefined,
                section,
                variable,
                format!("{owner}unit \"{u}\" is not in UnitDefinitions"),
            ),
            Some(known) => {
                if let Some(d) = d
                    && !known.contains(&d)
                {
                    c.report(
                        Rule::UnitDefined,
                        section,
                        variable,
                        format!("{owner}displayUnit \"{d}\" is not a DisplayUnit of unit \"{u}\""),
                    );
                }
            }
        },
        (None, Some(d)) => c.report(
            Rule::UnitDefined,
            section,
            variable,
            format!("{owner}displayUnit \"{d}\" is given without a unit"),
        ),
        (None, None) => {}
    }
}

fn types(c: &mut Checker) {
    let md = c.md;
    let mut seen = BTreeSet::new();
    for t in md.type_definitions.iter().flat_map(|t| &t.types) {
        let b = t.bounds();
        if !seen.insert(b.name) {
            c.report(
                Rule::DeclaredType,
                FMI3_TYPES,
                None,
                format!("the type name \"{}\" is used more than once", b.name),
            );
        }
        let owner = format!("{} \"{}\": ", t.element_name(), b.name);
        let display_unit = match t {
            TypeDefinition::Float32Type(f) => f.display_unit.as_deref(),
            TypeDefinition::Float64Type(f) => f.display_unit.as_deref(),
            _ => None,
        };
        unit_rules(c, FMI3_TYPES, None, &owner, b.unit, display_unit);
        if let (Some(lo), Some(hi)) = (b.min, b.max)
            && lo > hi
        {
            c.report(
                Rule::Range,
                FMI3_TYPES,
                None,
                format!("{owner}min {lo} is greater than max {hi}"),
            );
        }
        if let TypeDefinition::EnumerationType(e) = t {
            if e.items.is_empty() {
                c.report(
                    Rule::EmptyElement,
                    FMI3_TYPES,
                    None,
                    format!("{owner}no Item (an EnumerationType needs at least one)"),
                );
            }
            let mut values = BTreeSet::new();
            let mut names = BTreeSet::new();
            for item in &e.items {
                if !values.insert(item.value) {
                    c.report(
                        Rule::DeclaredType,
                        FMI3_TYPES,
                        None,
                        format!("{owner}item value {} is used more than once", item.value),
                    );
                }
                if !names.insert(item.name.as_str()) {
                    c.report(
                        Rule::DeclaredType,
                        FMI3_TYPES,
                        None,
                        format!("{owner}item name \"{}\" is used more than once", item.name),
                    );
                }
            }
        }
    }
}

/// Whether FMI 3.0 §2.4.7.4's table of causality and variability, with §2.4.7.5's of
/// `initial` (explicit or default), allows the combination: FMI 2.0's, plus structural
/// parameters, and inputs with their default (and only) initial "exact".
fn legal_combination3(
    causality: Causality,
    variability: Variability,
    initial: Option<Initial>,
) -> bool {
    match causality {
        Causality::Input => {
            matches!(variability, Variability::Discrete | Variability::Continuous)
                && matches!(initial, None | Some(Initial::Exact))
        }
        Causality::StructuralParameter => {
            matches!(variability, Variability::Fixed | Variability::Tunable)
                && initial == Some(Initial::Exact)
        }
        _ => legal_combination(causality, variability, initial),
    }
}

fn variables(c: &mut Checker) {
    let md = c.md;
    let structured = md.variable_naming_convention == Some(NamingConvention::Structured);
    let mut names = BTreeSet::new();
    let mut vrs: BTreeMap<u32, &str> = BTreeMap::new();
    let mut independents = 0;
    for v in &md.model_variables.variables {
        let common = v.common();
        let name = Some(common.name);
        if !names.insert(common.name) {
            c.report(
                Rule::UniqueName,
                FMI3_VARIABLE_ATTRIBUTES,
                name,
                "the name is used more than once",
            );
        }
        if common.name.trim().is_empty() {
            c.report(Rule::StructuredName, FMI3_NAMING, name, "the name is empty");
        } else if structured && !crate::is_structured_name(common.name) {
            c.report(
                Rule::StructuredName,
                FMI3_NAMING,
                name,
                "not a legal name under variableNamingConvention=\"structured\"",
            );
        } else if !structured && common.name.contains(['\r', '\n', '\t']) {
            c.report(
                Rule::StructuredName,
                FMI3_NAMING,
                name,
                "a flat name must not contain CR, LF or TAB",
            );
        }
        // FMI 3.0 value references are unique across all types (aliases are <Alias> elements).
        if let Some(other) = vrs.insert(common.value_reference, common.name) {
            c.report(
                Rule::UniqueValueReference,
                FMI3_VARIABLE_ATTRIBUTES,
                name,
                format!(
                    "valueReference {} is also that of \"{other}\"",
                    common.value_reference
                ),
            );
        }
        if !v.is_float() && common.variability == Variability::Continuous {
            c.report(
                Rule::ContinuousNonReal,
                FMI3_VARIABLE_ATTRIBUTES,
                name,
                format!(
                    "a {} variable cannot be continuous (only Float32 and Float64 can)",
                    v.type_name()
                ),
            );
        }
        if let Variable::Clock(_) = v {
            clock_attributes(c, v);
        } else {
            let initial = v.initial();
            if !legal_combination3(common.causality, common.variability, initial) {
                c.report(
                    Rule::CausalityVariability,
                    FMI3_VARIABLE_ATTRIBUTES,
                    name,
                    format!(
                        "causality=\"{}\" variability=\"{}\" initial=\"{}\" is not a legal combination",
                        common.causality,
                        common.variability,
                        initial.map_or("(none)", Initial::as_str)
                    ),
                );
            }
            let needs_start = common.causality == Causality::Input
                || matches!(initial, Some(Initial::Exact | Initial::Approx));
            let forbids_start =
                common.causality == Causality::Independent || initial == Some(Initial::Calculated);
            if needs_start && common.start_count == 0 {
                c.report(
                    Rule::StartRequired,
                    FMI3_TYPE_ATTRIBUTES,
                    name,
                    format!(
                        "no start value (required with causality=\"{}\", initial=\"{}\")",
                        common.causality,
                        initial.map_or("(none)", Initial::as_str)
                    ),
                );
            }
            if forbids_start && common.start_count > 0 {
                c.report(
                    Rule::StartForbidden,
                    FMI3_TYPE_ATTRIBUTES,
                    name,
                    "a start value is given but the variable is calculated or independent",
                );
            }
        }
        if common.causality == Causality::Independent {
            independents += 1;
            if !v.is_float() {
                c.report(
                    Rule::Independent,
                    FMI3_VARIABLE_ATTRIBUTES,
                    name,
                    format!(
                        "the independent variable is a {}, not a floating-point type",
                        v.type_name()
                    ),
                );
            } else if !common.dimensions.is_empty() {
                // The standard does not forbid it, but what time is an array?
                c.warn(
                    Rule::Independent,
                    FMI3_VARIABLE_ATTRIBUTES,
                    name,
                    "the independent variable is an array",
                );
            }
        }
        if let Some(of) = v.derivative()
            && md.variable(of).is_none()
        {
            c.report(
                Rule::Derivatives,
                FMI3_TYPE_ATTRIBUTES,
                name,
                format!("derivative {of} is not the valueReference of a variable"),
            );
        }
        dimensions(c, v);
        typed(c, v);
    }
    if independents != 1 {
        c.report(
            Rule::Independent,
            FMI3_VARIABLE_ATTRIBUTES,
            None,
            format!("{independents} independent variables, FMI 3.0 requires exactly one"),
        );
    }
}

/// The rules of a `<Clock>`'s causality, variability and missing `initial` (FMI 3.0 §2.4.7.4
/// and the schema).
fn clock_attributes(c: &mut Checker, v: &Variable) {
    let common = v.common();
    let name = Some(common.name);
    if !matches!(
        common.causality,
        Causality::Input | Causality::Output | Causality::Local
    ) {
        c.report(
            Rule::CausalityVariability,
            FMI3_VARIABLE_ATTRIBUTES,
            name,
            format!(
                "a Clock has causality input, output or local, not \"{}\"",
                common.causality
            ),
        );
    }
    if common.variability != Variability::Discrete {
        c.report(
            Rule::CausalityVariability,
            FMI3_VARIABLE_ATTRIBUTES,
            name,
            format!(
                "a Clock's variability is \"discrete\", not \"{}\"",
                common.variability
            ),
        );
    }
    if let Some(i) = common.initial {
        c.report(
            Rule::CausalityVariability,
            FMI3_VARIABLE_ATTRIBUTES,
            name,
            format!("a Clock has no initial attribute (initial=\"{i}\")"),
        );
    }
}

fn dimensions(c: &mut Checker, v: &Variable) {
    let md = c.md;
    let common = v.common();
    let name = Some(common.name);
    if !common.dimensions.is_empty() {
        let not_array = match v {
            Variable::Clock(_) => Some("a Clock"),
            _ if common.causality == Causality::StructuralParameter => {
                Some("a structural parameter")
            }
            _ => None,
        };
        if let Some(what) = not_array {
            c.report(
                Rule::Dimensions,
                FMI3_ARRAYS,
                name,
                format!("{what} cannot be an array (it has a <Dimension>)"),
            );
        }
    }
    for (axis, d) in common.dimensions.iter().enumerate() {
        match (d.start, d.value_reference) {
            (Some(0), None) => c.report(
                Rule::Dimensions,
                FMI3_ARRAYS,
                name,
                format!("Dimension {axis} has start 0: initial sizes must be positive"),
            ),
            (Some(_), None) => {}
            (None, Some(vr)) => size_parameter(c, name, axis, vr),
            _ => c.report(
                Rule::Dimensions,
                FMI3_ARRAYS,
                name,
                format!("Dimension {axis} needs exactly one of start and valueReference"),
            ),
        }
    }
    if let Some(n) = md.element_count(v)
        && common.start_count > 1
        && common.start_count as u64 != n
    {
        c.report(
            Rule::Dimensions,
            FMI3_TYPE_ATTRIBUTES,
            name,
            format!(
                "{} start values for {n} elements (one value, or one per element)",
                common.start_count
            ),
        );
    }
}

/// A `<Dimension valueReference>`: the size is the value of a `UInt64` constant or structural
/// parameter, whose start (the initial size) must be positive.
fn size_parameter(c: &mut Checker, name: Option<&str>, axis: usize, vr: u32) {
    let p = match c.md.variable(vr) {
        None => {
            return c.report(
                Rule::Dimensions,
                FMI3_ARRAYS,
                name,
                format!("Dimension {axis}: valueReference {vr} is no variable"),
            );
        }
        Some(p) => p,
    };
    let pc = p.common();
    let sizing =
        pc.causality == Causality::StructuralParameter || pc.variability == Variability::Constant;
    let Variable::UInt64(u) = p else {
        return c.report(
            Rule::Dimensions,
            FMI3_ARRAYS,
            name,
            format!(
                "Dimension {axis}: \"{}\" (valueReference {vr}) is a {}, not a UInt64",
                pc.name,
                p.type_name()
            ),
        );
    };
    if !sizing {
        c.report(
            Rule::Dimensions,
            FMI3_ARRAYS,
            name,
            format!(
                "Dimension {axis}: \"{}\" is neither a structural parameter nor a constant",
                pc.name
            ),
        );
    }
    if u.start.as_deref().is_some_and(|s| s.contains(&0)) {
        c.report(
            Rule::Dimensions,
            FMI3_ARRAYS,
            name,
            format!(
                "Dimension {axis}: \"{}\" has start 0: initial sizes must be positive",
                pc.name
            ),
        );
    }
}

/// The numeric attributes of a variable as `f64` (every integer type's order survives the
/// conversion, so the range comparisons made on it are right): start, min, max, or `None` for
/// the types without them.
type Numbers = (Vec<f64>, Option<Vec<f64>>, Option<Vec<f64>>);

fn numbers(v: &Variable) -> Option<Numbers> {
    macro_rules! f64s {
        ($x:expr) => {{
            #[allow(clippy::unnecessary_cast)]
            let n = (
                $x.start.iter().flatten().map(|&s| s as f64).collect(),
                $x.min
                    .as_ref()
                    .map(|l| l.iter().map(|&m| m as f64).collect()),
                $x.max
                    .as_ref()
                    .map(|l| l.iter().map(|&m| m as f64).collect()),
            );
            n
        }};
    }
    Some(match v {
        Variable::Float32(x) => f64s!(x),
        Variable::Float64(x) => f64s!(x),
        Variable::Int8(x) => f64s!(x),
        Variable::UInt8(x) => f64s!(x),
        Variable::Int16(x) => f64s!(x),
        Variable::UInt16(x) => f64s!(x),
        Variable::Int32(x) => f64s!(x),
        Variable::UInt32(x) => f64s!(x),
        Variable::Int64(x) => f64s!(x),
        Variable::UInt64(x) => f64s!(x),
        Variable::Enumeration(x) => f64s!(x),
        Variable::Boolean(_) | Variable::String(_) | Variable::Binary(_) | Variable::Clock(_) => {
            return None;
        }
    })
}

fn typed(c: &mut Checker, v: &Variable) {
    let md = c.md;
    let common = v.common();
    let name = Some(common.name);
    let declared = match common.declared_type {
        None => None,
        Some(t) => match md.type_definition(t) {
            None => {
                c.report(
                    Rule::DeclaredType,
                    FMI3_TYPE_ATTRIBUTES,
                    name,
                    format!("declaredType \"{t}\" is not in TypeDefinitions"),
                );
                None
            }
            Some(d) if d.element_name().strip_suffix("Type") != Some(v.type_name()) => {
                c.report(
                    Rule::DeclaredType,
                    FMI3_TYPE_ATTRIBUTES,
                    name,
                    format!(
                        "declaredType \"{t}\" is a {}, not a {}Type",
                        d.element_name(),
                        v.type_name()
                    ),
                );
                None
            }
            Some(d) => Some(d),
        },
    };
    if let Some((start, min, max)) = numbers(v) {
        let one = |list: Option<Vec<f64>>, what: &str, c: &mut Checker| match list.as_deref() {
            None | Some([]) => None,
            Some([x]) => Some(*x),
            Some(_) => {
                c.report(
                    Rule::Range,
                    FMI3_TYPES,
                    name,
                    format!("{what} must be a single value"),
                );
                None
            }
        };
        let bounds = declared.map(TypeDefinition::bounds);
        let min = one(min, "min", c).or(bounds.and_then(|b| b.min));
        let max = one(max, "max", c).or(bounds.and_then(|b| b.max));
        range(c, name, min, max, &start);
    }
    match v {
        Variable::Float32(f) => float_units(
            c,
            name,
            declared,
            f.unit.as_deref(),
            f.display_unit.as_deref(),
        ),
        Variable::Float64(f) => float_units(
            c,
            name,
            declared,
            f.unit.as_deref(),
            f.display_unit.as_deref(),
        ),
        Variable::Enumeration(e) => match declared {
            Some(TypeDefinition::EnumerationType(t)) => {
                for s in e.start.iter().flatten() {
                    if !t.items.iter().any(|item| item.value == *s) {
                        c.report(
                            Rule::Range,
                            FMI3_TYPES,
                            name,
                            format!("start {s} is not an item of \"{}\"", t.name),
                        );
                    }
                }
            }
            _ if e.declared_type.is_none() => c.report(
                Rule::DeclaredType,
                FMI3_TYPE_ATTRIBUTES,
                name,
                "an Enumeration needs a declaredType",
            ),
            _ => {}
        },
        Variable::Binary(b) => {
            for (k, s) in b.start.iter().enumerate() {
                if !is_hex_binary(&s.value) {
                    c.report(
                        Rule::Range,
                        FMI3_TYPE_ATTRIBUTES,
                        name,
                        format!(
                            "start element {k} \"{}\" is not hexBinary (pairs of hex digits)",
                            s.value
                        ),
                    );
                }
            }
        }
        Variable::Clock(k) => {
            if k.interval_variability.is_none() {
                c.report(
                    Rule::DeclaredType,
                    FMI3_TYPES,
                    name,
                    "a Clock needs an intervalVariability",
                );
            }
            if let Some(t) = k.interval_decimal
                && t.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
            {
                c.report(
                    Rule::Range,
                    FMI3_TYPES,
                    name,
                    format!("intervalDecimal {t} s is not greater than 0"),
                );
            }
        }
        _ => {}
    }
}

/// A floating-point variable's own unit and display unit (its type's are the type's to answer
/// for, in [`types`]): a display unit of its own is one of its unit's, own or inherited.
fn float_units(
    c: &mut Checker,
    name: Option<&str>,
    declared: Option<&TypeDefinition>,
    unit: Option<&str>,
    display_unit: Option<&str>,
) {
    let type_display = match declared {
        Some(TypeDefinition::Float32Type(t)) => t.display_unit.as_deref(),
        Some(TypeDefinition::Float64Type(t)) => t.display_unit.as_deref(),
        _ => None,
    };
    let type_unit = declared.and_then(|t| t.bounds().unit);
    match (unit, display_unit, type_unit) {
        (Some(_), _, _) => unit_rules(
            c,
            FMI3_TYPE_ATTRIBUTES,
            name,
            "",
            unit,
            display_unit.or(type_display),
        ),
        (None, Some(d), Some(u)) => {
            if display_units(c.md, u).is_some_and(|known| !known.contains(&d)) {
                c.report(
                    Rule::UnitDefined,
                    FMI3_TYPE_ATTRIBUTES,
                    name,
                    format!("displayUnit \"{d}\" is not a DisplayUnit of unit \"{u}\""),
                );
            }
        }
        (None, Some(_), None) => unit_rules(c, FMI3_TYPE_ATTRIBUTES, name, "", None, display_unit),
        (None, None, _) => {}
    }
}

/// Whether `s` is `xs:hexBinary`: an even number of hexadecimal digits.
fn is_hex_binary(s: &str) -> bool {
    s.len().is_multiple_of(2) && s.bytes().all(|b| b.is_ascii_hexdigit())
}

/// min <= max and min <= start <= max: FMI 3.0 §2.4.4 defines min and max as bounds of the
/// variable's value. A NaN start breaks no rule, but no bound holds for it.
fn range(c: &mut Checker, name: Option<&str>, min: Option<f64>, max: Option<f64>, start: &[f64]) {
    if let (Some(lo), Some(hi)) = (min, max)
        && lo > hi
    {
        c.report(
            Rule::Range,
            FMI3_TYPES,
            name,
            format!("min {lo} is greater than max {hi}"),
        );
    }
    for (k, &s) in start.iter().enumerate() {
        if s.is_nan() {
            c.warn(
                Rule::Range,
                FMI3_TYPE_ATTRIBUTES,
                name,
                format!("start element {k} is NaN"),
            );
        }
        if let Some(lo) = min
            && s < lo
        {
            c.report(
                Rule::Range,
                FMI3_TYPES,
                name,
                format!("start element {k} = {s} is below min {lo}"),
            );
        }
        if let Some(hi) = max
            && s > hi
        {
            c.report(
                Rule::Range,
                FMI3_TYPES,
                name,
                format!("start element {k} = {s} is above max {hi}"),
            );
        }
    }
}

/// The knowns of Output, ContinuousStateDerivative, ClockedState and EventIndicator
/// dependencies: inputs, continuous and discrete-time states, parameters, the independent
/// variable. What is constant between communication points (constants, fixed and tunable
/// variables) or may be a discrete-time state (discrete variables: the description names
/// those only as ClockedState) is not listed but cannot be meant to be refused.
fn known_when_stepping(v: &Variable, state: bool) -> Known {
    let common = v.common();
    match common.causality {
        Causality::Input | Causality::Parameter | Causality::Independent => Known::Yes,
        _ if state => Known::Yes,
        _ => match common.variability {
            Variability::Constant | Variability::Fixed | Variability::Tunable => Known::Arguably(
                "not among the knowns (inputs, states, parameters, the independent variable), \
                 though constant between communication points",
            ),
            Variability::Discrete => Known::Arguably(
                "a discrete variable is a known if it is a discrete-time state, which the \
                 description can say only with ClockedState",
            ),
            Variability::Continuous => {
                Known::No("an input, a state, a parameter or the independent variable")
            }
        },
    }
}

/// The knowns of InitialUnknown dependencies: inputs, initial="exact" variables, the
/// independent variable.
fn known_at_initialisation(v: &Variable) -> Known {
    let causality = v.common().causality;
    if matches!(causality, Causality::Input | Causality::Independent) {
        return Known::Yes;
    }
    match v.initial() {
        Some(Initial::Exact) => Known::Yes,
        Some(Initial::Approx) => Known::Arguably(APPROX_IS_NO_KNOWN),
        _ => Known::No(KNOWNS_AT_INITIALISATION),
    }
}

fn model_structure(c: &mut Checker) {
    let md = c.md;
    let by_vr: BTreeMap<u32, &Variable> = md
        .model_variables
        .variables
        .iter()
        .map(|v| (v.common().value_reference, v))
        .collect();
    let ms = &md.model_structure;
    // The continuous-time states: the variables a `derivative` attribute names; the discrete
    // ones listed as ClockedState.
    let states: BTreeSet<u32> = by_vr
        .values()
        .filter_map(|v| v.derivative())
        .chain(ms.clocked_states.iter().map(|u| u.value_reference))
        .collect();
    let outputs: BTreeSet<u32> = by_vr
        .iter()
        .filter(|(_, v)| v.common().causality == Causality::Output)
        .map(|(&vr, _)| vr)
        .collect();
    let unknown_at_init = |vr: u32| {
        by_vr.get(&vr).is_some_and(|v| {
            !v.common().clocked
                && matches!(v.initial(), Some(Initial::Approx | Initial::Calculated))
        })
    };
    // InitialUnknown: outputs and the state derivatives and states of ContinuousStateDerivative
    // with initial approx or calculated (unclocked), and the calculated parameters.
    let mut initial_unknowns: BTreeSet<u32> = by_vr
        .iter()
        .filter(|(vr, v)| {
            (v.common().causality == Causality::Output && unknown_at_init(**vr))
                || v.common().causality == Causality::CalculatedParameter
        })
        .map(|(&vr, _)| vr)
        .collect();
    for u in &ms.continuous_state_derivatives {
        let Some(d) = by_vr.get(&u.value_reference) else {
            continue;
        };
        match d.derivative() {
            Some(state) => {
                for vr in [u.value_reference, state] {
                    if unknown_at_init(vr) {
                        initial_unknowns.insert(vr);
                    }
                }
            }
            None => c.report(
                Rule::Derivatives,
                FMI3_MODEL_STRUCTURE,
                Some(d.common().name),
                "listed as ContinuousStateDerivative but has no derivative attribute",
            ),
        }
    }
    for (list, what) in [
        (&ms.outputs, "Output"),
        (
            &ms.continuous_state_derivatives,
            "ContinuousStateDerivative",
        ),
        (&ms.clocked_states, "ClockedState"),
        (&ms.initial_unknowns, "InitialUnknown"),
        (&ms.event_indicators, "EventIndicator"),
    ] {
        let mut listed = BTreeSet::new();
        for u in list {
            let Some(v) = by_vr.get(&u.value_reference) else {
                c.report(
                    Rule::Dependencies,
                    FMI3_MODEL_STRUCTURE,
                    None,
                    format!("{what} valueReference {} is no variable", u.value_reference),
                );
                continue;
            };
            let name = Some(v.common().name);
            if !listed.insert(u.value_reference) {
                c.report(
                    Rule::Dependencies,
                    FMI3_MODEL_STRUCTURE,
                    name,
                    format!("listed more than once as {what}"),
                );
            }
            let not_one = match what {
                "Output" => (!outputs.contains(&u.value_reference)).then_some(Rule::Outputs),
                // Clocked variables the FMU wishes to initialise may be listed too.
                "InitialUnknown" => (!initial_unknowns.contains(&u.value_reference)
                    && !v.common().clocked)
                    .then_some(Rule::InitialUnknowns),
                _ => None,
            };
            if let Some(rule) = not_one {
                c.report(
                    rule,
                    FMI3_MODEL_STRUCTURE,
                    name,
                    format!("listed as {what} but is not one"),
                );
            }
            if let (Some(d), Some(k)) = (&u.dependencies, &u.dependencies_kind)
                && d.len() != k.len()
            {
                c.report(
                    Rule::Dependencies,
                    FMI3_MODEL_STRUCTURE,
                    name,
                    format!(
                        "{what}: {} dependencies but {} dependenciesKind",
                        d.len(),
                        k.len()
                    ),
                );
            }
            if u.dependencies.is_none() && u.dependencies_kind.is_some() {
                c.report(
                    Rule::Dependencies,
                    FMI3_MODEL_STRUCTURE,
                    name,
                    format!("{what}: dependenciesKind without dependencies"),
                );
            }
            for d in u.dependencies.iter().flatten() {
                let Some(k) = by_vr.get(d) else {
                    c.report(
                        Rule::Dependencies,
                        FMI3_MODEL_STRUCTURE,
                        name,
                        format!("{what}: depends on valueReference {d}, which is no variable"),
                    );
                    continue;
                };
                let known = if what == "InitialUnknown" {
                    known_at_initialisation(k)
                } else {
                    known_when_stepping(k, states.contains(d))
                };
                let kc = k.common();
                match known {
                    Known::Yes => {}
                    Known::Arguably(why) => c.warn(
                        Rule::Dependencies,
                        FMI3_MODEL_STRUCTURE,
                        name,
                        format!(
                            "{what}: depends on \"{}\" (causality {}, variability {}): {why}",
                            kc.name, kc.causality, kc.variability
                        ),
                    ),
                    Known::No(knowns) => c.report(
                        Rule::Dependencies,
                        FMI3_MODEL_STRUCTURE,
                        name,
                        format!(
                            "{what}: depends on \"{}\" (causality {}, variability {}, initial {}), \
                             which is not a known ({knowns})",
                            kc.name,
                            kc.causality,
                            kc.variability,
                            k.initial().map_or("(none)", Initial::as_str)
                        ),
                    ),
                }
            }
        }
        let (expected, rule) = match what {
            "Output" => (&outputs, Rule::Outputs),
            "InitialUnknown" => (&initial_unknowns, Rule::InitialUnknowns),
            _ => continue,
        };
        for missing in expected.difference(&listed) {
            c.report(
                rule,
                FMI3_MODEL_STRUCTURE,
                Some(by_vr[missing].common().name),
                format!("missing from ModelStructure's {what} list"),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small valid description with every type shoal writes, arrays and a String array.
    fn sample() -> ModelDescription {
        let x = Float64 {
            name: "agent.x".into(),
            value_reference: 0,
            causality: Some(Causality::Input),
            declared_type: Some("m".into()),
            start: Some(vec![0.0]),
            min: Some(vec![f64::NEG_INFINITY]),
            dimensions: vec![
                Dimension {
                    start: Some(2),
                    value_reference: None,
                },
                Dimension {
                    start: Some(3),
                    value_reference: None,
                },
            ],
            ..Default::default()
        };
        let y = Float64 {
            name: "agent.y".into(),
            value_reference: 6,
            causality: Some(Causality::Output),
            initial: Some(Initial::Calculated),
            dimensions: vec![Dimension {
                start: Some(2),
                value_reference: None,
            }],
            ..Default::default()
        };
        ModelDescription {
            fmi_version: "3.0".into(),
            model_name: "m".into(),
            instantiation_token: "{t}".into(),
            description: None,
            author: None,
            version: None,
            copyright: None,
            license: None,
            generation_tool: None,
            generation_date_and_time: None,
            variable_naming_convention: Some(NamingConvention::Structured),
            model_exchange: None,
            co_simulation: Some(CoSimulation {
                model_identifier: "m".into(),
                ..Default::default()
            }),
            scheduled_execution: None,
            unit_definitions: Some(UnitDefinitions {
                units: vec![Unit {
                    name: "m".into(),
                    base_unit: None,
                    display_units: vec![],
                }],
            }),
            type_definitions: Some(TypeDefinitions {
                types: vec![
                    TypeDefinition::Float64Type(Float64Type {
                        name: "m".into(),
                        unit: Some("m".into()),
                        ..Default::default()
                    }),
                    TypeDefinition::EnumerationType(EnumerationType {
                        name: "E".into(),
                        items: vec![
                            Item {
                                name: "a".into(),
                                value: 1,
                                description: None,
                            },
                            Item {
                                name: "b".into(),
                                value: 2,
                                description: None,
                            },
                        ],
                        ..Default::default()
                    }),
                ],
            }),
            log_categories: None,
            default_experiment: None,
            model_variables: ModelVariables {
                variables: vec![
                    Variable::Float64(Float64 {
                        name: "time".into(),
                        value_reference: 20,
                        causality: Some(Causality::Independent),
                        ..Default::default()
                    }),
                    Variable::Float64(x),
                    Variable::Float64(y),
                    Variable::Int32(Int32 {
                        name: "n".into(),
                        value_reference: 8,
                        causality: Some(Causality::Parameter),
                        variability: Some(Variability::Fixed),
                        start: Some(vec![3]),
                        min: Some(vec![1]),
                        ..Default::default()
                    }),
                    Variable::Boolean(Boolean {
                        name: "on".into(),
                        value_reference: 9,
                        causality: Some(Causality::Parameter),
                        variability: Some(Variability::Fixed),
                        start: Some(vec![true, false]),
                        dimensions: vec![Dimension {
                            start: Some(2),
                            value_reference: None,
                        }],
                        ..Default::default()
                    }),
                    Variable::String(StringVariable {
                        name: "label".into(),
                        value_reference: 11,
                        causality: Some(Causality::Parameter),
                        variability: Some(Variability::Fixed),
                        start: vec![
                            StringStart { value: "p".into() },
                            StringStart {
                                value: "q r".into(),
                            },
                        ],
                        dimensions: vec![Dimension {
                            start: Some(2),
                            value_reference: None,
                        }],
                        ..Default::default()
                    }),
                    Variable::Enumeration(Enumeration {
                        name: "mode".into(),
                        value_reference: 13,
                        causality: Some(Causality::Parameter),
                        variability: Some(Variability::Fixed),
                        declared_type: Some("E".into()),
                        start: Some(vec![2]),
                        ..Default::default()
                    }),
                ],
            },
            model_structure: ModelStructure {
                outputs: vec![Unknown {
                    value_reference: 6,
                    dependencies: Some(vec![0]),
                    dependencies_kind: None,
                }],
                initial_unknowns: vec![Unknown {
                    value_reference: 6,
                    dependencies: None,
                    dependencies_kind: None,
                }],
                ..Default::default()
            },
        }
    }

    fn rules(md: &ModelDescription) -> Vec<Rule> {
        validate(md).iter().map(|p| p.rule).collect()
    }

    fn variable<'a>(md: &'a mut ModelDescription, name: &str) -> &'a mut Variable {
        md.model_variables
            .variables
            .iter_mut()
            .find(|v| v.common().name == name)
            .unwrap()
    }

    #[test]
    fn the_sample_is_valid_and_round_trips() {
        let md = sample();
        assert_eq!(validate(&md), vec![]);
        let xml = md.to_xml().unwrap();
        assert!(xml.contains(r#"min="-INF""#), "{xml}");
        assert!(xml.contains(r#"start="true false""#), "{xml}");
        assert!(xml.contains(r#"<Start value="q r"/>"#), "{xml}");
        assert_eq!(ModelDescription::from_xml(&xml).unwrap(), md);
        assert_eq!(fmi_version(&xml).as_deref(), Some("3.0"));
    }

    #[test]
    fn each_broken_rule_is_found() {
        let mut md = sample();
        if let Variable::Int32(n) = variable(&mut md, "n") {
            n.value_reference = 6;
        }
        assert!(rules(&md).contains(&Rule::UniqueValueReference));

        let mut md = sample();
        if let Variable::Float64(x) = variable(&mut md, "agent.x") {
            x.start = Some(vec![1.0; 5]);
        }
        assert_eq!(rules(&md), vec![Rule::Dimensions]);

        let mut md = sample();
        md.model_structure.outputs.clear();
        assert_eq!(rules(&md), vec![Rule::Outputs]);

        let mut md = sample();
        md.model_structure.outputs[0].dependencies = Some(vec![6]);
        assert_eq!(rules(&md), vec![Rule::Dependencies]);

        let mut md = sample();
        if let Variable::Enumeration(e) = variable(&mut md, "mode") {
            e.start = Some(vec![3]);
        }
        assert_eq!(rules(&md), vec![Rule::Range]);

        let mut md = sample();
        if let Some(TypeDefinition::Float64Type(t)) =
            md.type_definitions.as_mut().unwrap().types.first_mut()
        {
            t.unit = Some("s".into());
        }
        assert_eq!(rules(&md), vec![Rule::UnitDefined]);

        let mut md = sample();
        md.model_variables.variables.remove(0);
        assert_eq!(rules(&md), vec![Rule::Independent]);

        let mut md = sample();
        if let Variable::Float64(y) = variable(&mut md, "agent.y") {
            y.start = Some(vec![0.0]);
        }
        assert_eq!(rules(&md), vec![Rule::StartForbidden]);

        let mut md = sample();
        if let Variable::Float64(x) = variable(&mut md, "agent.x") {
            x.declared_type = Some("E".into());
        }
        assert_eq!(rules(&md), vec![Rule::DeclaredType]);

        let mut md = sample();
        if let Variable::Int32(n) = variable(&mut md, "n") {
            n.start = Some(vec![0]);
        }
        assert_eq!(rules(&md), vec![Rule::Range]);

        let mut md = sample();
        md.model_structure.initial_unknowns.clear();
        assert_eq!(rules(&md), vec![Rule::InitialUnknowns]);

        let mut md = sample();
        if let Variable::Float64(x) = variable(&mut md, "agent.x") {
            x.name = "agent x".into();
        }
        assert_eq!(rules(&md), vec![Rule::StructuredName]);
    }
}
