// FMI importers such as fmpy dlclose() an FMU's library when they are done with it; Rust's
// thread-local destructors registered by then would point into unmapped code. `-z nodelete`
// keeps the library mapped for the life of the process.
fn main() {
    println!("cargo:rustc-cdylib-link-arg=-Wl,-z,nodelete");
}
