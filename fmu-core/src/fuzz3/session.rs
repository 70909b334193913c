//! One case: the instances and FMU states it made, the call wrapper that checks every call,
//! and the instance and life-cycle calls. Values and steps (`values.rs`) and FMU states
//! (`states.rs`) are further `impl` blocks of the same [`Session`].

use std::cell::RefCell;
use std::ffi::{CStr, CString, c_char, c_void};
use std::ptr::{null, null_mut};

use super::shape::{Shape, forbidden_after_error};
use super::sink::{self, Recorder};
use super::{
    Api, Categories, Experiment, Instantiation, MAX_LIVE, Mode, Name, OTHER_TYPES, Op, Required,
    Resources, Slot, StateRef, Stop, Target, Token, UNSUPPORTED,
};
use crate::abi3::{Fmi3Instance, Fmi3LogMessageCallback, Fmi3Status};
use crate::log::CATEGORIES;
use crate::model::Model;
use crate::status::{Fmi3Func as F3, Lifecycle, Standard, Status};

/// The importer's arguments, kept alive for the whole run.
pub(super) struct Args {
    pub(super) name: CString,
    pub(super) empty: CString,
    not_utf8: CString,
    pub(super) token: CString,
    pub(super) wrong_token: CString,
    pub(super) resources: Option<CString>,
    pub(super) missing: CString,
    pub(super) categories: Vec<CString>,
    pub(super) unknown_category: CString,
}

impl Args {
    pub(super) fn new(target: &Target) -> Args {
        let text = |s: &str| CString::new(s).expect("no NUL in the fuzz target's strings");
        let mut wrong = target.token.clone().into_bytes();
        if let Some(last) = wrong.last_mut() {
            *last = if *last == b'0' { b'1' } else { b'0' };
        }
        Args {
            name: text("fuzz3"),
            empty: CString::default(),
            not_utf8: CString::new(vec![b'f', 0xc3, 0x28]).expect("no NUL"),
            token: text(&target.token),
            wrong_token: CString::new(wrong).expect("no NUL"),
            resources: target.resource_path.as_deref().map(text),
            missing: text(
                &std::env::temp_dir()
                    .join(format!("shoal-fuzz3-missing-{}", std::process::id()))
                    .display()
                    .to_string(),
            ),
            categories: CATEGORIES.iter().map(|(c, _)| text(c)).collect(),
            unknown_category: text("logNoSuchCategory"),
        }
    }
}

/// The current communication point and stop time the driver expects an instance to have.
#[derive(Debug, Clone, Copy)]
pub(super) struct Clock {
    pub(super) time: f64,
    pub(super) stop: Option<f64>,
}

/// A live instance and what the driver expects of it (None: not known, after a state the
/// driver could not follow).
pub(super) struct Live {
    pub(super) c: Fmi3Instance,
    pub(super) serial: usize,
    pub(super) recorder: *mut Recorder,
    pub(super) state: Option<Lifecycle>,
    pub(super) clock: Option<Clock>,
}

/// An FMU state some instance handed out.
pub(super) struct HandleRecord {
    pub(super) value: usize,
    pub(super) owner: usize,
    pub(super) live: bool,
    pub(super) state: Option<Lifecycle>,
    pub(super) clock: Option<Clock>,
}

/// What a call must do.
pub(super) enum Expect {
    /// Return fmi3Error, for this reason.
    Refused(String),
    /// Return fmi3OK or fmi3Warning.
    Accepted,
    /// Anything valid.
    Any,
}

pub(super) fn succeeded(s: Status) -> bool {
    matches!(s, Status::Ok | Status::Warning)
}

pub(super) fn status_of(raw: Fmi3Status) -> Option<Status> {
    [
        Status::Ok,
        Status::Warning,
        Status::Discard,
        Status::Error,
        Status::Fatal,
    ]
    .into_iter()
    .find(|s| *s as Fmi3Status == raw)
}

