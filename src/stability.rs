//! summary.json's `sampled_loop`: fmu-flock's check of the sampled closed loop
//! ([`fmu_flock::stability`]) for the scenario's flock, field, start and communication step,
//! with both couplings: the stability verdict Theorem 2 cannot give.
//!
//! It is made after a run that completed only, within [`BUDGET`] of CPU time, and a Ctrl-C
//! stops it; otherwise the summary says why it was skipped. The check's numbers come from the
//! scenario's parameters, not from the run, and parameters that make a run fail can make it
//! endless: a flock of 64 with k2 = 1e15 failed at t = 1.1 s, and its eigenvalues then ran for
//! more than 300 s before summary.json was written.

use std::sync::mpsc;
use std::time::{Duration, Instant};

use fmu_auv::vehicle::ModelKind;
use fmu_flock::stability::sampled_loop;
use fmu_flock::{FieldSample, Params};
use serde_json::Value;

use crate::master::{Coupling, Status};
use crate::scenario::{Loaded, VehicleModel};
use crate::vehicle_identification::identify;

/// The scenario's flock parameters (flock.fmu's defaults where the scenario is silent).
fn flock_params(loaded: &Loaded) -> Option<Params> {
    let f = loaded.scenario.flock.as_ref()?;
    let d = Params::default();
    Some(Params {
        d: f.d.unwrap_or(d.d),
        r: f.r.unwrap_or(d.r),
        epsilon: f.epsilon.unwrap_or(d.epsilon),
        a: f.a.unwrap_or(d.a),
        b: f.b.unwrap_or(d.b),
        h: f.h.unwrap_or(d.h),
        c: f.c.unwrap_or(d.c),
        k1: f.k1.unwrap_or(d.k1),
        k2: f.k2.unwrap_or(d.k2),
        v_max: f.v_max.unwrap_or(d.v_max),
        vz_max: f.vz_max.unwrap_or(d.vz_max),
        tether_q: f.tether_q.unwrap_or(d.tether_q),
        tether_p: f.tether_p.unwrap_or(d.tether_p),
        delta: f.delta.unwrap_or(d.delta),
        dim: loaded.scenario.dim,
        ..d
    })
}

/// Flocks larger than this skip the check: it linearises the whole loop densely and takes its
/// eigenvalues, O(N^3) in the agents (measured: 0.3 s at 20 agents, 2 s at 60, 83 s at 200,
/// far longer than the run it reports on).
pub const MAX_AGENTS: usize = 64;

/// CPU time the check may take after a run: 3.6 s did a whole 1 s run of 64 agents and its check.
pub const BUDGET: Duration = Duration::from_secs(30);

/// summary.json's `sampled_loop` after a run that ended with `run`: the check of [`report`]
/// if the run completed, made within `budget` of CPU time and stopped when `stop()` says so
/// (Ctrl-C); otherwise `{"skipped": reason}`. None without a flock.
pub fn after_run(
    loaded: &Loaded,
    coupling: Coupling,
    run: &Status,
    budget: Duration,
    stop: &dyn Fn() -> bool,
) -> Option<Value> {
    flock_params(loaded)?;
    if *run != Status::Completed {
        return Some(skipped(format!(
            "the run {} (the check describes the scenario, and is made after a completed run only)",
            run.word()
        )));
    }
    let loaded = loaded.clone();
    let checked = within(budget, stop, move || report(&loaded, coupling));
    Some(checked.unwrap_or_else(|why| skipped(why.to_string())))
}

fn skipped(why: String) -> Value {
    serde_json::json!({ "skipped": why })
}

/// The reason of a check a Ctrl-C stopped.
const INTERRUPTED: &str = "interrupted (Ctrl-C)";

/// Whether [`after_run`]'s answer is a check a Ctrl-C stopped.
pub fn was_interrupted(entry: &Option<Value>) -> bool {
    entry
        .as_ref()
        .and_then(|v| v.get("skipped"))
        .and_then(Value::as_str)
        == Some(INTERRUPTED)
}

/// Why [`within`] has no result: the reason the summary's `skipped` gives.
#[derive(Debug, thiserror::Error)]
enum NotChecked {
    /// No thread for the work.
    #[error("cannot start the check's thread: {0}")]
    Thread(std::io::Error),
    /// The work found nothing to check.
    #[error("nothing to check")]
    Nothing,
    /// The work panicked.
    #[error("the check panicked (see stderr)")]
    Panicked,
    /// A Ctrl-C came first.
    #[error("{INTERRUPTED}")]
    Interrupted,
    /// The work took more CPU time than its budget.
    #[error("took more than its budget of {budget_s} s of CPU time")]
    OverBudget {
        /// The budget (s of CPU time).
        budget_s: f64,
    },
}

