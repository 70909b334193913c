//! One FMU file opened for co-simulation (rust-fmi import, FMI 2.0 or 3.0 Co-Simulation, and
//! its variables as FMI 2.0 scalars), and one running instance of it with the calls the master
//! makes, each turning a bad status into a [`Failure`] that names the instance, the function
//! and the time.
//!
//! The rest of the master does not know the version: an FMI 3.0 file shows the scalar view of
//! [`super::fmu3`] (array `agent.x` [N, 3] as the scalars `agent[i].x[k]`), and its instance
//! gets and sets whole arrays, one fmi3Get/Set call per type and exchange.

use std::collections::HashMap;
use std::ffi::CString;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, InstanceCS};
use fmi::fmi2::{Fmi2Error, Fmi2Res};
use fmi::fmi3::import::Fmi3Import;
use fmi::fmi3::{Fmi3Error, Fmi3Model, Fmi3Res, GetSet};
use model_description::{
    Causality, ModelDescription, ScalarVariable, SimpleTypeKind, VariableKind,
};

use super::fmu3::{Elem, Ty, View};
use super::{Failure, ParamValue, SetupError};
use crate::stop::{Busy, Call, StopToken};
use crate::{fatal, logs};

/// The folders rust-fmi unpacked FMUs into (`$TMPDIR/fmi-rs*`) that are still in use: each is
/// removed when its [`FmuFile`] drops, and by [`remove_unpacked`] when a second Ctrl-C ends
/// the process without dropping anything.
static UNPACKED: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn unpacked() -> std::sync::MutexGuard<'static, Vec<PathBuf>> {
    UNPACKED.lock().unwrap_or_else(|p| p.into_inner())
}

/// Removes every unpacked FMU folder still listed (for an exit that skips the destructors).
pub fn remove_unpacked() {
    for dir in unpacked().drain(..) {
        let _ = std::fs::remove_dir_all(dir);
    }
}

/// An FMU file, unpacked once and shared by all its instances (on any thread).
pub struct FmuFile {
    /// The .fmu file.
    pub path: PathBuf,
    import: Import,
    /// Its variables as FMI 2.0 scalars (for FMI 3.0, the [`View`]'s), in ModelVariables order.
    vars: Vec<ScalarVariable>,
    by_name: HashMap<String, usize>,
    /// Enumeration items (name, value) by type name.
    enum_items: HashMap<String, Vec<(String, i32)>>,
    /// Set when an instance returned fmi2Fatal or fmi3Fatal: then no instance of this FMU is
    /// called again, nor freed ([`fatal`]).
    fatal: Arc<AtomicBool>,
}

/// The importer of either version.
enum Import {
    Fmi2(Box<Fmi2Import>),
    /// The import and the scalar view (whose `vars` moved into the [`FmuFile`]).
    Fmi3(Box<(Fmi3Import, View)>),
}

impl Import {
    fn archive_path(&self) -> &Path {
        match self {
            Import::Fmi2(i) => fmi::traits::FmiImport::archive_path(&**i),
            Import::Fmi3(b) => fmi::traits::FmiImport::archive_path(&b.0),
        }
    }
}

impl Drop for FmuFile {
    fn drop(&mut self) {
        // The folder itself goes with `import` (tempfile): only the listing is ours.
        let dir = self.import.archive_path().to_owned();
        unpacked().retain(|d| *d != dir);
    }
}

/// A parameter value compiled against the variable's type.
#[derive(Debug, Clone)]
pub enum SetOp {
    /// fmi2SetReal of (value reference, value). For an FMI 3.0 file the reference is the
    /// scalar's index in the view (the instance sets its whole array).
    Real(u32, f64),
    /// fmi2SetInteger (also Enumeration items).
    Integer(u32, i32),
    /// fmi2SetBoolean.
    Boolean(u32, bool),
    /// fmi2SetString.
    String(u32, CString),
}

/// What a variable is, as far as the master cares.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// fmi2Real.
    Real,
    /// fmi2Integer.
    Integer,
    /// fmi2Boolean.
    Boolean,
    /// fmi2String.
    String,
    /// An Enumeration (exchanged as fmi2Integer).
    Enumeration,
}

impl FmuFile {
    /// Whether the FMU is FMI 3.0 (its array variables seen here as FMI 2.0-named scalars).
    pub fn is_fmi3(&self) -> bool {
        matches!(self.import, Import::Fmi3(_))
    }

