//! Reads a modelDescription.xml, validates it, and writes it back: `cargo run --example rewrite FILE`.
fn main() {
    let path = std::env::args().nth(1).expect("usage: rewrite FILE");
    let xml = std::fs::read_to_string(&path).expect("readable file");
    let md = model_description::ModelDescription::from_xml(&xml).expect("parses");
    for p in model_description::validate(&md) {
        eprintln!("{path}: {p}");
    }
    print!("{}", md.to_xml().expect("writes"));
}
