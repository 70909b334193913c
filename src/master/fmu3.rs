//! The scalar view of an FMI 3.0 model description: the rest of the master sees every FMI 3.0
//! array variable as the FMI 2.0 scalars it replaces, and the wrapper ([`super::fmu`]) moves
//! whole arrays per call.
//!
//! * **Names.** An array `agent.x` with dimensions [N, 3] is the scalars `agent.x[i,k]`
//!   (1-based, row-major: the FMI 3.0 order of its values). A name is looked up with its index
//!   groups taken out wherever they stand, so `agent[3].x[2]` (shoal's FMI 2.0 name, whose
//!   pattern `agent[{}].x[{}]` the FMI 3.0 export turns into `agent.x`) and `agent.x[3,2]` are
//!   the same scalar. The FMI 3.0 name alone cannot say where each index stood in the FMI 2.0
//!   name (`agent.F` is `agent[i].F`, `quadratic.centre` is `quadratic.centre[i]`), so the
//!   lookup, not a list of generated names, accepts the FMI 2.0 form.
//! * **References.** In the view, a scalar's `value_reference` is its index in
//!   [`View::elems`] (which says the array's FMI 3.0 value reference and the element's
//!   offset), not an FMI reference: FMI 3.0 references name whole arrays.
//! * **Types** as the FMI 3.0 export maps them (docs of fmu-core): Float64 is Real, Int32 is
//!   Integer, Enumeration (exchanged as Int64) is Enumeration, Boolean, String. Variables of
//!   the other FMI 3.0 types are listed so that an error can name their type.

use std::collections::HashMap;

use crate::array_size::{Axis, Values};
use fmi::fmi3::schema::{
    AbstractVariableTrait, ArrayableVariableTrait, Causality as C3, Dimension,
    Fmi3ModelDescription, InitializableVariableTrait, TypedVariableTrait, Variability as V3,
    Variable,
};
use model_description::{
    BooleanVariable, Causality, EnumerationVariable, IntegerVariable, RealVariable, ScalarVariable,
    StringVariable, Variability, VariableKind,
};

/// How an element's array travels (the fmi3Get/Set function).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ty {
    /// fmi3Get/SetFloat64.
    Float64,
    /// fmi3Get/SetInt32.
    Int32,
    /// fmi3Get/SetInt64 (Enumeration items).
    Int64,
    /// fmi3Get/SetBoolean.
    Boolean,
    /// fmi3Get/SetString.
    String,
}

/// One scalar of the view: element `offset` of the array with FMI 3.0 reference `vr`.
#[derive(Debug, Clone, Copy)]
pub struct Elem {
    /// The array's (or scalar's) FMI 3.0 value reference.
    pub vr: u32,
    /// Row-major offset of the element in the array.
    pub offset: usize,
    /// Number of elements of the array.
    pub len: usize,
    /// View index of the array's first element (its elements are consecutive in the view).
    pub first: usize,
    /// Its type.
    pub ty: Ty,
}

/// The scalar view of one FMI 3.0 description.
pub struct View {
    /// The scalars, in ModelVariables order, each array's elements in row-major order.
    pub vars: Vec<ScalarVariable>,
    /// Where each scalar lives (same index as `vars`).
    pub elems: Vec<Elem>,
    /// View index by canonical name (`x`, `agent.x[3,2]`).
    by_name: HashMap<String, usize>,
    /// Enumeration items (name, value) by type name.
    pub enum_items: HashMap<String, Vec<(String, i32)>>,
    /// Variables the master does not exchange, with the reason (e.g. `of FMI 3.0 type Float32`).
    pub unsupported: HashMap<String, String>,
    /// The values of the variables read so far, against the bound.
    values: Values,
}