    /// Unpacks `path` into a temporary folder (listed for removal on every exit path) and
    /// reads its description (FMI 2.0 or 3.0, by its `fmiVersion`).
    pub fn open(path: &Path) -> Result<Self, SetupError> {
        let bad = |what: String| SetupError(format!("{}: {what}", path.display()));
        // The same reader and rules as `shoal check` (crate::archive), not rust-fmi's own.
        let files = crate::archive::Archive::open(path).and_then(|mut a| a.unpack());
        let files = files.map_err(|e| SetupError(e.to_string()))?;
        let version = fmi_version(&files.xml);
        let (import, vars, enum_items) = match version.as_deref() {
            // Without a readable fmiVersion, the FMI 2.0 reader says what is wrong.
            Some("2.0") | None => {
                let md = ModelDescription::from_xml(&files.xml)
                    .map_err(|e| bad(format!("modelDescription.xml: {e}")))?;
                if md.fmi_version != "2.0" {
                    return Err(bad(format!(
                        "fmiVersion {:?}: the master imports FMI 2.0 and 3.0",
                        md.fmi_version
                    )));
                }
                if md.co_simulation.is_none() {
                    return Err(bad("not a Co-Simulation FMU (no <CoSimulation>)".into()));
                }
                let import = <Fmi2Import as fmi::traits::FmiImport>::new(files.dir, &files.xml)
                    .map_err(|e| bad(format!("cannot import: {e}")))?;
                let items = fmi2_items(&md);
                (
                    Import::Fmi2(Box::new(import)),
                    md.model_variables.variables,
                    items,
                )
            }
            Some(v) if v.starts_with("3.") => {
                // (rust-fmi reads a copy without the elements inside <Annotation>s.)
                let for_rust_fmi = crate::fmi3_annotations::for_rust_fmi(&files.xml);
                let import = <Fmi3Import as fmi::traits::FmiImport>::new(files.dir, &for_rust_fmi)
                    .map_err(|e| bad(format!("modelDescription.xml (FMI {v}): {e}")))?;
                let md = fmi::traits::FmiImport::model_description(&import);
                let Some(cs) = &md.co_simulation else {
                    let has = [
                        md.model_exchange.as_ref().map(|_| "ModelExchange"),
                        md.scheduled_execution
                            .as_ref()
                            .map(|_| "ScheduledExecution"),
                    ];
                    let has: Vec<&str> = has.into_iter().flatten().collect();
                    return Err(bad(format!(
                        "not a Co-Simulation FMU (FMI {v}: no <CoSimulation>; it offers {}); the master runs Co-Simulation only",
                        if has.is_empty() {
                            "no interface".to_owned()
                        } else {
                            has.join(" and ")
                        }
                    )));
                };
                // The binary is looked for now, not at the first instantiation, so that the
                // error comes before any run and names the file the FMU lacks.
                let id = fmi::schema::traits::FmiInterfaceType::model_identifier(cs);
                let lib = fmi::traits::FmiImport::shared_lib_path(&import, id)
                    .map_err(|e| bad(format!("no binary for this platform: {e}")))?;
                let dir = fmi::traits::FmiImport::archive_path(&import);
                if !dir.join(&lib).is_file() {
                    return Err(bad(format!(
                        "binary {} missing: the FMU has no Co-Simulation binary for this platform (modelIdentifier {id:?})",
                        lib.display()
                    )));
                }
                let mut view = View::read(&files.xml, md)
                    .map_err(|e| bad(format!("modelDescription.xml (FMI {v}): {e}")))?;
                let vars = std::mem::take(&mut view.vars);
                let items = std::mem::take(&mut view.enum_items);
                (Import::Fmi3(Box::new((import, view))), vars, items)
            }
            Some(v) => {
                return Err(bad(format!(
                    "fmiVersion {v:?}: the master imports FMI 2.0 and 3.0"
                )));
            }
        };
        unpacked().push(import.archive_path().to_owned());
        let by_name = vars
            .iter()
            .enumerate()
            .map(|(i, v)| (v.name.clone(), i))
            .collect();
        Ok(FmuFile {
            path: path.to_owned(),
            import,
            vars,
            by_name,
            enum_items,
            fatal: Arc::new(AtomicBool::new(false)),
        })
    }

    fn view(&self) -> Option<&View> {
        match &self.import {
            Import::Fmi3(b) => Some(&b.1),
            Import::Fmi2(_) => None,
        }
    }

    /// The variable called `name`, or an error naming the FMU, the component and the name.
    pub fn variable(&self, component: &str, name: &str) -> Result<&ScalarVariable, SetupError> {
        self.index_of(name).map(|i| &self.vars[i]).ok_or_else(|| {
            let why = match self.view().and_then(|v| v.why_not(name)) {
                Some(why) => format!("variable {name:?} {why}, which the master does not exchange"),
                None => format!("no variable {name:?}"),
            };
            SetupError(format!(
                "component {component:?} ({}): {why}",
                self.path.display()
            ))
        })
    }

