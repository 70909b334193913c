//! Scenarios (`examples/scenarios/*.toml`): what to simulate, turned into a master [`System`].
//!
//! A scenario names the number of agents, the field, the flock's gains, the vehicles and
//! their initial positions (explicit, or uniformly random in a box from a seed, at least
//! `min_separation` apart), and the experiment. Every table refuses unknown keys; an error
//! names the file, the line and the key. `set` tables pass any further parameter to an FMU by
//! its modelDescription name (checked against the FMU when the system is set up).

mod builder;
mod derived;
mod error;
mod schema;
mod system_file;

use std::path::{Path, PathBuf};

use crate::master::ParamValue;
use crate::toml_lines::{KeyAt, TomlLines};

pub use builder::{SWARM_ID, connect};
pub use error::{Rule, ScenarioError};
pub use schema::{
    ExperimentCfg, FieldCfg, FieldKind, FlockCfg, HelixCfg, InitialCfg, Packaging, Scenario,
    SourceCfg, VehicleModel, VehiclesCfg,
};
pub use system_file::{
    ComponentCfg, ConnectionCfg, LoadedSystem, SystemFile, is_system_file, load_system,
    load_system_with,
};

/// A scenario file, read and checked.
#[derive(Debug, Clone)]
pub struct Loaded {
    /// The scenario file.
    pub path: PathBuf,
    /// What it says.
    pub scenario: Scenario,
    /// Initial positions of the agents.
    pub positions: Vec<[f64; 3]>,
}

/// Most steps a run may take unless `--max-steps` says otherwise: 1e7 steps of 20 agents
/// already write about 40 GB of CSV.
pub const MAX_STEPS: u64 = 10_000_000;

/// What the command line changes in, or allows beyond, a file's experiment.
#[derive(Debug, Clone, Copy)]
pub struct RunLimits {
    /// `--stop` [s], instead of the file's.
    pub stop: Option<f64>,
    /// `shoal simulate --max-steps`: shoal runs the experiment, at most this many steps. None:
    /// the experiment is only written, for another tool to run (`shoal ssp`, which has no
    /// --max-steps and bounds only what a double can count: [`MAX_WRITTEN_STEPS`]).
    pub max_steps: Option<u64>,
}

impl Default for RunLimits {
    fn default() -> Self {
        RunLimits {
            stop: None,
            max_steps: Some(MAX_STEPS),
        }
    }
}

impl RunLimits {
    /// The limits of an experiment that is written, not run (`shoal ssp`, with its `--stop`).
    pub fn written(stop: Option<f64>) -> Self {
        RunLimits {
            stop,
            max_steps: None,
        }
    }
}

/// Steps of an experiment shoal writes but does not run: up to 2^53 the step count and the
/// communication points start + k h are exact in doubles; more is a typo of the step.
pub const MAX_WRITTEN_STEPS: f64 = 9_007_199_254_740_992.0;

/// The one validation of an experiment, for scenarios and system files alike: finite start,
/// stop > start, step > 0; for a run, a step at least 1e-6 of the span and at most
/// `max_steps` steps (for an experiment only written, at most [`MAX_WRITTEN_STEPS`]). Applies
/// `--stop`. Errors name the file, the line and the key.
fn check_experiment(
    file: &Path,
    lines: &TomlLines,
    e: &mut ExperimentCfg,
    limits: &RunLimits,
) -> Result<(), ScenarioError> {
    let stop_key = match limits.stop {
        Some(stop) => {
            e.stop = stop;
            KeyAt::unlined("experiment.stop (--stop)")
        }
        None => lines.key_at("experiment.stop"),
    };
    let bad = |at: KeyAt, rule: Rule| {
        Err(ScenarioError::Invalid {
            file: file.to_owned(),
            at,
            rule: Box::new(rule),
        })
    };
    if !e.start.is_finite() || e.start.abs() > 1e15 {
        return bad(
            lines.key_at("experiment.start"),
            Rule::Start { start: e.start },
        );
    }
    if !(e.stop.is_finite() && e.stop > e.start) {
        return bad(
            stop_key,
            Rule::Stop {
                stop: e.stop,
                start: e.start,
            },
        );
    }
    let span = e.stop - e.start;
    let step = e.step;
    if !(step.is_finite() && step > 0.0) {
        return bad(lines.key_at("experiment.step"), Rule::Step { step });
    }
    let steps = (span / step).ceil();
    let Some(max_steps) = limits.max_steps else {
        if steps > MAX_WRITTEN_STEPS {
            return bad(
                lines.key_at("experiment.step"),
                Rule::Uncountable { span, step, steps },
            );
        }
        return Ok(());
    };
    // A step below 1e-6 of the span is a typo (1e-300), unless --max-steps was raised to ask
    // for that many steps.
    let min_ratio = if max_steps > MAX_STEPS {
        1.0 / max_steps as f64
    } else {
        1e-6
    };
    if step < min_ratio * span {
        return bad(
            lines.key_at("experiment.step"),
            Rule::StepTooSmall {
                step,
                min_ratio,
                span,
            },
        );
    }
    if steps > max_steps as f64 {
        return bad(
            lines.key_at("experiment.step"),
            Rule::TooManySteps {
                span,
                step,
                steps,
                max_steps,
            },
        );
    }
    Ok(())
}