/// `agent[3].x[2]` or `agent.x[3,2]` -> `agent.x[3,2]`; `None` for a name without indices.
fn canonical(name: &str) -> Option<String> {
    let (mut base, mut idx, mut rest) = (String::new(), Vec::new(), name);
    while let Some(open) = rest.find('[') {
        let close = open + rest[open..].find(']')?;
        base.push_str(&rest[..open]);
        for part in rest[open + 1..close].split(',') {
            idx.push(part.trim().parse::<u64>().ok()?.to_string());
        }
        rest = &rest[close + 1..];
    }
    if idx.is_empty() {
        return None;
    }
    base.push_str(rest);
    Some(format!("{base}[{}]", idx.join(",")))
}

/// The 1-based index list of row-major element `k` of an array of `dims`: `3,2`.
fn index_list(dims: &[usize], mut k: usize) -> String {
    let mut idx = vec![0; dims.len()];
    for (i, d) in dims.iter().enumerate().rev() {
        idx[i] = k % d + 1;
        k /= d;
    }
    idx.iter()
        .map(ToString::to_string)
        .collect::<Vec<_>>()
        .join(",")
}

fn causality(c: C3) -> Option<Causality> {
    Some(match c {
        C3::Parameter => Causality::Parameter,
        C3::CalculatedParameter => Causality::CalculatedParameter,
        C3::Input => Causality::Input,
        C3::Output => Causality::Output,
        C3::Local | C3::Dependent => Causality::Local,
        C3::Independent => Causality::Independent,
        // Not settable here: the master does not enter Configuration Mode.
        C3::StructuralParameter => return None,
    })
}

fn variability(v: V3) -> Variability {
    match v {
        V3::Constant => Variability::Constant,
        V3::Fixed => Variability::Fixed,
        V3::Tunable => Variability::Tunable,
        V3::Discrete => Variability::Discrete,
        V3::Continuous => Variability::Continuous,
    }
}

/// Element `k` of a start list (one value stands for every element).
fn start_at<T: Clone>(start: Option<&[T]>, k: usize) -> Option<T> {
    match start? {
        [one] => Some(one.clone()),
        all => all.get(k).cloned(),
    }
}

/// An FMI 3.0 `<Enumeration>` variable. rust-fmi 0.8's schema (fmi-schema) has no such
/// element and skips it, so this reader takes these from the XML itself.
#[derive(Debug, Default)]
struct Enum3 {
    name: String,
    vr: u32,
    causality: Option<C3>,
    variability: Option<V3>,
    declared_type: String,
    start: Option<Vec<i64>>,
    dims: Vec<Dimension>,
}

