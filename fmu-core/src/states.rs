//! The FMU states an instance handed out (`fmi2FMUstate`), owned by the instance.
//!
//! An importer passes state pointers back as raw addresses. Dereferencing one to look for a
//! magic number crashes on a state of another FMU (a different layout), a freed state or
//! garbage, so a pointer is never dereferenced: it is looked up by its address among the states
//! this instance handed out and has not freed. Each state also records whose it is (the model's
//! magic number, the GUID and the instance), checked on every use, so that a registry bug cannot
//! let one model read another's state. Freeing the instance frees its states.

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};

use crate::hash::fnv1a64;
use crate::model::Model;
use crate::snapshot::Snapshot;

/// The state magic number of model `M`: differs between field, flock and auv.
pub fn magic<M: Model>() -> u64 {
    fnv1a64(
        0,
        format!("shoal FMU state of {}", M::INFO.identifier).as_bytes(),
    )
}

/// A number unique to each instance of the process (for a state's owner).
pub fn next_instance_id() -> u64 {
    static NEXT: AtomicU64 = AtomicU64::new(1);
    NEXT.fetch_add(1, Ordering::Relaxed)
}

/// The handle of a state: its address, as the importer sees it.
pub type Handle = usize;

/// Why a handle was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refused {
    /// Not a state this instance handed out, or one it freed: from another FMU or instance,
    /// freed, or garbage.
    Unknown,
    /// Registered, but its identity is another model's, GUID's or instance's.
    Identity,
}

impl Refused {
    /// The log line for this refusal of `handle`.
    pub fn message(self, handle: Handle) -> String {
        match self {
            Refused::Unknown => format!(
                "{handle:#x} is not an FMU state this instance handed out (from another FMU or instance, freed, or garbage)"
            ),
            Refused::Identity => {
                format!("the FMU state {handle:#x} belongs to another model, GUID or instance")
            }
        }
    }
}

/// The states of one instance.
pub struct Registry<M: Model> {
    states: HashMap<Handle, Box<Snapshot<M>>>,
}

impl<M: Model> Default for Registry<M> {
    fn default() -> Self {
        Registry {
            states: HashMap::new(),
        }
    }
}

impl<M: Model> Registry<M> {
    /// Takes ownership of a state and returns its handle (stable: the box never moves).
    pub fn hand_out(&mut self, snapshot: Snapshot<M>) -> Handle {
        let boxed = Box::new(snapshot);
        let handle = std::ptr::from_ref::<Snapshot<M>>(&boxed) as Handle;
        self.states.insert(handle, boxed);
        handle
    }

    /// Whether this instance handed out `handle` and it carries the owner's identity (this
    /// model's magic number, `guid`, `instance`).
    pub fn check(&self, handle: Handle, guid: &str, instance: u64) -> Result<(), Refused> {
        let s = self.states.get(&handle).ok_or(Refused::Unknown)?;
        if s.magic != magic::<M>() || s.guid != guid || s.instance != instance {
            return Err(Refused::Identity);
        }
        Ok(())
    }

    /// The state behind `handle`, if [`Registry::check`] admits it.
    pub fn get_mut(
        &mut self,
        handle: Handle,
        guid: &str,
        instance: u64,
    ) -> Result<&mut Snapshot<M>, Refused> {
        self.check(handle, guid, instance)?;
        self.states
            .get_mut(&handle)
            .map(|b| &mut **b)
            .ok_or(Refused::Unknown)
    }

    /// Frees the state behind `handle`.
    pub fn free(&mut self, handle: Handle, guid: &str, instance: u64) -> Result<(), Refused> {
        self.check(handle, guid, instance)?;
        self.states.remove(&handle);
        Ok(())
    }

    /// Whether `handle` is one of this instance's states.
    pub fn contains(&self, handle: Handle) -> bool {
        self.states.contains_key(&handle)
    }

    /// Number of states held.
    pub fn len(&self) -> usize {
        self.states.len()
    }

    /// Whether no state is held.
    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }
}
