//! What the short run's worker is doing, and what the calls before took.
//!
//! `--timeout` is for the FMU's code: a call that has not returned within it is reported with
//! the cost of the run so far, so that a hung FMU can be told from a slow one. (The check of a
//! 100,000-agent flock.fmu ran out of its 60 s in initialisation, with no word on where the
//! time went: rust-fmi reading the 0.7 GiB description, the binary, or the FMU's own work.)
//! rust-fmi's reading of modelDescription.xml is shoal's own, bounded work that runs no FMU
//! code: it is timed and reported, but not counted against `--timeout`.

use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The first phase of every short run: not the FMU's code, so not counted against `--timeout`.
pub const READING: &str = "rust-fmi reading modelDescription.xml";

/// The call under way, since when, and the calls made before it.
pub struct Progress(Mutex<State>);

struct State {
    call: String,
    since: Instant,
    /// The calls that returned, with how long each took, in order.
    done: Vec<(String, Duration)>,
    /// When the FMU's code began to run (the first call after [`READING`]).
    fmu_since: Option<Instant>,
}

impl Progress {
    /// A run whose first phase is [`READING`].
    pub fn new() -> Self {
        Progress(Mutex::new(State {
            call: READING.to_owned(),
            since: Instant::now(),
            done: Vec::new(),
            fmu_since: None,
        }))
    }

    fn state(&self) -> std::sync::MutexGuard<'_, State> {
        self.0.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// `name` is under way from now; the call before it has returned.
    pub fn enter(&self, name: impl Into<String>) {
        let mut s = self.state();
        let now = Instant::now();
        let took = now - s.since;
        let before = std::mem::replace(&mut s.call, name.into());
        s.done.push((before, took));
        s.since = now;
        s.fmu_since.get_or_insert(now);
    }

    /// The call under way.
    pub fn call(&self) -> String {
        self.state().call.clone()
    }

    /// When the FMU's code began to run, if it has.
    pub fn fmu_since(&self) -> Option<Instant> {
        self.state().fmu_since
    }

    /// What the run has cost so far: each function's calls that took 0.1 s or more, in the
    /// order they were first made, and the call under way.
    pub fn cost(&self) -> String {
        let s = self.state();
        // (A step's label names its step and time: `fmi2DoStep (step 3 of 10, ...)`.)
        let function = |label: &str| label.split(" (").next().unwrap_or(label).to_owned();
        let mut by_function: Vec<(String, usize, Duration)> = Vec::new();
        for (label, took) in &s.done {
            let f = function(label);
            match by_function.iter_mut().find(|(g, _, _)| *g == f) {
                Some((_, n, total)) => {
                    *n += 1;
                    *total += *took;
                }
                None => by_function.push((f, 1, *took)),
            }
        }
        let mut parts: Vec<String> = by_function
            .into_iter()
            .filter(|(_, _, total)| total.as_secs_f64() >= 0.1)
            .map(|(f, n, total)| {
                let calls = if n > 1 {
                    format!(" ({n} calls)")
                } else {
                    String::new()
                };
                let outside = if f == READING { ", not counted" } else { "" };
                format!("{f}{calls} {:.1} s{outside}", total.as_secs_f64())
            })
            .collect();
        parts.push(format!(
            "{} running for {:.1} s",
            s.call,
            s.since.elapsed().as_secs_f64()
        ));
        parts.join("; ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cost_groups_calls_by_function_and_counts_from_the_fmus_code() {
        let p = Progress::new();
        assert_eq!(p.fmu_since(), None);
        std::thread::sleep(Duration::from_millis(120));
        p.enter("loading the binary and fmi2Instantiate");
        let started = p.fmu_since().unwrap();
        p.enter("fmi2GetVersion");
        for k in 1..=2 {
            p.enter(format!("fmi2DoStep (step {k} of 10, t = 0 s, h = 0.1 s)"));
            std::thread::sleep(Duration::from_millis(60));
        }
        p.enter("fmi2DoStep (step 3 of 10, t = 0.2 s, h = 0.1 s)");
        assert_eq!(p.fmu_since(), Some(started));
        assert_eq!(p.call(), "fmi2DoStep (step 3 of 10, t = 0.2 s, h = 0.1 s)");
        // The reading took 0.12 s or more, the two steps 0.12 s or more in all; fmi2GetVersion
        // and the loading took (far) under 0.1 s.
        let cost = p.cost();
        assert!(cost.starts_with(&format!("{READING} 0.")), "{cost}");
        assert!(
            cost.contains(" s, not counted; fmi2DoStep (2 calls) 0."),
            "{cost}"
        );
        assert!(
            !cost.contains("fmi2GetVersion") && !cost.contains("loading"),
            "{cost}"
        );
        assert!(
            cost.contains("; fmi2DoStep (step 3 of 10, t = 0.2 s, h = 0.1 s) running for "),
            "{cost}"
        );
    }
}