/// How often each function returned each status, over a run (printed at its end).
#[derive(Default)]
pub(super) struct Stats {
    pub(super) calls: std::collections::BTreeMap<String, [u64; 5]>,
    pub(super) cases: u64,
}

impl Stats {
    pub(super) fn count(&mut self, f: F3, s: Status) {
        self.calls.entry(f.c_name()).or_default()[s as usize] += 1;
    }

    pub(super) fn report(&self) -> String {
        let total: u64 = self.calls.values().flatten().sum();
        let mut out = format!(
            "fmu_core::fuzz3: {} cases, {total} calls of {} functions (OK, Warning, Discard, Error, Fatal):\n",
            self.cases,
            self.calls.len()
        );
        for (f, n) in &self.calls {
            out += &format!("  {f}: {n:?}\n");
        }
        out
    }
}

/// One case: the instances, the states they handed out, and the serialised states seen.
pub(super) struct Session<'a, M: Model> {
    pub(super) stats: &'a RefCell<Stats>,
    pub(super) api: &'a Api<M>,
    pub(super) shape: &'a Shape,
    pub(super) args: &'a Args,
    pub(super) live: Vec<Live>,
    pub(super) handles: Vec<HandleRecord>,
    pub(super) archive: Vec<Vec<u8>>,
    pub(super) serial: usize,
}

impl<M: Model> Drop for Session<'_, M> {
    fn drop(&mut self) {
        for l in self.live.drain(..) {
            // SAFETY: a live instance of this FMU, freed once; its recorder outlives it.
            unsafe { (self.api.free_instance)(l.c) };
            if !l.recorder.is_null() {
                // SAFETY: the instance that logged to it is gone.
                unsafe { Recorder::free(l.recorder) };
            }
        }
    }
}

impl<'a, M: Model> Session<'a, M> {
    pub(super) fn new(
        stats: &'a RefCell<Stats>,
        api: &'a Api<M>,
        shape: &'a Shape,
        args: &'a Args,
        archive: Vec<Vec<u8>>,
    ) -> Self {
        Session {
            stats,
            api,
            shape,
            args,
            live: Vec::new(),
            handles: Vec::new(),
            archive,
            serial: 0,
        }
    }

    pub(super) fn slot(&self, s: Slot) -> Option<usize> {
        match s {
            Slot::Live(k) if !self.live.is_empty() => Some(k % self.live.len()),
            _ => None,
        }
    }

    pub(super) fn state(&self, k: Option<usize>) -> Option<Lifecycle> {
        k.and_then(|k| self.live[k].state)
    }

    /// Why the instance must refuse `f` whatever the arguments, if it must.
    pub(super) fn gate(&self, k: Option<usize>, f: F3) -> Option<String> {
        let Some(k) = k else {
            return Some("the instance is NULL".into());
        };
        let state = self.live[k].state?;
        let name = state.name(Standard::Fmi3);
        if !f.allowed_in(state) {
            return Some(format!(
                "the FMI 3.0 state machine has no {} in {name}",
                f.c_name()
            ));
        }
        if state == Lifecycle::Error && forbidden_after_error(f) {
            return Some(format!(
                "after an fmi3Error the simulation cannot be continued ({} in {name})",
                f.c_name()
            ));
        }
        None
    }

    /// What `f` must do: refused by the state or `refusal`; accepted when `must_work` and the
    /// instance's state is known; anything otherwise.
    pub(super) fn expect(
        &self,
        k: Option<usize>,
        f: F3,
        refusal: Option<String>,
        must_work: bool,
    ) -> Expect {
        match self.gate(k, f).or(refusal) {
            Some(why) => Expect::Refused(why),
            None if must_work && self.state(k).is_some() => Expect::Accepted,
            None => Expect::Any,
        }
    }

