//! docs/interface.md is what `shoal docs` writes from the variable tables now.

#[test]
fn the_committed_interface_document_is_current() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/interface.md");
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    let now = shoal::interface::markdown().unwrap();
    assert!(
        committed == now,
        "{} is not current: run `shoal docs --out docs/interface.md` and commit it",
        path.display()
    );
}

#[test]
fn the_document_lists_every_fmu_and_the_variables_the_scenarios_connect() {
    let now = shoal::interface::markdown().unwrap();
    for needle in [
        "## field.fmu",
        "## flock.fmu",
        "## auv.fmu",
        "| `agent[i].x[k]` | i = 1..20, k = 1..3 |",
        "| `agent[i].grad[k]` |",
        "| `agent[i].q_ref[k]` |",
        "| `q_ref[i]` | i = 1..3 |",
        "| `x[i]` | i = 1..3 |",
    ] {
        assert!(now.contains(needle), "no {needle:?} in\n{now}");
    }
}
