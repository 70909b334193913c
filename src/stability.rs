//! summary.json's `sampled_loop`: fmu-flock's check of the sampled closed loop
//! ([`fmu_flock::stability`]) for the scenario's flock, field, start and communication step,
//! with both couplings: the stability verdict Theorem 2 cannot give.

use fmu_auv::vehicle::ModelKind;
use fmu_flock::stability::sampled_loop;
use fmu_flock::{FieldSample, Params};

use crate::master::Coupling;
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
    use super::*;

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