/// A modelDescription.xml of FMI 3.0 the master cannot read: the element, attribute and value.
#[derive(Debug, thiserror::Error)]
pub enum Fmi3XmlError {
    /// Not well-formed XML.
    #[error("modelDescription.xml: {0}")]
    Xml(#[from] quick_xml::Error),
    /// An attribute that is not well-formed.
    #[error("modelDescription.xml: {0}")]
    Attribute(#[from] quick_xml::events::attributes::AttrError),
    /// An `<Enumeration>` attribute of the wrong form.
    #[error("<Enumeration>: {attribute} = {value:?}")]
    Enumeration {
        /// The attribute.
        attribute: &'static str,
        /// Its value.
        value: String,
    },
    /// A `<Dimension>` attribute that is no unsigned integer.
    #[error("{variable}: <Dimension {attribute}={value:?}>")]
    Dimension {
        /// The array variable.
        variable: String,
        /// `start` or `valueReference`.
        attribute: &'static str,
        /// Its value.
        value: String,
    },
    /// A `<Dimension>` with neither a size nor a parameter.
    #[error("{variable}: <Dimension> needs start or valueReference")]
    NoSize {
        /// The array variable.
        variable: String,
    },
    /// A `<Dimension valueReference>` that names no UInt64 with a start.
    #[error(
        "{variable}: its <Dimension valueReference=\"{vr}\"> names no UInt64 variable with a start value"
    )]
    NoParameter {
        /// The array variable.
        variable: String,
        /// The value reference.
        vr: u32,
    },
    /// An enumeration item whose value is outside Int32.
    #[error("{enumeration}.{item}: value {value} out of range")]
    ItemValue {
        /// The enumeration type.
        enumeration: String,
        /// The item.
        item: String,
        /// Its value.
        value: i64,
    },
    /// A variable this reader saw and rust-fmi's schema did not.
    #[error("ModelVariables: <{tag}> was not read by rust-fmi's FMI 3.0 schema")]
    Unread {
        /// The element.
        tag: String,
    },
    /// Variables rust-fmi's schema read and this reader did not see.
    #[error("ModelVariables: rust-fmi read variables this reader did not see")]
    Unseen,
    /// More values than shoal reads of one FMU.
    #[error(transparent)]
    TooManyValues(#[from] crate::array_size::TooManyValues),
}

/// The tag of every child of `<ModelVariables>` in order, with the parsed `<Enumeration>`s.
fn model_variable_tags(xml: &str) -> Result<Vec<(String, Option<Enum3>)>, Fmi3XmlError> {
    use quick_xml::events::Event;
    let mut r = quick_xml::Reader::from_str(xml);
    let (mut depth, mut in_mv, mut out) = (0usize, false, Vec::<(String, Option<Enum3>)>::new());
    loop {
        let ev = r.read_event()?;
        let (start, empty) = match &ev {
            Event::Start(s) => (Some(s), false),
            Event::Empty(s) => (Some(s), true),
            Event::End(_) => {
                depth -= 1;
                if in_mv && depth == 1 {
                    in_mv = false;
                }
                continue;
            }
            Event::Eof => return Ok(out),
            _ => continue,
        };
        let Some(s) = start else { continue };
        let tag = AsRef::<str>::as_ref(&s.name()).to_owned();
        let attr = |key: &str| -> Result<Option<String>, Fmi3XmlError> {
            for a in s.attributes() {
                let a = a?;
                if AsRef::<str>::as_ref(&a.key) == key {
                    let v = a.normalized_value(quick_xml::XmlVersion::Implicit1_0)?;
                    return Ok(Some(v.into_owned()));
                }
            }
            Ok(None)
        };
        if depth == 1 && tag == "ModelVariables" {
            in_mv = true;
        } else if in_mv && depth == 2 {
            let e = if tag == "Enumeration" {
                let bad = |attribute: &'static str, v: &str| Fmi3XmlError::Enumeration {
                    attribute,
                    value: v.to_owned(),
                };
                let name = attr("name")?.unwrap_or_default();
                let vr = attr("valueReference")?.unwrap_or_default();
                let parse_enum = |key: &str| -> Result<Option<String>, Fmi3XmlError> { attr(key) };
                Some(Enum3 {
                    vr: vr.parse().map_err(|_| bad("valueReference", &vr))?,
                    causality: parse_enum("causality")?
                        .map(|c| c.parse().map_err(|_| bad("causality", &c)))
                        .transpose()?,
                    variability: parse_enum("variability")?
                        .map(|c| c.parse().map_err(|_| bad("variability", &c)))
                        .transpose()?,
                    declared_type: attr("declaredType")?.unwrap_or_default(),
                    start: attr("start")?
                        .map(|s| {
                            s.split_whitespace()
                                .map(|x| x.parse().map_err(|_| bad("start", &s)))
                                .collect::<Result<Vec<i64>, _>>()
                        })
                        .transpose()?,
                    dims: Vec::new(),
                    name,
                })
            } else {
                None
            };
            out.push((tag, e));
        } else if in_mv
            && depth == 3
            && tag == "Dimension"
            && let Some((_, Some(e))) = out.last_mut()
        {
            let d = match (attr("start")?, attr("valueReference")?) {
                (Some(n), None) => {
                    Dimension::Fixed(n.parse().map_err(|_| Fmi3XmlError::Dimension {
                        variable: e.name.clone(),
                        attribute: "start",
                        value: n.clone(),
                    })?)
                }
                (None, Some(v)) => {
                    Dimension::Variable(v.parse().map_err(|_| Fmi3XmlError::Dimension {
                        variable: e.name.clone(),
                        attribute: "valueReference",
                        value: v.clone(),
                    })?)
                }
                _ => {
                    return Err(Fmi3XmlError::NoSize {
                        variable: e.name.clone(),
                    });
                }
            };
            e.dims.push(d);
        }
        if !empty {
            depth += 1;
        }
    }
}

