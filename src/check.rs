//! `shoal check`: our own validation of any FMI 2.0 or 3.0 CS FMU: the archive, the XML against the
//! standard's rules, the binary's exported functions (read from its ELF symbols, without
//! loading it), and, in a build with the `importer` feature, a short run through rust-fmi, the
//! master's importer. An FMI 3.0 FMU gets the same, by the FMI 3.0 rules and calls (see
//! [`check_fmi3`]).
//!
//! Every finding names the section of the standard it is read from. A problem breaks a rule the
//! standard states (or the FMU fails when run as the standard says); a warning is what shoal
//! looks at beyond the letter of the standard, and does not fail the check.
//!
//! Messages come in a fixed order: the archive's, the XML rules' (in the validator's fixed
//! order), the symbols', then the run's in call order; two checks of one file print the same
//! lines.

use std::path::Path;
use std::time::Duration;

use model_description::section::*;
use model_description::{ModelDescription, Problem};

use crate::error::{CliError, CliResult};

#[cfg(feature = "importer")]
mod outputs3;
#[cfg(feature = "importer")]
mod progress;
#[cfg(feature = "importer")]
mod run;
#[cfg(feature = "importer")]
mod run3;

/// What a build without the importer says in place of the run's note, for both standards.
#[cfg(not(feature = "importer"))]
const SKIPPED: &str = "the short run (instantiate, 10 steps) was skipped: this shoal was built \
    without the `importer` feature (rebuild with `--features importer`, which needs libclang)";

/// What a check found.
#[derive(Debug, Default)]
pub struct Report {
    /// Observations that are not problems (what was run, what was skipped).
    pub notes: Vec<String>,
    /// What the standard does not forbid but may trip a tool up, each naming its section; the
    /// check passes with them.
    pub warnings: Vec<String>,
    /// What is wrong with the FMU, each naming its section; empty when it passed.
    pub problems: Vec<String>,
}

impl Report {
    /// The validator's findings on modelDescription.xml, each to its list.
    fn findings(&mut self, found: Vec<Problem>) {
        for p in found {
            let line = format!("modelDescription.xml: {p}");
            if p.is_warning() {
                self.warnings.push(line);
            } else {
                self.problems.push(line);
            }
        }
    }

    /// Whether the binary `inside` the unpacked FMU is there to be checked. Without it the FMU
    /// breaks no rule as long as it carries another implementation (sources, another
    /// platform's binary: `section`), but nothing of it can be run here.
    fn binary_present(
        &mut self,
        unpacked: &crate::archive::Unpacked,
        inside: &str,
        section: &str,
    ) -> bool {
        if unpacked.dir.path().join(inside).is_file() {
            return true;
        }
        let root = unpacked.dir.path();
        let implemented = ["binaries", "sources"]
            .iter()
            .any(|d| std::fs::read_dir(root.join(d)).is_ok_and(|mut e| e.next().is_some()));
        let why = format!("{inside} is missing (the CoSimulation modelIdentifier names it)");
        if implemented {
            self.warnings.push(format!(
                "warning: {why}: the FMU implements another platform or ships sources, so its \
                 functions and the short run were not checked ({section})"
            ));
        } else {
            self.problems.push(format!(
                "{why}, and the FMU has no other binary or sources: an FMU carries at least one \
                 implementation ({section})"
            ));
        }
        false
    }
}

/// The line of a missing CoSimulation interface: the standard lets an FMU be Model Exchange (or
/// Scheduled Execution) only, but shoal checks and runs Co-Simulation.
fn no_co_simulation(r: &mut Report, section: &str) {
    r.warnings.push(format!(
        "warning: modelDescription.xml declares no CoSimulation interface: shoal checks the \
         binary and runs Co-Simulation FMUs only, so neither was checked ({section})"
    ));
}

