//! shoal as a library: the co-simulation master, scenarios and system files, the results a run
//! writes, the FMU export and the SSP writer. The `shoal` binary (src/main.rs) is only its
//! command-line front end.
//!
//! The crates below it: `fmu-field`, `fmu-flock` and `fmu-auv` (the models, as FMUs through
//! `fmu-core`), `model-description` (modelDescription.xml and SSP types) and `lpv-synth` (the
//! controller synthesis). ARCHITECTURE.md draws the graph.
#![forbid(unsafe_code)]
#![warn(missing_docs)]
// A build without some features leaves helpers of the commands it omits unused.
#![cfg_attr(
    not(all(feature = "simulate", feature = "synthesize")),
    allow(dead_code)
)]

/// `println!` that gives up quietly when stdout is gone (`shoal synthesize | head`): the work is
/// done and written by then, and `println!` would panic on the broken pipe.
#[macro_export]
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

#[cfg(feature = "simulate")]
mod animate;
mod archive;
mod array_size;
pub mod check;
#[cfg(feature = "simulate")]
mod digest;
pub mod error;
pub mod export;
mod export_options;
#[cfg(feature = "importer")]
pub mod fatal;
#[cfg(feature = "simulate")]
mod fit;
#[cfg(feature = "importer")]
mod fmi3_annotations;
mod fmi_version;
pub mod interface;
mod interface_section;
pub mod interrupt;
#[cfg(feature = "importer")]
pub mod logs;
#[cfg(feature = "simulate")]
pub mod master;
pub mod models;
mod package;
#[cfg(feature = "simulate")]
mod plots;
#[cfg(feature = "simulate")]
pub mod python_host;
mod regular_file;
#[cfg(feature = "simulate")]
pub mod results;
#[cfg(feature = "simulate")]
pub mod scenario;
#[cfg(feature = "simulate")]
pub mod simulate;
#[cfg(feature = "simulate")]
pub mod ssp;
#[cfg(feature = "simulate")]
mod ssp_error;
#[cfg(feature = "simulate")]
mod stability;
pub mod stop;
#[cfg(feature = "simulate")]
pub mod swarm_geometry;
mod symbols;
#[cfg(feature = "synthesize")]
pub mod synthesize;
#[cfg(feature = "simulate")]
mod toml_lines;
#[cfg(feature = "simulate")]
mod vehicle_identification;
