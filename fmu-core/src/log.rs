//! Log levels, the categories every shoal FMU declares, and the filter `fmi2SetDebugLogging` sets.

use crate::status::Status;

/// How serious a log line is; decides its category and the status passed to the logger.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Level {
    /// Informational (`logEvents`).
    Info,
    /// A warning (`logStatusWarning`).
    Warning,
    /// An error (`logStatusError`).
    Error,
    /// A fatal error (`logStatusFatal`).
    Fatal,
}

/// `LogCategories` of every shoal FMU: (name, description).
pub const CATEGORIES: &[(&str, &str)] = &[
    (
        "logEvents",
        "Informational messages: initialisation figures, step events",
    ),
    (
        "logStatusWarning",
        "Warnings: questionable parameter values, saturation",
    ),
    (
        "logStatusError",
        "Errors: illegal calls, bad arguments, failed steps",
    ),
    (
        "logStatusFatal",
        "Fatal errors: a panic inside the model; the instance is unusable",
    ),
    ("logAll", "All of the above"),
];

impl Level {
    /// The log category of lines of this level.
    pub fn category(self) -> &'static str {
        match self {
            Level::Info => "logEvents",
            Level::Warning => "logStatusWarning",
            Level::Error => "logStatusError",
            Level::Fatal => "logStatusFatal",
        }
    }

    /// The fmi2 status a line of this level is logged with.
    pub fn status(self) -> Status {
        match self {
            Level::Info => Status::Ok,
            Level::Warning => Status::Warning,
            Level::Error => Status::Error,
            Level::Fatal => Status::Fatal,
        }
    }

    fn index(self) -> usize {
        match self {
            Level::Info => 0,
            Level::Warning => 1,
            Level::Error => 2,
            Level::Fatal => 3,
        }
    }
}

/// Which lines reach the logger. Errors and fatal errors always do (an importer must be able to
/// see why a call failed); informational lines and warnings only with debug logging on for
/// their category.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Filter {
    enabled: [bool; 4],
}

impl Filter {
    /// A filter with logging on or off, all categories.
    pub fn new(logging_on: bool) -> Self {
        Filter {
            enabled: [logging_on; 4],
        }
    }

    /// Whether a line of `level` reaches the logger.
    pub fn passes(&self, level: Level) -> bool {
        matches!(level, Level::Error | Level::Fatal) || self.enabled[level.index()]
    }

    /// Applies `fmi2SetDebugLogging`: with no categories, switches all; otherwise the listed
    /// ones. An unknown category is an error naming it.
    pub fn set(&mut self, on: bool, categories: &[&str]) -> Result<(), UnknownCategory> {
        if categories.is_empty() {
            self.enabled = [on; 4];
            return Ok(());
        }
        for &c in categories {
            match c {
                "logAll" => self.enabled = [on; 4],
                "logEvents" => self.enabled[0] = on,
                "logStatusWarning" => self.enabled[1] = on,
                "logStatusError" => self.enabled[2] = on,
                "logStatusFatal" => self.enabled[3] = on,
                other => {
                    return Err(UnknownCategory {
                        category: other.to_owned(),
                    });
                }
            }
        }
        Ok(())
    }
}

/// A category `fmi2SetDebugLogging` names that this FMU does not declare.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("unknown log category {category:?} (this FMU declares {})", declared())]
pub struct UnknownCategory {
    /// The category as passed.
    pub category: String,
}

/// The declared categories, comma-separated.
fn declared() -> String {
    let known: Vec<&str> = CATEGORIES.iter().map(|c| c.0).collect();
    known.join(", ")
}
