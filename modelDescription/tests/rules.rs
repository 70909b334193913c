//! Every rule of `validate`, each with a model description that breaks it (and only it, where
//! the rule allows): the problem must name the rule and the variable.

use model_description::*;

/// A small valid CS model: a parameter, an input, an output that depends on it, a state.
fn valid() -> ModelDescription {
    ModelDescription::from_xml(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="m" guid="{0}" variableNamingConvention="structured">
  <CoSimulation modelIdentifier="m"/>
  <UnitDefinitions><Unit name="m"><BaseUnit m="1"/><DisplayUnit name="mm" factor="1000"/></Unit></UnitDefinitions>
  <TypeDefinitions>
    <SimpleType name="Kind"><Enumeration><Item name="a" value="1"/><Item name="b" value="2"/></Enumeration></SimpleType>
  </TypeDefinitions>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.1"/>
  <ModelVariables>
    <ScalarVariable name="k" valueReference="0" causality="parameter" variability="fixed"><Real start="1" min="0" max="2" unit="m"/></ScalarVariable>
    <ScalarVariable name="u[1]" valueReference="1" causality="input"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="y[1]" valueReference="2" causality="output"><Real unit="m" displayUnit="mm"/></ScalarVariable>
    <ScalarVariable name="x" valueReference="3" causality="output" initial="exact"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="der(x)" valueReference="4"><Real derivative="4"/></ScalarVariable>
    <ScalarVariable name="kind" valueReference="0" causality="parameter" variability="fixed"><Enumeration declaredType="Kind" start="1"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="3" dependencies="2"/><Unknown index="4" dependencies=""/></Outputs>
    <Derivatives><Unknown index="5" dependencies="4"/></Derivatives>
    <InitialUnknowns><Unknown index="3" dependencies="2"/><Unknown index="5" dependencies="4"/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>"#,
    )
    .unwrap()
}

fn var<'a>(md: &'a mut ModelDescription, name: &str) -> &'a mut ScalarVariable {
    md.model_variables
        .variables
        .iter_mut()
        .find(|v| v.name == name)
        .unwrap()
}

fn real<'a>(md: &'a mut ModelDescription, name: &str) -> &'a mut RealVariable {
    match &mut var(md, name).kind {
        VariableKind::Real(r) => r,
        _ => panic!("{name} is not Real"),
    }
}

/// Asserts that `md` breaks `rule`, naming `variable` (when given): a problem.
#[track_caller]
fn breaks(md: &ModelDescription, rule: Rule, variable: Option<&str>) {
    finds(md, Severity::Problem, rule, variable);
}

/// Asserts that `md` draws a warning of `rule` on `variable`, and no problem at all.
#[track_caller]
fn warns(md: &ModelDescription, rule: Rule, variable: Option<&str>) {
    finds(md, Severity::Warning, rule, variable);
    let problems: Vec<_> = validate(md)
        .into_iter()
        .filter(|p| !p.is_warning())
        .collect();
    assert!(problems.is_empty(), "a warning only, got {problems:#?}");
}

/// Asserts that `md` has a finding of `severity` and `rule` on `variable`, and that every
/// finding names its rule, its variable and the section of FMI 2.0 it cites.
#[track_caller]
fn finds(md: &ModelDescription, severity: Severity, rule: Rule, variable: Option<&str>) {
    let problems = validate(md);
    assert!(
        problems.iter().any(|p| p.rule == rule
            && p.severity == severity
            && (variable.is_none() || p.variable.as_deref() == variable)),
        "expected a {severity:?} {rule:?} on {variable:?}, got {problems:#?}"
    );
    for p in &problems {
        let text = p.to_string();
        assert!(
            text.contains(&format!("{:?}", p.rule)),
            "{text} does not name its rule"
        );
        if let Some(v) = &p.variable {
            assert!(
                text.contains(v.as_str()),
                "{text} does not name its variable"
            );
        }
        assert!(
            p.section.starts_with("FMI 2.0 §") && text.ends_with(&format!("({})", p.section)),
            "{text} does not cite its FMI 2.0 section"
        );
    }
}

