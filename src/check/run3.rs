//! The short run of `shoal check` for an FMI 3.0 Co-Simulation FMU, through rust-fmi's FMI 3.0
//! import like the master's: load the binary, fmi3InstantiateCoSimulation, enter and exit
//! Initialization Mode, 10 fmi3DoStep, read every output of every type rust-fmi reads (whole
//! arrays, [`super::outputs3`]), terminate, free. The worker thread, timeout, call naming and
//! log capture are the FMI 2.0 run's ([`super::run`]); what differs is the standard's calls.
//!
//! Why not the master's `FmuFile`/`Unit`: they exist only with the `simulate` feature (check
//! runs with `importer` alone), they stop at the first bad status where the check reports
//! every call's, and they unpack the FMU a second time.

use std::time::Duration;

use fmi::fmi3::import::Fmi3Import;
use fmi::fmi3::instance::InstanceCS;
use fmi::fmi3::{CoSimulation, Common, Fmi3Error, Fmi3Model};
use fmi::traits::FmiImport;
use model_description::fmi3::ModelDescription;
use model_description::section::{
    FMI3_BINARIES, FMI3_INSTANTIATE, FMI3_PLATFORM_TYPES, FMI3_SCHEMA, FMI3_STATUS, FMI3_STEP_MODE,
    FMI3_VERSION,
};

use super::Report;
use super::outputs3::Outputs;
use super::progress::Progress;
use super::run::{
    Calls, DEFAULT_STEP, INSTANCE, chain, enter, logged_errors, on_worker, unexpected_string,
};
use crate::archive::Unpacked;
use crate::{fatal, logs};
use fmu_core::host::StringFunction;

/// Runs the FMU on a worker thread; after `timeout` the check reports the call under way.
pub fn short_run(unpacked: Unpacked, md: &ModelDescription, timeout: Duration, r: &mut Report) {
    let md = md.clone();
    on_worker(unpacked, timeout, r, move |unpacked, at, r| {
        logs::install(false);
        logs::clear(INSTANCE);
        // rust-fmi's FMI 3.0 logger does not say which instance logged (see `logs`): every
        // call of this thread is the check's instance's.
        logs::within(logs::Caller::of(INSTANCE), || {
            call_fmu(unpacked, &md, at, r)
        })
    });
}

fn status_name(e: &Fmi3Error) -> &'static str {
    match e {
        Fmi3Error::Discard => "fmi3Discard",
        Fmi3Error::Error => "fmi3Error",
        Fmi3Error::Fatal => "fmi3Fatal",
    }
}

/// Everything that runs the FMU's code; `call` names the function under way.
fn call_fmu(unpacked: Unpacked, md: &ModelDescription, call: &Progress, r: &mut Report) {
    // (rust-fmi reads a copy without the elements inside <Annotation>s.)
    let for_rust_fmi = crate::fmi3_annotations::for_rust_fmi(&unpacked.xml);
    let import = match Fmi3Import::new(unpacked.dir, &for_rust_fmi) {
        Ok(i) => i,
        // rust-fmi's reader is stricter than the schema (it refuses some attributes the
        // standard allows): what it refuses is the importer's limit, judged above by the rules.
        Err(e) => {
            r.warnings.push(format!(
                "warning: the short run was skipped: rust-fmi, shoal's importer, cannot read \
                 modelDescription.xml (FMI 3.0): {}; shoal simulate cannot load this FMU either \
                 ({FMI3_SCHEMA})",
                chain(&e)
            ));
            return;
        }
    };
    enter(
        call,
        "loading the binary and fmi3InstantiateCoSimulation".into(),
    );
    let so = md
        .co_simulation
        .as_ref()
        .map(|cs| {
            format!(
                "binaries/{}/{}.so",
                crate::fmi_version::FMI3_PLATFORM,
                cs.model_identifier
            )
        })
        .unwrap_or_default();
    // No event mode, no early return, no intermediate variables: what a fixed-step master asks.
    let mut inst = match import.instantiate_cs(INSTANCE, false, true, false, false, &[]) {
        Ok(i) => i,
        Err(fmi::Error::LibLoading { source }) => {
            r.problems.push(format!(
                "cannot load {so}: {} ({FMI3_BINARIES})",
                chain(&source)
            ));
            return;
        }
        Err(fmi::Error::Instantiation) => {
            r.problems.push(format!(
                "fmi3InstantiateCoSimulation returned NULL (no instance) ({FMI3_INSTANTIATE})"
            ));
            logged_errors(r);
            return;
        }
        Err(e) => {
            r.problems
                .push(format!("fmi3InstantiateCoSimulation: {}", chain(&e)));
            logged_errors(r);
            return;
        }
    };
    enter(call, "fmi3GetVersion".into());
    let id = md
        .co_simulation
        .as_ref()
        .map_or("", |cs| &cs.model_identifier);
    let returned = unexpected_string(&import, id, StringFunction::Fmi3GetVersion, "3.0");
    if let Some(p) = returned.problem() {
        r.problems.push(format!("{p} ({FMI3_VERSION})"));
    }
    if run(&mut inst, md, call, r) {
        fatal::abandon(inst);
    } else {
        enter(call, "fmi3FreeInstance".into());
        drop(inst);
    }
    logged_errors(r);
}

