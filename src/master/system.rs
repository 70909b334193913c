//! The system the master runs: components, connections, signals, the experiment and the
//! options, and what a run reports (its status, failure, outcome, observer).

use std::fmt;
use std::path::PathBuf;

/// A parameter value as a scenario or the command line gives it.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    /// A Real (fmi2Real).
    Real(f64),
    /// An Integer (also an Enumeration's item number).
    Integer(i64),
    /// A Boolean.
    Boolean(bool),
    /// A String (also an Enumeration's item name).
    String(String),
}

impl fmt::Display for ParamValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParamValue::Real(x) => write!(f, "{x}"),
            ParamValue::Integer(i) => write!(f, "{i}"),
            ParamValue::Boolean(b) => write!(f, "{b}"),
            ParamValue::String(s) => write!(f, "{s:?}"),
        }
    }
}

/// One component: an FMU file, an instance name, parameter values (applied in this order).
#[derive(Debug, Clone)]
pub struct ComponentSpec {
    /// Instance name: non-empty, without '.'.
    pub name: String,
    /// The .fmu file.
    pub fmu: PathBuf,
    /// Parameter values by modelDescription name, applied in this order.
    pub params: Vec<(String, ParamValue)>,
}

/// `component.variable`, split.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct VarRef {
    /// The component's instance name.
    pub component: String,
    /// The variable's modelDescription name.
    pub variable: String,
}

impl VarRef {
    /// `component.variable`.
    pub fn new(component: &str, variable: &str) -> Self {
        VarRef {
            component: component.into(),
            variable: variable.into(),
        }
    }
}

impl fmt::Display for VarRef {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}.{}", self.component, self.variable)
    }
}

/// An output feeding an input.
#[derive(Debug, Clone, PartialEq)]
pub struct Connection {
    /// The output.
    pub from: VarRef,
    /// The input it feeds.
    pub to: VarRef,
}

/// Start, stop and macro step (s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Experiment {
    /// Start time (s).
    pub start: f64,
    /// Stop time (s).
    pub stop: f64,
    /// Macro step (s).
    pub step: f64,
}

/// A system of FMUs.
#[derive(Debug, Clone)]
pub struct System {
    /// The components, stepped in this order.
    pub components: Vec<ComponentSpec>,
    /// Output-to-input connections.
    pub connections: Vec<Connection>,
    /// Start, stop and macro step.
    pub experiment: Experiment,
    /// Outputs recorded besides the connected ones (e.g. `flock.lambda2`).
    pub record: Vec<VarRef>,
    /// Inputs the master drives with a function of time (held over each step, like any
    /// input), for an embedding application or a test (SSP 1.0 cannot express them: a
    /// scenario's references are FMUs).
    pub signals: Vec<Signal>,
}

/// A function of time (s) that the master writes into an input before every step.
pub type SignalFn = std::sync::Arc<dyn Fn(f64) -> f64 + Send + Sync>;

/// A master-driven input: the master knows no particular signal, the layer that builds the
/// system (an embedding application, a test's ramp) supplies the function.
#[derive(Clone)]
pub struct Signal {
    /// The Real input it drives.
    pub to: VarRef,
    /// Its value at time t (s).
    pub at: SignalFn,
}

impl fmt::Debug for Signal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Signal -> {}", self.to)
    }
}

/// How the components exchange values within a macro step. One enum for the scenario files
/// (`coupling = "gauss-seidel"`) and the command line (`--coupling gauss-seidel`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Coupling {
    #[default]
    /// Every component steps from the outputs at t; outputs are exchanged after the step.
    Jacobi,
    /// Component by component (stage by stage), each reading the freshest outputs.
    GaussSeidel,
    /// OMSimulator's order: every component steps as in Jacobi, then the inputs are updated from
    /// the new outputs, feed-through outputs read after the inputs they depend on.
    ///
    /// OMSimulator's fixed-step `oms-ma` master (SystemWC::doStep) steps every component from t
    /// with the inputs it holds, then walks the dependency-sorted connections once, setting each
    /// input from its output at t + h; an output that depends directly on an input (field.fmu's
    /// samples on the vehicle's `x`) is so read after that input was set. shoal repeats passes
    /// of set-and-read, stage by stage, until no output changes: the same values for any system
    /// without an algebraic loop (one is refused at run time). The same update follows
    /// initialisation, as OMSimulator's does before its first step. Without feed-through this
    /// is Jacobi; with it, a component reads at t the feed-through outputs of t, where Jacobi
    /// hands it those of t - h. Its communication points are OMSimulator's too,
    /// t = min(t + h, stop) while t < stop (with [`InitialInputs::Zero`], fmpy's), so that a run
    /// reproduces OMSimulator's to the bit.
    StepThenPropagate,
}

