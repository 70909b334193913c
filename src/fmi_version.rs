//! The FMI standard an export writes (`--fmi`, a scenario's `[export] fmi`).

/// The FMI 3.0 platform tuple of shoal's binaries (FMI 3.0 §2.5.1: `<arch>-<sys>`), FMI 2.0's
/// `linux64`.
pub const FMI3_PLATFORM: &str = "x86_64-linux";

/// The standard an FMU is written for (in JSON: "2.0" or "3.0").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub enum FmiVersion {
    /// FMI 2.0 Co-Simulation: one scalar variable per array element.
    #[default]
    #[serde(rename = "2.0")]
    Fmi2,
    /// FMI 3.0 Co-Simulation: one array variable per block (the FMI 3.0 contract).
    #[serde(rename = "3.0")]
    Fmi3,
}

impl FmiVersion {
    /// Parses `--fmi`'s value: 2 or 3 (2.0 and 3.0 also).
    pub fn parse(text: &str) -> Result<Self, UnknownFmiVersion> {
        match text.trim() {
            "2" | "2.0" => Ok(FmiVersion::Fmi2),
            "3" | "3.0" => Ok(FmiVersion::Fmi3),
            other => Err(UnknownFmiVersion {
                text: other.to_owned(),
            }),
        }
    }
}

/// A `--fmi` or `[export] fmi` value that names no FMI version shoal writes.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{text:?}: must be 2 or 3 (FMI 2.0 or FMI 3.0)")]
pub struct UnknownFmiVersion {
    /// The value given (trimmed).
    pub text: String,
}

impl std::fmt::Display for FmiVersion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            FmiVersion::Fmi2 => "FMI 2.0",
            FmiVersion::Fmi3 => "FMI 3.0",
        })
    }
}
