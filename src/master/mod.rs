//! The co-simulation master: loads FMI 2.0 and FMI 3.0 CS FMUs with rust-fmi, connects outputs
//! to inputs by name and steps them with a fixed macro step, by Jacobi, Gauss-Seidel or
//! step-then-propagate coupling.
//!
//! * **Stages.** Components step in the order they are listed; consecutive components of the
//!   same FMU file form one *stage* (the N vehicles). A stage's members are independent of each
//!   other within a step (each reads the bus as it was before the stage), so they may step on
//!   several threads; the results do not depend on the number of threads.
//! * **Threads in safe code only.** rust-fmi's instances hold the C component pointer and are
//!   therefore not `Send`. Instead of asserting otherwise, every instance is created, used and
//!   freed on one thread: a worker thread owns a fixed slice of each parallel stage and gets its
//!   inputs and returns its outputs through channels. (So rayon's work stealing, which moves
//!   tasks between threads, is not used.)
//! * **Jacobi**: all components step from t with inputs from the outputs at t, then all outputs
//!   are exchanged. Every worker gets its step first, so the workers (the vehicles) step while
//!   the calling thread steps its own components (field, flock). **Gauss-Seidel**: stage by
//!   stage, each stage reads the freshest outputs. **Step-then-propagate** (OMSimulator's
//!   order): every component steps as in Jacobi, then the inputs are updated until the
//!   feed-through outputs settle (set-and-read passes), so a component reads at t the
//!   feed-through outputs of t, on OMSimulator's clock ([`Coupling::StepThenPropagate`]).
//! * **Initial inputs**: [`InitialInputs::Outputs`] exchanges outputs during initialisation
//!   (iterated once per stage, so feed-through chains settle, as OSP libcosim does);
//!   [`InitialInputs::Zero`] feeds 0.0 to every connected input in the first step, as fmpy's
//!   `simulate_ssp` does (and advances time by repeated addition, like fmpy).
//! * **Failure**: a component returning fmi2Error/fmi2Fatal (or fmi2Discard, which a fixed-step
//!   master cannot honour) stops the run; the [`Failure`] names the instance, the function, the
//!   time and the FMU's last log lines. The observer has been given every completed step.

mod executor;
pub mod fmu;
mod fmu3;
mod plan;
mod system;

pub use crate::stop::StopToken;
pub use executor::run;
pub use system::{
    ComponentSpec, Connection, Coupling, Experiment, Failure, InitialInputs, Observer, Options,
    Outcome, ParamValue, SetupError, Signal, SignalFn, Status, System, VarRef,
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failure_report_quotes_the_log() {
        let f = Failure {
            instance: "auv03".into(),
            function: "fmi2DoStep".into(),
            time: 1.5,
            status: "fmi2Error".into(),
            log: vec!["[ERROR] diverged".into()],
        };
        let s = f.to_string();
        assert!(s.starts_with("auv03 failed in fmi2DoStep at t = 1.5 s (fmi2Error)"));
        assert!(s.ends_with("\n    [ERROR] diverged"));
    }

    #[test]
    fn bad_experiments_and_missing_files_are_setup_errors() {
        struct Null;
        impl Observer for Null {
            fn columns(&mut self, _: &[String]) {}
            fn sample(&mut self, _: f64, _: &[f64]) -> std::io::Result<()> {
                Ok(())
            }
        }
        let mut sys = System {
            components: vec![ComponentSpec {
                name: "a".into(),
                fmu: "/nonexistent/a.fmu".into(),
                params: vec![],
            }],
            connections: vec![],
            experiment: Experiment {
                start: 0.0,
                stop: 1.0,
                step: 0.0,
            },
            record: vec![],
            signals: vec![],
        };
        let e = run(&sys, &Options::default(), &mut Null).unwrap_err();
        assert!(e.0.contains("step = 0"), "{e}");
        sys.experiment.step = 0.1;
        let e = run(&sys, &Options::default(), &mut Null).unwrap_err();
        assert!(e.0.contains("/nonexistent/a.fmu"), "{e}");
        sys.components.push(sys.components[0].clone());
        let e = run(&sys, &Options::default(), &mut Null).unwrap_err();
        assert!(e.0.contains("used twice"), "{e}");
    }
}