/// Refuses NaN and infinities anywhere in the file, naming the line and the key.
fn check_finite(file: &Path, lines: &TomlLines) -> Result<(), ScenarioError> {
    match lines.first_non_finite() {
        Some((at, text)) => Err(ScenarioError::NotFinite {
            file: file.to_owned(),
            at,
            text,
        }),
        None => Ok(()),
    }
}

/// The flock's gains as flock.fmu will check them (its own `Params::validate`, so the rules
/// are written once), but here, before any FMU runs, naming the line and the key.
fn check_flock(
    file: &Path,
    lines: &TomlLines,
    dim: usize,
    f: &FlockCfg,
) -> Result<(), ScenarioError> {
    let mut p = fmu_flock::Params {
        dim,
        ..Default::default()
    };
    let fields: [(&str, Option<f64>, &mut f64); 17] = [
        ("d", f.d, &mut p.d),
        ("r", f.r, &mut p.r),
        ("epsilon", f.epsilon, &mut p.epsilon),
        ("a", f.a, &mut p.a),
        ("b", f.b, &mut p.b),
        ("h", f.h, &mut p.h),
        ("c", f.c, &mut p.c),
        ("k1", f.k1, &mut p.k1),
        ("k2", f.k2, &mut p.k2),
        ("v_max", f.v_max, &mut p.v_max),
        ("vz_max", f.vz_max, &mut p.vz_max),
        ("tether_q", f.tether_q, &mut p.tether_q),
        ("tether_p", f.tether_p, &mut p.tether_p),
        ("delta", f.delta, &mut p.delta),
        ("d_safe", f.d_safe, &mut p.d_safe),
        ("k_safe", f.k_safe, &mut p.k_safe),
        ("reach", f.reach, &mut p.reach),
    ];
    for (name, value, slot) in fields {
        // `[flock.set]` reaches the same parameter, after the named keys.
        let set = f.set.get(name).and_then(|v| match v {
            toml::Value::Float(x) => Some(*x),
            toml::Value::Integer(i) => Some(*i as f64),
            _ => None,
        });
        if let Some(v) = set.or(value) {
            *slot = v;
        }
    }
    match p.validate() {
        Err(fmu_flock::FlockError::InvalidParameter {
            name,
            value,
            reason,
        }) => {
            let key = if f.set.contains_key(name) {
                format!("flock.set.{name}")
            } else {
                format!("flock.{name}")
            };
            let at = lines.key_at(&key);
            Err(ScenarioError::Flock {
                file: file.to_owned(),
                default: at.line.is_none(),
                at,
                value,
                reason,
            })
        }
        Err(source) => Err(ScenarioError::FlockParameters {
            file: file.to_owned(),
            source,
        }),
        Ok(()) => Ok(()),
    }
}

/// Reads and checks a scenario file; errors name the file, the line and the key.
pub fn load(path: &Path) -> Result<Loaded, ScenarioError> {
    load_with(path, &RunLimits::default())
}

