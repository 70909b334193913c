//! The FMU-state calls of a [`Session`] (get, set, free, size, serialise, deserialise), the
//! driver's own look at an instance's state, and a state continued in another instance.

use std::ptr::{null, null_mut};

use super::session::{Clock, Expect, HandleRecord, Session, succeeded};
use super::shape::Cell;
use super::{Experiment, MAX_LIVE, Room, StateRef, Stop, When};
use crate::abi3::Fmi3FmuState;
use crate::fuzz::{self, Mutation};
use crate::model::Model;
use crate::snapshot::Core;
use crate::status::{Fmi3Func as F3, Lifecycle};

impl<M: Model> Session<'_, M> {
    // --- FMU states ---

    pub(super) fn serial(&self, k: usize) -> usize {
        self.live[k].serial
    }

    /// The pointer value a [`StateRef`] stands for.
    pub(super) fn handle_value(&self, k: Option<usize>, r: StateRef) -> usize {
        match r {
            StateRef::Own(i) => {
                let own: Vec<usize> = match k {
                    Some(k) => self
                        .handles
                        .iter()
                        .filter(|h| h.owner == self.serial(k))
                        .map(|h| h.value)
                        .collect(),
                    None => vec![],
                };
                if own.is_empty() {
                    0
                } else {
                    own[i % own.len()]
                }
            }
            StateRef::Anyone(i) if !self.handles.is_empty() => {
                self.handles[i % self.handles.len()].value
            }
            StateRef::Anyone(_) | StateRef::Null => 0,
            StateRef::Garbage(g) => g | 0x10,
        }
    }

    /// Takes a state of instance `k` first when `r` names one of its own and it has none yet, so
    /// that the call after it meets a state more often than NULL.
    pub(super) fn ensure_own(&mut self, k: Option<usize>, r: StateRef) {
        let Some(serial) = k.map(|k| self.serial(k)) else {
            return;
        };
        if matches!(r, StateRef::Own(_))
            && !self.handles.iter().any(|h| h.owner == serial)
            && self.gate(k, F3::GetFMUState).is_none()
        {
            self.get_state(k, StateRef::Null, false);
        }
    }

    /// The record of a live state `value` of instance `k`, if it is one.
    pub(super) fn owned(&self, k: Option<usize>, value: usize) -> Option<usize> {
        let k = k?;
        self.handles
            .iter()
            .position(|h| h.live && h.value == value && h.owner == self.serial(k))
    }

    /// Records a state an instance handed out.
    pub(super) fn hand_out(
        &mut self,
        k: usize,
        value: usize,
        state: Option<Lifecycle>,
        clock: Option<Clock>,
    ) {
        assert!(value != 0, "a new FMU state is NULL after fmi3OK");
        assert!(
            !self.handles.iter().any(|h| h.live && h.value == value),
            "a new FMU state {value:#x} has the address of a live one"
        );
        self.handles.push(HandleRecord {
            value,
            owner: self.serial(k),
            live: true,
            state,
            clock,
        });
    }

    pub(super) fn get_state(&mut self, k: Option<usize>, r: StateRef, null_arg: bool) {
        let into = self.handle_value(k, r);
        let owned = self.owned(k, into);
        let refusal = if null_arg {
            Some("FMUState is NULL".to_owned())
        } else if into != 0 && owned.is_none() {
            Some(format!("*FMUState {into:#x} is no state of this instance"))
        } else {
            None
        };
        let f = F3::GetFMUState;
        let e = self.expect(k, f, refusal, true);
        let mut s = into as Fmi3FmuState;
        let p: *mut Fmi3FmuState = if null_arg { null_mut() } else { &mut s };
        let api = self.api;
        // SAFETY: `p` writable or NULL.
        let status = self.call(k, f, &e, |c| unsafe { (api.get_fmu_state)(c, p) });
        if let Some(k) = k
            && succeeded(status)
        {
            let (state, clock) = (self.live[k].state, self.live[k].clock);
            match owned {
                Some(h) => {
                    assert_eq!(
                        s as usize, into,
                        "fmi3GetFMUState into a state must keep its pointer"
                    );
                    self.handles[h].state = state;
                    self.handles[h].clock = clock;
                }
                None => self.hand_out(k, s as usize, state, clock),
            }
        }
    }

    pub(super) fn set_state(&mut self, k: Option<usize>, r: StateRef) {
        let value = self.handle_value(k, r);
        let owned = self.owned(k, value);
        let refusal = if value == 0 {
            Some("FMUState is NULL".to_owned())
        } else if owned.is_none() {
            Some(format!("{value:#x} is no state of this instance"))
        } else {
            None
        };
        let f = F3::SetFMUState;
        let e = self.expect(k, f, refusal, true);
        let api = self.api;
        // SAFETY: a state pointer is only looked up by the runtime.
        let status = self.call(k, f, &e, |c| unsafe {
            (api.set_fmu_state)(c, value as Fmi3FmuState)
        });
        if let (Some(k), Some(h)) = (k, owned)
            && succeeded(status)
        {
            self.live[k].state = self.handles[h].state;
            self.live[k].clock = self.handles[h].clock;
        }
    }

    pub(super) fn free_state(&mut self, k: Option<usize>, r: StateRef, null_arg: bool) {
        let value = self.handle_value(k, r);
        let owned = self.owned(k, value);
        let refusal = if null_arg {
            Some("FMUState is NULL".to_owned())
        } else if value != 0 && owned.is_none() {
            Some(format!("{value:#x} is no state of this instance"))
        } else {
            None
        };
        let f = F3::FreeFMUState;
        let e = self.expect(k, f, refusal, true);
        let mut s = value as Fmi3FmuState;
        let p: *mut Fmi3FmuState = if null_arg { null_mut() } else { &mut s };
        let api = self.api;
        // SAFETY: `p` writable or NULL.
        let status = self.call(k, f, &e, |c| unsafe { (api.free_fmu_state)(c, p) });
        if succeeded(status) && !null_arg {
            assert!(s.is_null(), "fmi3FreeFMUState must leave *FMUState NULL");
            if let Some(h) = owned {
                self.handles[h].live = false;
            }
        }
    }

    pub(super) fn size(&mut self, k: Option<usize>, r: StateRef, null_size: bool) {
        let value = self.handle_value(k, r);
        let refusal = if value == 0 || null_size {
            Some("FMUState or size is NULL".to_owned())
        } else if self.owned(k, value).is_none() {
            Some(format!("{value:#x} is no state of this instance"))
        } else {
            None
        };
        let f = F3::SerializedFMUStateSize;
        let e = self.expect(k, f, refusal, true);
        let mut size = usize::MAX;
        let p: *mut usize = if null_size { null_mut() } else { &mut size };
        let api = self.api;
        // SAFETY: `p` writable or NULL; the state pointer is only looked up.
        let status = self.call(k, f, &e, |c| unsafe {
            (api.serialized_fmu_state_size)(c, value as Fmi3FmuState, p)
        });
        if succeeded(status) {
            assert!(
                (1..1 << 30).contains(&size),
                "fmi3SerializedFMUStateSize gave {size} bytes"
            );
        }
    }

    pub(super) fn serialize(&mut self, k: Option<usize>, r: StateRef, room: Room) {
        let value = self.handle_value(k, r);
        let owned = self.owned(k, value);
        let f = F3::SerializeFMUState;
        // The size the FMU says, when it can say it.
        let exact = match (k, owned) {
            (Some(_), Some(_)) if self.gate(k, F3::SerializedFMUStateSize).is_none() => {
                let mut size = 0usize;
                let api = self.api;
                let e = self.expect(k, F3::SerializedFMUStateSize, None, true);
                // SAFETY: `size` writable; the state pointer is only looked up.
                let status = self.call(k, F3::SerializedFMUStateSize, &e, |c| unsafe {
                    (api.serialized_fmu_state_size)(c, value as Fmi3FmuState, &mut size)
                });
                succeeded(status).then_some(size)
            }
            _ => None,
        };
        let size = match (room, exact) {
            (Room::Exact | Room::Null, Some(x)) => x,
            (Room::Short(d), Some(x)) => x.saturating_sub(usize::from(d)),
            (Room::Spare(d), Some(x)) => x + usize::from(d),
            (_, None) => 64,
        };
        let refusal = if value == 0 {
            Some("FMUState is NULL".to_owned())
        } else if owned.is_none() {
            Some(format!("{value:#x} is no state of this instance"))
        } else if exact.is_some_and(|x| size < x) {
            Some(format!(
                "the buffer has {size} bytes, fewer than the state's {exact:?}"
            ))
        } else if matches!(room, Room::Null) {
            Some("serializedState is NULL".to_owned())
        } else {
            None
        };
        let e = self.expect(k, f, refusal, exact.is_some());
        const GUARD: usize = 16;
        let mut buf = vec![u8::FILL; size + GUARD];
        let p = if matches!(room, Room::Null) {
            null_mut()
        } else {
            buf.as_mut_ptr()
        };
        let api = self.api;
        // SAFETY: `size` writable bytes behind `p` (or NULL); the state pointer is only looked up.
        let status = self.call(k, f, &e, |c| unsafe {
            (api.serialize_fmu_state)(c, value as Fmi3FmuState, p, size)
        });
        assert!(
            buf[size..].iter().all(|&b| b == u8::FILL),
            "fmi3SerializeFMUState wrote past size = {size}"
        );
        if !succeeded(status) {
            assert!(
                buf.iter().all(|&b| b == u8::FILL),
                "fmi3SerializeFMUState returned {status:?} but wrote into the buffer"
            );
            return;
        }
        if let (Some(x), Some(h)) = (exact, owned) {
            buf.truncate(x);
            // The state holds what the driver expects it to: its life-cycle state and time.
            let core =
                crate::state_format::decode::<M>(self.args.token.to_str().expect("UTF-8"), &buf)
                    .unwrap_or_else(|e| {
                        panic!(
                            "fmi3SerializeFMUState wrote bytes the state format cannot read: {e}"
                        )
                    });
            let rec = &self.handles[h];
            if let Some(s) = rec.state {
                assert_eq!(core.lifecycle, s, "the serialised state's life cycle");
            }
            if let Some(c) = rec.clock {
                assert!(
                    core.time.same(c.time),
                    "the serialised state's time {} s, expected {} s",
                    core.time,
                    c.time
                );
            }
            self.keep(buf);
        }
    }

    /// Keeps serialised bytes for later deserialisation (the most recent few).
    pub(super) fn keep(&mut self, bytes: Vec<u8>) {
        const KEEP: usize = 12;
        if self.archive.len() >= KEEP {
            self.archive.remove(0);
        }
        self.archive.push(bytes);
    }

    pub(super) fn deserialize(
        &mut self,
        k: Option<usize>,
        n: usize,
        m: Option<&Mutation>,
        r: StateRef,
        nulls: u8,
    ) {
        let Some(base) = (!self.archive.is_empty()).then(|| &self.archive[n % self.archive.len()])
        else {
            return;
        };
        let bytes = match m {
            Some(m) => fuzz::apply(base, m),
            None => base.clone(),
        };
        let into = self.handle_value(k, r);
        let owned = self.owned(k, into);
        let refusal = if nulls & 1 != 0 && !bytes.is_empty() {
            Some("serializedState is NULL".to_owned())
        } else if nulls & 2 != 0 {
            Some("FMUState is NULL".to_owned())
        } else {
            None
        };
        let f = F3::DeserializeFMUState;
        // Undamaged bytes of a state of this FMU must be accepted.
        let e = self.expect(k, f, refusal, m.is_none());
        let mut s = into as Fmi3FmuState;
        let bp = if nulls & 1 != 0 {
            null()
        } else {
            bytes.as_ptr()
        };
        let sp: *mut Fmi3FmuState = if nulls & 2 != 0 { null_mut() } else { &mut s };
        let (api, len) = (self.api, bytes.len());
        // SAFETY: `len` readable bytes behind `bp` (or NULL), `sp` writable or NULL.
        let status = self.call(k, f, &e, |c| unsafe {
            (api.deserialize_fmu_state)(c, bp, len, sp)
        });
        let Some(k) = k else { return };
        if !succeeded(status) {
            return;
        }
        let core =
            crate::state_format::decode::<M>(self.args.token.to_str().expect("UTF-8"), &bytes)
                .unwrap_or_else(|e| {
                    panic!("fmi3DeserializeFMUState accepted bytes the state format refuses: {e}")
                });
        // A state is only ever taken where fmi3GetFMUState is allowed: never in Fatal, after
        // which nothing but fmi3FreeInstance works.
        assert!(
            F3::GetFMUState.allowed_in(core.lifecycle),
            "fmi3DeserializeFMUState accepted a state in {:?}, which no fmi3GetFMUState hands out (mutation {m:?})",
            core.lifecycle
        );
        let clock = Some(Clock {
            time: core.time,
            stop: core.stop_time,
        });
        match owned {
            Some(h) => {
                assert_eq!(
                    s as usize, into,
                    "fmi3DeserializeFMUState into a state must keep its pointer"
                );
                self.handles[h].state = Some(core.lifecycle);
                self.handles[h].clock = clock;
            }
            None => self.hand_out(k, s as usize, Some(core.lifecycle), clock),
        }
    }

    /// The instance's whole state, taken through the FMU-state functions (which change
    /// nothing); None where they are refused.
    pub(super) fn observe(&mut self, k: Option<usize>) -> Option<Core<M>> {
        let bytes = self.state_bytes(k?)?;
        crate::state_format::decode::<M>(self.args.token.to_str().expect("UTF-8"), &bytes).ok()
    }

    /// The serialised state of instance `k` (get, size, serialise, free).
    pub(super) fn state_bytes(&mut self, k: usize) -> Option<Vec<u8>> {
        if matches!(self.live[k].state, Some(Lifecycle::Fatal)) {
            return None;
        }
        let api = self.api;
        let e = self.expect(Some(k), F3::GetFMUState, None, true);
        let mut s: Fmi3FmuState = null_mut();
        // SAFETY: `s` writable.
        let got = self.call(Some(k), F3::GetFMUState, &e, |c| unsafe {
            (api.get_fmu_state)(c, &mut s)
        });
        if !succeeded(got) {
            return None;
        }
        let e = Expect::Accepted;
        let mut size = 0usize;
        // SAFETY: a state of this instance, `size` writable.
        self.call(Some(k), F3::SerializedFMUStateSize, &e, |c| unsafe {
            (api.serialized_fmu_state_size)(c, s, &mut size)
        });
        let mut bytes = vec![0u8; size];
        // SAFETY: `size` writable bytes.
        self.call(Some(k), F3::SerializeFMUState, &e, |c| unsafe {
            (api.serialize_fmu_state)(c, s, bytes.as_mut_ptr(), size)
        });
        // SAFETY: `s` writable, a state of this instance.
        self.call(Some(k), F3::FreeFMUState, &e, |c| unsafe {
            (api.free_fmu_state)(c, &mut s)
        });
        Some(bytes)
    }

    // --- A state continued elsewhere ---

    /// Serialises instance `k`'s state in Step Mode, deserialises it into a new instance, and
    /// steps both `steps` times by 0.01 s: statuses and every variable must agree bit for bit.
    pub(super) fn round_trip(&mut self, k: Option<usize>, steps: usize) {
        let Some(k) = k else { return };
        if self.live[k].state != Some(Lifecycle::StepComplete) || self.live.len() >= MAX_LIVE {
            return;
        }
        let Some(bytes) = self.state_bytes(k) else {
            return;
        };
        let j = self.instantiate_valid();
        let api = self.api;
        let mut s: Fmi3FmuState = null_mut();
        let e = Expect::Accepted;
        // SAFETY: `bytes.len()` readable bytes, `s` writable.
        self.call(Some(j), F3::DeserializeFMUState, &e, |c| unsafe {
            (api.deserialize_fmu_state)(c, bytes.as_ptr(), bytes.len(), &mut s)
        });
        // SAFETY: the state just handed out.
        self.call(Some(j), F3::SetFMUState, &e, |c| unsafe {
            (api.set_fmu_state)(c, s)
        });
        // SAFETY: `s` writable, a state of instance j.
        self.call(Some(j), F3::FreeFMUState, &e, |c| unsafe {
            (api.free_fmu_state)(c, &mut s)
        });
        self.live[j].state = self.live[k].state;
        self.live[j].clock = self.live[k].clock;
        for _ in 0..steps {
            let (a, b) = (
                self.step(Some(k), When::Now, 0.01, 0),
                self.step(Some(j), When::Now, 0.01, 0),
            );
            assert_eq!(
                a, b,
                "fmi3DoStep on an instance and on its deserialised copy"
            );
            let (x, y) = (self.observe(Some(k)), self.observe(Some(j)));
            if let (Some(x), Some(y)) = (&x, &y) {
                let differs = self.shape.difference(&x.values, &y.values);
                assert!(
                    differs.is_none() && x.time.same(y.time) && x.lifecycle == y.lifecycle,
                    "an instance and its deserialised copy differ after the same steps: {differs:?}, t = {} s and {} s, {:?} and {:?}",
                    x.time,
                    y.time,
                    x.lifecycle,
                    y.lifecycle
                );
            }
            if !succeeded(a) {
                break;
            }
        }
        self.free(Some(j));
    }

    /// Serialised states of every life-cycle state a state can be taken in, from a fresh
    /// instance: the seeds of deserialisation.
    pub(super) fn base_states(&mut self) -> Vec<Vec<u8>> {
        let k = self.instantiate_valid();
        let mut out = Vec::new();
        out.extend(self.state_bytes(k));
        let plain = Experiment {
            tolerance: None,
            start: 0.0,
            stop: Some(Stop::After(10.0)),
        };
        assert!(
            succeeded(self.enter_init(Some(k), &plain)),
            "the base run's initialisation"
        );
        out.extend(self.state_bytes(k));
        self.exit_init(Some(k));
        assert_eq!(
            self.live[k].state,
            Some(Lifecycle::StepComplete),
            "the base run's initialisation"
        );
        for _ in 0..5 {
            assert!(
                succeeded(self.step(Some(k), When::Now, 0.01, 0)),
                "a step of the base run"
            );
        }
        out.extend(self.state_bytes(k));
        self.terminate(Some(k));
        out.extend(self.state_bytes(k));
        // An error (a step in Terminated) leads to the error state, where states can be taken too.
        self.step(Some(k), When::Now, 0.01, 0);
        out.extend(self.state_bytes(k));
        self.free(Some(k));
        out
    }
}
