//! The FMI 3.0 rules on the descriptions of the c-ref test FMUs (tests/fixtures/c-ref, which
//! the Python tests build and run): valid as written, with every FMI 3.0 variable type, states
//! and their derivatives, exact outputs and parameters among dependencies, and an array sized
//! by a structural parameter; each edit that breaks a rule is found, as a problem where the
//! standard states the rule and as a warning where it does not, citing its section.

use model_description::fmi3::{ModelDescription, Variable};
use model_description::{Problem, Rule, Severity, validate3};

const FALL: &str = include_str!("../../tests/fixtures/c-ref/fall3.xml");
const FEEDTHROUGH: &str = include_str!("../../tests/fixtures/c-ref/feedthrough3.xml");

fn read(xml: &str) -> ModelDescription {
    ModelDescription::from_xml(xml).unwrap_or_else(|e| panic!("{e}\n{xml}"))
}

/// `xml` with `from` (which must occur) replaced by `to`.
#[track_caller]
fn edit(xml: &str, from: &str, to: &str) -> String {
    assert!(xml.contains(from), "{from:?} is not in the description");
    xml.replacen(from, to, 1)
}

/// Every finding names its rule and cites its FMI 3.0 section, at the end of its line.
#[track_caller]
fn cited(found: &[Problem]) {
    for p in found {
        let text = p.to_string();
        assert!(text.contains(&format!("[{:?}]", p.rule)), "{text}: no rule");
        assert!(
            p.section.starts_with("FMI 3.0 §") && text.ends_with(&format!("({})", p.section)),
            "{text}: no FMI 3.0 section"
        );
        if let Some(v) = &p.variable {
            assert!(text.contains(&format!("\"{v}\"")), "{text}: no variable");
        }
    }
}

/// Asserts that the description `xml` has exactly one finding, of `severity` and `rule` on
/// `variable`, and returns it.
#[track_caller]
fn only(xml: &str, severity: Severity, rule: Rule, variable: Option<&str>) -> Problem {
    let found = validate3(&read(xml));
    cited(&found);
    match found.as_slice() {
        [p] if p.severity == severity && p.rule == rule && p.variable.as_deref() == variable => {
            p.clone()
        }
        _ => panic!("expected one {severity:?} {rule:?} on {variable:?}, got {found:#?}"),
    }
}

#[test]
fn the_fixtures_are_valid() {
    for xml in [FALL, FEEDTHROUGH] {
        let md = read(xml);
        assert_eq!(validate3(&md), vec![], "{}", md.model_name);
    }
}

#[test]
fn every_variable_type_is_read() {
    let md = read(FEEDTHROUGH);
    let types: Vec<&str> = md
        .model_variables
        .variables
        .iter()
        .map(Variable::type_name)
        .collect();
    for t in [
        "Float32",
        "Float64",
        "Int8",
        "UInt8",
        "Int16",
        "UInt16",
        "Int32",
        "UInt32",
        "Int64",
        "UInt64",
        "Boolean",
        "String",
        "Binary",
        "Enumeration",
    ] {
        assert!(types.contains(&t), "{t} not read: {types:?}");
    }
    // The array's size is the structural parameter n's start.
    let array = md.variable(33).unwrap();
    assert_eq!(array.element_count(), None);
    assert_eq!(md.element_count(array), Some(3));
    match md.variable(32).unwrap() {
        Variable::Float64(u) => assert_eq!(u.start.as_deref(), Some(&[1.0, 2.0, 3.0][..])),
        other => panic!("{other:?}"),
    }
    match md.variable(27).unwrap() {
        Variable::Binary(b) => {
            assert_eq!(b.max_size, Some(16));
            assert_eq!(b.start[0].value, "00ff10a5");
        }
        other => panic!("{other:?}"),
    }
    // A clock reads too (the fixtures have none: they run without Event Mode).
    let clock = edit(
        FEEDTHROUGH,
        "</ModelVariables>",
        r#"<Clock name="tick" valueReference="40" causality="input" intervalVariability="triggered"/></ModelVariables>"#,
    );
    let md = read(&clock);
    assert!(matches!(md.variable(40), Some(Variable::Clock(_))));
    assert_eq!(validate3(&md), vec![]);
}