/// `work`'s result if it comes within `budget` of the CPU time of its own thread (wall time
/// where Linux's /proc does not say: a budget of wall time ran out at 64 agents on a machine
/// with four runs to a core, for a check of 3.6 s of CPU) and before `stop()`; else why not.
/// The work runs on a thread of its own, which is left running when it is too late
/// (nalgebra's eigenvalue iteration cannot be told to stop; the thread ends with the process,
/// which writes the summary and exits).
fn within<T: Send + 'static>(
    budget: Duration,
    stop: &dyn Fn() -> bool,
    work: impl FnOnce() -> Option<T> + Send + 'static,
) -> Result<T, NotChecked> {
    let (tx, rx) = mpsc::channel();
    let (at_tx, at_rx) = mpsc::channel();
    let spawned = std::thread::Builder::new()
        .name("sampled-loop".into())
        .spawn(move || {
            let _ = at_tx.send(CpuClock::of_this_thread());
            let _ = tx.send(work());
        });
    if let Err(e) = spawned {
        return Err(NotChecked::Thread(e));
    }
    let clock = at_rx.recv().ok().flatten();
    let start = Instant::now();
    let used = || {
        clock
            .as_ref()
            .and_then(CpuClock::seconds)
            .unwrap_or_else(|| start.elapsed().as_secs_f64())
    };
    loop {
        // Short waits: a Ctrl-C is answered within a tenth of a second.
        match rx.recv_timeout(Duration::from_millis(100)) {
            Ok(Some(v)) => return Ok(v),
            Ok(None) => return Err(NotChecked::Nothing),
            Err(mpsc::RecvTimeoutError::Disconnected) => return Err(NotChecked::Panicked),
            Err(mpsc::RecvTimeoutError::Timeout) => {}
        }
        if stop() {
            return Err(NotChecked::Interrupted);
        }
        if used() >= budget.as_secs_f64() {
            return Err(NotChecked::OverBudget {
                budget_s: budget.as_secs_f64(),
            });
        }
    }
}

/// The CPU time of one thread, as Linux's /proc/PID/task/TID/stat counts it.
struct CpuClock(std::path::PathBuf);

impl CpuClock {
    /// The calling thread's clock (None without /proc).
    fn of_this_thread() -> Option<CpuClock> {
        let task = std::fs::read_link("/proc/thread-self").ok()?;
        let clock = CpuClock(std::path::Path::new("/proc").join(task).join("stat"));
        clock.seconds().map(|_| clock)
    }

    /// User and system time so far (s): the stat file's fields 14 and 15, in USER_HZ ticks
    /// (100 a second, Linux's fixed unit for /proc).
    fn seconds(&self) -> Option<f64> {
        let text = std::fs::read_to_string(&self.0).ok()?;
        // Field 2, the thread's name, is in parentheses and may hold spaces: count after it.
        let fields: Vec<&str> = text
            .get(text.rfind(')')? + 1..)?
            .split_whitespace()
            .collect();
        let ticks = |i: usize| fields.get(i)?.parse::<u64>().ok();
        Some((ticks(11)? + ticks(12)?) as f64 / 100.0)
    }
}

