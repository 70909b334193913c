//! The short run of `shoal check` for an FMI 3.0 Co-Simulation FMU, through rust-fmi's FMI 3.0
//! import like the master's: load the binary, fmi3InstantiateCoSimulation, enter and exit
//! Initialization Mode, 10 fmi3DoStep, read every Float64 output (whole arrays), terminate,
//! free. The worker thread, timeout, call naming and log capture are the FMI 2.0 run's
//! ([`super::run`]); what differs is the standard's calls.
//!
//! Why not the master's `FmuFile`/`Unit`: they exist only with the `simulate` feature (check
//! runs with `importer` alone), they stop at the first bad status where the check reports
//! every call's, and they unpack the FMU a second time.

use std::time::Duration;

use fmi::fmi3::import::Fmi3Import;
use fmi::fmi3::instance::InstanceCS;
use fmi::fmi3::{CoSimulation, Common, Fmi3Error, Fmi3Model, Fmi3Res, GetSet};
use fmi::traits::FmiImport;
use model_description::Causality;
use model_description::fmi3::{ModelDescription, Variable};

use super::Report;
use super::progress::Progress;
use super::run::{
    Calls, DEFAULT_STEP, INSTANCE, chain, enter, logged_errors, on_worker, unexpected_string,
};
use crate::archive::Unpacked;
use crate::array_size::{Axis, Values};
use crate::master::{fatal, logs};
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
        Err(e) => {
            r.problems.push(format!(
                "rust-fmi cannot read modelDescription.xml (FMI 3.0): {}",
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
                crate::package::FMI3_PLATFORM,
                cs.model_identifier
            )
        })
        .unwrap_or_default();
    // No event mode, no early return, no intermediate variables: what a fixed-step master asks.
    let mut inst = match import.instantiate_cs(INSTANCE, false, true, false, false, &[]) {
        Ok(i) => i,
        Err(fmi::Error::LibLoading { source }) => {
            r.problems
                .push(format!("cannot load {so}: {}", chain(&source)));
            return;
        }
        Err(fmi::Error::Instantiation) => {
            r.problems
                .push("fmi3InstantiateCoSimulation returned NULL (no instance)".into());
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
    r.problems.extend(unexpected_string(
        &import,
        id,
        StringFunction::Fmi3GetVersion,
        "3.0",
    ));
    if run(&mut inst, md, call, r) {
        fatal::abandon(inst);
    } else {
        enter(call, "fmi3FreeInstance".into());
        drop(inst);
    }
    logged_errors(r);
}

/// The Float64 outputs as (value reference, elements), once the values of every variable of
/// fixed size are counted within the bound of [`crate::array_size`], as the master counts
/// them; `Err` names an output whose size is not fixed, or the variable past the bound.
fn float64_outputs(md: &ModelDescription) -> Result<Vec<(u32, usize)>, String> {
    let mut values = Values::default();
    let mut outputs = Vec::new();
    for v in &md.model_variables.variables {
        let c = v.common();
        let output = matches!(v, Variable::Float64(_)) && c.causality == Causality::Output;
        let axes: Option<Vec<Axis>> = c
            .dimensions
            .iter()
            .map(|d| d.start.map(Axis::fixed))
            .collect();
        let Some(axes) = axes else {
            if output {
                return Err(format!(
                    "output {} has a <Dimension> without a fixed start: its size is not read",
                    c.name
                ));
            }
            // (Not read by the run.)
            continue;
        };
        let n = values.add(c.name, &axes)?;
        if output {
            outputs.push((c.value_reference, n));
        }
    }
    Ok(outputs)
}

/// Initialise, 10 steps, read the Float64 outputs (all finite), terminate; whether a call
/// returned fmi3Fatal (then the run stopped there).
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
    let outputs = match float64_outputs(md) {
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
        // Asked for without event mode or early return: a fixed-step master cannot honour them.
        if stepped && (terminate || early || event) {
            r.problems.push(format!(
                "fmi3DoStep (step {} of 10, t = {t} s) set{}{}{}, which was not asked for",
                i + 1,
                if terminate {
                    " terminateSimulation"
                } else {
                    ""
                },
                if early { " earlyReturn" } else { "" },
                if event { " eventHandlingNeeded" } else { "" },
            ));
        }
        t += h;
    }
    enter(call, "fmi3GetFloat64 / fmi3Terminate".into());
    let vrs: Vec<u32> = outputs.iter().map(|o| o.0).collect();
    let mut values = vec![0.0; outputs.iter().map(|o| o.1).sum()];
    calls.call("fmi3GetFloat64", || {
        if vrs.is_empty() {
            Ok(Fmi3Res::OK)
        } else {
            inst.get_float64(&vrs, &mut values)
        }
    });
    if !calls.succeeded("fmi3GetFloat64") {
        values.clear();
    }
    calls.call("fmi3Terminate", || Common::terminate(inst));
    let mut ok = true;
    for (name, outcome) in &calls.made {
        if let Err(e) = outcome {
            ok = false;
            r.problems
                .push(format!("{name} returned {}", status_name(e)));
        }
    }
    r.problems
        .extend(calls.stopped("fmi3Fatal", "fmi3FreeInstance"));
    let mut bad = Vec::new();
    let mut at = 0;
    for &(vr, n) in &outputs {
        if values
            .get(at..at + n)
            .is_some_and(|v| v.iter().any(|x| !x.is_finite()))
        {
            bad.push(vr);
        }
        at += n;
    }
    if !bad.is_empty() {
        r.problems.push(format!(
            "Float64 outputs with value references {bad:?} are not finite after 10 steps"
        ));
    }
    if ok {
        let stop = stop.map_or("none".to_owned(), |s| format!("{s} s"));
        r.notes.push(format!(
            "ran InstantiateCoSimulation, EnterInitializationMode (start {start} s, stop {stop}), ExitInitializationMode, 10 DoSteps of {h} s ({step_from}), Terminate, FreeInstance; {} Float64 outputs ({} values) finite",
            outputs.len(),
            values.len()
        ));
    }
    calls.fatal.is_some()
}