    pub(super) fn recorder(&mut self, k: Option<usize>) -> Option<&mut Recorder> {
        let r = self.live[k?].recorder;
        // SAFETY: a live recorder; the FMU only writes to it during a call, none is under way.
        (!r.is_null()).then(|| unsafe { &mut *r })
    }

    /// One call of `f` on instance `k` (None: NULL), with every check that applies to any call.
    pub(super) fn call(
        &mut self,
        k: Option<usize>,
        f: F3,
        expect: &Expect,
        run: impl FnOnce(Fmi3Instance) -> Fmi3Status,
    ) -> Status {
        let c = k.map_or(null_mut(), |k| self.live[k].c);
        if let Some(r) = self.recorder(k) {
            r.lines.clear();
            r.in_call = true;
        }
        sink::begin(f);
        let raw = run(c);
        sink::end();
        let name = f.c_name();
        let status = status_of(raw).unwrap_or_else(|| {
            panic!("{name} returned {raw}, which is no fmi3Status (fmi3OK = 0 .. fmi3Fatal = 4)")
        });
        self.stats.borrow_mut().count(f, status);
        let lines = match self.recorder(k) {
            Some(r) => {
                r.in_call = false;
                Some(r.lines.clone())
            }
            None => None,
        };
        for j in 0..self.live.len() {
            if let Some(fault) = self
                .recorder(Some(j))
                .and_then(|r| r.faults.first().cloned())
            {
                panic!("after {name}: {fault}");
            }
        }
        if let Some(lines) = &lines
            && matches!(status, Status::Error | Status::Fatal)
        {
            let prefix = format!("{name}: ");
            if !lines
                .iter()
                .any(|(s, _, m)| *s == status as Fmi3Status && m.starts_with(&prefix))
            {
                panic!(
                    "{name} returned {status:?} without a log line of that status naming it: {lines:?}"
                );
            }
        }
        // fmi3Fatal is a panic caught at the boundary: none of the fuzzed models panics on
        // purpose, so it is a bug in the runtime or the model, whatever the arguments.
        assert!(
            status != Status::Fatal,
            "{name} returned fmi3Fatal: the runtime or the model panicked (log: {lines:?})"
        );
        match expect {
            Expect::Refused(why) if status != Status::Error => {
                panic!(
                    "{name} returned {status:?}, but must be refused with fmi3Error: {why} (log: {lines:?})"
                )
            }
            Expect::Accepted if !succeeded(status) => {
                panic!("{name} returned {status:?} where it must succeed (log: {lines:?})")
            }
            _ => {}
        }
        if let Some(k) = k {
            let l = &mut self.live[k];
            match status {
                Status::Fatal => l.state = Some(Lifecycle::Fatal),
                Status::Error if l.state != Some(Lifecycle::Fatal) => {
                    l.state = Some(Lifecycle::Error)
                }
                _ => {}
            }
        }
        status
    }