impl View {
    /// The view of `md` (rust-fmi's reading of `xml`) and of the Enumerations in `xml`.
    pub fn read(xml: &str, md: &Fmi3ModelDescription) -> Result<View, Fmi3XmlError> {
        let tags = model_variable_tags(xml)?;
        let mut view = View {
            vars: Vec::new(),
            elems: Vec::new(),
            by_name: HashMap::new(),
            enum_items: HashMap::new(),
            unsupported: HashMap::new(),
            values: Values::default(),
        };
        for t in md.type_definitions.iter().flat_map(|t| &t.type_definitions) {
            if let fmi::fmi3::schema::TypeDefinition::Enumeration(e) = t {
                let items = e
                    .items
                    .iter()
                    .map(|i| {
                        i32::try_from(i.value)
                            .map(|v| (i.name.clone(), v))
                            .map_err(|_| Fmi3XmlError::ItemValue {
                                enumeration: e.name.clone(),
                                item: i.name.clone(),
                                value: i.value,
                            })
                    })
                    .collect::<Result<_, _>>()?;
                view.enum_items.insert(e.name.clone(), items);
            }
        }
        // Sizes of dimensions given by a constant or structural parameter: its start (the
        // master never changes structural parameters).
        let uint64_start = |vr: u32| {
            md.model_variables.variables.iter().find_map(|v| match v {
                Variable::UInt64(u) if u.value_reference == vr => start_at(u.start(), 0),
                _ => None,
            })
        };
        let mut rust_fmi_vars = md.model_variables.variables.iter();
        for (tag, e) in tags {
            if let Some(e) = e {
                let dims = view.dims(&e.name, &e.dims, &uint64_start)?;
                let kind = |k: usize| {
                    VariableKind::Enumeration(EnumerationVariable {
                        declared_type: e.declared_type.clone(),
                        start: start_at(e.start.as_deref(), k).and_then(|s| i32::try_from(s).ok()),
                        ..Default::default()
                    })
                };
                let c = e.causality.unwrap_or_default();
                let v = e.variability.unwrap_or(V3::Discrete);
                view.push(&e.name, e.vr, c, v, &dims, Ty::Int64, kind);
                continue;
            }
            let v = rust_fmi_vars
                .next()
                .ok_or_else(|| Fmi3XmlError::Unread { tag: tag.clone() })?;
            view.add(v, &uint64_start)?;
        }
        if rust_fmi_vars.next().is_some() {
            return Err(Fmi3XmlError::Unseen);
        }
        Ok(view)
    }

    /// The sizes of `name`'s dimensions, once its values are counted within the bound of
    /// [`crate::array_size`] (before any of them is allocated).
    fn dims(
        &mut self,
        name: &str,
        dims: &[Dimension],
        uint64_start: &dyn Fn(u32) -> Option<u64>,
    ) -> Result<Vec<usize>, Fmi3XmlError> {
        let axes = dims
            .iter()
            .map(|d| match d {
                Dimension::Fixed(n) => Ok(Axis::fixed(*n)),
                Dimension::Variable(vr) => uint64_start(*vr)
                    .map(|n| Axis::parameter(*vr, n))
                    .ok_or_else(|| Fmi3XmlError::NoParameter {
                        variable: name.to_owned(),
                        vr: *vr,
                    }),
            })
            .collect::<Result<Vec<_>, _>>()?;
        self.values.add(name, &axes)?;
        // (Each size is within the product, which is within usize.)
        Ok(axes.iter().map(|a| a.size as usize).collect())
    }

