//! A fleet: N vehicles of one configuration, which differ only in their start poses, stepped
//! together over the same communication steps. This is what auv.fmu (a fleet of one) and
//! swarm.fmu (a fleet of N) wrap.
//!
//! Every vehicle of a fleet has the same periods, the same start time and sees the same steps,
//! so its controller updates fall on the same instants as every other's: the fleet runs its
//! Hippocampus vehicles in lockstep, [`LANES`] at a time, the inner controller's blend of all
//! of them in one pass, one vehicle per SIMD lane (`Vehicle::step_lanes`). Each vehicle's
//! arithmetic is its own [`Vehicle`]'s, in the same order, so a vehicle of a fleet gives the
//! bits of the same vehicle alone (tests/fleet.rs). The vehicles that do not fill a group of
//! [`LANES`], the unicycle and external mode step as vehicles alone.

use crate::AuvError;
use crate::controller::{LANES, LaneScratch};
use crate::vehicle::{ControllerSet, Inputs, Outputs, Vehicle, VehicleConfig, VehicleState};

/// The start pose of one vehicle of a fleet: position [m] (NED) and roll, pitch, yaw [rad].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    /// Initial position [m] (NED).
    pub x0: [f64; 3],
    /// Initial roll, pitch, yaw [rad].
    pub euler0: [f64; 3],
}

/// A vehicle of a fleet could not be built or restored.
#[derive(Debug, thiserror::Error)]
#[error("vehicle {index}: {source}")]
pub struct FleetError {
    /// The vehicle's 1-based index in the fleet.
    pub index: usize,
    /// Why.
    pub source: AuvError,
}

/// N vehicles stepped together (module docs).
#[derive(Debug, Clone)]
pub struct Fleet {
    vehicles: Vec<Vehicle>,
    /// The batched blend's buffers, so that steps never allocate.
    /// One scratch per thread.
    lanes: Vec<LaneScratch>,
    threads: usize,
}

impl Fleet {
    /// One vehicle per pose, each with `config` except its start pose, at rest at time `t0` [s].
    /// A vehicle that cannot be built ([`Vehicle::new`]) is named by its 1-based index.
    pub fn new(
        config: VehicleConfig,
        poses: &[Pose],
        ctrl: &ControllerSet,
        t0: f64,
    ) -> Result<Self, FleetError> {
        let vehicles = poses
            .iter()
            .enumerate()
            .map(|(i, pose)| {
                let cfg = VehicleConfig {
                    x0: pose.x0,
                    euler0: pose.euler0,
                    ..config
                };
                Vehicle::new(cfg, ctrl, t0).map_err(|source| FleetError {
                    index: i + 1,
                    source,
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            vehicles,
            lanes: vec![LaneScratch::default()],
            threads: 1,
        })
    }

    /// The number of vehicles.
    pub fn len(&self) -> usize {
        self.vehicles.len()
    }

    /// Whether the fleet has no vehicle.
    pub fn is_empty(&self) -> bool {
        self.vehicles.is_empty()
    }

    /// Vehicle `i` (0-based).
    pub fn vehicle(&self, i: usize) -> &Vehicle {
        &self.vehicles[i]
    }

    /// Advances every vehicle from the current time by `h` [s], vehicle `i` with `inputs[i]`
    /// (held over the step, as [`Vehicle::step`]).
    ///
    /// # Panics
    /// When `inputs` has not one entry per vehicle (a programming error), and where
    /// [`Vehicle::step`] panics.
    pub fn step(&mut self, h: f64, inputs: &[Inputs]) {
        assert_eq!(inputs.len(), self.vehicles.len(), "one input per vehicle");
        let groups = self.vehicles.len().div_ceil(LANES);
        let threads = self.threads.clamp(1, groups.max(1));
        self.lanes.resize_with(threads, LaneScratch::default);
        if threads == 1 {
            step_part(&mut self.vehicles, inputs, h, &mut self.lanes[0]);
            return;
        }
        // Whole groups of LANES per thread: each vehicle's arithmetic is the same whichever
        // thread runs it, so the results do not depend on the number of threads.
        let per = groups.div_ceil(threads) * LANES;
        let mut parts = self
            .vehicles
            .chunks_mut(per)
            .zip(inputs.chunks(per))
            .zip(self.lanes.iter_mut());
        let ((first, first_inputs), first_scratch) = parts.next().expect("at least one part");
        // A panic on a worker (a plant that overflowed) is caught there, silently like one on
        // the FMU call's own thread, and resumed on this thread with its message and place
        // (resuming calls no hook, so nothing reaches stderr), where the FMU's call turns it
        // into an error.
        let failed = std::thread::scope(|scope| {
            let workers: Vec<_> = parts
                .map(|((vehicles, inputs), scratch)| {
                    scope.spawn(move || {
                        fmu_core::catch_panic(|| step_part(vehicles, inputs, h, scratch))
                    })
                })
                .collect();
            step_part(first, first_inputs, h, first_scratch);
            workers
                .into_iter()
                .filter_map(|w| w.join().ok().and_then(Result::err))
                .next()
        });
        if let Some(panic) = failed {
            std::panic::resume_unwind(Box::new(panic.to_string()));
        }
    }

    /// Sets the number of threads [`Self::step`] divides the vehicles between (at least 1;
    /// more than the groups of [`LANES`] vehicles gain nothing). The results do not depend on
    /// it.
    pub fn set_threads(&mut self, threads: usize) {
        self.threads = threads.max(1);
    }

    /// Vehicle `i`'s outputs at the current time.
    pub fn outputs(&self, i: usize) -> Outputs {
        self.vehicles[i].outputs()
    }

    /// Every vehicle's dynamic state, in order (for FMU get/set state).
    pub fn snapshot(&self) -> Vec<VehicleState> {
        self.vehicles.iter().map(Vehicle::snapshot).collect()
    }

    /// Restores a snapshot of a fleet of the same configuration and size.
    pub fn restore(&mut self, states: &[VehicleState]) -> Result<(), FleetError> {
        if states.len() != self.vehicles.len() {
            return Err(FleetError {
                index: states.len().min(self.vehicles.len()) + 1,
                source: AuvError::Json {
                    context: "FMU state".into(),
                    message: format!(
                        "holds {} vehicles, this fleet has {}",
                        states.len(),
                        self.vehicles.len()
                    ),
                },
            });
        }
        for (i, (veh, s)) in self.vehicles.iter_mut().zip(states).enumerate() {
            veh.restore(s).map_err(|source| FleetError {
                index: i + 1,
                source,
            })?;
        }
        Ok(())
    }
}

/// Steps `vehicles` with `inputs`: whole groups of [`LANES`] in lockstep, the rest alone.
fn step_part(vehicles: &mut [Vehicle], inputs: &[Inputs], h: f64, scratch: &mut LaneScratch) {
    let mut groups = vehicles.chunks_exact_mut(LANES);
    let mut group_inputs = inputs.chunks_exact(LANES);
    for (group, inp) in (&mut groups).zip(&mut group_inputs) {
        let group: &mut [Vehicle; LANES] = group.try_into().expect("chunks of LANES");
        let inp: &[Inputs; LANES] = inp.try_into().expect("chunks of LANES");
        Vehicle::step_lanes(group, h, inp, scratch);
    }
    let rest = groups.into_remainder();
    for (veh, inp) in rest.iter_mut().zip(group_inputs.remainder()) {
        veh.step(h, inp);
    }
}
