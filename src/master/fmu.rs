//! One FMU file opened for co-simulation (rust-fmi import + its typed model description), and
//! one running instance of it with the calls the master makes, each turning a bad status into
//! a [`Failure`] that names the instance, the function and the time.

use std::collections::HashMap;
use std::ffi::CString;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, InstanceCS};
use fmi::fmi2::{Fmi2Error, Fmi2Res};
use model_description::{
    Causality, ModelDescription, ScalarVariable, SimpleTypeKind, VariableKind,
};

use super::interrupt::{Busy, Call};
use super::{Failure, ParamValue, SetupError, logs};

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
    import: Fmi2Import,
    /// Its modelDescription.xml.
    pub md: ModelDescription,
    by_name: HashMap<String, usize>,
}

impl Drop for FmuFile {
    fn drop(&mut self) {
        // The folder itself goes with `import` (tempfile): only the listing is ours.
        let dir = fmi::traits::FmiImport::archive_path(&self.import);
        unpacked().retain(|d| d != dir);
    }
}

/// A parameter value compiled against the variable's type.
#[derive(Debug, Clone)]
pub enum SetOp {
    /// fmi2SetReal of (value reference, value).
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
    /// Unpacks `path` into a temporary folder (listed for removal on every exit path) and
    /// reads its description.
    pub fn open(path: &Path) -> Result<Self, SetupError> {
        let bad = |what: String| SetupError(format!("{}: {what}", path.display()));
        // The same reader and rules as `shoal check` (crate::archive), not rust-fmi's own.
        let files = crate::archive::Archive::open(path).and_then(|mut a| a.unpack());
        let files = files.map_err(SetupError)?;
        let md = ModelDescription::from_xml(&files.xml)
            .map_err(|e| bad(format!("modelDescription.xml: {e}")))?;
        if md.fmi_version != "2.0" {
            return Err(bad(format!(
                "fmiVersion {:?}: the master imports FMI 2.0 only",
                md.fmi_version
            )));
        }
        if md.co_simulation.is_none() {
            return Err(bad("not a Co-Simulation FMU (no <CoSimulation>)".into()));
        }
        let import = <Fmi2Import as fmi::traits::FmiImport>::new(files.dir, &files.xml)
            .map_err(|e| bad(format!("cannot import: {e}")))?;
        unpacked().push(fmi::traits::FmiImport::archive_path(&import).to_owned());
        let by_name = md
            .model_variables
            .variables
            .iter()
            .enumerate()
            .map(|(i, v)| (v.name.clone(), i))
            .collect();
        Ok(FmuFile {
            path: path.to_owned(),
            import,
            md,
            by_name,
        })
    }

    /// The variable called `name`, or an error naming the FMU, the component and the name.
    pub fn variable(&self, component: &str, name: &str) -> Result<&ScalarVariable, SetupError> {
        self.by_name
            .get(name)
            .map(|&i| &self.md.model_variables.variables[i])
            .ok_or_else(|| {
                SetupError(format!(
                    "component {component:?} ({}): no variable {name:?}",
                    self.path.display()
                ))
            })
    }

    /// Index of a variable in `ModelVariables` (the order of result columns).
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.by_name.get(name).copied()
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
        self.md
            .type_definitions
            .iter()
            .flat_map(|t| &t.simple_types)
            .filter(|t| t.name == declared_type)
            .flat_map(|t| match &t.kind {
                SimpleTypeKind::Enumeration(e) => {
                    e.items.iter().map(|i| (i.name.clone(), i.value)).collect()
                }
                _ => Vec::new(),
            })
            .collect()
    }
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
    inst: InstanceCS,
    /// Real inputs set before every step, in the order the master sends them.
    in_vrs: Vec<u32>,
    /// Real outputs, then Integer outputs (returned as f64), in the order the master expects.
    out_real: Vec<u32>,
    out_int: Vec<u32>,
    int_buf: Vec<i32>,
    /// Time the instance is at, for failure reports.
    pub time: f64,
    /// The call in progress, for the message of a second Ctrl-C when one hangs.
    busy: Arc<Busy>,
}

impl Drop for Unit {
    fn drop(&mut self) {
        Busy::release(&self.busy);
    }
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

impl Unit {
    fn check(&self, func: &'static str, r: Result<Fmi2Res, Fmi2Error>) -> Result<(), Failure> {
        r.map(drop).map_err(|e| Failure {
            instance: self.name.clone(),
            function: func.to_owned(),
            time: self.time,
            status: status_name(&e).to_owned(),
            log: logs::last_lines(&self.name),
        })
    }