    pub(super) fn apply(&mut self, op: &Op) {
        match op {
            Op::Instantiate(a) => {
                self.instantiate(a);
            }
            Op::InstantiateOther(me, callback) => self.instantiate_other(*me, *callback),
            Op::Free(s) => self.free(self.slot(*s)),
            Op::Version => {
                // SAFETY: no arguments; the result is a static string.
                let v = unsafe { CStr::from_ptr((self.api.get_version)()) };
                assert_eq!(v, c"3.0", "fmi3GetVersion");
            }
            Op::Logging(s, on, c) => self.logging(self.slot(*s), *on, c),
            Op::Start(s) => self.start(self.slot(*s)),
            Op::Recover(s) => self.recover(self.slot(*s)),
            Op::EnterInit(s, e) => {
                self.enter_init(self.slot(*s), e);
            }
            Op::ExitInit(s) => self.exit_init(self.slot(*s)),
            Op::Terminate(s) => self.terminate(self.slot(*s)),
            Op::Reset(s) => self.reset(self.slot(*s)),
            Op::Get(s, a) => self.get(self.slot(*s), a),
            Op::Set(s, a, seeds) => self.set(self.slot(*s), a, seeds),
            Op::OtherType(s, which, a) => self.other_type(self.slot(*s), OTHER_TYPES[*which], a),
            Op::Step(s, when, h, nulls) => {
                self.step(self.slot(*s), *when, *h, *nulls);
            }
            Op::GetState(s, r, null_arg) => self.get_state(self.slot(*s), *r, *null_arg),
            Op::SetState(s, r) => {
                let k = self.slot(*s);
                self.ensure_own(k, *r);
                self.set_state(k, *r)
            }
            Op::FreeState(s, r, null_arg) => self.free_state(self.slot(*s), *r, *null_arg),
            Op::Size(s, r, null_size) => {
                let k = self.slot(*s);
                self.ensure_own(k, *r);
                self.size(k, *r, *null_size)
            }
            Op::Serialize(s, r, room) => {
                let k = self.slot(*s);
                self.ensure_own(k, *r);
                self.serialize(k, *r, *room)
            }
            Op::Deserialize(s, n, m, r, nulls) => {
                self.deserialize(self.slot(*s), *n, m.as_ref(), *r, *nulls)
            }
            Op::Unsupported(s, which, nulls) => {
                self.unsupported(self.slot(*s), UNSUPPORTED[*which], *nulls)
            }
            Op::RoundTrip(s, steps) => self.round_trip(self.slot(*s), *steps),
        }
    }

    // --- Instances ---

    /// `fmi3InstantiateCoSimulation`; the new instance's index when it returned one.
    pub(super) fn instantiate(&mut self, a: &Instantiation) -> Option<usize> {
        if self.live.len() >= MAX_LIVE {
            return None;
        }
        let args = self.args;
        let name = match a.name {
            Name::Plain => args.name.as_ptr(),
            Name::Empty => args.empty.as_ptr(),
            Name::NotUtf8 => args.not_utf8.as_ptr(),
            Name::Null => null(),
        };
        let token = match a.token {
            Token::Right => args.token.as_ptr(),
            Token::Wrong => args.wrong_token.as_ptr(),
            Token::Null => null(),
        };
        let resources = match a.resources {
            Resources::Right => args.resources.as_ref().map_or(null(), |r| r.as_ptr()),
            Resources::Null => null(),
            Resources::Missing => args.missing.as_ptr(),
        };
        let (required, n_required) = match &a.required {
            Required::None => (null(), 0),
            Required::Null(n) => (null(), *n),
            Required::Some(vrs) => (vrs.as_ptr(), vrs.len()),
        };
        let mut refusal = Vec::new();
        match a.name {
            Name::Null => refusal.push("instanceName is NULL"),
            Name::NotUtf8 => refusal.push("instanceName is not UTF-8"),
            _ => {}
        }
        match a.token {
            Token::Null => refusal.push("instantiationToken is NULL"),
            Token::Wrong => refusal.push("instantiationToken is another export's"),
            Token::Right => {}
        }
        if matches!(a.resources, Resources::Missing) {
            refusal.push("resourcePath does not exist");
        }
        if a.event_mode_used {
            refusal.push("eventModeUsed = true, but hasEventMode=\"false\"");
        }
        if n_required > 0 {
            refusal.push("nRequiredIntermediateVariables > 0, but no variable has intermediateUpdate=\"true\"");
        }
        let must_work = refusal.is_empty()
            && matches!(a.name, Name::Plain)
            && (matches!(a.resources, Resources::Right) || args.resources.is_none());
        let recorder = if a.callback {
            Recorder::into_raw()
        } else {
            null_mut()
        };
        let callback: Fmi3LogMessageCallback = a
            .callback
            .then_some(sink::record as crate::abi3::Fmi3LogMessage);
        let f = F3::InstantiateCoSimulation;
        if !recorder.is_null() {
            // SAFETY: just allocated, no FMU knows it yet.
            unsafe { (*recorder).in_call = true };
        }
        sink::begin(f);
        // SAFETY: strings NUL-terminated or NULL, the array of n_required elements or NULL, the
        // callback valid with its recorder as environment.
        let c = unsafe {
            (self.api.instantiate_co_simulation)(
                name,
                token,
                resources,
                a.visible,
                a.logging,
                a.event_mode_used,
                a.early_return,
                required,
                n_required,
                recorder.cast::<c_void>(),
                callback,
                None,
            )
        };
        sink::end();
        // Counted as fmi3OK when it returned an instance, as fmi3Error when NULL.
        let made = if c.is_null() {
            Status::Error
        } else {
            Status::Ok
        };
        self.stats.borrow_mut().count(f, made);
        let lines = if recorder.is_null() {
            None
        } else {
            // SAFETY: the call is over; nothing else holds the recorder.
            let r = unsafe { &mut *recorder };
            r.in_call = false;
            if let Some(fault) = r.faults.first() {
                panic!("{}: {fault}", f.c_name());
            }
            Some(r.lines.clone())
        };
        if c.is_null() {
            if !recorder.is_null() {
                // SAFETY: no instance was made, so nothing logs to it any more.
                unsafe { Recorder::free(recorder) };
            }
            assert!(
                !must_work,
                "fmi3InstantiateCoSimulation returned NULL for valid arguments {a:?}: {lines:?}"
            );
            if let Some(lines) = lines {
                let said = lines.iter().any(|(s, _, m)| {
                    *s == Status::Error as Fmi3Status
                        && m.starts_with("fmi3InstantiateCoSimulation: ")
                });
                assert!(
                    said,
                    "fmi3InstantiateCoSimulation returned NULL without an error line saying why ({a:?}): {lines:?}"
                );
            }
            return None;
        }
        assert!(
            refusal.is_empty(),
            "fmi3InstantiateCoSimulation returned an instance although {} ({a:?})",
            refusal.join(", ")
        );
        self.serial += 1;
        self.live.push(Live {
            c,
            serial: self.serial,
            recorder,
            state: Some(Lifecycle::Instantiated),
            clock: Some(Clock {
                time: 0.0,
                stop: None,
            }),
        });
        Some(self.live.len() - 1)
    }

