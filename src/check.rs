//! `shoal check`: our own validation of any FMI 2.0 CS FMU: the archive, the XML against our
//! rules, the binary's symbols, and a short run through the importer.

use std::path::Path;
use std::sync::{Arc, Mutex, mpsc};
use std::time::Duration;

use model_description::{Causality, ModelDescription, VariableKind};

use crate::error::{CliError, CliResult};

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
/// with the process.
pub fn check(fmu: &Path, timeout: Duration) -> CliResult<Report> {
    let mut r = Report::default();
    if !fmu.is_file() {
        return Err(CliError::Usage(format!(
            "cannot open {}: no such file",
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
    let (dir, xml) = (&unpacked.dir, &unpacked.xml);
    let md = match ModelDescription::from_xml(xml) {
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
    let so = dir
        .path()
        .join("binaries/linux64")
        .join(format!("{}.so", cs.model_identifier));
    if !so.is_file() {
        r.problems.push(format!(
            "binaries/linux64/{}.so is missing (the CoSimulation modelIdentifier names it)",
            cs.model_identifier
        ));
        return Ok(r);
    }
    let call = Arc::new(Mutex::new(String::from("dlopen")));
    let (tx, rx) = mpsc::channel();
    let resources = dir.path().join("resources");
    let (md, at) = (md.clone(), Arc::clone(&call));
    std::thread::spawn(move || {
        let mut r = Report::default();
        call_fmu(&so, &md, &resources, &at, &mut r);
        let _ = tx.send(r);
    });
    match rx.recv_timeout(timeout) {
        Ok(fmu_report) => {
            r.notes.extend(fmu_report.notes);
            r.problems.extend(fmu_report.problems);
        }
        Err(_) => {
            let call = call.lock().map(|c| c.clone()).unwrap_or_default();
            r.problems.push(format!(
                "{call} did not return within {} s (--timeout): the check gave up on the FMU",
                timeout.as_secs_f64()
            ));
            // The worker is still inside the binary: its folder is removed on the way out all
            // the same (the mapped code stays valid after unlinking on Linux), and the worker
            // ends with the process.
        }
    }
    Ok(r)
}

/// Everything that runs the FMU's code: loading the binary, its symbols, version and a short
/// run; `call` names the function under way, for the timeout report.
fn call_fmu(
    so: &Path,
    md: &ModelDescription,
    resources: &Path,
    call: &Mutex<String>,
    r: &mut Report,
) {
    let lib = match fmu_core::import::Library::open(so) {
        Ok(l) => l,
        Err(e) => {
            r.problems.push(e);
            return;
        }
    };
    let missing = lib.missing_symbols();
    if !missing.is_empty() {
        r.problems.push(format!(
            "the binary lacks {} FMI 2.0 function(s): {}",
            missing.len(),
            missing.join(", ")
        ));
        return;
    }
    match lib.version_and_platform() {
        Ok((v, p)) => {
            if v != "2.0" {
                r.problems
                    .push(format!("fmi2GetVersion returned {v:?}, expected \"2.0\""));
            }
            if p != "default" {
                r.problems.push(format!(
                    "fmi2GetTypesPlatform returned {p:?}, expected \"default\""
                ));
            }
        }
        Err(e) => r.problems.push(e),
    }
    run(&lib, md, resources, call, r);
}

/// Instantiate, set up, initialise, 10 steps, terminate, free; outputs must be finite.
fn run(
    lib: &fmu_core::import::Library,
    md: &ModelDescription,
    resources: &Path,
    call: &Mutex<String>,
    r: &mut Report,
) {
    let enter = |name: String| {
        if let Ok(mut c) = call.lock() {
            *c = name;
        }
    };
    enter("fmi2Instantiate".into());
    let uri = format!("file://{}", resources.display());
    let slave = match lib.instantiate("check", &md.guid, Some(&uri)) {
        Ok(s) => s,
        Err((e, log)) => {
            r.problems.push(format!("fmi2Instantiate: {e}"));
            for l in log {
                r.problems
                    .push(format!("  FMU log [{}]: {}", l.category, l.message));
            }
            return;
        }
    };
    let de = md.default_experiment.clone().unwrap_or_default();
    let start = de.start_time.unwrap_or(0.0);
    let h = de.step_size.unwrap_or(0.01);
    let outputs: Vec<u32> = md
        .model_variables
        .variables
        .iter()
        .filter(|v| v.causality() == Causality::Output && matches!(v.kind, VariableKind::Real(_)))
        .map(|v| v.value_reference)
        .collect();
    enter("fmi2SetupExperiment / fmi2EnterInitializationMode / fmi2ExitInitializationMode".into());
    let mut t = start;
    let mut steps = Vec::new();
    steps.push(("fmi2SetupExperiment", slave.setup_experiment(start, None)));
    steps.push((
        "fmi2EnterInitializationMode",
        slave.enter_initialization_mode(),
    ));
    steps.push((
        "fmi2ExitInitializationMode",
        slave.exit_initialization_mode(),
    ));
    for i in 0..10 {
        enter(format!(
            "fmi2DoStep (step {} of 10, t = {t} s, h = {h} s)",
            i + 1
        ));
        steps.push(("fmi2DoStep", slave.do_step(t, h)));
        t += h;
    }
    enter("fmi2GetReal / fmi2Terminate / fmi2FreeInstance".into());
    let (get_status, values) = match slave.get_real(&outputs) {
        Ok((s, v)) => (Ok(s), v),
        Err(e) => (Err(e), vec![]),
    };
    steps.push(("fmi2GetReal", get_status));
    steps.push(("fmi2Terminate", slave.terminate()));
    let mut ok = true;
    for (name, outcome) in steps {
        match outcome {
            Ok(Ok(fmu_core::Status::Ok | fmu_core::Status::Warning)) => {}
            Ok(Ok(s)) => {
                ok = false;
                r.problems.push(format!("{name} returned {s:?}"));
            }
            Ok(Err(code)) => {
                ok = false;
                r.problems
                    .push(format!("{name} returned {code}, not an fmi2Status"));
            }
            Err(e) => {
                ok = false;
                r.problems.push(e);
            }
        }
    }
    let bad: Vec<u32> = outputs
        .iter()
        .zip(&values)
        .filter(|(_, v)| !v.is_finite())
        .map(|(vr, _)| *vr)
        .collect();
    if !bad.is_empty() {
        r.problems.push(format!(
            "outputs with value references {bad:?} are not finite after 10 steps"
        ));
    }
    for l in slave.take_log() {
        if l.status >= fmu_core::Status::Error as i32 {
            r.problems
                .push(format!("FMU log [{}]: {}", l.category, l.message));
        }
    }
    drop(slave);
    if ok {
        r.notes.push(format!(
            "ran Instantiate, SetupExperiment, Enter/ExitInitializationMode, 10 DoSteps of {h} s, Terminate, FreeInstance; {} Real outputs finite",
            outputs.len()
        ));
    }
}