/// Initialise, 10 steps, read the outputs (the floating-point ones finite), terminate; whether
/// a call returned fmi3Fatal (then the run stopped there).
fn run(inst: &mut InstanceCS, md: &ModelDescription, call: &Progress, r: &mut Report) -> bool {
    let de = md.default_experiment.clone().unwrap_or_default();
    let start = de.start_time.unwrap_or(0.0);
    let (h, step_from) = match de.step_size {
        Some(h) => (h, "the DefaultExperiment's stepSize"),
        None => (DEFAULT_STEP, "no DefaultExperiment stepSize"),
    };
    // A stop time the 10 steps would pass is not passed on: the FMU may refuse to step beyond
    // it, which would be the check's doing, not the FMU's.
    let stop = de.stop_time.filter(|&s| s >= start + 10.0 * h);
    let outputs = match Outputs::of(md) {
        Ok(o) => o,
        Err(e) => {
            r.problems.push(format!("modelDescription.xml: {e}"));
            return false;
        }
    };
    enter(
        call,
        "fmi3EnterInitializationMode / fmi3ExitInitializationMode".into(),
    );
    let mut t = start;
    let mut calls = Calls::new(|e| matches!(e, Fmi3Error::Fatal));
    calls.call("fmi3EnterInitializationMode", || {
        Common::enter_initialization_mode(inst, None, start, stop)
    });
    calls.call("fmi3ExitInitializationMode", || {
        Common::exit_initialization_mode(inst)
    });
    for i in 0..10 {
        enter(
            call,
            format!("fmi3DoStep (step {} of 10, t = {t} s, h = {h} s)", i + 1),
        );
        let (mut event, mut terminate, mut early, mut last) = (false, false, false, t);
        let before = calls.made.len();
        calls.call("fmi3DoStep", || {
            CoSimulation::do_step(
                inst,
                t,
                h,
                true,
                &mut event,
                &mut terminate,
                &mut early,
                &mut last,
            )
        });
        let stepped = calls.made.len() > before && calls.made[before].1.is_ok();
        // Instantiated without event mode or early return: the FMU must not signal either.
        if stepped && (early || event) {
            r.problems.push(format!(
                "fmi3DoStep (step {} of 10, t = {t} s) set{}{}, which an instance without event \
                 mode and early return must not ({FMI3_STEP_MODE})",
                i + 1,
                if early { " earlyReturn" } else { "" },
                if event { " eventHandlingNeeded" } else { "" },
            ));
        }
        // The FMU may ask to stop at any step; the check steps on to see the 10 through.
        if stepped && terminate {
            r.warnings.push(format!(
                "warning: fmi3DoStep (step {} of 10, t = {t} s) set terminateSimulation: the FMU \
                 asks to end the simulation there ({FMI3_STEP_MODE})",
                i + 1
            ));
        }
        t += h;
    }
    enter(
        call,
        "fmi3Get{VariableType} of the outputs / fmi3Terminate".into(),
    );
    // After a fatal status nothing more is called, the getters included.
    let reading = (calls.fatal.is_none()).then(|| outputs.read(inst));
    if let Some(reading) = &reading
        && !reading.non_finite.is_empty()
    {
        r.warnings.push(format!(
            "warning: floating-point outputs with value references {:?} are not finite after 10 \
             steps: no rule forbids it, but a master passes them on to every input they feed \
             ({FMI3_PLATFORM_TYPES})",
            reading.non_finite
        ));
    }
    let all_finite = reading.as_ref().is_some_and(|r| r.non_finite.is_empty());
    for (name, outcome) in reading.map(|r| r.calls).unwrap_or_default() {
        calls.call(name, || outcome);
    }
    calls.call("fmi3Terminate", || Common::terminate(inst));
    let mut ok = true;
    for (name, outcome) in &calls.made {
        if let Err(e) = outcome {
            ok = false;
            r.problems.push(format!(
                "{name} returned {} ({FMI3_STATUS})",
                status_name(e)
            ));
        }
    }
    r.problems
        .extend(calls.stopped("fmi3Fatal", "fmi3FreeInstance"));
    if ok {
        let stop = stop.map_or("none".to_owned(), |s| format!("{s} s"));
        r.notes.push(format!(
            "ran InstantiateCoSimulation, EnterInitializationMode (start {start} s, stop {stop}), ExitInitializationMode, 10 DoSteps of {h} s ({step_from}), Terminate, FreeInstance; {}",
            outputs.summary(all_finite)
        ));
    }
    calls.fatal.is_some()
}
