//! The errors of scenario and system files: the file, the line and key, the value and the rule
//! it breaks, so that a caller can match on them and the user reads one sentence.

use std::path::PathBuf;

use crate::toml_lines::KeyAt;

use super::MAX_BOX_M;
use super::system_file::MAX_COMPONENTS;

/// A scenario or system file that cannot be read or is refused.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file cannot be read.
    #[error("{}: cannot read: {source}", file.display())]
    Read {
        /// The file.
        file: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Not TOML of the file's schema (the parser names the line and key).
    #[error("{}: {source}", file.display())]
    Parse {
        /// The file.
        file: PathBuf,
        /// The parser's reason.
        source: toml::de::Error,
    },
    /// A `[current]` in a scenario without vehicles.
    #[error(
        "{}: [current] acts on vehicles, and vehicles.model = \"perfect\" has none",
        file.display()
    )]
    CurrentWithoutVehicles {
        /// The file.
        file: PathBuf,
    },
    /// A `[current]` current.fmu would refuse (its own rule, checked before any FMU runs).
    #[error("{}: [current]: {source}", file.display())]
    Current {
        /// The file.
        file: PathBuf,
        /// current.fmu's reason, naming the variable and value.
        source: fmu_current::CurrentError,
    },
    /// A `[helix]` reference.fmu would refuse (its own rule, checked before any FMU runs).
    #[error("{}: [helix]: {source}", file.display())]
    Helix {
        /// The file.
        file: PathBuf,
        /// reference.fmu's reason, naming the variable and value.
        source: fmu_reference::ReferenceError,
    },
    /// A `[helix]` without its one vehicle.
    #[error("{}: [helix] needs its one vehicle (agents = 1)", file.display())]
    HelixVehicle {
        /// The file.
        file: PathBuf,
    },
    /// A NaN or an infinity.
    #[error("{}: {at} = {text}: must be a finite number", file.display())]
    NotFinite {
        /// The file.
        file: PathBuf,
        /// `line N: key`.
        at: String,
        /// The number as written.
        text: String,
    },
    /// A key whose value breaks a rule.
    #[error("{}: {at}: {rule}", file.display())]
    Invalid {
        /// The file.
        file: PathBuf,
        /// The line and key.
        at: KeyAt,
        /// The value and the rule it breaks (boxed: the largest part, and every loader
        /// returns this error).
        rule: Box<Rule>,
    },
    /// A flock gain flock.fmu would refuse (its own rule, checked before any FMU runs).
    #[error(
        "{}: {at}: {value}{} {reason}",
        file.display(),
        if *default { " (flock.fmu's default)" } else { "" }
    )]
    Flock {
        /// The file.
        file: PathBuf,
        /// The line and key (`flock.d` or `flock.set.d`).
        at: KeyAt,
        /// The value.
        value: f64,
        /// Whether the file leaves it at flock.fmu's default.
        default: bool,
        /// flock.fmu's rule.
        reason: &'static str,
    },
    /// Any other refusal of the flock's parameters.
    #[error("{}: [flock]: {source}", file.display())]
    FlockParameters {
        /// The file.
        file: PathBuf,
        /// flock.fmu's reason.
        source: fmu_flock::FlockError,
    },
    /// A parameter value of a type no FMU variable has.
    #[error(
        "{}: {key} = {value}: a parameter value is a number, boolean or string",
        file.display()
    )]
    Parameter {
        /// The file.
        file: PathBuf,
        /// The key.
        key: String,
        /// The value.
        value: toml::Value,
    },
    /// A variable reference without a component.
    #[error("{}: {key} = {value:?}: expected component.variable", file.display())]
    Reference {
        /// The file.
        file: PathBuf,
        /// The key.
        key: &'static str,
        /// The value.
        value: String,
    },
}