#[test]
fn the_base_example_is_valid() {
    assert_eq!(validate(&valid()), vec![]);
}

#[test]
fn fmi_version_and_header() {
    let mut md = valid();
    md.fmi_version = "3.0".into();
    breaks(&md, Rule::FmiVersion, None);
    let mut md = valid();
    md.guid = " ".into();
    warns(&md, Rule::Header, None);
    let mut md = valid();
    md.co_simulation = None;
    breaks(&md, Rule::Header, None);
    let mut md = valid();
    md.co_simulation.as_mut().unwrap().model_identifier = "my model".into();
    breaks(&md, Rule::Header, None);
}

#[test]
fn unique_names_and_value_references() {
    let mut md = valid();
    var(&mut md, "x").name = "k".into();
    breaks(&md, Rule::UniqueName, Some("k"));
    let mut md = valid();
    var(&mut md, "x").value_reference = 1;
    breaks(&md, Rule::UniqueValueReference, Some("x"));
    // Real and Enumeration have separate value-reference spaces: "kind" shares 0 with "k".
    assert!(validate(&valid()).is_empty());
}

#[test]
fn structured_names() {
    let mut md = valid();
    var(&mut md, "x").name = "x[".into();
    breaks(&md, Rule::StructuredName, Some("x["));
    md.variable_naming_convention = Some(NamingConvention::Flat);
    assert!(validate(&md).iter().all(|p| p.rule != Rule::StructuredName));
    var(&mut md, "x[").name = "x\ty".into();
    breaks(&md, Rule::StructuredName, Some("x\ty"));
}

#[test]
fn continuous_only_for_real() {
    let mut md = valid();
    var(&mut md, "kind").variability = Some(Variability::Continuous);
    breaks(&md, Rule::ContinuousNonReal, Some("kind"));
}

#[test]
fn causality_variability_initial() {
    let mut md = valid();
    var(&mut md, "k").variability = Some(Variability::Continuous);
    breaks(&md, Rule::CausalityVariability, Some("k"));
    let mut md = valid();
    var(&mut md, "u[1]").initial = Some(Initial::Exact);
    breaks(&md, Rule::CausalityVariability, Some("u[1]"));
    let mut md = valid();
    var(&mut md, "k").initial = Some(Initial::Calculated);
    breaks(&md, Rule::CausalityVariability, Some("k"));
    let mut md = valid();
    var(&mut md, "u[1]").variability = Some(Variability::Fixed);
    breaks(&md, Rule::CausalityVariability, Some("u[1]"));
}

#[test]
fn start_required_and_forbidden() {
    let mut md = valid();
    real(&mut md, "u[1]").start = None;
    breaks(&md, Rule::StartRequired, Some("u[1]"));
    let mut md = valid();
    real(&mut md, "k").start = None;
    breaks(&md, Rule::StartRequired, Some("k"));
    let mut md = valid();
    real(&mut md, "y[1]").start = Some(1.0);
    breaks(&md, Rule::StartForbidden, Some("y[1]"));
}

#[test]
fn units_defined() {
    let mut md = valid();
    real(&mut md, "k").unit = Some("furlong".into());
    breaks(&md, Rule::UnitDefined, Some("k"));
    // A display unit its unit does not list "is ignored" (FMI 2.0 §2.2.3): allowed.
    let mut md = valid();
    real(&mut md, "y[1]").display_unit = Some("km".into());
    warns(&md, Rule::UnitDefined, Some("y[1]"));
    let mut md = valid();
    real(&mut md, "x").display_unit = Some("mm".into());
    breaks(&md, Rule::UnitDefined, Some("x"));
}

#[test]
fn declared_types() {
    let mut md = valid();
    if let VariableKind::Enumeration(e) = &mut var(&mut md, "kind").kind {
        e.declared_type = "Colour".into();
    }
    breaks(&md, Rule::DeclaredType, Some("kind"));
    let mut md = valid();
    real(&mut md, "k").declared_type = Some("Kind".into());
    breaks(&md, Rule::DeclaredType, Some("k"));
}