/// Checks `fmu`; every problem is listed, none stops the others from being looked for, except
/// where a later check needs an earlier one (no XML: no run).
///
/// The FMU's own code runs on a worker thread: if its calls have not returned after `timeout`
/// (a step that never ends), the check reports that and gives up on the thread, which ends
/// with the process. Without the `importer` feature no FMU code runs, and a note says so.
pub fn check(fmu: &Path, timeout: Duration) -> CliResult<Report> {
    let mut r = Report::default();
    // A FIFO, directory or device is refused before it is read (a FIFO would block).
    if let Err(source) = crate::regular_file::open(fmu) {
        return Err(CliError::Unopenable {
            path: fmu.to_owned(),
            source,
        });
    }
    // The same reader and rules as `simulate`: an archive one refuses, the other refuses too.
    let unpacked = match crate::archive::Archive::open(fmu).and_then(|mut a| a.unpack()) {
        Ok(u) => u,
        Err(e) => {
            r.problems.push(e.to_string());
            return Ok(r);
        }
    };
    if model_description::fmi3::fmi_version(&unpacked.xml).is_some_and(|v| v.starts_with("3.")) {
        check_fmi3(unpacked, timeout, &mut r);
        return Ok(r);
    }
    let md = match ModelDescription::from_xml(&unpacked.xml) {
        Ok(md) => md,
        Err(e) => {
            r.problems
                .push(format!("modelDescription.xml: {e} ({FMI2_SCHEMA})"));
            return Ok(r);
        }
    };
    r.findings(model_description::validate(&md));
    let Some(cs) = &md.co_simulation else {
        no_co_simulation(&mut r, FMI2_MODEL_DESCRIPTION);
        return Ok(r);
    };
    let inside = format!("binaries/linux64/{}.so", cs.model_identifier);
    if !r.binary_present(&unpacked, &inside, FMI2_DISTRIBUTION) {
        return Ok(r);
    }
    let missing = std::fs::read(unpacked.dir.path().join(&inside))
        .map_err(crate::symbols::BinaryError::Read)
        .and_then(|bytes| crate::symbols::missing_fmi2_functions(&bytes));
    match missing {
        Err(e) => {
            r.problems
                .push(format!("{inside}: {e} ({FMI2_DISTRIBUTION})"));
            return Ok(r);
        }
        Ok(missing) if !missing.is_empty() => {
            r.problems.push(format!(
                "the binary lacks {} FMI 2.0 function(s): {} (an FMU implements every function \
                 of its interfaces, {FMI2_DISTRIBUTION})",
                missing.len(),
                missing.join(", ")
            ));
            return Ok(r);
        }
        Ok(_) => {}
    }
    #[cfg(feature = "importer")]
    run::short_run(unpacked, &md, timeout, &mut r);
    #[cfg(not(feature = "importer"))]
    {
        let _ = (unpacked, timeout);
        r.notes.push(format!(
            "archive, modelDescription.xml and the 34 exported functions checked; {SKIPPED}"
        ));
    }
    Ok(r)
}

/// The note of an FMI 3.0 check's static part (its run adds its own note).
const FMI3_CHECKED: &str = "FMI 3.0: archive, modelDescription.xml (FMI 3.0 rules) and the \
    75 exported fmi3 functions checked";

/// The checks of an FMI 3.0 FMU: its XML against [`model_description::validate3`], and the 75
/// functions of the FMI 3.0 headers in `binaries/x86_64-linux/<modelIdentifier>.so`, then
/// (with the importer) the short run of [`run3`].
fn check_fmi3(unpacked: crate::archive::Unpacked, timeout: Duration, r: &mut Report) {
    let md = match model_description::fmi3::ModelDescription::from_xml(&unpacked.xml) {
        Ok(md) => md,
        Err(e) => {
            r.problems.push(format!(
                "modelDescription.xml (FMI 3.0): {e} ({FMI3_SCHEMA})"
            ));
            return;
        }
    };
    r.findings(model_description::validate3(&md));
    let Some(cs) = &md.co_simulation else {
        no_co_simulation(r, FMI3_MODEL_DESCRIPTION);
        return;
    };
    let inside = format!(
        "binaries/{}/{}.so",
        crate::fmi_version::FMI3_PLATFORM,
        cs.model_identifier
    );
    if !r.binary_present(&unpacked, &inside, FMI3_BINARIES) {
        return;
    }
    let missing = std::fs::read(unpacked.dir.path().join(&inside))
        .map_err(crate::symbols::BinaryError::Read)
        .and_then(|bytes| crate::symbols::missing_fmi3_functions(&bytes));
    match missing {
        Err(e) => {
            r.problems.push(format!("{inside}: {e} ({FMI3_BINARIES})"));
            return;
        }
        Ok(missing) if !missing.is_empty() => {
            r.problems.push(format!(
                "the binary lacks {} FMI 3.0 function(s): {} (an FMU implements every function \
                 of fmi3Functions.h, {FMI3_DISTRIBUTION})",
                missing.len(),
                missing.join(", ")
            ));
            return;
        }
        Ok(_) => r.notes.push(FMI3_CHECKED.to_owned()),
    }
    #[cfg(feature = "importer")]
    run3::short_run(unpacked, &md, timeout, r);
    #[cfg(not(feature = "importer"))]
    {
        let _ = (unpacked, timeout);
        r.notes.push(format!("FMI 3.0: {SKIPPED}"));
    }
}
