//! The CLI's error: what went wrong, with the file, field and value, and the exit code.
//!
//! Each variant carries the parts a user needs to act (the option or file, the field, the value
//! and what it must be) as fields, so that a caller of the library can match on them instead of
//! parsing text. The two text variants remain for commands whose errors are still written as
//! sentences (`check`, the FMU packaging, `synthesize`).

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
    /// Bad arguments or an unusable input, as a sentence: exit code 2.
    #[error("{0}")]
    Usage(String),
    /// The work itself failed (a check found problems, a run failed): exit code 1.
    #[error("{0}")]
    Failed(String),
}

impl CliError {
    /// The process exit code: 1 when the work failed, 2 when it could not start.
    pub fn exit_code(&self) -> u8 {
        match self {
            CliError::Failed(_) => 1,
            _ => 2,
        }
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

    /// An [`Input`](CliError::Input) error whose message (from the loader) names the file.
    pub fn input(file: impl Into<PathBuf>) -> impl FnOnce(String) -> Self {
        let file = file.into();
        move |message| CliError::Input { file, message }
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
