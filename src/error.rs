//! The CLI's error: what went wrong, with the file, field and value, and the exit code.
//!
//! Each variant carries the parts a user needs to act (the option or file, the field, the value
//! and what it must be) as fields, so that a caller of the library can match on them instead of
//! parsing text; the loaders' own errors (scenario, archive) are carried whole. Two text variants
//! remain: [`CliError::Input`] for the checks of a scenario against its FMUs that simulate and
//! ssp write in place, and [`CliError::Failed`] for a run's joined messages.

use std::path::PathBuf;

#[cfg(feature = "simulate")]
use crate::master::SetupError;

/// An error of a `shoal` command.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// A command-line option with a value it cannot take: exit code 2.
    #[error("{option} {value}: {expected}")]
    Option {
        /// The option as typed, e.g. `--agents`.
        option: &'static str,
        /// The value given.
        value: String,
        /// What it must be.
        expected: String,
    },
    /// A file or folder that cannot be read, created or written: exit code 2.
    #[error("{}: {action}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// What was attempted: `cannot read`, `cannot create`, `cannot write`.
        action: &'static str,
        /// Why it failed.
        #[source]
        source: std::io::Error,
    },
    /// An input file whose content is wrong (scenario, system or controller file; the message
    /// names the line, the key and the value): exit code 2.
    #[error("{message}")]
    Input {
        /// The file.
        file: PathBuf,
        /// What is wrong in it, including the file, line, key and value.
        message: String,
    },
    /// An input file the master cannot set up (no such variable, wrong type): exit code 2.
    #[cfg(feature = "simulate")]
    #[error("{}: {source}", file.display())]
    Setup {
        /// The scenario or system file.
        file: PathBuf,
        /// The master's reason.
        #[source]
        source: SetupError,
    },
    /// An FMU exported with a configuration the scenario does not fit: exit code 2.
    #[error(
        "{}: {file}: {field} = {found}, but the scenario needs {wanted}; export FMUs for this scenario, or drop --fmus to let simulate export them",
        fmu.display()
    )]
    Mismatch {
        /// The FMU.
        fmu: PathBuf,
        /// The file inside it (`resources/config.json`).
        file: &'static str,
        /// The field, e.g. `model.agents`.
        field: String,
        /// Its value in the FMU.
        found: String,
        /// The value the scenario needs.
        wanted: String,
    },
    /// The file an option names cannot be read: exit code 2.
    #[error("{option} {}: {source}", path.display())]
    OptionFile {
        /// The option, e.g. `--config`.
        option: &'static str,
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The JSON file an option names does not parse: exit code 2.
    #[error(
        "{option} {}: line {}, column {}: {source}",
        path.display(),
        source.line(),
        source.column()
    )]
    OptionJson {
        /// The option, e.g. `--config`.
        option: &'static str,
        /// The file.
        path: PathBuf,
        /// The parser's reason.
        source: serde_json::Error,
    },
    /// A scenario or system file that cannot be read or is refused: exit code 2.
    #[cfg(feature = "simulate")]
    #[error(transparent)]
    Scenario(Box<crate::scenario::ScenarioError>),
    /// A system `shoal ssp` cannot describe: exit code 2.
    #[cfg(feature = "simulate")]
    #[error("{}: {source}", file.display())]
    Ssp {
        /// The scenario or system file.
        file: PathBuf,
        /// Why.
        source: crate::ssp_error::SspError,
    },
    /// An FMU archive that cannot be opened or unpacked: exit code 2.
    #[error(transparent)]
    Archive(#[from] crate::archive::ArchiveError),
    /// A file `check` cannot open (a FIFO, a folder, no such file): exit code 2.
    #[error("cannot open {}: {source}", path.display())]
    Unopenable {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A command whose cargo feature this build left out: exit code 2.
    #[error(
        "`shoal {command}` is not in this build: it needs the `{feature}` feature (cargo install --path . --features {feature}; see the README's Install)"
    )]
    NotBuilt {
        /// The command.
        command: &'static str,
        /// The feature.
        feature: &'static str,
    },
    /// `export --for` in a build without scenarios: exit code 2.
    #[error(
        "`shoal export --for SCENARIO` reads scenarios, which this build leaves out: it needs the `simulate` feature (see the README's Install)"
    )]
    NoScenarios,
    /// An export configuration the model's table refuses (a start value): exit code 2.
    #[error("{fmu}.fmu: {source}")]
    Declaration {
        /// The model identifier.
        fmu: &'static str,
        /// The variable and why.
        source: fmu_core::table::TableError,
    },
    /// No FMU shared library in the folders searched: exit code 2.
    #[error(
        "{file} not found in {}; build the FMU binaries first (`make fmus`) or pass --binaries DIR",
        searched.iter().map(|d| d.display().to_string()).collect::<Vec<_>>().join(", ")
    )]
    NoBinary {
        /// The library's file name.
        file: String,
        /// The folders searched.
        searched: Vec<PathBuf>,
    },
    /// An FMU shared library that cannot be read: exit code 2.
    #[error("cannot read {}: {source}", path.display())]
    BinaryRead {
        /// The library.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// An FMU shared library whose symbols cannot be read: exit code 2.
    #[error("{}: {source}", path.display())]
    Binary {
        /// The library.
        path: PathBuf,
        /// Why.
        source: crate::symbols::BinaryError,
    },
    /// An FMU shared library without every function of its standard: exit code 2.
    #[error(
        "{} lacks {} of the {all} {fmi} functions ({}): was it built without the `export` feature? (`make fmus`)",
        path.display(),
        missing.len(),
        missing.join(", ")
    )]
    BinaryIncomplete {
        /// The library.
        path: PathBuf,
        /// The number of functions of the standard.
        all: usize,
        /// The standard.
        fmi: crate::fmi_version::FmiVersion,
        /// The functions it lacks.
        missing: Vec<String>,
    },
    /// A file that cannot be written (created, zipped, renamed into place): exit code 2.
    #[error("cannot write {}: {source}", path.display())]
    Unwritable {
        /// The file.
        path: PathBuf,
        /// Why.
        source: WriteFailure,
    },
    /// `check` found problems (listed on stderr): exit code 1.
    #[error("{}: {problems} problem(s)", fmu.display())]
    Problems {
        /// The FMU.
        fmu: PathBuf,
        /// How many.
        problems: usize,
    },
    /// An FMU needs libpython, and shoal cannot load it: exit code 1.
    #[cfg(feature = "simulate")]
    #[error(transparent)]
    PythonHost(Box<crate::python_host::PythonHostError>),
    /// The synthesis of a loop failed: exit code 1.
    #[cfg(feature = "synthesize")]
    #[error("{loop_name} loop: {source}")]
    Synthesis {
        /// `inner`, `outer` or `planar`.
        loop_name: String,
        /// lpv-synth's reason.
        source: lpv_synth::SynthError,
    },
    /// Something shoal made cannot be written as JSON (a bug in shoal): exit code 1.
    #[error("{what}: {source}")]
    Json {
        /// What was serialised, e.g. `controller JSON`.
        what: String,
        /// serde_json's reason.
        source: serde_json::Error,
    },
    /// Something shoal made cannot be written as XML (a bug in shoal): exit code 1.
    #[error("{what}: {source}")]
    Xml {
        /// The file, e.g. `SystemStructure.ssd`.
        what: String,
        /// The writer's reason.
        source: model_description::Error,
    },
    /// A generated modelDescription.xml that its validator refuses (a bug in shoal): exit
    /// code 1.
    #[error(
        "{fmu}.fmu: the generated {fmi} modelDescription.xml is invalid (a bug in shoal):\n  {}",
        problems.iter().map(ToString::to_string).collect::<Vec<_>>().join("\n  ")
    )]
    InvalidDescription {
        /// The model identifier.
        fmu: &'static str,
        /// The standard.
        fmi: crate::fmi_version::FmiVersion,
        /// The validator's findings.
        problems: Vec<model_description::Problem>,
    },
    /// The model's default table refuses itself (a bug in shoal): exit code 1.
    #[error("{fmu}.fmu: {source}")]
    Interface {
        /// The model identifier.
        fmu: &'static str,
        /// The variable and why.
        source: fmu_core::table::TableError,
    },
    /// shoal's built-in controllers are not JSON (a bug in shoal): exit code 1.
    #[error("built-in controllers/{name}.json: {source}")]
    BuiltInJson {
        /// The controller's name.
        name: String,
        /// serde_json's reason.
        source: serde_json::Error,
    },
    /// shoal's built-in controllers are refused by the vehicle (a bug in shoal): exit code 1.
    #[error("built-in controllers: {0}")]
    BuiltIn(fmu_auv::AuvError),
    /// A Ctrl-C stopped the writing of a file: exit code 1.
    #[error("interrupted (Ctrl-C) while writing {}; no partial file is left", path.display())]
    InterruptedWriting {
        /// The file.
        path: PathBuf,
    },
    /// A Ctrl-C stopped an export: exit code 1.
    #[error("interrupted (Ctrl-C) during the export; no partial FMU is left")]
    InterruptedExport,
    /// A run that failed, its messages (the failure, the files not written) joined: exit
    /// code 1.
    #[error("{0}")]
    Failed(String),
}

