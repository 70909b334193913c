//! What the fuzz tests of both standards share: a resources folder as `shoal export` lays it.

use fmu_auv::fmu::CONTROLLER_FILE;

/// A resources folder named for `tag` with the default configuration and shoal's controllers
/// (the layout `shoal export` writes); its path.
pub fn resources_dir(tag: &str) -> std::path::PathBuf {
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
    let dir = std::env::temp_dir().join(format!("fmu-auv-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("config.json"), r#"{"model": {}, "start": {}}"#).unwrap();
    std::fs::write(dir.join(CONTROLLER_FILE), controllers.to_string()).unwrap();
    dir
}
