//! What the fuzz tests of both standards share: a resources folder as `shoal export` lays it.

use std::collections::BTreeSet;
use std::sync::Mutex;

use fmu_auv::fmu::CONTROLLER_FILE;

/// A resources folder named for `tag` with the default configuration and shoal's controllers
/// (the layout `shoal export` writes); its path. Written once per process and tag, under a
/// lock: the tests of one binary run on several threads, and rewriting the files while another
/// thread instantiates from them let it read a truncated file (a flaky fuzz finding).
pub fn resources_dir(tag: &str) -> std::path::PathBuf {
    static WRITTEN: Mutex<BTreeSet<String>> = Mutex::new(BTreeSet::new());
    let dir = std::env::temp_dir().join(format!("fmu-auv-{tag}-{}", std::process::id()));
    let mut written = WRITTEN.lock().unwrap_or_else(|p| p.into_inner());
    if written.insert(tag.to_owned()) {
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("config.json"), r#"{"model": {}, "start": {}}"#).unwrap();
        std::fs::write(
            dir.join(CONTROLLER_FILE),
            fmu_auv::shipped::controller_file(true),
        )
        .unwrap();
    }
    dir
}