/// The rule a scenario or system file's value breaks, with the value (and the bound).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Rule {
    /// `experiment.start`.
    #[error("{start} s must be finite and within 1e15 s")]
    Start {
        /// The start (s).
        start: f64,
    },
    /// `experiment.stop`.
    #[error("{stop} s must be finite and after start = {start} s")]
    Stop {
        /// The stop (s).
        stop: f64,
        /// The start (s).
        start: f64,
    },
    /// `experiment.step` not positive.
    #[error("step = {step} s must be finite and > 0")]
    Step {
        /// The step (s).
        step: f64,
    },
    /// More steps than a double counts.
    #[error(
        "{span} s in steps of {step} s is {steps} steps, more than the 2^53 a double counts exactly"
    )]
    Uncountable {
        /// stop - start (s).
        span: f64,
        /// The step (s).
        step: f64,
        /// The number of steps.
        steps: f64,
    },
    /// A step below the smallest fraction of the span.
    #[error(
        "step = {step} s must be > 0 and at least {min_ratio:e} of stop - start = {span} s (more steps need --max-steps)"
    )]
    StepTooSmall {
        /// The step (s).
        step: f64,
        /// The smallest step / span.
        min_ratio: f64,
        /// stop - start (s).
        span: f64,
    },
    /// More steps than `--max-steps`.
    #[error("{span} s in steps of {step} s is {steps} steps, more than --max-steps {max_steps}")]
    TooManySteps {
        /// stop - start (s).
        span: f64,
        /// The step (s).
        step: f64,
        /// The number of steps.
        steps: f64,
        /// The bound.
        max_steps: u64,
    },
    /// `agents`.
    #[error("{agents} must be 1..=10000")]
    Agents {
        /// The number given.
        agents: usize,
    },
    /// `dim`.
    #[error("{dim} must be 2 or 3")]
    Dim {
        /// The number given.
        dim: usize,
    },
    /// A helix scenario of several or perfect vehicles.
    #[error("a helix scenario has one real vehicle (agents = 1, model hippocampus)")]
    Helix,
    /// `field.c_f`.
    #[error("{c_f} must be >= 0")]
    FieldGain {
        /// The gain.
        c_f: f64,
    },
    /// A Gaussian source of negative width.
    #[error("source {number}: width {width:?} [1/m^2] must be >= 0")]
    SourceWidth {
        /// The source, 1-based.
        number: usize,
        /// Its inverse squared widths (1/m^2).
        width: [f64; 3],
    },
    /// A Gaussian field without sources.
    #[error("kind {kind} needs at least one source")]
    NoSource {
        /// The field kind.
        kind: &'static str,
    },
    /// A quadratic field with sources.
    #[error("a quadratic field has no Gaussian sources (use centre, weight)")]
    QuadraticSources,
    /// Neither a helix nor a field and a flock.
    #[error("give either [helix], or both [field] and [flock]")]
    Layout,
    /// `initial.min_separation`.
    #[error("{separation} m must be >= 0")]
    Separation {
        /// The separation (m).
        separation: f64,
    },
    /// A corner of the box of random positions beyond [`MAX_BOX_M`].
    #[error("{corner:?} m: the box of random positions must lie within +-{MAX_BOX_M:e} m")]
    BoxBound {
        /// The corner (m).
        corner: [f64; 3],
    },
    /// `initial.positions` of another length than `agents`.
    #[error("positions has {entries} entries for {agents} agents")]
    Positions {
        /// The entries given.
        entries: usize,
        /// The agents.
        agents: usize,
    },
    /// Neither positions nor a box.
    #[error("give positions, or min and max of the box to draw them from")]
    NoBox,
    /// A box whose max does not exceed its min.
    #[error("max {max:?} must exceed min {min:?}")]
    EmptyBox {
        /// The lower corner (m).
        min: [f64; 3],
        /// The upper corner (m).
        max: [f64; 3],
    },
    /// No room for the agents at the separation.
    #[error("cannot place {agents} agents {separation} m apart in the box {min:?}..{max:?}")]
    NoRoom {
        /// The agents.
        agents: usize,
        /// The separation (m).
        separation: f64,
        /// The lower corner (m).
        min: [f64; 3],
        /// The upper corner (m).
        max: [f64; 3],
    },
    /// `copies = 0`.
    #[error("0 (component {component}): give at least 1, or leave copies out")]
    NoCopies {
        /// The component.
        component: String,
    },
    /// More components than a system may have.
    #[error(
        "{copies} (component {component}) makes {total} components, more than the {MAX_COMPONENTS} a system may have"
    )]
    TooManyComponents {
        /// Its copies.
        copies: usize,
        /// The component.
        component: String,
        /// The components with it.
        total: usize,
    },
}
