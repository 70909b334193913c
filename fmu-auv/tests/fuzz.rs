//! auv.fmu under the fuzz target of `fmu_core::fuzz`, with shoal's own controllers: damaged
//! serialised states and random setter sequences never panic or hang (cases:
//! `SHOAL_FUZZ_CASES`, see docs/reliability.md "Fuzzing").

mod common;

use fmu_auv::fmu::AuvFmu;
use fmu_core::{ExportConfig, Instance, fuzz, guid::guid};

/// A resources folder with the default configuration and shoal's controllers (the layout
/// `shoal export` writes).
fn resources() -> String {
    format!("file://{}", common::resources_dir("fuzz").display())
}

fn maker() -> impl Fn() -> Instance<AuvFmu> {
    let cfg = ExportConfig::<AuvFmu>::default();
    let (table, _) = cfg.declare().unwrap();
    let g = guid::<AuvFmu>(&cfg, &table);
    let uri = resources();
    move || Instance::new("fuzz", &g, Some(&uri), false).unwrap()
}

#[test]
fn damaged_states_are_refused_or_stepped() {
    fuzz::fuzz_states(maker(), 5);
}

#[test]
fn random_setter_sequences_return() {
    fuzz::fuzz_setters(maker());
}
