//! field.fmu under the fuzz target of `fmu_core::fuzz`: damaged serialised states and random
//! setter sequences never panic or hang (cases: `SHOAL_FUZZ_CASES`, see docs/reliability.md,
//! "Fuzzing").

use fmu_core::{ExportConfig, Instance, fuzz, guid::guid};
use fmu_field::FieldFmu;

fn new() -> Instance<FieldFmu> {
    let cfg = ExportConfig::<FieldFmu>::default();
    let (table, _) = cfg.declare().unwrap();
    Instance::new("fuzz", &guid::<FieldFmu>(&cfg, &table), None, false).unwrap()
}

#[test]
fn damaged_states_are_refused_or_stepped() {
    fuzz::fuzz_states(new, 5);
}

#[test]
fn random_setter_sequences_return() {
    fuzz::fuzz_setters(new);
}