    /// Index of a variable in `ModelVariables` (the order of result columns); for FMI 3.0, of
    /// the scalar in the view, by its FMI 2.0 or 3.0 name.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        match self.view() {
            Some(v) => v.index_of(name),
            None => self.by_name.get(name).copied(),
        }
    }

    /// Compiles a parameter value against the variable's type; errors name component,
    /// variable and value.
    pub fn compile(
        &self,
        component: &str,
        name: &str,
        value: &ParamValue,
    ) -> Result<SetOp, SetupError> {
        let var = self.variable(component, name)?;
        let vr = var.value_reference;
        let bad = |why: &str| {
            SetupError(format!(
                "component {component:?}: parameter {name} = {value}: {why}"
            ))
        };
        if matches!(
            var.causality,
            Some(Causality::Output)
                | Some(Causality::Local)
                | Some(Causality::Independent)
                | Some(Causality::CalculatedParameter)
        ) || var.causality.is_none()
        {
            return Err(bad("the variable is not a parameter or an input"));
        }
        Ok(match (&var.kind, value) {
            (VariableKind::Real(_), ParamValue::Real(x)) => SetOp::Real(vr, *x),
            (VariableKind::Real(_), ParamValue::Integer(i)) => SetOp::Real(vr, *i as f64),
            (VariableKind::Integer(_), ParamValue::Integer(i)) => SetOp::Integer(
                vr,
                i32::try_from(*i).map_err(|_| bad("out of the range of an FMI Integer"))?,
            ),
            (VariableKind::Enumeration(e), ParamValue::Integer(i)) => {
                let i = i32::try_from(*i).map_err(|_| bad("out of range"))?;
                let items = self.items(&e.declared_type);
                if !items.is_empty() && !items.iter().any(|(_, v)| *v == i) {
                    return Err(bad(&format!(
                        "not a value of {} (items: {})",
                        e.declared_type,
                        describe_items(&items)
                    )));
                }
                SetOp::Integer(vr, i)
            }
            (VariableKind::Enumeration(e), ParamValue::String(s)) => {
                let items = self.items(&e.declared_type);
                let v = items.iter().find(|(n, _)| n == s).ok_or_else(|| {
                    bad(&format!(
                        "not an item of {} (items: {})",
                        e.declared_type,
                        describe_items(&items)
                    ))
                })?;
                SetOp::Integer(vr, v.1)
            }
            (VariableKind::Boolean(_), ParamValue::Boolean(b)) => SetOp::Boolean(vr, *b),
            (VariableKind::String(_), ParamValue::String(s)) => SetOp::String(
                vr,
                CString::new(s.as_str()).map_err(|_| bad("contains a NUL character"))?,
            ),
            (kind, _) => {
                return Err(bad(&format!(
                    "the variable is of type {}",
                    kind.type_name()
                )));
            }
        })
    }

    fn items(&self, declared_type: &str) -> Vec<(String, i32)> {
        self.enum_items
            .get(declared_type)
            .cloned()
            .unwrap_or_default()
    }
}

/// The `fmiVersion` attribute of the root element, read before choosing the reader.
fn fmi_version(xml: &str) -> Option<String> {
    let mut r = quick_xml::Reader::from_str(xml);
    loop {
        match r.read_event().ok()? {
            quick_xml::events::Event::Start(e) | quick_xml::events::Event::Empty(e) => {
                return e
                    .try_get_attribute("fmiVersion")
                    .ok()??
                    .normalized_value(quick_xml::XmlVersion::Implicit1_0)
                    .ok()
                    .map(|v| v.into_owned());
            }
            quick_xml::events::Event::Eof => return None,
            _ => {}
        }
    }
}

fn fmi2_items(md: &ModelDescription) -> HashMap<String, Vec<(String, i32)>> {
    md.type_definitions
        .iter()
        .flat_map(|t| &t.simple_types)
        .filter_map(|t| match &t.kind {
            SimpleTypeKind::Enumeration(e) => Some((
                t.name.clone(),
                e.items.iter().map(|i| (i.name.clone(), i.value)).collect(),
            )),
            _ => None,
        })
        .collect()
}

