//! What an output depends on: the data behind `ModelStructure` (FMI 2.0 `Outputs` and
//! `InitialUnknowns`; FMI 3.0's `Output` and `InitialUnknown` read the same data).
//!
//! Each output block declares two things, both in terms of whole blocks of the table:
//!
//! * [`Dependencies::step`]: the inputs it reads directly (direct feed-through) once
//!   initialised. Empty means "a function of the model's state only": `dependencies=""`.
//! * [`Dependencies::initial`]: what else it reads in initialisation mode, where the knowns are
//!   the inputs and the parameters (`initial="exact"`). The default, [`Initial::Parameters`],
//!   says "every parameter", which is what a model whose `initialize` builds its state from
//!   all its parameters computes. The initial dependencies always include the step ones: the
//!   outputs are the same functions of the inputs in both modes.
//!
//! An importer that sees no `dependencies` attribute must assume an output depends on every
//! known, inputs included; OMSimulator then finds algebraic loops through every connection
//! and solves them at initialisation. These lists tell it the truth instead; the Python test
//! `test_dependencies.py` checks them numerically against the FMUs (perturb a known, watch
//! which outputs change).

/// One block an output element depends on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum On {
    /// Element `i` (of the first axis) depends on the elements of that block whose first index
    /// is `i` (e.g. `agent[i].F` on `agent[i].x[1..3]`). Both blocks are arrays over the same
    /// first axis (the agents).
    Row(usize),
    /// Every element depends on every element of that block (e.g. the flock's `energy`, a
    /// sum over the agents, on every `agent[i].F`).
    All(usize),
}

impl On {
    /// The block depended on.
    pub fn block(self) -> usize {
        match self {
            On::Row(b) | On::All(b) => b,
        }
    }
}

/// What an output depends on at initialisation, beyond its [`Dependencies::step`] inputs.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum Initial {
    /// Every parameter of the model (the default).
    #[default]
    Parameters,
    /// Only these parameter blocks (e.g. `agent[i].q_ref` on `agent[i].q0`).
    Only(Vec<On>),
}

/// What an output block depends on (see the module docs); for other blocks it is unused.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Dependencies {
    /// The inputs read directly once initialised (`Outputs`); empty: the state only.
    pub step: Vec<On>,
    /// What else is read at initialisation (`InitialUnknowns`).
    pub initial: Initial,
}