    /// An instance with the right arguments and a log callback: must not fail.
    pub(super) fn instantiate_valid(&mut self) -> usize {
        let a = Instantiation {
            name: Name::Plain,
            token: Token::Right,
            resources: Resources::Right,
            visible: false,
            logging: false,
            event_mode_used: false,
            early_return: false,
            required: Required::None,
            callback: true,
        };
        self.instantiate(&a)
            .expect("an instance with the right arguments (and room for it)")
    }

    pub(super) fn instantiate_other(&mut self, model_exchange: bool, callback: bool) {
        let recorder = Recorder::into_raw();
        let cb: Fmi3LogMessageCallback =
            callback.then_some(sink::record as crate::abi3::Fmi3LogMessage);
        let args = self.args;
        let (name, token) = (args.name.as_ptr(), args.token.as_ptr());
        let resources = args.resources.as_ref().map_or(null(), |r| r.as_ptr());
        let env = recorder.cast::<c_void>();
        // SAFETY: just allocated.
        unsafe { (*recorder).in_call = true };
        let f = if model_exchange {
            F3::InstantiateModelExchange
        } else {
            F3::InstantiateScheduledExecution
        };
        sink::begin(f);
        // SAFETY: valid strings, the callback NULL or valid with its recorder.
        let c = unsafe {
            if model_exchange {
                (self.api.instantiate_model_exchange)(name, token, resources, false, true, env, cb)
            } else {
                (self.api.instantiate_scheduled_execution)(
                    name, token, resources, false, true, env, cb, None, None, None,
                )
            }
        };
        sink::end();
        let made = if c.is_null() {
            Status::Error
        } else {
            Status::Ok
        };
        self.stats.borrow_mut().count(f, made);
        // SAFETY: the call is over and made no instance (checked next), so nothing logs to it.
        let r = unsafe { Box::from_raw(recorder) };
        assert!(c.is_null(), "{} returned an instance", f.c_name());
        if let Some(fault) = r.faults.first() {
            panic!("{}: {fault}", f.c_name());
        }
        let prefix = format!("{}: ", f.c_name());
        assert_eq!(
            callback,
            r.lines
                .iter()
                .any(|(s, _, m)| *s == Status::Error as Fmi3Status && m.starts_with(&prefix)),
            "{} must say why it refuses, through the callback it was given: {:?}",
            f.c_name(),
            r.lines
        );
    }

