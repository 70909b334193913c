//! The safe interface a model implements; the runtime turns it into an FMI 2.0 and 3.0 CS slave.

use std::path::{Path, PathBuf};

use serde::{Serialize, de::DeserializeOwned};

use crate::table::{Table, Values};

/// The most internal sub-steps (integration steps, controller updates) one `fmi2DoStep` may take:
/// beyond, the step is refused as unbounded work (at 1 ms sub-steps, a step of 10^4 s).
pub const MAX_SUBSTEPS_PER_STEP: f64 = 1e7;

/// Refuses a step of `h` seconds that would take more than [`MAX_SUBSTEPS_PER_STEP`] sub-steps of
/// `finest` seconds (`what` names the variable that sets `finest`).
pub fn check_step_work(h: f64, finest: f64, what: &'static str) -> Result<(), TooMuchWork> {
    let n = h / finest;
    if n.is_finite() && n <= MAX_SUBSTEPS_PER_STEP {
        Ok(())
    } else {
        Err(TooMuchWork { h, n, finest, what })
    }
}

/// A step refused by [`check_step_work`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "a step of {h} s would take {n:.3e} sub-steps of {finest} s ({what}), more than the bound {MAX_SUBSTEPS_PER_STEP:e}: take shorter communication steps"
)]
pub struct TooMuchWork {
    /// The communication step (s).
    pub h: f64,
    /// The number of sub-steps it would take.
    pub n: f64,
    /// The shortest sub-step (s).
    pub finest: f64,
    /// The variable that sets `finest`.
    pub what: &'static str,
}

/// A resource location or file that could not be read ([`Resources::read`],
/// [`crate::resources::uri_to_path`]).
#[derive(Debug, thiserror::Error)]
pub enum ResourceError {
    /// The importer passed no resource location.
    #[error("resource {0:?} needed, but fmuResourceLocation was NULL")]
    NoLocation(String),
    /// The file could not be read.
    #[error("cannot read resource {}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// An `fmuResourceLocation` that is not a `file:` URI.
    #[error("fmuResourceLocation {uri:?} is not a file: URI")]
    NotFileUri {
        /// The URI.
        uri: String,
    },
    /// An `fmuResourceLocation` with a `%` not followed by two hex digits.
    #[error("fmuResourceLocation {uri:?} has a bad %-escape")]
    BadEscape {
        /// The URI.
        uri: String,
    },
    /// An `fmuResourceLocation` whose decoded bytes are not UTF-8.
    #[error("fmuResourceLocation {uri:?} is not UTF-8 after decoding")]
    NotUtf8 {
        /// The URI.
        uri: String,
    },
}

/// Static facts about a model, written into its modelDescription.xml.
#[derive(Debug, Clone, Copy)]
pub struct ModelInfo {
    /// `modelName`.
    pub name: &'static str,
    /// `CoSimulation/@modelIdentifier`: also the name of the shared library.
    pub identifier: &'static str,
    /// `description`.
    pub description: &'static str,
    /// DefaultExperiment: start, stop and step (s).
    pub default_experiment: (f64, f64, f64),
}

/// Where an instance finds its resources (the unpacked FMU's `resources/` folder), if the
/// importer gave a location.
#[derive(Debug, Clone, Default)]
pub struct Resources {
    /// The unpacked `resources/` folder, if the importer gave its location.
    pub dir: Option<PathBuf>,
}

impl Resources {
    /// Reads a resource file; the error names the file.
    pub fn read(&self, name: &str) -> Result<Vec<u8>, ResourceError> {
        let dir = self
            .dir
            .as_deref()
            .ok_or_else(|| ResourceError::NoLocation(name.to_owned()))?;
        let path = dir.join(name);
        std::fs::read(&path).map_err(|source| ResourceError::Read { path, source })
    }

    /// The resources folder, if the importer gave its location.
    pub fn dir(&self) -> Option<&Path> {
        self.dir.as_deref()
    }
}

/// What a model may say while it works: warnings and informational lines reach the importer's
/// logger (under `logStatusWarning` and `logEvents`), subject to `fmi2SetDebugLogging`.
#[derive(Debug, Default)]
pub struct Context {
    /// Current simulation time (s).
    pub time: f64,
    pub(crate) messages: Vec<(crate::log::Level, String)>,
}

