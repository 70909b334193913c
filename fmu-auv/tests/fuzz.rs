//! auv.fmu under the fuzz target of `fmu_core::fuzz`, with shoal's own controllers: damaged
//! serialised states and random setter sequences never panic or hang (cases:
//! `SHOAL_FUZZ_CASES`, see README.md "Fuzzing").

use fmu_auv::fmu::{AuvFmu, CONTROLLER_FILE};
use fmu_core::{ExportConfig, Instance, fuzz, guid::guid};

/// A resources folder with the default configuration and shoal's controllers (the layout
/// `shoal export` writes).
fn resources() -> String {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../controllers");
    let part = |name: &str| -> serde_json::Value {
        let text = std::fs::read_to_string(format!("{root}/{name}.json")).unwrap();
        serde_json::from_str(&text).unwrap()
    };
    let controllers = serde_json::json!({
        "inner": part("inner"),
        "outer": part("outer"),
        "planar_unicycle": part("planar"),
    });
    let dir = std::env::temp_dir().join(format!("fmu-auv-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("config.json"), r#"{"model": {}, "start": {}}"#).unwrap();
    std::fs::write(dir.join(CONTROLLER_FILE), controllers.to_string()).unwrap();
    format!("file://{}", dir.display())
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
