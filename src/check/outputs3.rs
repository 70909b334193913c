//! The outputs the FMI 3.0 short run reads after its steps: every variable type rust-fmi reads
//! outside Event Mode (Float32/64, Int8-64, UInt8-64, Boolean, String, Binary, Enumeration as
//! Int64), whole arrays, sized by their `<Dimension>`s or the structural parameters these name.
//! Clocks are read only in Event Mode, which the check does not enter: they are counted, not
//! read. The floating-point values are checked for finiteness, which no rule requires (a
//! warning when they are not).

use fmi::fmi3::instance::InstanceCS;
use fmi::fmi3::{Fmi3Error, Fmi3Res, GetSet};
use model_description::Causality;
use model_description::fmi3::{ModelDescription, Variable};
use model_description::section::FMI3_ARRAYS;

use crate::array_size::{Axis, Values};

/// The bytes read per Binary value without a `maxSize` (rust-fmi copies each into a buffer of
/// the caller's size and fails if the value is longer).
const BINARY_BUFFER: usize = 1 << 20;

/// At most this many bytes of Binary buffers for all outputs together; beyond, they are not read.
const BINARY_TOTAL: usize = 64 << 20;

/// The fmi3Get functions the run calls, one per transported type.
#[derive(Clone, Copy)]
enum Getter {
    Float64,
    Float32,
    Int8,
    UInt8,
    Int16,
    UInt16,
    Int32,
    UInt32,
    Int64,
    UInt64,
    Boolean,
    String,
    Binary,
}

impl Getter {
    /// Every getter, in the order the run calls them (Float64 first: the note counts it first).
    const ALL: [Getter; 13] = [
        Getter::Float64,
        Getter::Float32,
        Getter::Int8,
        Getter::UInt8,
        Getter::Int16,
        Getter::UInt16,
        Getter::Int32,
        Getter::UInt32,
        Getter::Int64,
        Getter::UInt64,
        Getter::Boolean,
        Getter::String,
        Getter::Binary,
    ];

    /// The C function.
    fn call(self) -> &'static str {
        match self {
            Getter::Float64 => "fmi3GetFloat64",
            Getter::Float32 => "fmi3GetFloat32",
            Getter::Int8 => "fmi3GetInt8",
            Getter::UInt8 => "fmi3GetUInt8",
            Getter::Int16 => "fmi3GetInt16",
            Getter::UInt16 => "fmi3GetUInt16",
            Getter::Int32 => "fmi3GetInt32",
            Getter::UInt32 => "fmi3GetUInt32",
            Getter::Int64 => "fmi3GetInt64",
            Getter::UInt64 => "fmi3GetUInt64",
            Getter::Boolean => "fmi3GetBoolean",
            Getter::String => "fmi3GetString",
            Getter::Binary => "fmi3GetBinary",
        }
    }

    /// The variable types it reads (an Enumeration travels as Int64).
    fn types(self) -> &'static str {
        match self {
            Getter::Int64 => "Int64 and Enumeration",
            other => &other.call()["fmi3Get".len()..],
        }
    }

    /// Whether it reads `v`.
    fn reads(self, v: &Variable) -> bool {
        matches!(
            (self, v),
            (Getter::Float64, Variable::Float64(_))
                | (Getter::Float32, Variable::Float32(_))
                | (Getter::Int8, Variable::Int8(_))
                | (Getter::UInt8, Variable::UInt8(_))
                | (Getter::Int16, Variable::Int16(_))
                | (Getter::UInt16, Variable::UInt16(_))
                | (Getter::Int32, Variable::Int32(_))
                | (Getter::UInt32, Variable::UInt32(_))
                | (Getter::Int64, Variable::Int64(_) | Variable::Enumeration(_))
                | (Getter::UInt64, Variable::UInt64(_))
                | (Getter::Boolean, Variable::Boolean(_))
                | (Getter::String, Variable::String(_))
                | (Getter::Binary, Variable::Binary(_))
        )
    }
}

