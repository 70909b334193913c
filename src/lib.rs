//! shoal as a library: the co-simulation master, scenarios and system files, the results a run
//! writes, the FMU export and the SSP writer. The `shoal` binary (src/main.rs) is only its
//! command-line front end.
//!
//! The crates below it: `fmu-field`, `fmu-flock` and `fmu-auv` (the models, as FMUs through
//! `fmu-core`), `model-description` (modelDescription.xml and SSP types) and `lpv-synth` (the
//! controller synthesis). ARCHITECTURE.md draws the graph.

#![warn(missing_docs)]

/// `println!` that gives up quietly when stdout is gone (`shoal synthesize | head`): the work is
/// done and written by then, and `println!` would panic on the broken pipe.
#[macro_export]
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

mod animate;
mod archive;
pub mod check;
mod digest;
pub mod error;
pub mod export;
mod fit;
pub mod interface;
pub mod master;
mod package;
mod plots;
pub mod results;
pub mod scenario;
pub mod simulate;
pub mod ssp;
mod stability;
pub mod synthesize;
mod toml_lines;