/// [`load`] with the command line's stop time and step limit.
pub fn load_with(path: &Path, limits: &RunLimits) -> Result<Loaded, ScenarioError> {
    let text = read(path)?;
    let mut scenario: Scenario = toml::from_str(&text).map_err(|source| ScenarioError::Parse {
        file: path.to_owned(),
        source,
    })?;
    let lines = TomlLines::new(&text);
    check_finite(path, &lines)?;
    check_experiment(path, &lines, &mut scenario.experiment, limits)?;
    let bad = |key: &str, rule: Rule| ScenarioError::Invalid {
        file: path.to_owned(),
        at: lines.key_at(key),
        rule: Box::new(rule),
    };
    let s = &scenario;
    if s.agents == 0 || s.agents > 10_000 {
        return Err(bad("agents", Rule::Agents { agents: s.agents }));
    }
    if s.dim != 2 && s.dim != 3 {
        return Err(bad("dim", Rule::Dim { dim: s.dim }));
    }
    match (&s.helix, &s.field, &s.flock) {
        (Some(_), None, None) => {
            if s.agents != 1 || s.vehicles.model == VehicleModel::Perfect {
                return Err(bad("helix", Rule::Helix));
            }
        }
        (None, Some(f), Some(flock)) => {
            check_flock(path, &lines, s.dim, flock)?;
            // NaN and infinities were refused above (check_finite): plain comparisons suffice.
            if f.c_f < 0.0 {
                return Err(bad("field.c_f", Rule::FieldGain { c_f: f.c_f }));
            }
            for (j, src) in f.sources.iter().enumerate() {
                // 0 is a flat axis (the planar field); a negative width grows without bound.
                if src.width.iter().any(|w| *w < 0.0) {
                    return Err(bad(
                        "field.sources",
                        Rule::SourceWidth {
                            number: j + 1,
                            width: src.width,
                        },
                    ));
                }
            }
            if f.kind != FieldKind::Quadratic && f.sources.is_empty() {
                return Err(bad(
                    "field.sources",
                    Rule::NoSource {
                        kind: fmu_core::Item::name(f.kind),
                    },
                ));
            }
            if f.kind == FieldKind::Quadratic && !f.sources.is_empty() {
                return Err(bad("field.sources", Rule::QuadraticSources));
            }
        }
        _ => {
            return Err(bad("helix / field / flock", Rule::Layout));
        }
    }
    if s.initial.min_separation < 0.0 {
        return Err(bad(
            "initial.min_separation",
            Rule::Separation {
                separation: s.initial.min_separation,
            },
        ));
    }
    for (key, corner) in [
        ("initial.min", s.initial.min),
        ("initial.max", s.initial.max),
    ] {
        if let Some(c) = corner
            && c.iter().any(|x| x.abs() > MAX_BOX_M)
        {
            return Err(bad(key, Rule::BoxBound { corner: c }));
        }
    }
    let positions = initial_positions(s).map_err(|why| bad("initial", why))?;
    if let Some(c) = &scenario.vehicles.controller {
        scenario.vehicles.controller = Some(path.parent().unwrap_or(Path::new(".")).join(c));
    }
    Ok(Loaded {
        path: path.to_owned(),
        scenario,
        positions,
    })
}

/// Largest coordinate of the box random positions are drawn from (m): a box of +-1.7e308 m has
/// an infinite width, no position drawn in it is finite, and its error said only that 20 agents
/// 3 m apart did not fit. A million kilometres is any flock's room and far from overflow.
pub const MAX_BOX_M: f64 = 1e9;

fn initial_positions(s: &Scenario) -> Result<Vec<[f64; 3]>, Rule> {
    let i = &s.initial;
    if let Some(p) = &i.positions {
        if p.len() != s.agents {
            return Err(Rule::Positions {
                entries: p.len(),
                agents: s.agents,
            });
        }
        return Ok(p.clone());
    }
    let (Some(lo), Some(hi)) = (i.min, i.max) else {
        return Err(Rule::NoBox);
    };
    let dims = if s.dim == 2 { 2 } else { 3 };
    if (0..dims).any(|k| hi[k] <= lo[k] || hi[k].is_nan() || lo[k].is_nan()) {
        return Err(Rule::EmptyBox { min: lo, max: hi });
    }
    // SplitMix64: a seed means the same positions in every build of shoal.
    let mut rng = fmu_core::seeded::SplitMix64(i.seed);
    let mut out: Vec<[f64; 3]> = Vec::with_capacity(s.agents);
    let mut tries = 0u64;
    while out.len() < s.agents {
        tries += 1;
        if tries > 1_000_000 {
            return Err(Rule::NoRoom {
                agents: s.agents,
                separation: i.min_separation,
                min: lo,
                max: hi,
            });
        }
        let mut p = [0.0; 3];
        for k in 0..3 {
            p[k] = lo[k] + (hi[k] - lo[k]) * rng.next_f64();
        }
        if s.dim == 2 {
            p[2] = i.plane_z;
        }
        let far = out.iter().all(|q| {
            let d2: f64 = (0..dims).map(|k| (p[k] - q[k]).powi(2)).sum();
            d2 >= i.min_separation * i.min_separation
        });
        if far {
            out.push(p);
        }
    }
    Ok(out)
}

/// The text of a scenario or system file.
fn read(path: &Path) -> Result<String, ScenarioError> {
    crate::regular_file::read_to_string(path).map_err(|source| ScenarioError::Read {
        file: path.to_owned(),
        source,
    })
}

