//! The CLI's error: what went wrong, with the file, field and value, and the exit code.

use std::fmt;

#[derive(Debug)]
pub enum CliError {
    /// Bad arguments or an unusable output location: exit code 2.
    Usage(String),
    /// The work itself failed (a check found problems, a run failed): exit code 1.
    Failed(String),
}

impl CliError {
    pub fn exit_code(&self) -> u8 {
        match self {
            CliError::Usage(_) => 2,
            CliError::Failed(_) => 1,
        }
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CliError::Usage(m) | CliError::Failed(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for CliError {}

pub type CliResult<T> = Result<T, CliError>;
