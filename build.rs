//! The link of every shoal binary with the importer: rust-fmi's FMI 2.0 logger callback
//! (`callback_log`, which reads NULL strings from the FMU as C strings) is replaced by
//! fmu-core's NULL-safe one (`fmu_core::host`, which says why).

fn main() {
    println!("cargo::rerun-if-changed=build.rs");
    let importer = std::env::var_os("CARGO_FEATURE_IMPORTER").is_some();
    let linux = std::env::var("CARGO_CFG_TARGET_OS").is_ok_and(|os| os == "linux");
    if importer && linux {
        println!("cargo::rustc-link-arg=-Wl,--wrap=callback_log");
    }
}
