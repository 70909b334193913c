//! What the integration tests share: the FMUs exported from the FMU binaries of `make fmus`.

use std::path::{Path, PathBuf};

use shoal::export::{ExportOptions, FmiVersion, export};
use shoal::models::FmuPaths;

/// The FMU shared libraries (`make fmus`): SHOAL_FMU_BINARIES, as the Makefile exports it, or
/// target/fmu/release.
pub fn binaries() -> PathBuf {
    let dir = std::env::var_os("SHOAL_FMU_BINARIES")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("target/fmu/release"));
    assert!(
        dir.join("libfmu_field.so").is_file(),
        "{}: no libfmu_field.so; build the FMU binaries first (`make fmus`)",
        dir.display()
    );
    dir
}

/// Exports the three FMUs as FMI 2.0 or FMI 3.0.
pub fn export_fmus_as(dir: &Path, agents: usize, fmi: FmiVersion) -> FmuPaths {
    export(&ExportOptions {
        models: None,
        out: dir.to_owned(),
        agents,
        field_kind: None,
        sources: 1,
        dim: 3,
        starts: Default::default(),
        binaries: Some(binaries()),
        controller: None,
        fmi,
    })
    .expect("export");
    FmuPaths::in_dir(dir)
}