    fn add(
        &mut self,
        v: &Variable,
        uint64_start: &dyn Fn(u32) -> Option<u64>,
    ) -> Result<(), Fmi3XmlError> {
        macro_rules! push {
            ($x:expr, $ty:expr, |$k:ident, $start:ident| $kind:expr) => {{
                let x = $x;
                let dims = self.dims(x.name(), x.dimensions(), uint64_start)?;
                let $start = x.start();
                self.push(
                    x.name(),
                    x.value_reference(),
                    x.causality(),
                    x.variability(),
                    &dims,
                    $ty,
                    |$k| $kind,
                );
            }};
        }
        match v {
            Variable::Float64(x) => {
                push!(x, Ty::Float64, |k, s| VariableKind::Real(RealVariable {
                    declared_type: x.declared_type().map(str::to_owned),
                    start: start_at(s, k),
                    min: x.min,
                    max: x.max,
                    ..Default::default()
                }))
            }
            Variable::Int32(x) => push!(x, Ty::Int32, |k, s| VariableKind::Integer(
                IntegerVariable {
                    declared_type: x.declared_type().map(str::to_owned),
                    start: start_at(s, k),
                    min: x.min,
                    max: x.max,
                    ..Default::default()
                }
            )),
            Variable::Boolean(x) => push!(x, Ty::Boolean, |k, s| VariableKind::Boolean(
                BooleanVariable {
                    declared_type: x.declared_type().map(str::to_owned),
                    start: start_at(s, k),
                }
            )),
            Variable::String(x) => {
                push!(x, Ty::String, |k, s| VariableKind::String(StringVariable {
                    declared_type: x.declared_type().map(str::to_owned),
                    start: s.and_then(|s| start_at(
                        Some(&s.iter().map(|v| v.value.clone()).collect::<Vec<_>>()[..]),
                        k
                    )),
                }))
            }
            other => {
                let a = other_abstract(other);
                let why = if a.causality() == C3::StructuralParameter {
                    "is a structuralParameter (the master does not enter Configuration Mode)".into()
                } else {
                    format!("is of FMI 3.0 type {:?}", a.data_type()).replace("Fmi", "")
                };
                self.unsupported.insert(a.name().to_owned(), why);
            }
        }
        Ok(())
    }

    #[allow(clippy::too_many_arguments)]
    fn push(
        &mut self,
        name: &str,
        vr: u32,
        c: C3,
        v: V3,
        dims: &[usize],
        ty: Ty,
        kind: impl Fn(usize) -> VariableKind,
    ) {
        let Some(causality) = causality(c) else {
            self.unsupported.insert(
                name.to_owned(),
                "is a structuralParameter (the master does not enter Configuration Mode)".into(),
            );
            return;
        };
        let len: usize = dims.iter().product();
        let first = self.vars.len();
        for k in 0..len {
            let scalar = if dims.is_empty() {
                name.to_owned()
            } else {
                format!("{name}[{}]", index_list(dims, k))
            };
            self.by_name.insert(scalar.clone(), self.vars.len());
            self.elems.push(Elem {
                vr,
                offset: k,
                len,
                first,
                ty,
            });
            self.vars.push(ScalarVariable {
                name: scalar,
                value_reference: u32::try_from(self.vars.len()).unwrap_or(u32::MAX),
                description: None,
                causality: Some(causality),
                variability: Some(variability(v)),
                initial: None,
                can_handle_multiple_set_per_time_instant: None,
                annotations: None,
                kind: kind(k),
            });
        }
    }

    /// View index of a scalar by its FMI 3.0 name (`x`, `agent.x[3,2]`) or FMI 2.0 name
    /// (`agent[3].x[2]`).
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.by_name
            .get(name)
            .or_else(|| self.by_name.get(&canonical(name)?))
            .copied()
    }

    /// Why `name` (or the array it is an element of) is not in the view, if it is a variable.
    pub fn why_not(&self, name: &str) -> Option<String> {
        let base: String = {
            let mut s = String::new();
            let mut depth = 0;
            for ch in name.chars() {
                match ch {
                    '[' => depth += 1,
                    ']' => depth -= 1,
                    _ if depth == 0 => s.push(ch),
                    _ => {}
                }
            }
            s
        };
        self.unsupported
            .get(name)
            .or_else(|| self.unsupported.get(&base))
            .cloned()
    }
}

