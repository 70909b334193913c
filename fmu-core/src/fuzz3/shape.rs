//! What the driver knows of the model, its FMI 3.0 variables (read from the table of a safe
//! [`Instance`]), and the values it passes: seeds made into doubles, integers, items and
//! strings, and the patterns a getter's buffer is filled with.

use std::ffi::{CString, c_char};

use model_description::{Causality, Variability};

use super::{Ref, Target};
use crate::fmi3::Fmi3Type;
use crate::fuzz::INTERESTING;
use crate::instance::Instance;
use crate::model::Model;
use crate::status::{Fmi3Func as F3, Lifecycle};
use crate::table::{Block, Kind, Table, Values};

// What the driver knows of the model: its FMI 3.0 variables.

/// One FMI 3.0 variable: a table block.
pub(super) struct Variable {
    pub(super) vr: u32,
    pub(super) block: usize,
    pub(super) len: usize,
    pub(super) ty: Fmi3Type,
}

/// The model's variables as FMI 3.0 shows them (from the table of a safe [`Instance`] of the
/// target), and their start values.
pub(super) struct Shape {
    pub(super) table: Table,
    pub(super) vars: Vec<Variable>,
    pub(super) time: u32,
    pub(super) start: Values,
}

impl Shape {
    pub(super) fn of<M: Model>(target: &Target) -> Shape {
        let i = Instance::<M>::new_fmi3(
            "fuzz3",
            &target.token,
            target.resource_path.as_deref(),
            false,
        )
        .unwrap_or_else(|e| panic!("the fuzz target does not instantiate: {e}"));
        let table = i.table().clone();
        // A block without elements is no FMI 3.0 variable (describe3 leaves it out: its
        // first_vr is the next block's, or time's).
        let vars = table
            .blocks
            .iter()
            .enumerate()
            .filter(|(_, b)| !b.is_empty())
            .map(|(block, b)| Variable {
                vr: b.first_vr,
                block,
                len: b.len(),
                ty: Fmi3Type::of(&b.kind),
            })
            .collect();
        Shape {
            time: crate::fmi3::time_value_reference(&table),
            start: table.start_values(),
            table,
            vars,
        }
    }

    pub(super) fn var(&self, vr: u32) -> Option<&Variable> {
        self.vars.iter().find(|v| v.vr == vr)
    }

    pub(super) fn of_type(&self, ty: Fmi3Type) -> Vec<&Variable> {
        self.vars.iter().filter(|v| v.ty == ty).collect()
    }

    pub(super) fn resolve(&self, r: Ref, ty: Fmi3Type, setting: bool) -> u32 {
        match r {
            Ref::Var(k) => {
                let mut list = self.of_type(ty);
                if setting {
                    // Fixed parameters and outputs come through `Any`.
                    list.retain(|v| settable(self.block(v.block), Lifecycle::StepComplete));
                }
                match list.len() {
                    0 => self.vars[k % self.vars.len()].vr,
                    n => list[k % n].vr,
                }
            }
            Ref::Any(k) => self.vars[k % self.vars.len()].vr,
            Ref::Inside(k, j) => {
                let arrays: Vec<&Variable> = self.vars.iter().filter(|v| v.len > 1).collect();
                match arrays.len() {
                    0 => self.time + 1 + (j % 7) as u32,
                    n => {
                        let a = arrays[k % n];
                        a.vr + 1 + (j % (a.len - 1)) as u32
                    }
                }
            }
            Ref::Time => self.time,
            Ref::Raw(v) => v,
        }
    }

    /// The number of values `vrs` name as type `ty`; None if one names no variable of it.
    pub(super) fn values_of(&self, vrs: &[u32], ty: Fmi3Type) -> Option<usize> {
        vrs.iter()
            .map(|&vr| match self.var(vr) {
                _ if vr == self.time => (ty == Fmi3Type::Float64).then_some(1),
                Some(v) if v.ty == ty => Some(v.len),
                _ => None,
            })
            .sum()
    }

    /// The (block, element) of every value of a call whose references are all valid.
    pub(super) fn elements(&self, vrs: &[u32]) -> Vec<Option<(usize, usize)>> {
        vrs.iter()
            .flat_map(|&vr| match self.var(vr) {
                Some(v) => (0..v.len).map(|j| Some((v.block, j))).collect(),
                None => vec![None],
            })
            .collect()
    }

    pub(super) fn block(&self, b: usize) -> &Block {
        &self.table.blocks[b]
    }