fn param(v: &toml::Value, file: &Path, key: &str) -> Result<ParamValue, ScenarioError> {
    Ok(match v {
        toml::Value::Float(x) => ParamValue::Real(*x),
        toml::Value::Integer(i) => ParamValue::Integer(*i),
        toml::Value::Boolean(b) => ParamValue::Boolean(*b),
        toml::Value::String(s) => ParamValue::String(s.clone()),
        other => {
            return Err(ScenarioError::Parameter {
                file: file.to_owned(),
                key: key.to_owned(),
                value: other.clone(),
            });
        }
    })
}

/// Zero-padded instance names (`auv01`..`auv20`): no name is a prefix of another, which
/// fmpy's parameter matching (by name prefix) needs.
pub fn vehicle_name(i: usize, n: usize) -> String {
    let width = n.to_string().len();
    format!("auv{:0width$}", i + 1)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub(crate) fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    pub(crate) const MINIMAL: &str = r#"
name = "t"
agents = 4
[experiment]
stop = 1.0
step = 0.1
[field]
kind = "quadratic"
c_f = 4.0
[flock]
k2 = 0.1
[vehicles]
model = "perfect"
[initial]
seed = 3
min = [0.0, 0.0, 0.0]
max = [30.0, 30.0, 30.0]
min_separation = 5.0
"#;

    #[test]
    fn helix_reference_and_its_derivative() {
        let h = HelixCfg {
            radius: 3.0,
            omega: 0.5,
            phase: 0.4,
            climb: 0.1,
            centre: [1.0, 2.0, 3.0],
        };
        let t = 1.3;
        let eps = 1e-6;
        let (qp, qm) = (
            Loaded::helix_at(&h, t + eps).0,
            Loaded::helix_at(&h, t - eps).0,
        );
        let p = Loaded::helix_at(&h, t).1;
        for k in 0..3 {
            assert!(
                ((qp[k] - qm[k]) / (2.0 * eps) - p[k]).abs() < 1e-8,
                "axis {k}"
            );
        }
        // At t = 0 the helix starts at the phase: centre + R (cos 0.4, sin 0.4).
        let q0 = Loaded::helix_at(&h, 0.0).0;
        assert!((q0[0] - (1.0 + 3.0 * 0.4f64.cos())).abs() < 1e-15);
        assert!((q0[1] - (2.0 + 3.0 * 0.4f64.sin())).abs() < 1e-15);
        assert_eq!(Loaded::helix_at(&h, 10.0).0[2], 4.0);
    }

    #[test]
    fn unknown_key_names_file_line_and_key() {
        let d = tempfile::tempdir().unwrap();
        let p = write(
            d.path(),
            "s.toml",
            &MINIMAL.replace("k2 = 0.1", "k2 = 0.1\nkk = 1"),
        );
        let e = load(&p).unwrap_err().to_string();
        assert!(
            e.contains("s.toml") && e.contains("line 12") && e.contains("kk"),
            "{e}"
        );
    }

    #[test]
    fn export_fmi_picks_the_standard_and_bad_values_are_named() {
        use crate::export::FmiVersion;
        let d = tempfile::tempdir().unwrap();
        let fmi = |text: &str| {
            let p = write(d.path(), "s.toml", &format!("{MINIMAL}\n{text}"));
            load(&p).map(|l| l.export_options(d.path(), None).fmi)
        };
        assert_eq!(fmi("").unwrap(), FmiVersion::Fmi2);
        assert_eq!(fmi("[export]\nfmi = 3").unwrap(), FmiVersion::Fmi3);
        assert_eq!(fmi("[export]\nfmi = 3.0").unwrap(), FmiVersion::Fmi3);
        assert_eq!(fmi("[export]\nfmi = \"2.0\"").unwrap(), FmiVersion::Fmi2);
        let e = fmi("[export]\nfmi = 4").unwrap_err().to_string();
        assert!(
            e.contains("s.toml") && e.contains("fmi") && e.contains("\"4\": must be 2 or 3"),
            "{e}"
        );
        let e = fmi("[export]\nfmu = 3").unwrap_err().to_string();
        assert!(e.contains("fmu"), "{e}");
    }

    #[test]
    fn bad_values_are_named() {
        let d = tempfile::tempdir().unwrap();
        let p = write(
            d.path(),
            "s.toml",
            &MINIMAL.replace("agents = 4", "agents = 0"),
        );
        let e = load(&p).unwrap_err();
        assert!(
            matches!(&e, ScenarioError::Invalid { at, rule, .. } if at.key == "agents" && **rule == Rule::Agents { agents: 0 }),
            "{e:?}"
        );
        let e = e.to_string();
        assert!(e.contains("agents") && e.contains('0'), "{e}");
        let p = write(
            d.path(),
            "s.toml",
            &MINIMAL.replace("step = 0.1", "step = -0.1"),
        );
        assert!(load(&p).unwrap_err().to_string().contains("step = -0.1"));
        let p = write(
            d.path(),
            "s.toml",
            &MINIMAL.replace("\"perfect\"", "\"boat\""),
        );
        let e = load(&p).unwrap_err().to_string();
        assert!(e.contains("boat") && e.contains("line"), "{e}");
    }

    #[test]
    fn the_random_box_is_bounded_naming_its_key_and_value() {
        let d = tempfile::tempdir().unwrap();
        let huge = MINIMAL
            .replace("min = [0.0, 0.0, 0.0]", "min = [-1.7e308, 0.0, 0.0]")
            .replace("max = [30.0, 30.0, 30.0]", "max = [1.7e308, 30.0, 30.0]");
        let e = load(&write(d.path(), "s.toml", &huge))
            .unwrap_err()
            .to_string();
        // It said "cannot place 4 agents 5 m apart" (the box's width overflowed).
        assert!(
            e.contains("s.toml: line 16: initial.min: [-1.7e308, 0.0, 0.0] m")
                && e.contains("within +-1e9 m"),
            "{e}"
        );
        let edge = MINIMAL.replace("max = [30.0, 30.0, 30.0]", "max = [1e9, 30.0, 30.0]");
        assert_eq!(
            load(&write(d.path(), "s.toml", &edge))
                .unwrap()
                .positions
                .len(),
            4
        );
        let past = MINIMAL.replace("max = [30.0, 30.0, 30.0]", "max = [30.0, 30.0, 2e9]");
        let e = load(&write(d.path(), "s.toml", &past))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 17: initial.max: [30.0, 30.0, 2000000000.0] m"),
            "{e}"
        );
    }

    #[test]
    fn an_experiment_only_written_has_no_step_limit_of_a_run() {
        let d = tempfile::tempdir().unwrap();
        let p = write(d.path(), "s.toml", MINIMAL);
        // `shoal ssp --stop 1e6`: 1e7 steps of 0.1 s, written for another tool to run.
        let ssp = load_with(&p, &RunLimits::written(Some(1e6))).unwrap();
        assert_eq!(ssp.scenario.experiment.stop, 1e6);
        // A run of it needs --max-steps (simulate's option), as before.
        let run = RunLimits {
            stop: Some(1e6),
            ..Default::default()
        };
        let e = load_with(&p, &run).unwrap_err();
        assert!(
            matches!(
                &e,
                ScenarioError::Invalid { rule, .. }
                    if matches!(**rule, Rule::StepTooSmall { .. } | Rule::TooManySteps { .. })
            ),
            "{e:?}"
        );
        let e = e.to_string();
        assert!(e.contains("--max-steps"), "{e}");
        // A step beyond what a double counts is still refused, without naming --max-steps.
        let tiny = write(
            d.path(),
            "t.toml",
            &MINIMAL.replace("step = 0.1", "step = 1e-300"),
        );
        let e = load_with(&tiny, &RunLimits::written(None))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 6: experiment.step") && e.contains("2^53"),
            "{e}"
        );
        assert!(!e.contains("--max-steps"), "{e}");
    }

    #[test]
    fn seeded_positions_are_reproducible_and_separated() {
        let d = tempfile::tempdir().unwrap();
        let p = write(d.path(), "s.toml", MINIMAL);
        let a = load(&p).unwrap().positions;
        let b = load(&p).unwrap().positions;
        assert_eq!(a, b);
        assert_eq!(a.len(), 4);
        for i in 0..4 {
            for j in i + 1..4 {
                let d2: f64 = (0..3).map(|k| (a[i][k] - a[j][k]).powi(2)).sum();
                assert!(d2.sqrt() >= 5.0);
            }
            assert!(a[i].iter().all(|x| (0.0..30.0).contains(x)));
        }
        let other = write(d.path(), "o.toml", &MINIMAL.replace("seed = 3", "seed = 4"));
        assert_ne!(load(&other).unwrap().positions, a);
    }

    #[test]
    fn vehicle_names_are_prefix_free() {
        let names: Vec<String> = (0..20).map(|i| vehicle_name(i, 20)).collect();
        assert_eq!(names[0], "auv01");
        for a in &names {
            for b in &names {
                assert!(a == b || !b.starts_with(a.as_str()));
            }
        }
    }
}