fn describe_items(items: &[(String, i32)]) -> String {
    items
        .iter()
        .map(|(n, v)| format!("{n}={v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Kind of a variable, for connection and recording checks.
pub fn kind_of(var: &ScalarVariable) -> Kind {
    match var.kind {
        VariableKind::Real(_) => Kind::Real,
        VariableKind::Integer(_) => Kind::Integer,
        VariableKind::Boolean(_) => Kind::Boolean,
        VariableKind::String(_) => Kind::String,
        VariableKind::Enumeration(_) => Kind::Enumeration,
    }
}

/// One instance, with the value references it exchanges.
pub struct Unit {
    /// The instance name.
    pub name: String,
    /// The instance; `None` once it is abandoned after a fatal status of its FMU.
    inst: Option<Box<dyn FmiInstance>>,
    /// Whether it is an FMI 3.0 instance (for the names of its functions).
    fmi3: bool,
    /// Its FMU file's [`FmuFile::fatal`].
    fatal: Arc<AtomicBool>,
    /// Time the instance is at, for failure reports.
    pub time: f64,
    /// The call in progress, for the message of a second Ctrl-C when one hangs.
    busy: Arc<Busy>,
}

/// An FMI 2.0 instance and the value references it exchanges.
struct Inst2 {
    inst: InstanceCS,
    /// Real inputs set before every step, in the order the master sends them.
    in_vrs: Vec<u32>,
    /// Real outputs, then Integer outputs (returned as f64), in the order the master expects.
    out_real: Vec<u32>,
    out_int: Vec<u32>,
    int_buf: Vec<i32>,
}

/// An FMI 3.0 instance and the whole arrays it exchanges.
struct Inst3 {
    inst: fmi::fmi3::instance::InstanceCS,
    /// The instance name's number, for [`logs::within`].
    caller: logs::Caller,
    inputs: Arrays<f64>,
    out_real: Arrays<f64>,
    out_i32: Arrays<i32>,
    out_i64: Arrays<i64>,
    /// Per Integer output (in the master's order): from `out_i64` (else `out_i32`), position.
    out_int: Vec<(bool, usize)>,
}

/// Whole FMI 3.0 arrays in one buffer, and where the master's scalars sit in it.
struct Arrays<T> {
    /// The arrays' value references (each once).
    vrs: Vec<u32>,
    /// Their values, concatenated in `vrs` order.
    buf: Vec<T>,
    /// Position in `buf` of each scalar the master exchanges, in its order.
    pos: Vec<usize>,
    /// Where each array starts in `buf` (in `vrs` order).
    starts: Vec<usize>,
}

impl<T: Clone> Arrays<T> {
    /// The arrays holding the view scalars `ids`, initialised element by element by `init`
    /// (given the view index of each element).
    fn new(elems: &[Elem], ids: &[u32], init: impl Fn(usize) -> T) -> Self {
        let mut a = Arrays {
            vrs: Vec::new(),
            buf: Vec::new(),
            pos: Vec::new(),
            starts: Vec::new(),
        };
        let mut base: HashMap<u32, usize> = HashMap::new();
        for &id in ids {
            let e = elems[id as usize];
            let at = *base.entry(e.vr).or_insert_with(|| {
                a.vrs.push(e.vr);
                let at = a.buf.len();
                a.starts.push(at);
                a.buf.extend((e.first..e.first + e.len).map(&init));
                at
            });
            a.pos.push(at + e.offset);
        }
        a
    }
}

impl Drop for Unit {
    fn drop(&mut self) {
        // Its `busy` record leaves the stop token's list with it. (Otherwise dropping the
        // instance frees it, with fmi2FreeInstance / fmi3FreeInstance.)
        if self.fatal.load(Ordering::SeqCst)
            && let Some(inst) = self.inst.take()
        {
            fatal::abandon(inst);
        }
    }
}

/// The instance to call, or why it may not be called: an instance of its FMU returned a fatal
/// status (then this one is abandoned, see [`fatal`]).
fn live<'a>(
    inst: &'a mut Option<Box<dyn FmiInstance>>,
    fatal: &AtomicBool,
    call: Call,
) -> Result<&'a mut Box<dyn FmiInstance>, Bad> {
    if fatal.load(Ordering::SeqCst)
        && let Some(i) = inst.take()
    {
        fatal::abandon(i);
    }
    inst.as_mut()
        .ok_or_else(|| (call, fatal::NOT_CALLED.to_owned()))
}

/// Whether a failure's status is fmi2Fatal or fmi3Fatal.
fn is_fatal(status: &str) -> bool {
    status == status_name(&Fmi2Error::Fatal) || status == status3_name(&Fmi3Error::Fatal)
}

/// What the master tells a unit to exchange.
#[derive(Debug, Clone)]
pub struct UnitPlan {
    /// The instance name.
    pub name: String,
    /// Index of its FMU file in the system's opened files.
    pub file: usize,
    /// Parameter values, applied in order after instantiation.
    pub params: Vec<SetOp>,
    /// Value references of its connected (or signal-driven) Real inputs, in bus order.
    pub in_vrs: Vec<u32>,
    /// Value references of its Real outputs on the bus.
    pub out_real: Vec<u32>,
    /// Value references of its Integer and Enumeration outputs on the bus (recorded as f64).
    pub out_int: Vec<u32>,
}

impl UnitPlan {
    /// Number of inputs the unit takes per step.
    pub fn n_in(&self) -> usize {
        self.in_vrs.len()
    }
}

fn status_name(e: &Fmi2Error) -> &'static str {
    match e {
        Fmi2Error::Discard => "fmi2Discard",
        Fmi2Error::Error => "fmi2Error",
        Fmi2Error::Fatal => "fmi2Fatal",
        Fmi2Error::TypesPlatformMismatch(_) => "types platform mismatch",
    }
}

fn status3_name(e: &Fmi3Error) -> &'static str {
    match e {
        Fmi3Error::Discard => "fmi3Discard",
        Fmi3Error::Error => "fmi3Error",
        Fmi3Error::Fatal => "fmi3Fatal",
    }
}

/// A failed call and its status, before the [`Unit`] names itself and the time.
type Bad = (Call, String);

/// One FMI 2.0 call, marked busy while it runs.
fn call2(
    busy: &Busy,
    t: f64,
    inst: &mut InstanceCS,
    call: Call,
    f: impl FnOnce(&mut InstanceCS) -> Result<Fmi2Res, Fmi2Error>,
) -> Result<(), Bad> {
    busy.during(call, t, || f(inst))
        .map(drop)
        .map_err(|e| (call, status_name(&e).to_owned()))
}