/// FMI 3.0 §2.4.8: state derivatives (and states) with initial approx or calculated are
/// InitialUnknowns; exact ones are knowns of the others at initialisation.
#[test]
fn state_derivatives_are_initial_unknowns_and_exact_states_are_knowns() {
    let p = only(
        &edit(
            FALL,
            r#"<InitialUnknown valueReference="4" dependencies="5"/>"#,
            "",
        ),
        Severity::Problem,
        Rule::InitialUnknowns,
        Some("der(v)"),
    );
    assert_eq!(p.section, "FMI 3.0 §2.4.8");
    only(
        &edit(
            FALL,
            r#"<InitialUnknown valueReference="2" dependencies="3"/>"#,
            r#"<InitialUnknown valueReference="1" dependencies=""/><InitialUnknown valueReference="2" dependencies="3"/>"#,
        ),
        Severity::Problem,
        Rule::InitialUnknowns,
        Some("h"),
    );
    // der(h) is calculated: no known of e at initialisation.
    only(
        &edit(
            FALL,
            r#"<InitialUnknown valueReference="6" dependencies="1 3 5"/>"#,
            r#"<InitialUnknown valueReference="6" dependencies="1 2 5"/>"#,
        ),
        Severity::Problem,
        Rule::Dependencies,
        Some("e"),
    );
    // A state with initial="approx" is an InitialUnknown, and a known of no other.
    let approx = edit(
        FALL,
        r#"initial="exact" declaredType="Velocity" start="0""#,
        r#"initial="approx" declaredType="Velocity" start="0""#,
    );
    let found = validate3(&read(&approx));
    cited(&found);
    assert!(
        found.iter().any(|p| p.rule == Rule::InitialUnknowns
            && p.variable.as_deref() == Some("v")
            && !p.is_warning()),
        "{found:#?}"
    );
    assert!(
        found.iter().any(|p| p.rule == Rule::Dependencies
            && p.variable.as_deref() == Some("der(h)")
            && p.is_warning()),
        "{found:#?}"
    );
}

/// FMI 3.0 §2.4.8: the knowns of outputs and state derivatives are inputs, states, parameters
/// and time; a continuous variable that is none of them is not one, a discrete one may be a
/// discrete-time state (a warning).
#[test]
fn knowns_of_outputs_and_derivatives() {
    only(
        &edit(
            FALL,
            r#"<Output valueReference="6" dependencies="1 3 5" dependenciesKind="fixed dependent dependent"/>"#,
            r#"<Output valueReference="6" dependencies="2"/>"#,
        ),
        Severity::Problem,
        Rule::Dependencies,
        Some("e"),
    );
    let discrete = edit(
        FEEDTHROUGH,
        r#"<Output valueReference="8" dependencies="7"/>"#,
        r#"<Output valueReference="8" dependencies="10"/>"#,
    );
    only(
        &discrete,
        Severity::Warning,
        Rule::Dependencies,
        Some("int8_out"),
    );
}

#[test]
fn variability_and_initial_defaults() {
    // g has no variability: a parameter's default is fixed (the fixture is valid), so
    // continuous is a problem only when it is written (and g, without an initial then, is no
    // known of anything at initialisation).
    let found = validate3(&read(&edit(
        FALL,
        r#"causality="parameter""#,
        r#"causality="parameter" variability="continuous""#,
    )));
    cited(&found);
    assert!(
        found.iter().any(|p| p.rule == Rule::CausalityVariability
            && p.variable.as_deref() == Some("g")
            && !p.is_warning()),
        "{found:#?}"
    );
    only(
        &edit(
            FEEDTHROUGH,
            r#"name="int8_in" valueReference="7" causality="input""#,
            r#"name="int8_in" valueReference="7" causality="input" variability="continuous""#,
        ),
        Severity::Problem,
        Rule::ContinuousNonReal,
        Some("int8_in"),
    );
    // An input's initial is "exact" (its start is its value until set), never "calculated".
    let found = validate3(&read(&edit(
        FEEDTHROUGH,
        r#"initial="exact" start="1.5""#,
        r#"initial="calculated""#,
    )));
    cited(&found);
    let rules: Vec<Rule> = found.iter().map(|p| p.rule).collect();
    assert_eq!(
        rules,
        [Rule::CausalityVariability, Rule::StartRequired],
        "{found:#?}"
    );
}