    pub(super) fn free(&mut self, k: Option<usize>) {
        sink::begin(F3::FreeInstance);
        let Some(k) = k else {
            // SAFETY: NULL is ignored (FMI 3.0 section 2.3.1).
            unsafe { (self.api.free_instance)(null_mut()) };
            sink::end();
            return;
        };
        let l = self.live.remove(k);
        // SAFETY: a live instance, freed once.
        unsafe { (self.api.free_instance)(l.c) };
        sink::end();
        if !l.recorder.is_null() {
            // SAFETY: the instance is gone; nothing logs to the recorder any more.
            let r = unsafe { Box::from_raw(l.recorder) };
            if let Some(fault) = r.faults.first() {
                panic!("fmi3FreeInstance: {fault}");
            }
        }
        for h in &mut self.handles {
            if h.owner == l.serial {
                h.live = false;
            }
        }
    }

    // --- The life cycle ---

    pub(super) fn logging(&mut self, k: Option<usize>, on: bool, c: &Categories) {
        let args = self.args;
        let (list, n, refusal): (Vec<*const c_char>, usize, Option<&str>) = match c {
            Categories::All => (vec![], 0, None),
            Categories::Known(ix) => (
                ix.iter()
                    .map(|i| args.categories[i % args.categories.len()].as_ptr())
                    .collect(),
                ix.len(),
                None,
            ),
            Categories::Unknown => (
                vec![args.unknown_category.as_ptr()],
                1,
                Some("a category the FMU does not declare"),
            ),
            Categories::NullArray => (vec![], 2, Some("categories is NULL with nCategories = 2")),
            Categories::NullElement => (vec![null()], 1, Some("a category is NULL")),
        };
        let ptr = if list.is_empty() {
            null()
        } else {
            list.as_ptr()
        };
        let f = F3::SetDebugLogging;
        let e = self.expect(k, f, refusal.map(String::from), true);
        let api = self.api;
        // SAFETY: `n` strings behind `ptr` (or NULL, as the case says).
        self.call(k, f, &e, |c| unsafe {
            (api.set_debug_logging)(c, on, n, ptr)
        });
    }

    /// [`Op::Start`].
    pub(super) fn start(&mut self, k: Option<usize>) {
        if self.state(k) != Some(Lifecycle::Instantiated) {
            self.reset(k);
        }
        let plain = Experiment {
            tolerance: None,
            start: 0.0,
            stop: None,
        };
        if succeeded(self.enter_init(k, &plain)) {
            self.exit_init(k);
        }
    }

    /// [`Op::Recover`].
    pub(super) fn recover(&mut self, k: Option<usize>) {
        if !matches!(
            self.state(k),
            Some(Lifecycle::Error | Lifecycle::Terminated)
        ) {
            return;
        }
        let serial = k.map(|k| self.serial(k));
        let latest = self.handles.iter().rposition(|h| {
            h.live && Some(h.owner) == serial && h.state == Some(Lifecycle::StepComplete)
        });
        match latest {
            Some(h) => {
                let own = self
                    .handles
                    .iter()
                    .filter(|r| Some(r.owner) == serial)
                    .position(|r| r.value == self.handles[h].value)
                    .expect("the handle is the instance's own");
                self.set_state(k, StateRef::Own(own));
            }
            None => self.start(k),
        }
    }