/// One FMI 3.0 call, marked busy while it runs, its log lines filed under `caller`.
/// rust-fmi turns a status code outside fmi3Status into a panic (`unreachable!`, in safe Rust
/// after the FMU returned): that becomes this call's failure instead of ending the run.
fn call3<T>(
    busy: &Busy,
    t: f64,
    inst: &mut fmi::fmi3::instance::InstanceCS,
    caller: logs::Caller,
    call: Call,
    f: impl FnOnce(&mut fmi::fmi3::instance::InstanceCS) -> Result<T, Fmi3Error>,
) -> Result<T, Bad> {
    let r = busy.during(call, t, || {
        logs::within(caller, || {
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(inst)))
        })
    });
    match r {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err((call, status3_name(&e).to_owned())),
        Err(_) => Err((call, "a status that is no fmi3Status".to_owned())),
    }
}

/// Start values of the view's scalars, as the FMI 3.0 arrays' initial images.
impl FmuFile {
    fn start_f64(&self, i: usize) -> f64 {
        match &self.vars[i].kind {
            VariableKind::Real(r) => r.start.unwrap_or(0.0),
            _ => 0.0,
        }
    }

    fn start_int(&self, i: usize) -> i32 {
        match &self.vars[i].kind {
            VariableKind::Integer(v) => v.start.unwrap_or(0),
            VariableKind::Enumeration(v) => v.start.unwrap_or(0),
            _ => 0,
        }
    }

    fn start_bool(&self, i: usize) -> bool {
        matches!(&self.vars[i].kind, VariableKind::Boolean(b) if b.start == Some(true))
    }

    fn start_string(&self, i: usize) -> CString {
        match &self.vars[i].kind {
            VariableKind::String(s) => s
                .start
                .as_deref()
                .and_then(|s| CString::new(s).ok())
                .unwrap_or_default(),
            _ => CString::default(),
        }
    }
}

/// The images of the FMI 3.0 arrays a unit has written (parameters), so that setting one
/// element sends the others unchanged and the inputs start from what was set.
/// Why an instance could not be made (the run reports it as the status of the instantiation).
#[derive(Debug, thiserror::Error)]
enum InstantiateError {
    /// rust-fmi's or the FMU's refusal.
    #[error("{0}")]
    Fmi(fmi::Error),
    /// rust-fmi panicked on a string with a NUL.
    #[error(
        "rust-fmi could not pass the instance name, instantiationToken or resource path as C strings"
    )]
    CStrings,
}

#[derive(Default)]
struct Written {
    f64s: HashMap<u32, Vec<f64>>,
    i32s: HashMap<u32, Vec<i32>>,
    i64s: HashMap<u32, Vec<i64>>,
    bools: HashMap<u32, Vec<bool>>,
    strings: HashMap<u32, Vec<CString>>,
}

fn image<'a, T>(
    map: &'a mut HashMap<u32, Vec<T>>,
    e: &Elem,
    init: impl Fn(usize) -> T,
) -> &'a mut Vec<T> {
    map.entry(e.vr)
        .or_insert_with(|| (e.first..e.first + e.len).map(init).collect())
}

impl Unit {
    fn failure(&self, (call, status): Bad) -> Failure {
        if is_fatal(&status) {
            self.fatal.store(true, Ordering::SeqCst);
        }
        Failure {
            instance: self.name.clone(),
            function: call.name_in(self.fmi3).to_owned(),
            time: self.time,
            status,
            log: logs::last_lines(&self.name),
        }
    }

    /// Instantiates, sets the experiment's times and the parameters, and enters
    /// Initialization Mode (fmi2SetupExperiment's times travel with
    /// fmi3EnterInitializationMode in FMI 3.0).
    pub fn start(
        plan: &UnitPlan,
        file: &FmuFile,
        start: f64,
        stop: Option<f64>,
        token: &StopToken,
    ) -> Result<Unit, Failure> {
        logs::clear(&plan.name);
        let fmi3 = matches!(file.import, Import::Fmi3(_));
        let busy = token.register(&plan.name, fmi3);
        let instantiated = match &file.import {
            Import::Fmi2(import) => busy
                .during(Call::Instantiate, start, || {
                    import.instantiate_cs(&plan.name, false, true)
                })
                .map(|inst| -> Box<dyn FmiInstance> {
                    Box::new(Inst2 {
                        inst,
                        in_vrs: plan.in_vrs.clone(),
                        out_real: plan.out_real.clone(),
                        out_int: plan.out_int.clone(),
                        int_buf: vec![0; plan.out_int.len()],
                    })
                })
                .map_err(InstantiateError::Fmi),
            Import::Fmi3(b) => Self::instantiate3(plan, &b.0, &b.1, file, &busy, start),
        };
        let inst = instantiated.map_err(|e| Failure {
            instance: plan.name.clone(),
            function: Call::Instantiate.name_in(fmi3).into(),
            time: start,
            status: e.to_string(),
            log: logs::last_lines(&plan.name),
        })?;
        let mut unit = Unit {
            name: plan.name.clone(),
            inst: Some(inst),
            fmi3,
            fatal: Arc::clone(&file.fatal),
            time: start,
            busy,
        };
        let r = unit.initialise(plan, file, start, stop);
        r.map_err(|bad| unit.failure(bad))?;
        Ok(unit)
    }