    /// The first element whose value differs between `a` and `b` (bit for bit), named.
    pub(super) fn difference(&self, a: &Values, b: &Values) -> Option<String> {
        for block in &self.table.blocks {
            for j in 0..block.len() {
                let s = block.slot + j;
                let (x, y) = match block.kind {
                    Kind::Real { .. } => (a.real[s].to_bits() as i128, b.real[s].to_bits() as i128),
                    Kind::Integer { .. } | Kind::Enumeration { .. } => {
                        (i128::from(a.integer[s]), i128::from(b.integer[s]))
                    }
                    Kind::Boolean { .. } => (i128::from(a.boolean[s]), i128::from(b.boolean[s])),
                    Kind::String { .. } => {
                        if a.string[s] == b.string[s] {
                            continue;
                        }
                        (0, 1)
                    }
                };
                if x != y {
                    return Some(block.name(j));
                }
            }
        }
        None
    }
}

/// Whether FMI 3.0 lets a variable be set in `state` (section 2.3: inputs in every state that
/// has setters; parameters before Step Mode, tunable ones also in it; nothing else ever).
pub(super) fn settable(block: &Block, state: Lifecycle) -> bool {
    match block.causality {
        Causality::Input => true,
        Causality::Parameter => {
            block.variability == Variability::Tunable || state != Lifecycle::StepComplete
        }
        _ => false,
    }
}

/// What FMI 3.0 says an instance must refuse after an fmi3Error (section 2.2.4: "the simulation
/// cannot be continued"; only fmi3SetFMUState, fmi3Reset and fmi3FreeInstance lead on): every
/// call that would continue, reinitialise or reconfigure the simulation.
pub(super) fn forbidden_after_error(f: F3) -> bool {
    use F3::*;
    matches!(
        f,
        DoStep
            | EnterInitializationMode
            | ExitInitializationMode
            | Terminate
            | EnterEventMode
            | EnterStepMode
            | EnterConfigurationMode
            | SetFloat32
            | SetFloat64
            | SetInt8
            | SetUInt8
            | SetInt16
            | SetUInt16
            | SetInt32
            | SetUInt32
            | SetInt64
            | SetUInt64
            | SetBoolean
            | SetString
            | SetBinary
            | SetClock
    )
}

pub(super) fn getter(ty: Fmi3Type) -> F3 {
    match ty {
        Fmi3Type::Float64 => F3::GetFloat64,
        Fmi3Type::Int32 => F3::GetInt32,
        Fmi3Type::Int64 => F3::GetInt64,
        Fmi3Type::Boolean => F3::GetBoolean,
        Fmi3Type::String => F3::GetString,
    }
}

pub(super) fn setter(ty: Fmi3Type) -> F3 {
    match ty {
        Fmi3Type::Float64 => F3::SetFloat64,
        Fmi3Type::Int32 => F3::SetInt32,
        Fmi3Type::Int64 => F3::SetInt64,
        Fmi3Type::Boolean => F3::SetBoolean,
        Fmi3Type::String => F3::SetString,
    }
}

/// The getters and setters of the types shoal has no variables of.
pub const OTHER_TYPES: [F3; 18] = [
    F3::GetFloat32,
    F3::GetInt8,
    F3::GetUInt8,
    F3::GetInt16,
    F3::GetUInt16,
    F3::GetUInt32,
    F3::GetUInt64,
    F3::GetBinary,
    F3::GetClock,
    F3::SetFloat32,
    F3::SetInt8,
    F3::SetUInt8,
    F3::SetInt16,
    F3::SetUInt16,
    F3::SetUInt32,
    F3::SetUInt64,
    F3::SetBinary,
    F3::SetClock,
];

/// The functions the FMU exports but does not support (every call is an fmi3Error).
pub const UNSUPPORTED: [F3; 32] = [
    F3::EnterEventMode,
    F3::EnterConfigurationMode,
    F3::ExitConfigurationMode,
    F3::EvaluateDiscreteStates,
    F3::EnterContinuousTimeMode,
    F3::EnterStepMode,
    F3::UpdateDiscreteStates,
    F3::CompletedIntegratorStep,
    F3::SetTime,
    F3::SetContinuousStates,
    F3::GetContinuousStateDerivatives,
    F3::GetEventIndicators,
    F3::GetContinuousStates,
    F3::GetNominalsOfContinuousStates,
    F3::GetNumberOfEventIndicators,
    F3::GetNumberOfContinuousStates,
    F3::GetOutputDerivatives,
    F3::ActivateModelPartition,
    F3::GetDirectionalDerivative,
    F3::GetAdjointDerivative,
    F3::GetNumberOfVariableDependencies,
    F3::GetVariableDependencies,
    F3::GetIntervalDecimal,
    F3::GetIntervalFraction,
    F3::GetShiftDecimal,
    F3::GetShiftFraction,
    F3::SetIntervalDecimal,
    F3::SetIntervalFraction,
    F3::SetShiftDecimal,
    F3::SetShiftFraction,
    F3::InstantiateModelExchange,
    F3::InstantiateScheduledExecution,
];