/// What the connected inputs hold in the first step. One enum for the scenario files
/// (`initial_inputs = "zero"`) and the command line (`--initial-inputs zero`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum InitialInputs {
    /// Connected inputs start at the outputs' initial values (exchanged during initialisation).
    #[default]
    Outputs,
    /// Connected inputs are 0.0 in the first step: fmpy's `simulate_ssp` convention.
    Zero,
}

#[derive(Debug, Clone)]
/// How the master runs a system.
pub struct Options {
    /// Exchange order within a step.
    pub coupling: Coupling,
    /// What connected inputs hold in the first step.
    pub initial: InitialInputs,
    /// Threads stepping the parallel stages (1: everything on the calling thread).
    pub threads: usize,
    /// Stops the run at its next communication point once stopped, from any thread (the
    /// status is then [`Status::Interrupted`]); it also knows the FMU call each instance is in.
    pub stop: crate::stop::StopToken,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            coupling: Coupling::Jacobi,
            initial: InitialInputs::Outputs,
            threads: 1,
            stop: crate::stop::StopToken::new(),
        }
    }
}

/// A system that cannot be set up (bad file, name, type, value): nothing was run.
#[derive(Debug, Clone, PartialEq)]
pub struct SetupError(pub String);

impl fmt::Display for SetupError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for SetupError {}

/// A component call that failed during the run.
#[derive(Debug, Clone, PartialEq)]
pub struct Failure {
    /// The instance name.
    pub instance: String,
    /// The FMI function that failed, e.g. `fmi2DoStep`.
    pub function: String,
    /// Communication point of the call (s).
    pub time: f64,
    /// The returned status, e.g. `fmi2Error`.
    pub status: String,
    /// The FMU's last log lines.
    pub log: Vec<String>,
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} failed in {} at t = {} s ({})",
            self.instance, self.function, self.time, self.status
        )?;
        if self.log.is_empty() {
            write!(f, "; the FMU logged nothing")
        } else {
            write!(f, "; its last log lines:")?;
            for l in &self.log {
                write!(f, "\n    {l}")?;
            }
            Ok(())
        }
    }
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Status {
    /// Reached the stop time.
    Completed,
    /// A component call failed.
    Failed(Failure),
    /// Stopped by its [`Options::stop`] token (shoal: by Ctrl-C).
    Interrupted,
    /// The observer could not take a sample (e.g. the disk is full).
    ObserverFailed(String),
    /// A second Ctrl-C gave up waiting for an FMU call that did not return (the reason).
    GaveUp(String),
}

impl Status {
    /// One word for the summary: completed, failed or interrupted.
    pub fn word(&self) -> &'static str {
        match self {
            Status::Completed => "completed",
            Status::Failed(_) => "failed",
            Status::Interrupted => "interrupted",
            Status::ObserverFailed(_) => "failed",
            Status::GaveUp(_) => "interrupted",
        }
    }
}

/// The end of a run.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// How the run ended.
    pub status: Status,
    /// Time of the last completed communication point.
    pub time: f64,
    /// Communication steps completed.
    pub steps: u64,
    /// Wall-clock time of the run (s).
    pub wall_s: f64,
    /// Part of `wall_s` spent loading, instantiating and initialising the FMUs.
    pub setup_s: f64,
}

/// Receives the recorded values (column order of [`Observer::columns`]).
pub trait Observer {
    /// The recorded columns' names (`component.variable`), once before the first sample.
    fn columns(&mut self, names: &[String]);
    /// One row: the time and the values at that time.
    fn sample(&mut self, time: f64, values: &[f64]) -> std::io::Result<()>;
    /// Called after every macro step (for a progress bar).
    fn progress(&mut self, _time: f64, _wall_s: f64) {}
}