    /// Makes the FMI call `func` (marked busy while it runs) and checks its status.
    fn call(
        &mut self,
        call: Call,
        f: impl FnOnce(&mut InstanceCS) -> Result<Fmi2Res, Fmi2Error>,
    ) -> Result<(), Failure> {
        let inst = &mut self.inst;
        let r = self.busy.during(call, self.time, || f(inst));
        self.check(call.name(), r)
    }

    /// fmi2Instantiate, fmi2SetupExperiment, the parameters, fmi2EnterInitializationMode.
    pub fn start(
        plan: &UnitPlan,
        file: &FmuFile,
        start: f64,
        stop: Option<f64>,
    ) -> Result<Unit, Failure> {
        logs::clear(&plan.name);
        let busy = Busy::register(&plan.name);
        let inst = busy
            .during(Call::Instantiate, start, || {
                file.import.instantiate_cs(&plan.name, false, true)
            })
            .map_err(|e| {
                Busy::release(&busy);
                Failure {
                    instance: plan.name.clone(),
                    function: "fmi2Instantiate".into(),
                    time: start,
                    status: e.to_string(),
                    log: logs::last_lines(&plan.name),
                }
            })?;
        let mut unit = Unit {
            name: plan.name.clone(),
            inst,
            in_vrs: plan.in_vrs.clone(),
            out_real: plan.out_real.clone(),
            out_int: plan.out_int.clone(),
            int_buf: vec![0; plan.out_int.len()],
            time: start,
            busy,
        };
        unit.call(Call::SetupExperiment, |i| {
            Common::setup_experiment(i, None, start, stop)
        })?;
        for op in &plan.params {
            match op {
                SetOp::Real(vr, x) => {
                    unit.call(Call::SetReal, |i| Common::set_real(i, &[*vr], &[*x]))
                }
                SetOp::Integer(vr, n) => {
                    unit.call(Call::SetInteger, |i| Common::set_integer(i, &[*vr], &[*n]))
                }
                SetOp::Boolean(vr, b) => unit.call(Call::SetBoolean, |i| {
                    Common::set_boolean(i, &[*vr], &[i32::from(*b)])
                }),
                SetOp::String(vr, s) => unit.call(Call::SetString, |i| {
                    Common::set_string(i, &[*vr], std::slice::from_ref(s)).map(|()| Fmi2Res::OK)
                }),
            }?;
        }
        unit.call(Call::EnterInitializationMode, |i| {
            Common::enter_initialization_mode(i)
        })?;
        Ok(unit)
    }

    /// Sets the connected inputs (in the order of `in_vrs`).
    pub fn set_inputs(&mut self, values: &[f64]) -> Result<(), Failure> {
        if self.in_vrs.is_empty() {
            return Ok(());
        }
        let vrs = std::mem::take(&mut self.in_vrs);
        let r = self.call(Call::SetReal, |i| Common::set_real(i, &vrs, values));
        self.in_vrs = vrs;
        r
    }

    /// Appends the outputs (Reals, then Integers as f64) to `out`.
    pub fn get_outputs(&mut self, out: &mut Vec<f64>) -> Result<(), Failure> {
        if !self.out_real.is_empty() {
            let at = out.len();
            out.resize(at + self.out_real.len(), 0.0);
            let vrs = std::mem::take(&mut self.out_real);
            let r = self.call(Call::GetReal, |i| Common::get_real(i, &vrs, &mut out[at..]));
            self.out_real = vrs;
            r?;
        }
        if !self.out_int.is_empty() {
            let (vrs, mut buf) = (
                std::mem::take(&mut self.out_int),
                std::mem::take(&mut self.int_buf),
            );
            let r = self.call(Call::GetInteger, |i| Common::get_integer(i, &vrs, &mut buf));
            out.extend(buf.iter().map(|&i| f64::from(i)));
            (self.out_int, self.int_buf) = (vrs, buf);
            r?;
        }
        Ok(())
    }

    /// fmi2ExitInitializationMode.
    pub fn exit_init(&mut self) -> Result<(), Failure> {
        self.call(Call::ExitInitializationMode, |i| {
            Common::exit_initialization_mode(i)
        })
    }

    /// fmi2DoStep from t over h (s).
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<(), Failure> {
        self.time = t;
        self.call(Call::DoStep, |i| CoSimulation::do_step(i, t, h, true))?;
        self.time = t + h;
        Ok(())
    }

    /// fmi2Terminate.
    pub fn terminate(&mut self) -> Result<(), Failure> {
        self.call(Call::Terminate, Common::terminate)
    }
}