// Values in the importer's buffers.

/// An element of a getter's buffer: filled with a pattern before the call, so that what the
/// FMU wrote (and did not) shows.
pub(super) trait Cell: Copy {
    const FILL: Self;
    fn same(self, other: Self) -> bool;
}

impl Cell for f64 {
    // A signalling NaN no computation produces.
    const FILL: f64 = f64::from_bits(0x7ff4_5eed_0000_0001);
    fn same(self, other: f64) -> bool {
        self.to_bits() == other.to_bits()
    }
}

impl Cell for i32 {
    const FILL: i32 = 0x5eed_5eed;
    fn same(self, other: i32) -> bool {
        self == other
    }
}

impl Cell for i64 {
    const FILL: i64 = 0x5eed_5eed_5eed_5eed;
    fn same(self, other: i64) -> bool {
        self == other
    }
}

impl Cell for u8 {
    // Neither false (0) nor true (1): what the FMU writes into a C `bool` must be one of them.
    const FILL: u8 = 0xaa;
    fn same(self, other: u8) -> bool {
        self == other
    }
}

impl Cell for *const c_char {
    const FILL: *const c_char = std::ptr::dangling();
    fn same(self, other: *const c_char) -> bool {
        self == other
    }
}

/// A Float64 from a seed: an interesting double, any bit pattern, a small number, a value in
/// the variable's range, or its start value.
pub(super) fn real_value((sel, bits): (u8, u64), block: Option<&Block>, start: f64) -> f64 {
    let frac = (bits % 1001) as f64 / 1000.0;
    match sel % 8 {
        0 => INTERESTING[bits as usize % INTERESTING.len()],
        1 => f64::from_bits(bits),
        2 => ((bits % 2001) as f64 - 1000.0) / 100.0,
        3..=5 => match block.map(|b| &b.kind) {
            Some(Kind::Real { min, max, .. }) => match (min, max) {
                (Some(lo), Some(hi)) => lo + frac * (hi - lo),
                (Some(lo), None) => lo + 10.0 * frac,
                (None, Some(hi)) => hi - 10.0 * frac,
                (None, None) => 20.0 * frac - 10.0,
            },
            _ => frac,
        },
        _ => start,
    }
}

/// An Int32 or enumeration item from a seed: any, small, or in the variable's range or items.
pub(super) fn integer_value(
    (sel, bits): (u8, u64),
    block: Option<&Block>,
    table: &Table,
    start: i32,
) -> i32 {
    match sel % 6 {
        0 => bits as i32,
        1 => (bits % 7) as i32 - 2,
        2..=4 => match block.map(|b| &b.kind) {
            Some(Kind::Integer {
                min: Some(lo),
                max: Some(hi),
                ..
            }) => lo + (bits % (i64::from(*hi) - i64::from(*lo) + 1) as u64) as i32,
            Some(Kind::Enumeration { enumeration, .. }) => {
                1 + (bits % table.enumerations[*enumeration].items.len() as u64) as i32
            }
            _ => start,
        },
        _ => start,
    }
}

/// An Int64 from a seed: an Int32 one, or one just outside the Int32 range enumerations are
/// stored in.
pub(super) fn int64_value(
    seed: (u8, u64),
    block: Option<&Block>,
    table: &Table,
    start: i32,
) -> i64 {
    if seed.0 % 7 == 6 {
        let edges = [
            i64::from(i32::MAX) + 1,
            i64::from(i32::MIN) - 1,
            i64::MAX,
            i64::MIN,
        ];
        edges[seed.1 as usize % edges.len()]
    } else {
        i64::from(integer_value(seed, block, table, start))
    }
}

/// A string argument of `fmi3SetString`: text, empty, not UTF-8, or NULL.
pub(super) fn string_value((sel, bits): (u8, u64)) -> Option<CString> {
    match sel % 8 {
        0 => None,
        1 => Some(CString::new(vec![0xff, 0xfe, b'x']).expect("no NUL")),
        2 => Some(CString::default()),
        _ => {
            let text: Vec<u8> = bits.to_le_bytes().iter().map(|b| 0x20 + b % 0x5f).collect();
            Some(CString::new(text).expect("printable ASCII has no NUL"))
        }
    }
}
