//! auv.fmu's FMI 3.0 functions under the fuzz target of `fmu_core::fuzz3`, with shoal's own
//! controllers in its resources: random call sequences through the C entry points return a
//! valid status and keep the runtime's promises (cases: `SHOAL_FUZZ_CASES`, see
//! docs/reliability.md, "Fuzzing"). Beside it, the regression tests of what the fuzz found on auv.fmu.

// With the `export` feature the library itself defines the fmi3 symbols (those of the FMU
// binary), and the ones the fuzz emits beside them would not link.
#![cfg(not(feature = "export"))]

mod common;

use fmu_auv::fmu::AuvFmu;
use fmu_core::{ExportConfig, fuzz3, guid::guid};

/// A resources folder with the default configuration and shoal's controllers (the layout
/// `shoal export` writes), as FMI 3.0's native resourcePath.
fn resources() -> String {
    format!("{}/", common::resources_dir("fuzz3").display())
}

fmu_core::fuzz3_entry_points!(AuvFmu);

#[test]
fn random_fmi3_call_sequences_keep_the_runtime_promises() {
    let cfg = ExportConfig::<AuvFmu>::default();
    let (table, _) = cfg.declare().unwrap();
    let target = fuzz3::Target {
        token: guid::<AuvFmu>(&cfg, &table),
        resource_path: Some(resources()),
    };
    fuzz3::fuzz_abi(&fmi3_entry_points(), &target);
}

/// An instance of auv.fmu through the safe API, and the first value reference of a variable.
fn safe() -> (
    impl Fn() -> fmu_core::Instance<AuvFmu>,
    impl Fn(&str) -> u32,
) {
    let cfg = ExportConfig::<AuvFmu>::default();
    let (table, _) = cfg.declare().unwrap();
    let token = guid::<AuvFmu>(&cfg, &table);
    let res = resources();
    let new = move || {
        fmu_core::Instance::<AuvFmu>::new_fmi3("regression", &token, Some(&res), false).unwrap()
    };
    let vr = move |pattern: &str| {
        let block = table.blocks.iter().find(|b| b.pattern == pattern);
        block.unwrap().first_vr
    };
    (new, vr)
}

/// Whether another instance restores the state `i` is in (the log when it refuses).
fn restorable(
    i: &mut fmu_core::Instance<AuvFmu>,
    new: impl Fn() -> fmu_core::Instance<AuvFmu>,
) -> Result<(), String> {
    use fmu_core::{Fmi3Func, Func};
    let snapshot = i.snapshot(Func::Fmi3(Fmi3Func::GetFMUState)).unwrap();
    let bytes = i
        .serialize(Func::Fmi3(Fmi3Func::SerializeFMUState), &snapshot)
        .unwrap();
    let mut j = new();
    j.deserialize(&bytes)
        .map(|_| ())
        .map_err(|_| format!("{:?}", j.drain_log()))
}

/// fuzz3 finding: with a reference position q_ref of 1e300 m (no bound on an input), a step of
/// 0.01 s succeeded into a state that the FMU's own fmi3DeserializeFMUState refuses ("holds
/// 1e300, beyond the 1e12 ... any vehicle reaches"): a master that keeps states to roll back to
/// could not restore it. A step must not reach a state the instance would refuse.
#[test]
fn a_state_a_step_reaches_is_one_the_fmu_restores() {
    use fmu_core::{Fmi3Func, Func, fmi3::Fmi3Type, table::check_real};
    let (new, vr) = safe();
    let mut i = new();
    i.enter_initialization_mode_at(0.0, None, None).unwrap();
    i.exit_initialization_mode().unwrap();
    let set = Func::Fmi3(Fmi3Func::SetFloat64);
    let q_ref = [vr("q_ref[{}]")];
    i.set_arrays(
        set,
        Fmi3Type::Float64,
        &q_ref,
        &[1e300, 0.0, 0.0],
        check_real,
    )
    .unwrap();
    let stepped = i.do_step(0.0, 0.01);
    let restored = restorable(&mut i, new);
    assert!(
        stepped.is_err() || restored.is_ok(),
        "the step returned {stepped:?}, the state it reached is refused: {restored:?}"
    );
}

/// The same at initialisation: an initial position x0 of 1e300 m (a fixed parameter without
/// bounds) initialised into a state the FMU refuses to restore.
#[test]
fn a_state_initialisation_reaches_is_one_the_fmu_restores() {
    use fmu_core::{Fmi3Func, Func, fmi3::Fmi3Type, table::check_real};
    let (new, vr) = safe();
    let mut i = new();
    let set = Func::Fmi3(Fmi3Func::SetFloat64);
    let x0 = [vr("x0[{}]")];
    i.set_arrays(set, Fmi3Type::Float64, &x0, &[1e300, 0.0, 0.0], check_real)
        .unwrap();
    i.enter_initialization_mode_at(0.0, None, None).unwrap();
    let initialised = i.exit_initialization_mode();
    let restored = restorable(&mut i, new);
    assert!(
        initialised.is_err() || restored.is_ok(),
        "fmi3ExitInitializationMode returned {initialised:?}, the state it reached is refused: {restored:?}"
    );
}