#[test]
fn ranges() {
    let mut md = valid();
    real(&mut md, "k").start = Some(3.0);
    breaks(&md, Rule::Range, Some("k"));
    let mut md = valid();
    real(&mut md, "k").min = Some(5.0);
    breaks(&md, Rule::Range, Some("k"));
    let mut md = valid();
    if let VariableKind::Enumeration(e) = &mut var(&mut md, "kind").kind {
        e.start = Some(7);
    }
    breaks(&md, Rule::Range, Some("kind"));
    let mut md = valid();
    real(&mut md, "k").nominal = Some(0.0);
    warns(&md, Rule::Range, Some("k"));
}

#[test]
fn outputs_exact() {
    let mut md = valid();
    md.model_structure.outputs.as_mut().unwrap().unknowns.pop();
    breaks(&md, Rule::Outputs, Some("x"));
    let mut md = valid();
    md.model_structure
        .outputs
        .as_mut()
        .unwrap()
        .unknowns
        .push(Unknown {
            index: 1,
            dependencies: Some(vec![]),
            dependencies_kind: None,
        });
    breaks(&md, Rule::Outputs, Some("k"));
}

#[test]
fn derivatives_need_the_attribute() {
    let mut md = valid();
    md.model_structure.derivatives.as_mut().unwrap().unknowns[0].index = 4;
    breaks(&md, Rule::Derivatives, Some("x"));
}

#[test]
fn initial_unknowns_exact() {
    let mut md = valid();
    md.model_structure
        .initial_unknowns
        .as_mut()
        .unwrap()
        .unknowns
        .remove(0);
    breaks(&md, Rule::InitialUnknowns, Some("y[1]"));
    let mut md = valid();
    md.model_structure
        .initial_unknowns
        .as_mut()
        .unwrap()
        .unknowns
        .push(Unknown {
            index: 4,
            dependencies: None,
            dependencies_kind: None,
        });
    breaks(&md, Rule::InitialUnknowns, Some("x"));
    let mut md = valid();
    md.model_structure
        .initial_unknowns
        .as_mut()
        .unwrap()
        .unknowns
        .reverse();
    breaks(&md, Rule::InitialUnknowns, None);
}

#[test]
fn dependencies_exist_and_are_knowns() {
    let mut md = valid();
    md.model_structure.outputs.as_mut().unwrap().unknowns[0].dependencies = Some(vec![99]);
    breaks(&md, Rule::Dependencies, Some("y[1]"));
    let mut md = valid();
    md.model_structure.outputs.as_mut().unwrap().unknowns[0].index = 42;
    breaks(&md, Rule::Dependencies, None);
    let mut md = valid();
    // "k" is a parameter: not a known of an output by the letter of FMI 2.0 §2.2.8, one by
    // FMI 3.0 §2.4.8: a warning.
    md.model_structure.outputs.as_mut().unwrap().unknowns[0].dependencies = Some(vec![1]);
    warns(&md, Rule::Dependencies, Some("y[1]"));
    let mut md = valid();
    // "y[1]" (index 3) is a calculated output, no known of another output.
    md.model_structure.outputs.as_mut().unwrap().unknowns[1].dependencies = Some(vec![3]);
    breaks(&md, Rule::Dependencies, Some("x"));
    let mut md = valid();
    md.model_structure.outputs.as_mut().unwrap().unknowns[0].dependencies_kind =
        Some(vec!["fixed".into(), "tunable".into()]);
    breaks(&md, Rule::Dependencies, Some("y[1]"));
}

#[test]
fn no_empty_elements() {
    let mut md = valid();
    md.model_structure.derivatives = Some(Unknowns::default());
    breaks(&md, Rule::EmptyElement, None);
    let mut md = valid();
    md.log_categories = Some(LogCategories::default());
    breaks(&md, Rule::EmptyElement, None);
    // An empty element is also what a reader of the XML sees.
    let mut md = valid();
    md.model_structure.initial_unknowns = Some(Unknowns::default());
    let reread = ModelDescription::from_xml(&md.to_xml().unwrap()).unwrap();
    breaks(&reread, Rule::EmptyElement, None);
}