// Boxed: they are the largest variants, and every command returns a `CliResult`.
#[cfg(feature = "simulate")]
impl From<crate::scenario::ScenarioError> for CliError {
    fn from(e: crate::scenario::ScenarioError) -> Self {
        CliError::Scenario(Box::new(e))
    }
}

#[cfg(feature = "simulate")]
impl From<crate::python_host::PythonHostError> for CliError {
    fn from(e: crate::python_host::PythonHostError) -> Self {
        CliError::PythonHost(Box::new(e))
    }
}

/// Why a file could not be written ([`CliError::Unwritable`]).
#[derive(Debug, thiserror::Error)]
pub enum WriteFailure {
    /// The file system's reason.
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// The zip writer's reason.
    #[error("{0}")]
    Zip(#[from] zip::result::ZipError),
}

impl CliError {
    /// The process exit code: 1 when the work failed, 2 when it could not start.
    pub fn exit_code(&self) -> u8 {
        match self {
            CliError::Problems { .. }
            | CliError::Json { .. }
            | CliError::Xml { .. }
            | CliError::InvalidDescription { .. }
            | CliError::Interface { .. }
            | CliError::BuiltInJson { .. }
            | CliError::BuiltIn(_)
            | CliError::InterruptedWriting { .. }
            | CliError::InterruptedExport
            | CliError::Failed(_) => 1,
            #[cfg(feature = "simulate")]
            CliError::PythonHost(_) => 1,
            #[cfg(feature = "synthesize")]
            CliError::Synthesis { .. } => 1,
            _ => 2,
        }
    }