/// The outputs of one getter: value references and element counts.
struct Group {
    getter: Getter,
    outputs: Vec<(u32, usize)>,
}

impl Group {
    fn values(&self) -> usize {
        self.outputs.iter().map(|o| o.1).sum()
    }

    fn vrs(&self) -> Vec<u32> {
        self.outputs.iter().map(|o| o.0).collect()
    }
}

/// The outputs of a description, by getter, in the order the getters are called.
pub struct Outputs {
    groups: Vec<Group>,
    /// The bytes read per Binary value (maxSize where the variable states it).
    binary_sizes: Vec<usize>,
    clocks: usize,
}

/// Outputs whose buffers cannot be sized: the variable and its count.
#[derive(Debug, thiserror::Error)]
pub enum OutputsError {
    /// More values than shoal reads of one FMU.
    #[error(transparent)]
    TooManyValues(#[from] crate::array_size::TooManyValues),
    /// An output array whose `<Dimension>` size cannot be read.
    #[error("output {output} has a <Dimension> whose size cannot be read ({FMI3_ARRAYS})")]
    UnknownSize {
        /// The output.
        output: String,
    },
}

/// What reading them found.
pub struct Reading {
    /// Each getter called and what it returned.
    pub calls: Vec<(&'static str, Result<Fmi3Res, Fmi3Error>)>,
    /// The value references of the floating-point outputs with a value that is not finite.
    pub non_finite: Vec<u32>,
}

impl Outputs {
    /// The outputs of `md`; `Err` names one whose size cannot be read (an invalid description,
    /// which the rules report too).
    pub fn of(md: &ModelDescription) -> Result<Self, OutputsError> {
        // Every variable's values are counted within `crate::array_size`'s bound, as the
        // master counts them, before a buffer of that size is made.
        let mut values = Values::default();
        for v in &md.model_variables.variables {
            let c = v.common();
            let axes: Option<Vec<Axis>> = c
                .dimensions
                .iter()
                .map(|d| {
                    let size = md.dimension_size(d)?;
                    Some(
                        d.value_reference
                            .map_or(Axis::fixed(size), |vr| Axis::parameter(vr, size)),
                    )
                })
                .collect();
            if let Some(axes) = axes {
                values.add(c.name, &axes)?;
            }
        }
        let outputs: Vec<&Variable> = md
            .model_variables
            .variables
            .iter()
            .filter(|v| v.common().causality == Causality::Output)
            .collect();
        let size = |v: &Variable| {
            md.element_count(v)
                .and_then(|n| usize::try_from(n).ok())
                .ok_or_else(|| OutputsError::UnknownSize {
                    output: v.common().name.to_owned(),
                })
        };
        let groups = Getter::ALL
            .iter()
            .map(|&getter| {
                let outputs = outputs
                    .iter()
                    .filter(|v| getter.reads(v))
                    .map(|v| Ok((v.common().value_reference, size(v)?)))
                    .collect::<Result<_, OutputsError>>()?;
                Ok(Group { getter, outputs })
            })
            .collect::<Result<Vec<_>, OutputsError>>()?;
        let binary_sizes = outputs
            .iter()
            .filter_map(|v| match v {
                Variable::Binary(b) => Some((b, size(v).unwrap_or(0))),
                _ => None,
            })
            .flat_map(|(b, n)| {
                let each = b
                    .max_size
                    .and_then(|m| usize::try_from(m).ok())
                    .map_or(BINARY_BUFFER, |m| m.min(BINARY_TOTAL));
                std::iter::repeat_n(each, n)
            })
            .collect();
        let clocks = outputs
            .iter()
            .filter(|v| matches!(v, Variable::Clock(_)))
            .count();
        Ok(Outputs {
            groups,
            binary_sizes,
            clocks,
        })
    }

