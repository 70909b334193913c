//! What the fuzz tests of both standards share: a resources folder as `shoal export` lays it.

use fmu_auv::fmu::CONTROLLER_FILE;

/// A resources folder named for `tag` with the default configuration and shoal's controllers
/// (the layout `shoal export` writes); its path.
pub fn resources_dir(tag: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("fmu-auv-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("config.json"), r#"{"model": {}, "start": {}}"#).unwrap();
    std::fs::write(
        dir.join(CONTROLLER_FILE),
        fmu_auv::shipped::controller_file(true),
    )
    .unwrap();
    dir
}