    /// An [`Unwritable`](CliError::Unwritable) error about `path`.
    pub fn unwritable(path: impl Into<PathBuf>) -> impl FnOnce(WriteFailure) -> Self {
        let path = path.into();
        move |source| CliError::Unwritable { path, source }
    }

    /// An [`Io`](CliError::Io) error about `path`.
    pub fn io(path: impl Into<PathBuf>, action: &'static str, source: std::io::Error) -> Self {
        CliError::Io {
            path: path.into(),
            action,
            source,
        }
    }

    /// An [`Option`](CliError::Option) error.
    pub fn option(option: &'static str, value: impl ToString, expected: impl Into<String>) -> Self {
        CliError::Option {
            option,
            value: value.to_string(),
            expected: expected.into(),
        }
    }
}

/// The result of a `shoal` command.
pub type CliResult<T> = Result<T, CliError>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_the_option_or_file_and_the_value() {
        let e = CliError::option("--agents", 0, "must be between 1 and 100000");
        assert_eq!(e.to_string(), "--agents 0: must be between 1 and 100000");
        assert_eq!(e.exit_code(), 2);
        let e = CliError::io(
            "out/results.csv",
            "cannot write",
            std::io::Error::other("No space left on device"),
        );
        assert_eq!(
            e.to_string(),
            "out/results.csv: cannot write: No space left on device"
        );
        let e = CliError::Mismatch {
            fmu: "f/flock.fmu".into(),
            file: "resources/config.json",
            field: "model.agents".into(),
            found: "20".into(),
            wanted: "27".into(),
        };
        assert!(
            e.to_string().starts_with(
                "f/flock.fmu: resources/config.json: model.agents = 20, but the scenario needs 27;"
            ),
            "{e}"
        );
        assert_eq!(CliError::Failed("x".into()).exit_code(), 1);
    }
}
