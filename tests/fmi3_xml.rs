//! The FMI 3.0 modelDescription.xml of all three FMUs, against the FMI 3.0 contract
//! (docs of fmu_core::describe3) and against their FMI 2.0 descriptions, which are the
//! independent truth here: every FMI 3.0 array is the FMI 2.0 scalars of its block, in order.

use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;

use fmu_core::md::fmi3 as md3;
use fmu_core::{ExportConfig, Model};
use shoal::export::{ExportOptions, FmiVersion, auv_config, field_config, flock_config};

fn options(agents: usize, dim: usize) -> ExportOptions {
    ExportOptions {
        models: None,
        out: PathBuf::new(),
        agents,
        field_kind: None,
        sources: 2,
        dim,
        starts: BTreeMap::new(),
        binaries: None,
        controller: None,
        fmi: FmiVersion::Fmi3,
    }
}

/// The FMI 2.0 scalars of one FMI 3.0 variable, expanded from the FMI 3.0 side: (value
/// reference, FMI 2.0-style element name, start text) per element.
fn expand(v: &md3::Variable) -> Vec<(u32, Option<String>)> {
    let c = v.common();
    let n = v.element_count().expect("fixed dimensions") as usize;
    let starts: Option<Vec<String>> = match v {
        md3::Variable::Float64(f) => f
            .start
            .as_ref()
            .map(|s| s.iter().map(|x| x.to_string()).collect()),
        md3::Variable::Int32(i) => i
            .start
            .as_ref()
            .map(|s| s.iter().map(|x| x.to_string()).collect()),
        md3::Variable::Enumeration(e) => e
            .start
            .as_ref()
            .map(|s| s.iter().map(|x| x.to_string()).collect()),
        md3::Variable::Boolean(b) => b
            .start
            .as_ref()
            .map(|s| s.iter().map(|x| x.to_string()).collect()),
        md3::Variable::String(s) => {
            (!s.start.is_empty()).then(|| s.start.iter().map(|x| x.value.clone()).collect())
        }
        other => panic!("shoal writes no {} variable", other.type_name()),
    };
    (0..n)
        .map(|j| {
            let start = starts.as_ref().map(|s| {
                assert!(
                    s.len() == 1 || s.len() == n,
                    "{}: {} starts",
                    c.name,
                    s.len()
                );
                s[if s.len() == 1 { 0 } else { j }].clone()
            });
            (c.value_reference + j as u32, start)
        })
        .collect()
}

fn fmi2_start(v: &fmu_core::md::ScalarVariable) -> Option<String> {
    use fmu_core::md::VariableKind as K;
    match &v.kind {
        K::Real(r) => r.start.map(|x| x.to_string()),
        K::Integer(i) => i.start.map(|x| x.to_string()),
        K::Enumeration(e) => e.start.map(|x| x.to_string()),
        K::Boolean(b) => b.start.map(|x| x.to_string()),
        K::String(s) => s.start.clone(),
    }
}

