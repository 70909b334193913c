//! Reading and writing are inverse: a public example read, written and read again is unchanged,
//! and all three examples pass `validate`.

use model_description::{ModelDescription, VariableKind, validate};

fn examples() -> Vec<(&'static str, &'static str)> {
    vec![
        ("bouncing_ball", include_str!("data/bouncing_ball.xml")),
        ("dahlquist", include_str!("data/dahlquist.xml")),
        ("feedthrough", include_str!("data/feedthrough.xml")),
    ]
}

#[test]
fn public_examples_round_trip() {
    for (name, xml) in examples() {
        let md = ModelDescription::from_xml(xml).unwrap_or_else(|e| panic!("{name}: {e}"));
        let written = md.to_xml().unwrap();
        let again = ModelDescription::from_xml(&written)
            .unwrap_or_else(|e| panic!("{name}: {e}\n{written}"));
        assert_eq!(md, again, "{name} changed in a write/read round trip");
        assert_eq!(
            written,
            again.to_xml().unwrap(),
            "{name}: writing is not deterministic"
        );
    }
}

#[test]
fn public_examples_are_valid() {
    for (name, xml) in examples() {
        let md = ModelDescription::from_xml(xml).unwrap();
        let problems = validate(&md);
        assert!(problems.is_empty(), "{name}: {problems:#?}");
    }
}

#[test]
fn parsed_content_is_what_the_file_says() {
    let md = ModelDescription::from_xml(include_str!("data/bouncing_ball.xml")).unwrap();
    assert_eq!(md.model_name, "BouncingBall");
    assert_eq!(
        md.co_simulation.as_ref().unwrap().model_identifier,
        "BouncingBall"
    );
    let units = &md.unit_definitions.as_ref().unwrap().units;
    assert_eq!(units[2].name, "m/s2");
    assert_eq!(units[2].base_unit.as_ref().unwrap().s, Some(-2));
    let vars = &md.model_variables.variables;
    assert_eq!(vars.len(), 8);
    let VariableKind::Real(g) = &vars[5].kind else {
        panic!("g is Real")
    };
    assert_eq!(g.start, Some(-9.81));
    assert_eq!(g.declared_type.as_deref(), Some("Acceleration"));
    let ms = &md.model_structure;
    assert_eq!(
        ms.outputs.as_ref().unwrap().unknowns[0].dependencies,
        Some(vec![])
    );
    assert_eq!(
        ms.initial_unknowns.as_ref().unwrap().unknowns[1].dependencies,
        Some(vec![6])
    );
    let fd = ModelDescription::from_xml(include_str!("data/feedthrough.xml")).unwrap();
    let VariableKind::Enumeration(e) = &fd.model_variables.variables[10].kind else {
        panic!()
    };
    assert_eq!((e.declared_type.as_str(), e.start), ("Option", Some(1)));
    let VariableKind::String(s) = &fd.model_variables.variables[9].kind else {
        panic!()
    };
    assert_eq!(s.start.as_deref(), Some("Set me!"));
}

#[test]
fn broken_xml_is_an_error_not_a_panic() {
    for bad in [
        "",
        "<fmiModelDescription>",
        "<a/>",
        "<fmiModelDescription fmiVersion=\"2.0\"/>",
    ] {
        assert!(ModelDescription::from_xml(bad).is_err(), "{bad:?} parsed");
    }
}