fn other_abstract(v: &Variable) -> &dyn AbstractVariableTrait {
    match v {
        Variable::Int8(x) => x,
        Variable::UInt8(x) => x,
        Variable::Int16(x) => x,
        Variable::UInt16(x) => x,
        Variable::Int32(x) => x,
        Variable::UInt32(x) => x,
        Variable::Int64(x) => x,
        Variable::UInt64(x) => x,
        Variable::Float32(x) => x,
        Variable::Float64(x) => x,
        Variable::Boolean(x) => x,
        Variable::String(x) => x,
        Variable::Binary(x) => x,
        Variable::Clock(x) => x,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const XML: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="m" instantiationToken="{x}">
<CoSimulation modelIdentifier="m"/>
<TypeDefinitions><EnumerationType name="Kind"><Item name="a" value="1"/><Item name="b" value="2"/></EnumerationType></TypeDefinitions>
<ModelVariables>
<Float64 name="time" valueReference="99" causality="independent" variability="continuous"/>
<Float64 name="agent.x" valueReference="0" causality="input" start="1 2 3 4 5 6"><Dimension start="2"/><Dimension start="3"/></Float64>
<Enumeration name="kind" valueReference="50" causality="parameter" variability="fixed" declaredType="Kind" start="2"/>
<Float32 name="f" valueReference="60" causality="output"/>
<UInt64 name="n" valueReference="70" causality="structuralParameter" variability="fixed" start="2"/>
<Float64 name="agent.F" valueReference="6" causality="output"><Dimension valueReference="70"/></Float64>
</ModelVariables>
<ModelStructure><Output valueReference="6"/><Output valueReference="60"/></ModelStructure>
</fmiModelDescription>"#;

    fn view() -> View {
        let md =
            <Fmi3ModelDescription as fmi::schema::traits::FmiModelDescription>::deserialize(XML)
                .unwrap();
        View::read(XML, &md).unwrap()
    }

    #[test]
    fn arrays_become_row_major_scalars_under_both_names() {
        let v = view();
        let names: Vec<&str> = v.vars.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "time",
                "agent.x[1,1]",
                "agent.x[1,2]",
                "agent.x[1,3]",
                "agent.x[2,1]",
                "agent.x[2,2]",
                "agent.x[2,3]",
                "kind",
                "agent.F[1]",
                "agent.F[2]"
            ]
        );
        // The FMI 2.0 name of element (2, 1) of agent.x: offset 3 of the array vr 0.
        let i = v.index_of("agent[2].x[1]").unwrap();
        assert_eq!(i, v.index_of("agent.x[2,1]").unwrap());
        assert_eq!(
            (v.elems[i].vr, v.elems[i].offset, v.elems[i].len),
            (0, 3, 6)
        );
        assert!(matches!(&v.vars[i].kind, VariableKind::Real(r) if r.start == Some(4.0)));
        // agent.F's size comes from the structural parameter n's start.
        let f = v.index_of("agent[2].F").unwrap();
        assert_eq!(
            (v.elems[f].vr, v.elems[f].offset, v.elems[f].first),
            (6, 1, 8)
        );
        assert_eq!(v.index_of("agent[3].F"), None);
        assert_eq!(v.index_of("agent[0].F"), None);
    }

    #[test]
    fn enumerations_are_read_beside_rust_fmi() {
        let v = view();
        let k = v.index_of("kind").unwrap();
        assert_eq!(v.elems[k].ty, Ty::Int64);
        assert!(
            matches!(&v.vars[k].kind, VariableKind::Enumeration(e) if e.declared_type == "Kind" && e.start == Some(2))
        );
        assert_eq!(
            v.enum_items["Kind"],
            [("a".to_owned(), 1), ("b".to_owned(), 2)]
        );
    }

    #[test]
    fn other_types_are_named_with_their_type() {
        let v = view();
        assert_eq!(v.index_of("f"), None);
        assert_eq!(v.why_not("f").unwrap(), "is of FMI 3.0 type Float32");
        assert!(v.why_not("n").unwrap().contains("structuralParameter"));
        assert_eq!(v.why_not("agent.x[1,1]"), None);
    }
}