    /// Reads every group with at least one output.
    pub fn read(&self, inst: &mut InstanceCS) -> Reading {
        let mut r = Reading {
            calls: Vec::new(),
            non_finite: Vec::new(),
        };
        for g in self.groups.iter().filter(|g| !g.outputs.is_empty()) {
            let vrs = g.vrs();
            let n = g.values();
            let got = match g.getter {
                Getter::Float64 => floats(g, &mut r, |v| inst.get_float64(&vrs, v), f64::is_finite),
                Getter::Float32 => floats(g, &mut r, |v| inst.get_float32(&vrs, v), f32::is_finite),
                Getter::Int8 => inst.get_int8(&vrs, &mut vec![0; n]),
                Getter::UInt8 => inst.get_uint8(&vrs, &mut vec![0; n]),
                Getter::Int16 => inst.get_int16(&vrs, &mut vec![0; n]),
                Getter::UInt16 => inst.get_uint16(&vrs, &mut vec![0; n]),
                Getter::Int32 => inst.get_int32(&vrs, &mut vec![0; n]),
                Getter::UInt32 => inst.get_uint32(&vrs, &mut vec![0; n]),
                Getter::Int64 => inst.get_int64(&vrs, &mut vec![0; n]),
                Getter::UInt64 => inst.get_uint64(&vrs, &mut vec![0; n]),
                Getter::Boolean => inst.get_boolean(&vrs, &mut vec![false; n]),
                Getter::String => inst
                    .get_string(&vrs, &mut vec![std::ffi::CString::default(); n])
                    .map(|()| Fmi3Res::OK),
                Getter::Binary => {
                    if self.binary_sizes.iter().sum::<usize>() > BINARY_TOTAL {
                        continue;
                    }
                    let mut buffers: Vec<Vec<u8>> =
                        self.binary_sizes.iter().map(|&s| vec![0; s]).collect();
                    let mut views: Vec<&mut [u8]> =
                        buffers.iter_mut().map(Vec::as_mut_slice).collect();
                    inst.get_binary(&vrs, &mut views).map(|_| Fmi3Res::OK)
                }
            };
            r.calls.push((g.getter.call(), got));
        }
        r
    }

    /// The note of a good run: what was read, by type.
    pub fn summary(&self, all_finite: bool) -> String {
        let f64s = &self.groups[0];
        let finite = if all_finite {
            "finite"
        } else {
            "read, not all finite"
        };
        let mut text = format!(
            "{} Float64 outputs ({} values) {finite}",
            f64s.outputs.len(),
            f64s.values()
        );
        let others: Vec<String> = self.groups[1..]
            .iter()
            .filter(|g| !g.outputs.is_empty())
            .map(|g| {
                format!(
                    "{} {} ({} values)",
                    g.outputs.len(),
                    g.getter.types(),
                    g.values()
                )
            })
            .collect();
        if !others.is_empty() {
            text += &format!("; also read: {}", others.join(", "));
        }
        if self.binary_sizes.iter().sum::<usize>() > BINARY_TOTAL {
            text += &format!(
                "; Binary outputs not read (their buffers would pass {} MiB)",
                BINARY_TOTAL >> 20
            );
        }
        if self.clocks > 0 {
            text += &format!(
                "; {} Clock outputs not read (only in Event Mode, which the check does not enter)",
                self.clocks
            );
        }
        text
    }
}

/// Reads a floating-point group and records the outputs with a value that is not finite.
fn floats<T: Clone + Default>(
    g: &Group,
    r: &mut Reading,
    get: impl FnOnce(&mut [T]) -> Result<Fmi3Res, Fmi3Error>,
    finite: fn(T) -> bool,
) -> Result<Fmi3Res, Fmi3Error> {
    let mut values = vec![T::default(); g.values()];
    let got = get(&mut values);
    if got.is_ok() {
        let mut at = 0;
        for &(vr, n) in &g.outputs {
            if values[at..at + n].iter().any(|x| !finite(x.clone())) {
                r.non_finite.push(vr);
            }
            at += n;
        }
    }
    got
}
