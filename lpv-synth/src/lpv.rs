//! Gridded LPV plants. The gridded controllers they yield are in the controller-file layout of
//! `lpv-file` ([`GriddedController`]), the one auv.fmu reads.

pub use lpv_file::{Grid, GriddedController, INTERPOLATION};

use crate::SynthError;
use crate::ss::StateSpace;

/// A quasi-LPV plant that can be frozen at any scheduling point.
pub trait LpvPlant {
    /// Names of the scheduling variables, one per grid axis.
    fn scheduling(&self) -> Vec<String>;
    /// Names of the controller inputs (tracking errors), one per plant output.
    fn error_names(&self) -> Vec<String>;
    /// Names of the controller outputs (plant inputs).
    fn input_names(&self) -> Vec<String>;
    /// The plant frozen at scheduling point `rho`.
    fn at(&self, rho: &[f64]) -> Result<StateSpace, SynthError>;
}