    /// fmi3InstantiateCoSimulation (no event mode, no early return, no intermediate update).
    fn instantiate3(
        plan: &UnitPlan,
        import: &Fmi3Import,
        view: &View,
        file: &FmuFile,
        busy: &Busy,
        start: f64,
    ) -> Result<Box<dyn FmiInstance>, InstantiateError> {
        let caller = logs::Caller::of(&plan.name);
        let r = busy.during(Call::Instantiate, start, || {
            logs::within(caller, || {
                // rust-fmi panics (`expect`) on a name, token or resource path that is no C
                // string: refused here instead of ending the run.
                std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    import.instantiate_cs(&plan.name, false, true, false, false, &[])
                }))
            })
        });
        let inst = match r {
            Ok(Ok(inst)) => inst,
            Ok(Err(e)) => return Err(InstantiateError::Fmi(e)),
            Err(_) => return Err(InstantiateError::CStrings),
        };
        let elems = &view.elems;
        let (ints64, ints32): (Vec<u32>, Vec<u32>) = plan
            .out_int
            .iter()
            .partition(|&&id| elems[id as usize].ty == Ty::Int64);
        let (mut n32, mut n64) = (0, 0);
        let out_int = plan
            .out_int
            .iter()
            .map(|&id| {
                let is64 = elems[id as usize].ty == Ty::Int64;
                let k = if is64 { &mut n64 } else { &mut n32 };
                *k += 1;
                (is64, *k - 1)
            })
            .collect::<Vec<_>>();
        let mut out_i32 = Arrays::new(elems, &ints32, |_| 0i32);
        let mut out_i64 = Arrays::new(elems, &ints64, |_| 0i64);
        // `out_int` indexes the scalars of each type in order: map them to buffer positions.
        let out_int = out_int
            .into_iter()
            .map(|(is64, k)| (is64, if is64 { out_i64.pos[k] } else { out_i32.pos[k] }))
            .collect();
        out_i32.pos.clear();
        out_i64.pos.clear();
        Ok(Box::new(Inst3 {
            inst,
            caller,
            // Filled from the start values and parameters in `initialise`.
            inputs: Arrays::new(elems, &plan.in_vrs, |i| file.start_f64(i)),
            out_real: Arrays::new(elems, &plan.out_real, |_| 0.0),
            out_i32,
            out_i64,
            out_int,
        }))
    }

    fn initialise(
        &mut self,
        plan: &UnitPlan,
        file: &FmuFile,
        start: f64,
        stop: Option<f64>,
    ) -> Result<(), Bad> {
        let (busy, t) = (&*self.busy, self.time);
        live(&mut self.inst, &self.fatal, Call::EnterInitializationMode)?
            .initialise(busy, t, plan, file, start, stop)
    }

    /// Sets the connected inputs (in the order of the plan's `in_vrs`).
    pub fn set_inputs(&mut self, values: &[f64]) -> Result<(), Failure> {
        let (busy, t) = (&*self.busy, self.time);
        let r = live(&mut self.inst, &self.fatal, Call::SetReal)
            .and_then(|i| i.set_inputs(busy, t, values));
        r.map_err(|bad| self.failure(bad))
    }

    /// Appends the outputs (Reals, then Integers as f64) to `out`.
    pub fn get_outputs(&mut self, out: &mut Vec<f64>) -> Result<(), Failure> {
        let (busy, t) = (&*self.busy, self.time);
        let r =
            live(&mut self.inst, &self.fatal, Call::GetReal).and_then(|i| i.outputs(busy, t, out));
        r.map_err(|bad| self.failure(bad))
    }

    /// fmi2ExitInitializationMode (fmi3: the instance enters Step Mode, as without event mode).
    pub fn exit_init(&mut self) -> Result<(), Failure> {
        let (busy, t) = (&*self.busy, self.time);
        let r = live(&mut self.inst, &self.fatal, Call::ExitInitializationMode)
            .and_then(|i| i.exit_init(busy, t));
        r.map_err(|bad| self.failure(bad))
    }

    /// fmi2DoStep / fmi3DoStep from t over h (s).
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<(), Failure> {
        self.time = t;
        let busy = &*self.busy;
        let r = live(&mut self.inst, &self.fatal, Call::DoStep).and_then(|i| i.do_step(busy, t, h));
        r.map_err(|bad| self.failure(bad))?;
        self.time = t + h;
        Ok(())
    }

    /// fmi2Terminate / fmi3Terminate.
    pub fn terminate(&mut self) -> Result<(), Failure> {
        let (busy, t) = (&*self.busy, self.time);
        let r =
            live(&mut self.inst, &self.fatal, Call::Terminate).and_then(|i| i.terminate(busy, t));
        r.map_err(|bad| self.failure(bad))
    }
}

