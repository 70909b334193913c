//! What keeps a system from being written as SSP 1.0 (`shoal ssp`).

use std::path::PathBuf;

/// A system SSP 1.0 cannot describe, or an FMU of it that cannot be read: the component,
/// variable or FMU.
#[derive(Debug, thiserror::Error)]
pub enum SspError {
    /// An input a master signal drives.
    #[error(
        "{input} is driven by a master signal (e.g. the helix reference), which SSP 1.0 cannot express"
    )]
    Signal {
        /// The input, `component.variable`.
        input: String,
    },
    /// A connection to a component the system does not have.
    #[error("{component}: no such component")]
    NoComponent {
        /// The component.
        component: String,
    },
    /// A connector of a type SSP's connectors here do not write.
    #[error("{component}.{variable}: only Real and Integer connectors are written")]
    ConnectorType {
        /// The component.
        component: String,
        /// The variable.
        variable: String,
    },
    /// An FMI 3.0 FMU.
    #[error(
        "{}: an FMI 3.0 FMU; SSP 1.0 connectors name FMI 2.0 scalar variables, so shoal ssp packs FMI 2.0 FMUs (export them without --fmi 3)",
        fmu.display()
    )]
    Fmi3 {
        /// The FMU.
        fmu: PathBuf,
    },
    /// An FMU, variable or parameter value the master refuses.
    #[error(transparent)]
    Setup(#[from] crate::master::SetupError),
}
