//! `shoal check`: our own validation of any FMI 2.0 CS FMU: the archive, the XML against our
//! rules, the binary's exported functions (read from its ELF symbols, without loading it), and,
//! in a build with the `importer` feature, a short run through rust-fmi, the master's importer.
//! An FMI 3.0 FMU gets the same, by the FMI 3.0 rules and calls (see [`check_fmi3`]).
//!
//! Messages come in a fixed order: the archive's, the XML rules' (in the validator's fixed
//! order), the symbols', then the run's in call order; two checks of one file print the same
//! lines.

use std::path::Path;
use std::time::Duration;

use model_description::ModelDescription;

use crate::error::{CliError, CliResult};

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
    /// What is wrong with the FMU; empty when it passed.
    pub problems: Vec<String>,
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
    if let Err(e) = crate::regular_file::open(fmu) {
        return Err(CliError::Usage(format!(
            "cannot open {}: {e}",
            fmu.display()
        )));
    }
    // The same reader and rules as `simulate`: an archive one refuses, the other refuses too.
    let unpacked = match crate::archive::Archive::open(fmu).and_then(|mut a| a.unpack()) {
        Ok(u) => u,
        Err(e) => {
            r.problems.push(e);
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
            r.problems.push(format!("modelDescription.xml: {e}"));
            return Ok(r);
        }
    };
    for p in model_description::validate(&md) {
        r.problems.push(format!("modelDescription.xml: {p}"));
    }
    let Some(cs) = &md.co_simulation else {
        r.problems
            .push("modelDescription.xml declares no CoSimulation interface".into());
        return Ok(r);
    };
    let inside = format!("binaries/linux64/{}.so", cs.model_identifier);
    let so = unpacked.dir.path().join(&inside);
    if !so.is_file() {
        r.problems.push(format!(
            "{inside} is missing (the CoSimulation modelIdentifier names it)"
        ));
        return Ok(r);
    }
    let missing = std::fs::read(&so)
        .map_err(|e| format!("cannot read it: {e}"))
        .and_then(|bytes| crate::symbols::missing_fmi2_functions(&bytes));
    match missing {
        Err(e) => {
            r.problems.push(format!("{inside}: {e}"));
            return Ok(r);
        }
        Ok(missing) if !missing.is_empty() => {
            r.problems.push(format!(
                "the binary lacks {} FMI 2.0 function(s): {}",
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
                "modelDescription.xml (FMI 3.0): {e} (shoal reads the Float64, Int32, Boolean, \
                 String and Enumeration variables of FMI 3.0, not the other types)"
            ));
            return;
        }
    };
    for p in model_description::validate3(&md) {
        r.problems.push(format!("modelDescription.xml: {p}"));
    }
    let Some(cs) = &md.co_simulation else {
        r.problems
            .push("modelDescription.xml declares no CoSimulation interface".into());
        return;
    };
    let inside = format!(
        "binaries/{}/{}.so",
        crate::package::FMI3_PLATFORM,
        cs.model_identifier
    );
    let so = unpacked.dir.path().join(&inside);
    if !so.is_file() {
        r.problems.push(format!(
            "{inside} is missing (the CoSimulation modelIdentifier names it)"
        ));
        return;
    }
    let missing = std::fs::read(&so)
        .map_err(|e| format!("cannot read it: {e}"))
        .and_then(|bytes| crate::symbols::missing_fmi3_functions(&bytes));
    match missing {
        Err(e) => {
            r.problems.push(format!("{inside}: {e}"));
            return;
        }
        Ok(missing) if !missing.is_empty() => {
            r.problems.push(format!(
                "the binary lacks {} FMI 3.0 function(s): {}",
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
