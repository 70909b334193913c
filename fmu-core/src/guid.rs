//! The GUID of an exported FMU: a hash of the model, its version, the export configuration and
//! the variable table. Binary and XML compute it the same way, so an instance knows whether the
//! modelDescription.xml it is given belongs to it.

use crate::config::ExportConfig;
use crate::hash::fnv1a64;
use crate::model::Model;
use crate::table::Table;

/// `{xxxxxxxx-xxxx-xxxx-xxxx-xxxxxxxxxxxx}` from the model's identity and interface.
pub fn guid<M: Model>(config: &ExportConfig<M>, table: &Table) -> String {
    let text = format!(
        "{}|{}|{}|{}",
        M::INFO.identifier,
        env!("CARGO_PKG_VERSION"),
        serde_json::to_string(config).unwrap_or_default(),
        table.fingerprint()
    );
    let a = fnv1a64(0, text.as_bytes());
    let b = fnv1a64(0x9e37_79b9_7f4a_7c15, text.as_bytes());
    format!(
        "{{{:08x}-{:04x}-{:04x}-{:04x}-{:012x}}}",
        a >> 32,
        (a >> 16) & 0xffff,
        a & 0xffff,
        b >> 48,
        b & 0xffff_ffff_ffff
    )
}