/// What the master does with an instance, whichever standard it follows: FMI 2.0's scalars
/// ([`Inst2`]) and FMI 3.0's whole arrays ([`Inst3`]) behind one interface. Every call is
/// marked in `busy` while it runs (at the instance's time `t`) and fails as the call and the
/// status it returned.
trait FmiInstance {
    /// Sets up the experiment and the parameters, then enters Initialization Mode.
    fn initialise(
        &mut self,
        busy: &Busy,
        t: f64,
        plan: &UnitPlan,
        file: &FmuFile,
        start: f64,
        stop: Option<f64>,
    ) -> Result<(), Bad>;
    /// Sets the connected inputs, in the plan's order.
    fn set_inputs(&mut self, busy: &Busy, t: f64, values: &[f64]) -> Result<(), Bad>;
    /// Appends the outputs (Reals, then Integers as f64) to `out`.
    fn outputs(&mut self, busy: &Busy, t: f64, out: &mut Vec<f64>) -> Result<(), Bad>;
    /// Leaves Initialization Mode.
    fn exit_init(&mut self, busy: &Busy, t: f64) -> Result<(), Bad>;
    /// Steps from t over h [s].
    fn do_step(&mut self, busy: &Busy, t: f64, h: f64) -> Result<(), Bad>;
    /// Terminates.
    fn terminate(&mut self, busy: &Busy, t: f64) -> Result<(), Bad>;
}

impl FmiInstance for Inst2 {
    fn initialise(
        &mut self,
        busy: &Busy,
        t: f64,
        plan: &UnitPlan,
        _: &FmuFile,
        start: f64,
        stop: Option<f64>,
    ) -> Result<(), Bad> {
        let i = &mut self.inst;
        call2(busy, t, i, Call::SetupExperiment, |i| {
            Common::setup_experiment(i, None, start, stop)
        })?;
        for op in &plan.params {
            match op {
                SetOp::Real(vr, x) => call2(busy, t, i, Call::SetReal, |i| {
                    Common::set_real(i, &[*vr], &[*x])
                }),
                SetOp::Integer(vr, n) => call2(busy, t, i, Call::SetInteger, |i| {
                    Common::set_integer(i, &[*vr], &[*n])
                }),
                SetOp::Boolean(vr, b) => call2(busy, t, i, Call::SetBoolean, |i| {
                    Common::set_boolean(i, &[*vr], &[i32::from(*b)])
                }),
                SetOp::String(vr, s) => call2(busy, t, i, Call::SetString, |i| {
                    Common::set_string(i, &[*vr], std::slice::from_ref(s)).map(|()| Fmi2Res::OK)
                }),
            }?;
        }
        call2(busy, t, i, Call::EnterInitializationMode, |i| {
            Common::enter_initialization_mode(i)
        })
    }

    fn set_inputs(&mut self, busy: &Busy, t: f64, values: &[f64]) -> Result<(), Bad> {
        if self.in_vrs.is_empty() {
            return Ok(());
        }
        call2(busy, t, &mut self.inst, Call::SetReal, |x| {
            Common::set_real(x, &self.in_vrs, values)
        })
    }

    fn outputs(&mut self, busy: &Busy, t: f64, out: &mut Vec<f64>) -> Result<(), Bad> {
        if !self.out_real.is_empty() {
            let at = out.len();
            out.resize(at + self.out_real.len(), 0.0);
            call2(busy, t, &mut self.inst, Call::GetReal, |x| {
                Common::get_real(x, &self.out_real, &mut out[at..])
            })?;
        }
        if !self.out_int.is_empty() {
            call2(busy, t, &mut self.inst, Call::GetInteger, |x| {
                Common::get_integer(x, &self.out_int, &mut self.int_buf)
            })?;
            out.extend(self.int_buf.iter().map(|&n| f64::from(n)));
        }
        Ok(())
    }

    fn exit_init(&mut self, busy: &Busy, t: f64) -> Result<(), Bad> {
        call2(busy, t, &mut self.inst, Call::ExitInitializationMode, |x| {
            Common::exit_initialization_mode(x)
        })
    }

    fn do_step(&mut self, busy: &Busy, t: f64, h: f64) -> Result<(), Bad> {
        call2(busy, t, &mut self.inst, Call::DoStep, |x| {
            CoSimulation::do_step(x, t, h, true)
        })
    }

    fn terminate(&mut self, busy: &Busy, t: f64) -> Result<(), Bad> {
        call2(busy, t, &mut self.inst, Call::Terminate, Common::terminate)
    }
}