    pub(super) fn enter_init(&mut self, k: Option<usize>, e: &Experiment) -> Status {
        let start = e.start;
        let stop = e.stop.map(|s| match s {
            Stop::After(d) => start + d,
            Stop::At(t) => t,
        });
        let refusal = if !start.is_finite() {
            Some(format!("startTime {start} is not finite"))
        } else if let Some(s) = stop
            && !(s.is_finite() && s >= start)
        {
            Some(format!(
                "stopTime {s} is not a finite time at or after startTime {start}"
            ))
        } else if let Some(t) = e.tolerance
            && !(t.is_finite() && t > 0.0)
        {
            Some(format!("tolerance {t} is not positive"))
        } else {
            None
        };
        let f = F3::EnterInitializationMode;
        let ex = self.expect(k, f, refusal, true);
        let (api, tol) = (self.api, e.tolerance);
        let status = self.call(k, f, &ex, |c| {
            // SAFETY: plain values.
            unsafe {
                (api.enter_initialization_mode)(
                    c,
                    tol.is_some(),
                    tol.unwrap_or(0.0),
                    start,
                    stop.is_some(),
                    stop.unwrap_or(0.0),
                )
            }
        });
        if let Some(k) = k
            && succeeded(status)
        {
            self.live[k].state = Some(Lifecycle::InitializationMode);
            self.live[k].clock = Some(Clock { time: start, stop });
        }
        status
    }

    /// A function of the instance alone, then the state it leads to when it succeeds.
    pub(super) fn mode(
        &mut self,
        k: Option<usize>,
        f: F3,
        run: Mode,
        must_work: bool,
        to: Lifecycle,
    ) {
        let e = self.expect(k, f, None, must_work);
        // SAFETY: a live or NULL instance.
        let status = self.call(k, f, &e, |c| unsafe { run(c) });
        if let Some(k) = k
            && succeeded(status)
        {
            self.live[k].state = Some(to);
        }
    }

    pub(super) fn exit_init(&mut self, k: Option<usize>) {
        // The model initialises here, which may fail for its own reasons.
        let run = self.api.exit_initialization_mode;
        self.mode(
            k,
            F3::ExitInitializationMode,
            run,
            false,
            Lifecycle::StepComplete,
        );
    }

    pub(super) fn terminate(&mut self, k: Option<usize>) {
        let run = self.api.terminate;
        self.mode(k, F3::Terminate, run, true, Lifecycle::Terminated);
    }

    pub(super) fn reset(&mut self, k: Option<usize>) {
        let run = self.api.reset;
        self.mode(k, F3::Reset, run, true, Lifecycle::Instantiated);
        if let Some(k) = k
            && self.live[k].state == Some(Lifecycle::Instantiated)
        {
            self.live[k].clock = Some(Clock {
                time: 0.0,
                stop: None,
            });
        }
    }

    // --- What the FMU does not support ---