#[test]
fn default_experiment() {
    // FMI 2.0 §2.2.5 states no rule on the values ("a tool may ignore this information").
    let mut md = valid();
    md.default_experiment.as_mut().unwrap().stop_time = Some(0.0);
    warns(&md, Rule::DefaultExperiment, None);
    let mut md = valid();
    md.default_experiment.as_mut().unwrap().step_size = Some(-1.0);
    warns(&md, Rule::DefaultExperiment, None);
}

#[test]
fn one_independent_real() {
    let mut md = valid();
    for name in ["k", "u[1]"] {
        let v = var(&mut md, name);
        v.causality = Some(Causality::Independent);
        v.variability = Some(Variability::Continuous);
        if let VariableKind::Real(r) = &mut v.kind {
            r.start = None;
        }
    }
    breaks(&md, Rule::Independent, None);
}

/// Problems come in variable order, the same in every call (issue 13: `shoal check` printed
/// them in a different order from run to run, from hash-set iteration).
#[test]
fn problems_come_in_variable_order_every_time() {
    let mut md = valid();
    md.model_structure
        .outputs
        .as_mut()
        .unwrap()
        .unknowns
        .clear();
    md.model_structure
        .initial_unknowns
        .as_mut()
        .unwrap()
        .unknowns
        .clear();
    let first: Vec<String> = validate(&md).iter().map(ToString::to_string).collect();
    let named: Vec<String> = validate(&md)
        .into_iter()
        .filter(|p| p.rule == Rule::Outputs)
        .filter_map(|p| p.variable)
        .collect();
    assert_eq!(named, ["y[1]", "x"], "Outputs problems in index order");
    for _ in 0..32 {
        let again: Vec<String> = validate(&md).iter().map(ToString::to_string).collect();
        assert_eq!(again, first);
    }
}

/// The FMI 2.0 falling ball of the c-ref fixtures (as the Python tests build and run it): its
/// Derivatives and Outputs name the parameter g, a known by FMI 3.0 §2.4.8 and not by the
/// letter of FMI 2.0 §2.2.8: two warnings, no problem.
#[test]
fn parameters_among_dependencies_are_a_warning() {
    let md =
        ModelDescription::from_xml(include_str!("../../tests/fixtures/c-ref/fall2.xml")).unwrap();
    let found = validate(&md);
    let warned: Vec<(Rule, Option<&str>, &str)> = found
        .iter()
        .map(|p| {
            assert!(p.is_warning(), "{p}");
            (p.rule, p.variable.as_deref(), p.section)
        })
        .collect();
    assert_eq!(
        warned,
        [
            (Rule::Dependencies, Some("e"), "FMI 2.0 §2.2.8"),
            (Rule::Dependencies, Some("der(v)"), "FMI 2.0 §2.2.8")
        ],
        "{found:#?}"
    );
    warns(&md, Rule::Dependencies, Some("der(v)"));
}

/// FMI 2.0 §2.2.7: variables of one base type may share a value reference (aliases) when at
/// most one of them that is not a constant has a start, and constants alias only constants.
#[test]
fn aliases() {
    // y[1] (calculated) shares x's Real reference 3: a legal alias, a warning.
    let mut md = valid();
    var(&mut md, "y[1]").value_reference = 3;
    warns(&md, Rule::UniqueValueReference, Some("x"));
    // x and u[1] both have a start.
    let mut md = valid();
    var(&mut md, "x").value_reference = 1;
    breaks(&md, Rule::UniqueValueReference, Some("x"));
    // A constant aliased to a variable.
    let mut md = valid();
    let y = var(&mut md, "x");
    y.variability = Some(Variability::Constant);
    y.value_reference = 2;
    breaks(&md, Rule::UniqueValueReference, Some("x"));
}