/// FMI 3.0 §2.4.7.2: sizes are positive, one of start and valueReference, a structural
/// parameter or constant of type UInt64; start lists have one value or one per element.
#[test]
fn dimensions_and_structural_parameters() {
    for (from, to) in [
        (r#"start="3" min="1""#, r#"start="0" min="0""#),
        (
            r#"<Float64 name="array_in" valueReference="32" causality="input" start="1 2 3">"#,
            r#"<Float64 name="array_in" valueReference="32" causality="input" start="1 2">"#,
        ),
        (
            r#"<Dimension valueReference="31"/>"#,
            r#"<Dimension valueReference="5"/>"#,
        ),
        (
            r#"<Dimension valueReference="31"/>"#,
            r#"<Dimension valueReference="31" start="3"/>"#,
        ),
    ] {
        let found = validate3(&read(&edit(FEEDTHROUGH, from, to)));
        cited(&found);
        assert!(
            found
                .iter()
                .any(|p| p.rule == Rule::Dimensions && !p.is_warning()),
            "{to}: {found:#?}"
        );
    }
    only(
        &edit(
            FEEDTHROUGH,
            r#"start="3" min="1" max="3"/>"#,
            r#"start="3" min="1" max="3"><Dimension start="1"/></UInt64>"#,
        ),
        Severity::Problem,
        Rule::Dimensions,
        Some("n"),
    );
}

#[test]
fn types_units_binaries_and_clocks() {
    only(
        &edit(
            FEEDTHROUGH,
            r#"<Start value="00ff10a5"/>"#,
            r#"<Start value="0ff"/>"#,
        ),
        Severity::Problem,
        Rule::Range,
        Some("binary_in"),
    );
    only(
        &edit(FEEDTHROUGH, r#"start="-300""#, r#"start="-3000""#),
        Severity::Problem,
        Rule::Range,
        Some("int16_in"),
    );
    only(
        &edit(
            FALL,
            r#"name="e" valueReference="6" causality="output""#,
            r#"name="e" valueReference="6" causality="output" unit="kJ""#,
        ),
        Severity::Problem,
        Rule::UnitDefined,
        Some("e"),
    );
    only(
        &edit(
            FEEDTHROUGH,
            r#"declaredType="Count" start="-300""#,
            r#"declaredType="Ratio" start="-300""#,
        ),
        Severity::Problem,
        Rule::DeclaredType,
        Some("int16_in"),
    );
    let clock = |attributes: &str| {
        edit(
            FEEDTHROUGH,
            "</ModelVariables>",
            &format!(r#"<Clock name="tick" valueReference="40" {attributes}/></ModelVariables>"#),
        )
    };
    only(
        &clock(r#"causality="input" intervalVariability="triggered" initial="exact""#),
        Severity::Problem,
        Rule::CausalityVariability,
        Some("tick"),
    );
    only(
        &clock(r#"causality="parameter" intervalVariability="triggered""#),
        Severity::Problem,
        Rule::CausalityVariability,
        Some("tick"),
    );
    only(
        &clock(r#"causality="input""#),
        Severity::Problem,
        Rule::DeclaredType,
        Some("tick"),
    );
}

/// What the standard does not state is a warning: the default experiment's values, an empty
/// instantiation token, a NaN start.
#[test]
fn what_the_standard_does_not_state_is_a_warning() {
    only(
        &edit(FALL, r#"stopTime="1""#, r#"stopTime="0""#),
        Severity::Warning,
        Rule::DefaultExperiment,
        None,
    );
    only(
        &edit(
            FALL,
            r#"instantiationToken="{4f1d6c2a-93b7-4e0a-8d55-2c7e1b9a0f36}""#,
            r#"instantiationToken="""#,
        ),
        Severity::Warning,
        Rule::Header,
        None,
    );
    only(
        &edit(
            FEEDTHROUGH,
            r#"initial="exact" start="1.5""#,
            r#"initial="exact" start="NaN""#,
        ),
        Severity::Warning,
        Rule::Range,
        Some("float64_in"),
    );
}
