//! shoal's own controllers as committed in `controllers/` (the output of `shoal synthesize`),
//! compiled in once here so that the CLI's export, the tests, the examples and the benchmarks
//! all fly the same files without each knowing where they live.

/// `controllers/inner.json`: the gridded LPV attitude loop over theta, p, q, r.
pub const INNER: &str = include_str!("../../controllers/inner.json");
/// `controllers/outer.json`: the body-axes handle-point position loop.
pub const OUTER: &str = include_str!("../../controllers/outer.json");
/// `controllers/planar.json`: the planar unicycle's affine discrete LPV controller.
pub const PLANAR: &str = include_str!("../../controllers/planar.json");

/// A controller file (the layout of auv.fmu's `resources/controller.json`) holding the inner
/// and outer loops, and the planar unicycle's controller too when `planar` is set.
pub fn controller_file(planar: bool) -> String {
    let part = |name: &str, text: &str| -> serde_json::Value {
        serde_json::from_str(text)
            .unwrap_or_else(|e| panic!("the committed controllers/{name}.json does not parse: {e}"))
    };
    let mut doc =
        serde_json::json!({ "inner": part("inner", INNER), "outer": part("outer", OUTER) });
    if planar {
        doc["planar_unicycle"] = part("planar", PLANAR);
    }
    doc.to_string()
}
