//! flock.fmu in the registry: the flocking filters of all agents.

use fmu_core::ExportConfig;
use fmu_flock::{FlockConfig, FlockFmu};

use super::entry::{Entry, no_resources};
use crate::export_options::ExportOptions;

/// flock.fmu.
pub static FLOCK: Entry<FlockFmu> = Entry {
    crate_name: fmu_flock::CRATE,
    config: flock_config,
    resources: no_resources,
    #[cfg(feature = "simulate")]
    fit: scenario::fit,
    #[cfg(feature = "simulate")]
    wire: scenario::wire,
};

/// The model identifier, also the name of its one component in a scenario's system.
pub const FLOCK_ID: &str = <FlockFmu as fmu_core::Model>::INFO.identifier;

/// What flock.fmu's `resources/config.json` holds for `opts`.
pub fn flock_config(opts: &ExportOptions) -> ExportConfig<FlockFmu> {
    ExportConfig::<FlockFmu> {
        model: FlockConfig {
            agents: opts.agents,
            dim: opts.dim,
            ..FlockConfig::default()
        },
        start: opts.starts_of(FLOCK_ID),
    }
}

/// The scenario side: the fit check and the wiring.
#[cfg(feature = "simulate")]
mod scenario {
    use super::*;
    use crate::master::{ComponentSpec, ParamValue, System, VarRef};
    use crate::models::entry::{Fit, FmuPaths};
    use crate::scenario::{Loaded, ScenarioError, connect};
    use fmu_core::Item;
    use fmu_flock::fmu::VarNames;
    use fmu_flock::sensing::Sensing;

    // field.fmu's identifier, as its crate declares it.
    const FIELD_ID: &str = <fmu_field::FieldFmu as fmu_core::Model>::INFO.identifier;

    pub(super) fn fit(loaded: &Loaded) -> Option<Fit> {
        loaded.scenario.flock.as_ref().map(|_| Fit {
            component: FLOCK_ID.into(),
            ignore: &[],
        })
    }

    /// The flock component, its recorded outputs, and the field's values at each agent as its
    /// inputs.
    pub(super) fn wire(
        loaded: &Loaded,
        fmus: &FmuPaths,
        system: &mut System,
    ) -> Result<(), ScenarioError> {
        let s = &loaded.scenario;
        let (Some(field), Some(flock)) = (&s.field, &s.flock) else {
            return Ok(());
        };
        let v = VarNames::declared();
        let mut qp = Vec::new();
        for (name, value) in [
            (v.d, flock.d),
            (v.r, flock.r),
            (v.epsilon, flock.epsilon),
            (v.a, flock.a),
            (v.b, flock.b),
            (v.h, flock.h),
            (v.c, flock.c),
            (v.k1, flock.k1),
            (v.k2, flock.k2),
            (v.v_max, flock.v_max),
            (v.vz_max, flock.vz_max),
            (v.tether_q, flock.tether_q),
            (v.tether_p, flock.tether_p),
            (v.delta, flock.delta),
            (v.d_safe, flock.d_safe),
            (v.k_safe, flock.k_safe),
            (v.reach, flock.reach),
            (v.gamma_out, flock.gamma_out),
            (v.memory, flock.memory),
            (v.c_f, Some(field.c_f)),
        ] {
            if let Some(value) = value {
                qp.push((name.scalar().to_string(), ParamValue::Real(value)));
            }
        }
        // The FMU checks the item names (and the error names the variable and value).
        for (name, item) in [(v.coupling, &flock.coupling), (v.sensing, &flock.sensing)] {
            if let Some(item) = item {
                qp.push((name.scalar().into(), ParamValue::String(item.clone())));
            }
        }
        for (i, p) in loaded.positions.iter().enumerate() {
            for (k, x) in p.iter().enumerate() {
                qp.push((v.q0.at(&[i + 1, k + 1]), ParamValue::Real(*x)));
            }
        }
        loaded.set_params(&flock.set, "flock", &mut qp)?;
        // The readings reach the flock only where it reads them: exact sensing keeps today's
        // connections, and so today's columns and results.
        let sensing = v.sensing.scalar().to_string();
        let estimated = Sensing::Estimated;
        let estimated = qp
            .iter()
            .rev()
            .find(|(name, _)| *name == sensing)
            .is_some_and(|(_, value)| match value {
                ParamValue::String(s) => s == estimated.name(),
                ParamValue::Integer(i) => *i == i64::from(estimated.item()),
                _ => false,
            });
        system.components.push(ComponentSpec {
            name: FLOCK_ID.into(),
            fmu: fmus.get(FLOCK_ID),
            params: qp,
        });
        for out in [v.lambda2, v.links, v.energy, v.min_distance] {
            system.record.push(VarRef::new(FLOCK_ID, out.scalar()));
        }
        let f = fmu_field::fmu::VarNames::declared();
        let (from, to) = (FIELD_ID, FLOCK_ID);
        for i in 1..=s.agents {
            for k in 1..=3 {
                let c = connect(from, f.grad.at(&[i, k]), to, v.grad.at(&[i, k]));
                system.connections.push(c);
            }
            for k in 1..=6 {
                let c = connect(from, f.hess.at(&[i, k]), to, v.hess.at(&[i, k]));
                system.connections.push(c);
            }
            let c = connect(from, f.f.at(&[i]), to, v.f.at(&[i]));
            system.connections.push(c);
            if estimated {
                let c = connect(from, f.sensor.at(&[i]), to, v.sensor.at(&[i]));
                system.connections.push(c);
                for k in 1..=3 {
                    system
                        .record
                        .push(VarRef::new(FLOCK_ID, &v.grad_used.at(&[i, k])));
                }
                system.record.push(VarRef::new(FLOCK_ID, &v.fit.at(&[i])));
            }
        }
        Ok(())
    }
}