/// Everything this file checks, for one FMU and configuration.
fn check<M: Model>(config: &ExportConfig<M>, what: &str) {
    let (md2, table) = fmu_core::model_description::<M>(config).unwrap();
    let md = fmu_core::describe3::<M>(config, &table).unwrap();
    let problems = fmu_core::md::validate3(&md);
    assert!(problems.is_empty(), "{what}: {problems:#?}");

    // Our writer and reader agree.
    let xml = md.to_xml().unwrap();
    assert_eq!(md3::ModelDescription::from_xml(&xml).unwrap(), md, "{what}");
    assert_eq!(md3::fmi_version(&xml).as_deref(), Some("3.0"));

    // Header: the same token as the FMI 2.0 GUID, the contract's CoSimulation promises.
    assert_eq!(md.instantiation_token, md2.guid, "{what}");
    let cs = md.co_simulation.as_ref().unwrap();
    assert_eq!(cs.model_identifier, M::INFO.identifier);
    assert_eq!(cs.can_get_and_set_fmu_state, Some(true));
    assert_eq!(cs.can_serialize_fmu_state, Some(true));
    assert_eq!(cs.can_handle_variable_communication_step_size, Some(true));
    assert_eq!(cs.has_event_mode, Some(false));
    assert_eq!(cs.provides_intermediate_update, Some(false));

    // One variable per non-empty block plus `time`; names, references and dimensions as the
    // contract says.
    let vars = &md.model_variables.variables;
    let time = vars[0].common();
    assert_eq!(
        (time.name, time.causality, time.value_reference),
        (
            "time",
            fmu_core::md::Causality::Independent,
            table.variable_count()
        )
    );
    let blocks: Vec<_> = table.blocks.iter().filter(|b| !b.is_empty()).collect();
    assert_eq!(vars.len(), blocks.len() + 1, "{what}");
    for (v, b) in vars[1..].iter().zip(&blocks) {
        let c = v.common();
        assert_eq!(c.name, b.pattern.replace("[{}]", ""), "{what}");
        assert!(!c.name.contains('['), "{what}: {}", c.name);
        assert_eq!(c.value_reference, b.first_vr, "{what}: {}", c.name);
        let dims: Vec<u64> = c.dimensions.iter().map(|d| d.start.unwrap()).collect();
        let shape: Vec<u64> = b.shape.iter().map(|&n| n as u64).collect();
        assert_eq!(dims, shape, "{what}: {}", c.name);
        assert_eq!(Some(c.causality), Some(b.causality));
    }

    // Every FMI 3.0 element is the FMI 2.0 scalar of the same reference, with the same start
    // and an FMI 2.0 name of the array's name with indices; together they are all the scalars.
    let scalars: BTreeMap<u32, &fmu_core::md::ScalarVariable> = md2
        .model_variables
        .variables
        .iter()
        .map(|v| (v.value_reference, v))
        .collect();
    let mut covered = BTreeSet::new();
    for v in &vars[1..] {
        let c = v.common();
        for (vr, start) in expand(v) {
            let s = scalars[&vr];
            assert!(covered.insert(vr), "{what}: vr {vr} twice");
            assert_eq!(without_indices(&s.name), c.name, "{what}: vr {vr}");
            assert_eq!(start, fmi2_start(s), "{what}: {} start", s.name);
            assert_eq!(Some(c.causality), s.causality, "{what}: {}", s.name);
            assert_eq!(Some(c.variability), s.variability, "{what}: {}", s.name);
        }
    }
    assert_eq!(covered.len(), scalars.len(), "{what}: all FMI 2.0 scalars");

    // Output dependencies: the FMI 3.0 variables that hold the FMI 2.0 dependencies of any of
    // the array's scalars (FMI 2.0 lists 1-based indices, i.e. vr + 1).
    let holder = |vr: u32| -> u32 {
        vars[1..]
            .iter()
            .map(|v| v.common().value_reference)
            .filter(|&first| first <= vr)
            .max()
            .unwrap()
    };
    let mut expected: BTreeMap<u32, BTreeSet<u32>> = BTreeMap::new();
    for u in &md2.model_structure.outputs.as_ref().unwrap().unknowns {
        let vr = u.index - 1;
        let deps = expected.entry(holder(vr)).or_default();
        deps.extend(u.dependencies.iter().flatten().map(|&i| holder(i - 1)));
    }
    let got: BTreeMap<u32, BTreeSet<u32>> = md
        .model_structure
        .outputs
        .iter()
        .map(|u| {
            (
                u.value_reference,
                u.dependencies.iter().flatten().copied().collect(),
            )
        })
        .collect();
    assert_eq!(got, expected, "{what}: Output dependencies");

    // rust-fmi's reader (the master's FMI 3 import) reads it, with the same references and
    // dimensions. It has no Enumeration variable (it skips them), hence the filter.
    let theirs: fmi_schema::fmi3::Fmi3ModelDescription =
        fmi_schema::deserialize(&xml).unwrap_or_else(|e| panic!("{what}: fmi-schema: {e}"));
    assert_eq!(theirs.instantiation_token, md.instantiation_token);
    let ours: Vec<(String, u32, Vec<u64>)> = vars
        .iter()
        .filter(|v| !matches!(v, md3::Variable::Enumeration(_)))
        .map(|v| {
            let c = v.common();
            (
                c.name.to_owned(),
                c.value_reference,
                c.dimensions.iter().map(|d| d.start.unwrap()).collect(),
            )
        })
        .collect();
    use fmi_schema::fmi3::{AbstractVariableTrait, ArrayableVariableTrait, Variable as V};
    let read: Vec<(String, u32, Vec<u64>)> = theirs
        .model_variables
        .variables
        .iter()
        .map(|v| {
            let (a, dims): (&dyn AbstractVariableTrait, &[fmi_schema::fmi3::Dimension]) = match v {
                V::Float64(x) => (x, x.dimensions()),
                V::Int32(x) => (x, x.dimensions()),
                V::Boolean(x) => (x, x.dimensions()),
                V::String(x) => (x, x.dimensions()),
                other => panic!("{what}: fmi-schema read a {other:?}"),
            };
            (
                a.name().to_owned(),
                a.value_reference(),
                dims.iter().map(|d| d.as_fixed().unwrap()).collect(),
            )
        })
        .collect();
    assert_eq!(read, ours, "{what}");
    assert_eq!(
        theirs.model_structure.outputs().count(),
        md.model_structure.outputs.len()
    );
}

/// An FMI 2.0 scalar's name without its `[i]` index groups: `agent[3].x[2]` -> `agent.x`.
fn without_indices(name: &str) -> String {
    let mut out = String::new();
    let mut depth = 0;
    for ch in name.chars() {
        match ch {
            '[' => depth += 1,
            ']' => depth -= 1,
            _ if depth == 0 => out.push(ch),
            _ => {}
        }
    }
    out
}

#[test]
fn all_three_fmus_in_several_configurations() {
    for (agents, dim) in [(1, 3), (20, 3), (20, 2), (300, 2)] {
        let opts = options(agents, dim);
        let what = format!("{agents} agents, {dim}D");
        check(&field_config(&opts), &format!("field.fmu, {what}"));
        check(&flock_config(&opts), &format!("flock.fmu, {what}"));
        check(&auv_config(&opts), &format!("auv.fmu, {what}"));
    }
}

#[test]
fn a_1000_agent_flock_has_one_variable_per_block() {
    let opts = options(1000, 3);
    let (md2, table) = fmu_core::model_description(&flock_config(&opts)).unwrap();
    let md = fmu_core::describe3(&flock_config(&opts), &table).unwrap();
    assert_eq!(
        md2.model_variables.variables.len(),
        table.variable_count() as usize
    );
    let blocks = table.blocks.iter().filter(|b| !b.is_empty()).count();
    assert_eq!(md.model_variables.variables.len(), blocks + 1);
    println!(
        "flock.fmu, 1000 agents: {} FMI 2.0 variables, {} FMI 3.0 variables",
        md2.model_variables.variables.len(),
        md.model_variables.variables.len()
    );
}