    pub(super) fn unsupported(&mut self, k: Option<usize>, f: F3, nulls: bool) {
        if matches!(
            f,
            F3::InstantiateModelExchange | F3::InstantiateScheduledExecution
        ) {
            self.instantiate_other(f == F3::InstantiateModelExchange, nulls);
            return;
        }
        let e = self.expect(
            k,
            f,
            Some(format!("{} is not supported", f.c_name())),
            false,
        );
        let mut words = [0u64; 8];
        let mut vrs = [0u32, 1, 2];
        let (w, n): (*mut u64, usize) = if nulls {
            (null_mut(), 3)
        } else {
            (words.as_mut_ptr(), 2)
        };
        let v: *mut u32 = if nulls { null_mut() } else { vrs.as_mut_ptr() };
        let (b, d) = (w.cast::<bool>(), w.cast::<f64>());
        let api = self.api;
        // SAFETY (each arm): every pointer NULL (`nulls`) or valid for `n` <= 2 elements of any
        // type in the 8 aligned words; the runtime reads none of them for these functions.
        self.call(k, f, &e, |c| unsafe {
            match f {
                F3::EnterEventMode => (api.enter_event_mode)(c),
                F3::EnterConfigurationMode => (api.enter_configuration_mode)(c),
                F3::ExitConfigurationMode => (api.exit_configuration_mode)(c),
                F3::EvaluateDiscreteStates => (api.evaluate_discrete_states)(c),
                F3::EnterContinuousTimeMode => (api.enter_continuous_time_mode)(c),
                F3::EnterStepMode => (api.enter_step_mode)(c),
                F3::UpdateDiscreteStates => (api.update_discrete_states)(
                    c,
                    b,
                    b.wrapping_add(1),
                    b.wrapping_add(2),
                    b.wrapping_add(3),
                    b.wrapping_add(4),
                    d.wrapping_add(1),
                ),
                F3::CompletedIntegratorStep => {
                    (api.completed_integrator_step)(c, true, b, b.wrapping_add(1))
                }
                F3::SetTime => (api.set_time)(c, f64::NAN),
                F3::SetContinuousStates => (api.set_continuous_states)(c, d, n),
                F3::GetContinuousStateDerivatives => {
                    (api.get_continuous_state_derivatives)(c, d, n)
                }
                F3::GetEventIndicators => (api.get_event_indicators)(c, d, n),
                F3::GetContinuousStates => (api.get_continuous_states)(c, d, n),
                F3::GetNominalsOfContinuousStates => {
                    (api.get_nominals_of_continuous_states)(c, d, n)
                }
                F3::GetNumberOfEventIndicators => (api.get_number_of_event_indicators)(c, w.cast()),
                F3::GetNumberOfContinuousStates => {
                    (api.get_number_of_continuous_states)(c, w.cast())
                }
                F3::GetOutputDerivatives => {
                    (api.get_output_derivatives)(c, v, n, w.cast::<i32>(), d, n)
                }
                F3::ActivateModelPartition => (api.activate_model_partition)(c, 0, 0.0),
                F3::GetDirectionalDerivative => {
                    (api.get_directional_derivative)(c, v, n, v, n, d, n, d, n)
                }
                F3::GetAdjointDerivative => (api.get_adjoint_derivative)(c, v, n, v, n, d, n, d, n),
                F3::GetNumberOfVariableDependencies => {
                    (api.get_number_of_variable_dependencies)(c, 0, w.cast())
                }
                F3::GetVariableDependencies => {
                    (api.get_variable_dependencies)(c, 0, w.cast(), v, w.cast(), v, n)
                }
                F3::GetIntervalDecimal => (api.get_interval_decimal)(c, v, n, d, v),
                F3::GetIntervalFraction => (api.get_interval_fraction)(c, v, n, w, w, v),
                F3::GetShiftDecimal => (api.get_shift_decimal)(c, v, n, d),
                F3::GetShiftFraction => (api.get_shift_fraction)(c, v, n, w, w),
                F3::SetIntervalDecimal => (api.set_interval_decimal)(c, v, n, d),
                F3::SetIntervalFraction => (api.set_interval_fraction)(c, v, n, w, w),
                F3::SetShiftDecimal => (api.set_shift_decimal)(c, v, n, d),
                F3::SetShiftFraction => (api.set_shift_fraction)(c, v, n, w, w),
                other => unreachable!("{other:?} is not in UNSUPPORTED"),
            }
        });
        assert!(
            words.iter().all(|&x| x == 0),
            "{} wrote into the importer's arrays",
            f.c_name()
        );
    }
}