impl FmiInstance for Inst3 {
    fn initialise(
        &mut self,
        busy: &Busy,
        t: f64,
        plan: &UnitPlan,
        file: &FmuFile,
        start: f64,
        stop: Option<f64>,
    ) -> Result<(), Bad> {
        let i = self;
        let Some(view) = file.view() else {
            return Err((Call::Instantiate, "not an FMI 3.0 file".into()));
        };
        let mut w = Written::default();
        for op in &plan.params {
            let id = match op {
                SetOp::Real(id, _)
                | SetOp::Integer(id, _)
                | SetOp::Boolean(id, _)
                | SetOp::String(id, _) => *id as usize,
            };
            let e = view.elems[id];
            let (inst, caller) = (&mut i.inst, i.caller);
            match (op, e.ty) {
                (SetOp::Real(_, x), _) => {
                    let img = image(&mut w.f64s, &e, |k| file.start_f64(k));
                    img[e.offset] = *x;
                    call3(busy, t, inst, caller, Call::SetReal, |i| {
                        i.set_float64(&[e.vr], img)
                    })
                }
                (SetOp::Integer(_, n), Ty::Int64) => {
                    let img = image(&mut w.i64s, &e, |k| i64::from(file.start_int(k)));
                    img[e.offset] = i64::from(*n);
                    call3(busy, t, inst, caller, Call::SetInt64, |i| {
                        i.set_int64(&[e.vr], img)
                    })
                }
                (SetOp::Integer(_, n), _) => {
                    let img = image(&mut w.i32s, &e, |k| file.start_int(k));
                    img[e.offset] = *n;
                    call3(busy, t, inst, caller, Call::SetInteger, |i| {
                        i.set_int32(&[e.vr], img)
                    })
                }
                (SetOp::Boolean(_, b), _) => {
                    let img = image(&mut w.bools, &e, |k| file.start_bool(k));
                    img[e.offset] = *b;
                    call3(busy, t, inst, caller, Call::SetBoolean, |i| {
                        i.set_boolean(&[e.vr], img)
                    })
                }
                (SetOp::String(_, s), _) => {
                    let img = image(&mut w.strings, &e, |k| file.start_string(k));
                    img[e.offset] = s.clone();
                    call3(busy, t, inst, caller, Call::SetString, |i| {
                        i.set_string(&[e.vr], img).map(|()| Fmi3Res::OK)
                    })
                }
            }?;
        }
        // Inputs in an array that a parameter wrote (an input array written before
        // the run) start from what was written.
        for (vr, &at) in i.inputs.vrs.iter().zip(&i.inputs.starts) {
            if let Some(img) = w.f64s.get(vr) {
                i.inputs.buf[at..at + img.len()].copy_from_slice(img);
            }
        }
        call3(
            busy,
            t,
            &mut i.inst,
            i.caller,
            Call::EnterInitializationMode,
            |i| fmi::fmi3::Common::enter_initialization_mode(i, None, start, stop),
        )
        .map(drop)
    }

    fn set_inputs(&mut self, busy: &Busy, t: f64, values: &[f64]) -> Result<(), Bad> {
        if self.inputs.pos.is_empty() {
            return Ok(());
        }
        for (&p, &v) in self.inputs.pos.iter().zip(values) {
            self.inputs.buf[p] = v;
        }
        let a = &self.inputs;
        call3(busy, t, &mut self.inst, self.caller, Call::SetReal, |x| {
            x.set_float64(&a.vrs, &a.buf)
        })
        .map(drop)
    }

    fn outputs(&mut self, busy: &Busy, t: f64, out: &mut Vec<f64>) -> Result<(), Bad> {
        let i = self;
        let (inst, caller) = (&mut i.inst, i.caller);
        if !i.out_real.vrs.is_empty() {
            let a = &mut i.out_real;
            call3(busy, t, inst, caller, Call::GetReal, |x| {
                x.get_float64(&a.vrs, &mut a.buf)
            })?;
            out.extend(a.pos.iter().map(|&p| a.buf[p]));
        }
        if !i.out_i32.vrs.is_empty() {
            let a = &mut i.out_i32;
            call3(busy, t, inst, caller, Call::GetInteger, |x| {
                x.get_int32(&a.vrs, &mut a.buf)
            })?;
        }
        if !i.out_i64.vrs.is_empty() {
            let a = &mut i.out_i64;
            call3(busy, t, inst, caller, Call::GetInt64, |x| {
                x.get_int64(&a.vrs, &mut a.buf)
            })?;
        }
        // (Enumeration items are i32 in FMI 2.0 and in the view: exact as f64.)
        out.extend(i.out_int.iter().map(|&(is64, p)| {
            if is64 {
                i.out_i64.buf[p] as f64
            } else {
                f64::from(i.out_i32.buf[p])
            }
        }));
        Ok(())
    }

    fn exit_init(&mut self, busy: &Busy, t: f64) -> Result<(), Bad> {
        call3(
            busy,
            t,
            &mut self.inst,
            self.caller,
            Call::ExitInitializationMode,
            fmi::fmi3::Common::exit_initialization_mode,
        )
        .map(drop)
    }

    fn do_step(&mut self, busy: &Busy, t: f64, h: f64) -> Result<(), Bad> {
        let (mut event, mut terminate, mut early, mut last) = (false, false, false, t);
        call3(busy, t, &mut self.inst, self.caller, Call::DoStep, |x| {
            fmi::fmi3::CoSimulation::do_step(
                x,
                t,
                h,
                true,
                &mut event,
                &mut terminate,
                &mut early,
                &mut last,
            )
        })?;
        // A fixed-step master without event mode cannot honour these.
        if terminate {
            Err((Call::DoStep, "terminateSimulation = true".to_owned()))
        } else if early {
            Err((
                Call::DoStep,
                format!("earlyReturn at t = {last} s, which was not allowed"),
            ))
        } else {
            Ok(())
        }
    }

    fn terminate(&mut self, busy: &Busy, t: f64) -> Result<(), Bad> {
        call3(busy, t, &mut self.inst, self.caller, Call::Terminate, |x| {
            fmi::fmi3::Common::terminate(x)
        })
        .map(drop)
    }
}
