use thiserror::Error;

/// Everything that can go wrong when configuring a vehicle. Stepping never fails: all checks
/// happen when a model or controller is built, so that an FMU refuses at instantiation, with a
/// message that names the offending field, rather than misbehaving later.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum AuvError {
    #[error("controller JSON `{context}`: {message}")]
    Json { context: String, message: String },

    /// A controller file that lpv-file's reader refuses (the JSON path and the value).
    #[error("controller file: {0}")]
    File(#[from] lpv_file::Error),

    #[error(
        "controller `{controller}`, matrix {matrix} at grid point {point}: entry ({row},{col}) is not finite ({value})"
    )]
    NonFinite {
        controller: String,
        matrix: &'static str,
        point: String,
        row: usize,
        col: usize,
        value: f64,
    },

    #[error("controller `{controller}`: grid {message}")]
    Grid { controller: String, message: String },

    #[error("parameter `{name}` = {value}: {message}")]
    Parameter {
        name: String,
        value: f64,
        message: String,
    },
}
