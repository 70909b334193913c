//! reference.fmu's FMI 3.0 functions under the fuzz target of `fmu_core::fuzz3`: random call
//! sequences through the C entry points return a valid status and keep the runtime's promises
//! (cases: `SHOAL_FUZZ_CASES`, see README.md "Fuzzing").

// With the `export` feature the library itself defines the fmi3 symbols (those of the FMU
// binary), and the ones the fuzz emits beside them would not link.
#![cfg(not(feature = "export"))]

use fmu_core::{ExportConfig, fuzz3, guid::guid};
use fmu_reference::ReferenceFmu;

fmu_core::fuzz3_entry_points!(ReferenceFmu);

#[test]
fn random_fmi3_call_sequences_keep_the_runtime_promises() {
    let cfg = ExportConfig::<ReferenceFmu>::default();
    let (table, _) = cfg.declare().unwrap();
    let target = fuzz3::Target {
        token: guid::<ReferenceFmu>(&cfg, &table),
        resource_path: None,
    };
    fuzz3::fuzz_abi(&fmi3_entry_points(), &target);
}