/// The check as a JSON value, or the reason it could not be made; None without a flock.
pub fn report(loaded: &Loaded, coupling: Coupling) -> Option<serde_json::Value> {
    let (params, field) = (flock_params(loaded)?, loaded.field()?);
    let n = loaded.positions.len();
    if n > MAX_AGENTS {
        return Some(serde_json::json!({
            "skipped": format!(
                "{n} agents: the sampled-loop check is dense, O(N^3), and runs for at most {MAX_AGENTS} agents"
            )
        }));
    }
    let sample = |x: &[f64; 3]| {
        let e = field.eval(*x, 0.0);
        FieldSample {
            f: e.f,
            grad: e.grad,
            hess: e.hess,
        }
    };
    let h = loaded.scenario.experiment.step;
    // Step-then-propagate is the model's Jacobi ordering (the vehicles get q_k, the field's
    // gradient is taken at x_k), exactly: the gradient's extra step of lag that the model leaves
    // out of Jacobi is what its update removes.
    let gauss_seidel = coupling == Coupling::GaussSeidel;
    // The vehicle the scenario flies (perfect tracking has none: the Hippocampus then, the
    // vehicle its references are made for).
    let model = match loaded.scenario.vehicles.model {
        VehicleModel::Unicycle => ModelKind::Unicycle,
        _ => ModelKind::Hippocampus,
    };
    let vehicle = match identify(model, loaded.scenario.dim, h) {
        Ok(v) => v,
        Err(e) => {
            return Some(serde_json::json!({ "error": format!("vehicle identification: {e}") }));
        }
    };
    Some(
        match sampled_loop(
            &params,
            &loaded.positions,
            &sample,
            h,
            vehicle.loops(),
            gauss_seidel,
        ) {
            Ok(s) => {
                let mut v = serde_json::to_value(s).unwrap_or_default();
                v["vehicle"] = serde_json::to_value(&vehicle).unwrap_or_default();
                v
            }
            Err(e) => serde_json::json!({ "error": e }),
        },
    )
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};

    use super::*;

    /// Work that spins until `done` (at most 30 s): CPU time, and no stray thread left.
    fn spin(done: &Arc<AtomicBool>) -> impl FnOnce() -> Option<u8> + Send + 'static {
        let done = done.clone();
        move || {
            let t = Instant::now();
            while !done.load(Ordering::Relaxed) && t.elapsed() < Duration::from_secs(30) {
                std::hint::black_box(0);
            }
            Some(7)
        }
    }

    #[test]
    fn within_gives_the_result_in_time_and_says_why_not_otherwise() {
        let never = || false;
        assert_eq!(
            within(Duration::from_secs(10), &never, || Some(7)).ok(),
            Some(7)
        );
        let done = Arc::new(AtomicBool::new(false));
        // Work that burns CPU past the budget is given up on once it has.
        let t = Instant::now();
        let late = within(Duration::from_millis(300), &never, spin(&done)).unwrap_err();
        assert!(matches!(late, NotChecked::OverBudget { budget_s: 0.3 }));
        assert!(
            late.to_string().contains("budget of 0.3 s of CPU time"),
            "{late}"
        );
        assert!(t.elapsed() < Duration::from_secs(15), "{:?}", t.elapsed());
        // Waiting is no CPU time: a check that sleeps past the budget is not late.
        let nap = || {
            std::thread::sleep(Duration::from_millis(600));
            Some(8)
        };
        assert_eq!(
            within(Duration::from_millis(300), &never, nap).ok(),
            Some(8)
        );
        let t = Instant::now();
        let asked = within(Duration::from_secs(10), &|| true, spin(&done)).unwrap_err();
        assert!(asked.to_string().contains("Ctrl-C"), "{asked}");
        assert!(matches!(asked, NotChecked::Interrupted));
        assert!(t.elapsed() < Duration::from_secs(2), "{:?}", t.elapsed());
        done.store(true, Ordering::Relaxed);
        let panics = || -> Option<u8> { panic!("on purpose") };
        let e = within(Duration::from_secs(10), &never, panics).unwrap_err();
        assert!(matches!(e, NotChecked::Panicked), "{e}");
        assert!(e.to_string().contains("panicked"), "{e}");
    }

    #[test]
    fn a_threads_cpu_clock_counts_its_own_work_only() {
        let clock = CpuClock::of_this_thread().expect("Linux's /proc");
        let before = clock.seconds().unwrap();
        // Another thread burns 0.3 s of its own CPU time while this one waits for it.
        let theirs = std::thread::spawn(|| {
            let c = CpuClock::of_this_thread().unwrap();
            let t = Instant::now();
            while c.seconds().unwrap() < 0.3 && t.elapsed() < Duration::from_secs(30) {
                std::hint::black_box(0);
            }
            c.seconds().unwrap()
        })
        .join()
        .unwrap();
        assert!(theirs >= 0.3, "{theirs} s");
        let mine = clock.seconds().unwrap() - before;
        assert!(mine < 0.1, "{mine} s");
    }

    #[test]
    fn small_flocks_get_the_check_and_large_ones_say_why_not() {
        let text = include_str!("../examples/scenarios/source-seeking-3d.toml")
            .replace("model = \"hippocampus\"", "model = \"perfect\"");
        let dir = tempfile::tempdir().unwrap();
        for (n, skipped) in [(20, false), (MAX_AGENTS + 1, true)] {
            let path = dir.path().join(format!("s{n}.toml"));
            std::fs::write(&path, text.replace("agents = 20", &format!("agents = {n}"))).unwrap();
            let loaded = crate::scenario::load(&path).unwrap();
            let r = report(&loaded, Coupling::GaussSeidel).unwrap();
            assert_eq!(r.get("skipped").is_some(), skipped, "{n} agents: {r}");
            assert_eq!(r.get("measured").is_some(), !skipped, "{n} agents: {r}");
            if !skipped {
                // With the vehicle identified from auv.fmu: eq. (9) unstable, reference stable.
                assert_eq!(r["vehicle"]["model"], "hippocampus", "{r}");
                let margin = |c: &str| r[c]["margin"].as_f64().unwrap();
                assert!(margin("measured") < 0.0 && margin("reference") > 0.0, "{r}");
            }
        }
    }
}
