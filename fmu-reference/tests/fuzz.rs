//! reference.fmu under the fuzz target of `fmu_core::fuzz`: damaged serialised states and random
//! setter sequences never panic or hang (cases: `SHOAL_FUZZ_CASES`, see README.md "Fuzzing").

use fmu_core::{ExportConfig, Instance, fuzz, guid::guid};
use fmu_reference::ReferenceFmu;

fn new() -> Instance<ReferenceFmu> {
    let cfg = ExportConfig::<ReferenceFmu>::default();
    let (table, _) = cfg.declare().unwrap();
    Instance::new("fuzz", &guid::<ReferenceFmu>(&cfg, &table), None, false).unwrap()
}

#[test]
fn damaged_states_are_refused_or_stepped() {
    fuzz::fuzz_states(new, 5);
}

#[test]
fn random_setter_sequences_return() {
    fuzz::fuzz_setters(new);
}