impl Context {
    /// A context at simulation time `time` (s), with nothing said yet.
    pub fn new(time: f64) -> Self {
        Context {
            time,
            messages: Vec::new(),
        }
    }

    /// Says a warning (logged under `logStatusWarning`, status `fmi2Warning`).
    pub fn warn(&mut self, message: impl Into<String>) {
        self.messages
            .push((crate::log::Level::Warning, message.into()));
    }

    /// Says an informational line (logged under `logEvents`).
    pub fn info(&mut self, message: impl Into<String>) {
        self.messages
            .push((crate::log::Level::Info, message.into()));
    }

    /// Lines said so far (level, text): for tests and importers of the Rust API.
    pub fn messages(&self) -> impl Iterator<Item = (&crate::log::Level, &str)> {
        self.messages.iter().map(|(l, m)| (l, m.as_str()))
    }
}

/// A model: physics plus one declarative table of its variables.
///
/// The runtime owns the [`Values`] of all variables; the model reads its inputs and parameters
/// from them and writes its outputs into them. The model value itself is the rest of the state
/// (serialised whole for `fmi2SerializeFMUstate`, hence the serde bounds).
pub trait Model: Sized + Send + Clone + Serialize + DeserializeOwned + 'static {
    /// What is fixed at export (number of agents, ...). Stored in `resources/config.json`.
    type Config: Serialize + DeserializeOwned + Default + Clone + std::fmt::Debug + PartialEq;

    /// Static facts for the modelDescription.xml.
    const INFO: ModelInfo;

    /// What the model's calls can fail with. The runtime logs its `Display` text (naming the
    /// variable and the value) and returns `fmi2Error` (or NULL from `fmi2Instantiate`).
    type Error: std::fmt::Display;

    /// Declares every variable of this configuration into `table` and returns the model with its
    /// handles. Called at export (for the XML and docs) and at instantiation (for dispatch).
    fn declare(config: &Self::Config, table: &mut Table) -> Self;

    /// Called once at instantiation, with the resources (e.g. a controller file). A failure
    /// makes `fmi2Instantiate` return NULL with the message logged.
    fn load(&mut self, resources: &Resources) -> Result<(), Self::Error> {
        let _ = resources;
        Ok(())
    }

    /// After a stored FMU state replaced the model (`fmi2SetFMUstate`), takes back from `live`
    /// what [`Model::load`] prepared from this instance's own resources: a stored state may come
    /// from another process, whose resource folder is gone. Default: nothing to take back.
    fn rebind(&mut self, live: &Self) {
        let _ = live;
    }

    /// Refuses a stored state (from `fmi2DeSerializeFMUstate`, after [`Model::rebind`]) that the
    /// next call could not handle: non-finite or inconsistent internal state, or one that would
    /// make the next step's work unbounded. `values` are the state's, already checked against
    /// the table (types, min/max, finiteness). Default: nothing beyond that check.
    fn check_state(&self, values: &Values) -> Result<(), Self::Error> {
        let _ = values;
        Ok(())
    }

    /// Sets the internal state from the parameters; must be idempotent. Called before values are
    /// read in initialisation mode and at `fmi2ExitInitializationMode`. An error names the
    /// variable and the value.
    fn initialize(&mut self, values: &mut Values, ctx: &mut Context) -> Result<(), Self::Error>;

    /// Writes the outputs from the state and current inputs. Called lazily, once before values
    /// are read after anything changed (a set, a step, initialisation, a restored FMU state):
    /// reads in between return what it wrote, so each output is computed once per step.
    fn outputs(&mut self, values: &mut Values, ctx: &mut Context) -> Result<(), Self::Error>;

    /// Advances the state from `ctx.time` to `ctx.time + h` (h > 0, finite), inputs held. The
    /// outputs in `values` may be stale here ([`Model::outputs`] is not called before a step):
    /// a step must not read what `outputs` writes.
    fn step(&mut self, values: &mut Values, h: f64, ctx: &mut Context) -> Result<(), Self::Error>;
}
