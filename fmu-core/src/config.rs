//! What an export fixes, stored as `resources/config.json`: the model's own configuration (the
//! number of agents, ...) and start values that override the table's defaults.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::model::Model;
use crate::table::{Table, TableError};

/// What an export fixes for model `M`: its configuration and parameter start overrides, stored in `resources/config.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, bound = "M: Model")]
pub struct ExportConfig<M: Model> {
    /// The model crate's configuration.
    #[serde(default)]
    pub model: M::Config,
    /// Start values by variable name (`"kind": "gaussian"`, `"quadratic.centre[1]": 2.0`).
    #[serde(default)]
    pub start: BTreeMap<String, serde_json::Value>,
}

impl<M: Model> Default for ExportConfig<M> {
    fn default() -> Self {
        ExportConfig {
            model: M::Config::default(),
            start: BTreeMap::new(),
        }
    }
}

impl<M: Model> ExportConfig<M> {
    /// Declares the model's table and applies the start overrides.
    pub fn declare(&self) -> Result<(Table, M), TableError> {
        let mut table = Table::new();
        let model = M::declare(&self.model, &mut table);
        for (name, value) in &self.start {
            table.override_start(name, value)?;
        }
        Ok((table, model))
    }
}
