//! The declarative variable table of a model.
//!
//! A model declares its variables once, as blocks (a scalar, or an array such as
//! `agent[i].x[k]` of shape `[N, 3]`). From that one table come the modelDescription.xml
//! ([`crate::describe`]), the value-reference dispatch of the runtime ([`crate::instance`]) and
//! the HTML documentation ([`crate::docs`]), so the XML and the binary cannot disagree.
//!
//! Value references are assigned in declaration order, one per scalar, across all types; a
//! variable's value reference is therefore its 0-based position in `ModelVariables`, which keeps
//! them unique across types (some importers assume that) and makes `ModelStructure` indices
//! `vr + 1`.

use std::marker::PhantomData;

use model_description::{Causality, Initial, Variability};
use serde::{Deserialize, Serialize};

/// The storage of every variable's current value, laid out by the table.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Values {
    /// Real variables (slots in declaration order).
    pub real: Vec<f64>,
    /// Integer and Enumeration variables.
    pub integer: Vec<i32>,
    /// Boolean variables.
    pub boolean: Vec<bool>,
    /// String variables.
    pub string: Vec<String>,
}

/// A type a variable can have; Enumerations are stored as `i32`, as FMI 2.0 transports them.
pub trait Scalar: Clone + PartialEq + std::fmt::Debug + Send + Sync + 'static {
    /// The storage vector of this type.
    fn storage(v: &Values) -> &Vec<Self>;
    /// The storage vector of this type, mutably.
    fn storage_mut(v: &mut Values) -> &mut Vec<Self>;
}

macro_rules! scalar {
    ($t:ty, $field:ident) => {
        impl Scalar for $t {
            fn storage(v: &Values) -> &Vec<Self> {
                &v.$field
            }
            fn storage_mut(v: &mut Values) -> &mut Vec<Self> {
                &mut v.$field
            }
        }
    };
}
scalar!(f64, real);
scalar!(i32, integer);
scalar!(bool, boolean);
scalar!(String, string);

/// A model's handle on a declared block: a range of slots in [`Values`].
#[derive(Debug, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Var<T> {
    block: usize,
    slot: usize,
    len: usize,
    #[serde(skip)]
    _type: PhantomData<fn() -> T>,
}

impl<T> Clone for Var<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for Var<T> {}

impl<T> Var<T> {
    /// The block's index in [`Table::blocks`].
    pub fn block(&self) -> usize {
        self.block
    }
}

impl<T: Scalar> Var<T> {
    /// All values of the block, in row-major order of its shape.
    pub fn of<'v>(&self, values: &'v Values) -> &'v [T] {
        &T::storage(values)[self.slot..self.slot + self.len]
    }

    /// All values of the block, mutably.
    pub fn of_mut<'v>(&self, values: &'v mut Values) -> &'v mut [T] {
        &mut T::storage_mut(values)[self.slot..self.slot + self.len]
    }

    /// The value of a scalar block (the first element of an array block).
    pub fn get(&self, values: &Values) -> T {
        self.of(values)[0].clone()
    }

    /// Sets a scalar block (the first element of an array block).
    pub fn set(&self, values: &mut Values, value: T) {
        self.of_mut(values)[0] = value;
    }

    /// Number of scalars in the block.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the block has no element.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// The base type of a block, with its type-specific attributes.
#[derive(Debug, Clone, PartialEq)]
pub enum Kind {
    /// A Real block.
    Real {
        /// SI unit (see [`crate::units`]).
        unit: Option<&'static str>,
        /// Smallest admissible value.
        min: Option<f64>,
        /// Largest admissible value.
        max: Option<f64>,
        /// Nominal value (scaling hint).
        nominal: Option<f64>,
        /// Start value(s): one for all elements, or one per element.
        start: Option<Vec<f64>>,
    },
    /// An Integer block.
    Integer {
        /// Smallest admissible value.
        min: Option<i32>,
        /// Largest admissible value.
        max: Option<i32>,
        /// Start value(s): one for all elements, or one per element.
        start: Option<Vec<i32>>,
    },
    /// A Boolean block.
    Boolean {
        /// Start value(s): one for all elements, or one per element.
        start: Option<Vec<bool>>,
    },
    /// A String block.
    String {
        /// Start value(s): one for all elements, or one per element.
        start: Option<Vec<String>>,
    },
    /// An Enumeration block.
    Enumeration {
        /// Index into [`Table::enumerations`].
        enumeration: usize,
        /// Start item number(s): one for all elements, or one per element.
        start: Option<Vec<i32>>,
    },
}

/// Which storage vector a kind lives in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Storage {
    /// [`Values::real`].
    Real,
    /// [`Values::integer`] (Integers and Enumerations).
    Integer,
    /// [`Values::boolean`].
    Boolean,
    /// [`Values::string`].
    String,
}

impl Kind {
    /// The storage vector of this kind.
    pub fn storage(&self) -> Storage {
        match self {
            Kind::Real { .. } => Storage::Real,
            Kind::Integer { .. } | Kind::Enumeration { .. } => Storage::Integer,
            Kind::Boolean { .. } => Storage::Boolean,
            Kind::String { .. } => Storage::String,
        }
    }

    /// The FMI type name, as in the XML element.
    pub fn type_name(&self) -> &'static str {
        match self {
            Kind::Real { .. } => "Real",
            Kind::Integer { .. } => "Integer",
            Kind::Boolean { .. } => "Boolean",
            Kind::String { .. } => "String",
            Kind::Enumeration { .. } => "Enumeration",
        }
    }

    fn start_len(&self) -> Option<usize> {
        match self {
            Kind::Real { start, .. } => start.as_ref().map(Vec::len),
            Kind::Integer { start, .. } | Kind::Enumeration { start, .. } => {
                start.as_ref().map(Vec::len)
            }
            Kind::Boolean { start } => start.as_ref().map(Vec::len),
            Kind::String { start } => start.as_ref().map(Vec::len),
        }
    }
}

pub use crate::dependencies::{Dependencies, Initial as InitialDependencies, On};

/// One declared block of variables.
#[derive(Debug, Clone, PartialEq)]
pub struct Block {
    /// The name with one `{}` per axis, replaced by 1-based indices: `agent[{}].x[{}]`.
    pub pattern: String,
    /// Length of each axis (empty: a scalar).
    pub shape: Vec<usize>,
    /// FMI causality.
    pub causality: Causality,
    /// FMI variability.
    pub variability: Variability,
    /// FMI `initial`, where the causality allows one.
    pub initial: Option<Initial>,
    /// The description of every element.
    pub description: String,
    /// Base type and its attributes.
    pub kind: Kind,
    /// What each element depends on (outputs; see [`crate::dependencies`]).
    pub dependencies: Dependencies,
    /// Value reference of the first element.
    pub first_vr: u32,
    /// Slot of the first element in its storage vector.
    pub slot: usize,
    /// A Real output that may legitimately be +-infinite (a minimum over no pairs): the runtime
    /// refuses every other non-finite output as an overflow.
    pub may_be_infinite: bool,
    /// The group the block is repeated over ([`Decl::repeated`]): its first axis is the
    /// group's members, which are independent of each other.
    pub group: Option<String>,
}

impl Block {
    /// Number of scalars.
    pub fn len(&self) -> usize {
        self.shape.iter().product()
    }

    /// Whether the block has no element (an axis of length 0).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The name of element `j` (row-major).
    pub fn name(&self, j: usize) -> String {
        let mut indices = vec![0usize; self.shape.len()];
        let mut rest = j;
        for (axis, n) in self.shape.iter().enumerate().rev() {
            indices[axis] = rest % n + 1;
            rest /= n;
        }
        let mut out = String::with_capacity(self.pattern.len() + 8);
        let mut parts = self.pattern.split("{}");
        out.push_str(parts.next().unwrap_or_default());
        for (i, part) in parts.enumerate() {
            out.push_str(&indices[i].to_string());
            out.push_str(part);
        }
        out
    }

    /// The first-axis index (0-based) of element `j`; 0 for scalars.
    pub fn row(&self, j: usize) -> usize {
        let inner: usize = self.shape.iter().skip(1).product();
        if self.shape.is_empty() { 0 } else { j / inner }
    }

    /// The elements whose first-axis index is `row` (the scalar's one element for row 0): in
    /// row-major order they are contiguous, so dependencies are listed without scanning the
    /// whole block for every output (which made an export quadratic in the number of agents).
    pub fn row_elements(&self, row: usize) -> std::ops::Range<usize> {
        let inner: usize = self.shape.iter().skip(1).product();
        let len = self.len();
        (row * inner).min(len)..((row + 1) * inner).min(len)
    }

    /// A short human-readable text of the element's start value, for docs and logs.
    pub fn start_text(&self, j: usize, table: &Table) -> Option<String> {
        fn pick<T: Clone>(v: &Option<Vec<T>>, j: usize) -> Option<T> {
            v.as_ref().map(|s| {
                if s.len() == 1 {
                    s[0].clone()
                } else {
                    s[j].clone()
                }
            })
        }
        match &self.kind {
            Kind::Real { start, .. } => pick(start, j).map(|x| x.to_string()),
            Kind::Integer { start, .. } => pick(start, j).map(|x| x.to_string()),
            Kind::Boolean { start } => pick(start, j).map(|x| x.to_string()),
            Kind::String { start } => pick(start, j),
            Kind::Enumeration { enumeration, start } => pick(start, j).map(|x| {
                table.enumerations[*enumeration]
                    .item_name(x)
                    .map_or(x.to_string(), str::to_owned)
            }),
        }
    }
}

/// An enumeration type (`TypeDefinitions/SimpleType/Enumeration`), items numbered from 1.
#[derive(Debug, Clone, PartialEq)]
pub struct Enumeration {
    /// `SimpleType/@name`.
    pub name: &'static str,
    /// `SimpleType/@description`.
    pub description: &'static str,
    /// (name, description) of items 1, 2, ...
    pub items: Vec<(&'static str, &'static str)>,
}

impl Enumeration {
    /// The item name of a value.
    pub fn item_name(&self, value: i32) -> Option<&'static str> {
        let i = usize::try_from(value).ok()?.checked_sub(1)?;
        self.items.get(i).map(|(name, _)| *name)
    }

    /// The value of an item name.
    pub fn value_of(&self, name: &str) -> Option<i32> {
        self.items
            .iter()
            .position(|(n, _)| *n == name)
            .map(|i| i as i32 + 1)
    }
}

impl Enumeration {
    fn of<E: Item>() -> Self {
        Enumeration {
            name: E::TYPE_NAME,
            description: E::DESCRIPTION,
            items: E::ITEMS.to_vec(),
        }
    }
}

/// A Rust enum that is an FMI enumeration type: its items, numbered from 1, with their names
/// and descriptions spelled once (by [`crate::enumeration!`] or [`crate::items!`]).
pub trait Item: Copy + PartialEq + std::fmt::Debug + Send + Sync + 'static {
    /// `SimpleType/@name`.
    const TYPE_NAME: &'static str;
    /// `SimpleType/@description`.
    const DESCRIPTION: &'static str;
    /// (name, description) of items 1, 2, ...
    const ITEMS: &'static [(&'static str, &'static str)];
    /// The variant of item number `value`, if there is one.
    fn from_item(value: i32) -> Option<Self>;
    /// The item number (from 1) of this variant.
    fn item(self) -> i32;
    /// The item name of this variant.
    fn name(self) -> &'static str {
        Self::ITEMS[usize::try_from(self.item() - 1).expect("items are numbered from 1")].0
    }
    /// The variant whose item name is `name`, if there is one.
    fn from_name(name: &str) -> Option<Self> {
        let i = Self::ITEMS.iter().position(|(n, _)| *n == name)?;
        Self::from_item(i32::try_from(i + 1).ok()?)
    }
}

/// The value type of an enumeration variable of type `E`: stored as its `i32` item number, as FMI
/// 2.0 transports it, read and written as `E`.
#[derive(Debug)]
pub struct Enum<E>(PhantomData<fn() -> E>);

impl<E: Item> Var<Enum<E>> {
    /// The item of a scalar enumeration variable.
    pub fn get(&self, values: &Values) -> E {
        let value = values.integer[self.slot];
        // The runtime admits only items (fmi2SetInteger, start values and stored states are
        // checked against the table), so the fallback is never taken.
        E::from_item(value)
            .or_else(|| E::from_item(1))
            .expect("an enumeration has at least one item")
    }
}

/// The whole table: blocks in declaration order, enumeration types, and how many slots each
/// storage vector needs.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Table {
    /// The declared blocks, in declaration (= value reference) order.
    pub blocks: Vec<Block>,
    /// The enumeration types, in order of first use.
    pub enumerations: Vec<Enumeration>,
    counts: [usize; 4],
    next_vr: u32,
    /// The block of every value reference: a get or set of many values looks each up.
    block_of: Vec<u32>,
}

/// A block being declared: `table.add(Decl::real("d").parameter().unit("m").start(7.0).doc("..."))`.
#[derive(Debug, Clone)]
#[must_use = "a declaration does nothing until passed to Table::add"]
pub struct Decl<T> {
    block: Block,
    /// The enumeration type of an enumeration block, registered by [`Table::add`].
    enumeration: Option<Enumeration>,
    _type: PhantomData<fn() -> T>,
}

impl<T> Decl<T> {
    fn new(pattern: &str, kind: Kind) -> Self {
        Decl {
            block: Block {
                pattern: pattern.to_owned(),
                shape: Vec::new(),
                causality: Causality::Local,
                variability: Variability::Continuous,
                initial: None,
                description: String::new(),
                kind,
                dependencies: Dependencies::default(),
                first_vr: 0,
                slot: 0,
                may_be_infinite: false,
                group: None,
            },
            enumeration: None,
            _type: PhantomData,
        }
    }

    /// The shape of an array block; the pattern must have one `{}` per axis.
    pub fn shape(mut self, shape: &[usize]) -> Self {
        self.block.shape = shape.to_vec();
        self
    }

    /// One copy of this block per member of a group of `n` (`Some(("vehicle", n))`): the
    /// pattern `x[{}]` becomes `vehicle[{}].x[{}]`, the shape gains a leading axis of `n`, and
    /// per-element start values repeat for every member. `None` leaves the block as it is, so
    /// one declaration serves a model of one member and a model of many (auv.fmu and
    /// swarm.fmu). Call it after the start values.
    ///
    /// The members are independent: an output of member i that depends on "every parameter"
    /// (the default) depends on member i's repeated parameters and on the parameters that are
    /// not repeated, not on the other members'.
    pub fn repeated(mut self, group: Option<(&str, usize)>) -> Self {
        let Some((name, n)) = group else {
            return self;
        };
        self.block.group = Some(name.to_owned());
        self.block.pattern = format!("{name}[{{}}].{}", self.block.pattern);
        self.block.shape.insert(0, n);
        fn repeat<V: Clone>(start: &mut Option<Vec<V>>, n: usize) {
            if let Some(v) = start
                && v.len() > 1
            {
                *v = std::iter::repeat_n(v.iter().cloned(), n)
                    .flatten()
                    .collect();
            }
        }
        match &mut self.block.kind {
            Kind::Real { start, .. } => repeat(start, n),
            Kind::Integer { start, .. } | Kind::Enumeration { start, .. } => repeat(start, n),
            Kind::Boolean { start } => repeat(start, n),
            Kind::String { start } => repeat(start, n),
        }
        self
    }

    /// A parameter fixed at initialisation.
    pub fn parameter(mut self) -> Self {
        self.block.causality = Causality::Parameter;
        self.block.variability = Variability::Fixed;
        self.block.initial = Some(Initial::Exact);
        self
    }

    /// A parameter that may also change between communication steps.
    pub fn tunable(mut self) -> Self {
        self.block.causality = Causality::Parameter;
        self.block.variability = Variability::Tunable;
        self.block.initial = Some(Initial::Exact);
        self
    }

    /// An input, held constant over a communication step.
    pub fn input(mut self) -> Self {
        self.block.causality = Causality::Input;
        self.block.initial = None;
        if !matches!(self.block.kind, Kind::Real { .. }) {
            self.block.variability = Variability::Discrete;
        }
        self
    }

    /// An output computed by the model (`initial="calculated"`).
    pub fn output(mut self) -> Self {
        self.block.causality = Causality::Output;
        self.block.initial = Some(Initial::Calculated);
        if !matches!(self.block.kind, Kind::Real { .. }) {
            self.block.variability = Variability::Discrete;
        }
        self
    }

    /// A piecewise-constant output (changes only at communication points).
    pub fn discrete(mut self) -> Self {
        self.block.variability = Variability::Discrete;
        self
    }

    /// The output depends, row by row, on these input blocks (direct feed-through).
    pub fn depends_on_row<U>(mut self, inputs: &[Var<U>]) -> Self {
        let on = inputs.iter().map(|v| On::Row(v.block));
        self.block.dependencies.step.extend(on);
        self
    }

    /// Every element of the output depends on every element of these input blocks (direct
    /// feed-through, e.g. a sum over the agents).
    pub fn depends_on<U>(mut self, inputs: &[Var<U>]) -> Self {
        let on = inputs.iter().map(|v| On::All(v.block));
        self.block.dependencies.step.extend(on);
        self
    }

    /// The description of every element of the block.
    pub fn doc(mut self, description: &str) -> Self {
        self.block.description = description.to_owned();
        self
    }
}

impl Decl<f64> {
    /// A Real block named `pattern` (continuous local until a causality is given).
    pub fn real(pattern: &str) -> Self {
        Decl::new(
            pattern,
            Kind::Real {
                unit: None,
                min: None,
                max: None,
                nominal: None,
                start: None,
            },
        )
    }

    /// An output whose infinite value means something (e.g. "no pair"), not an overflow.
    pub fn may_be_infinite(mut self) -> Self {
        self.block.may_be_infinite = true;
        self
    }

    /// The SI unit (see [`crate::units`]).
    pub fn unit(mut self, u: &'static str) -> Self {
        if let Kind::Real { unit, .. } = &mut self.block.kind {
            *unit = Some(u);
        }
        self
    }

    /// The smallest admissible value, refused below by `fmi2SetReal`.
    pub fn min(mut self, value: f64) -> Self {
        if let Kind::Real { min, .. } = &mut self.block.kind {
            *min = Some(value);
        }
        self
    }

    /// The largest admissible value, refused above by `fmi2SetReal`.
    pub fn max(mut self, value: f64) -> Self {
        if let Kind::Real { max, .. } = &mut self.block.kind {
            *max = Some(value);
        }
        self
    }

    /// The nominal value (a scaling hint for importers).
    pub fn nominal(mut self, value: f64) -> Self {
        if let Kind::Real { nominal, .. } = &mut self.block.kind {
            *nominal = Some(value);
        }
        self
    }

    /// One start value for every element.
    pub fn start(self, value: f64) -> Self {
        self.starts(vec![value])
    }

    /// One start value per element, row-major.
    pub fn starts(mut self, values: Vec<f64>) -> Self {
        if let Kind::Real { start, .. } = &mut self.block.kind {
            *start = Some(values);
        }
        self
    }
}

impl Decl<i32> {
    /// An Integer block named `pattern`.
    pub fn integer(pattern: &str) -> Self {
        Decl::new(
            pattern,
            Kind::Integer {
                min: None,
                max: None,
                start: None,
            },
        )
        .discrete()
    }

    /// The admissible range `lo..=hi`.
    pub fn range(mut self, lo: i32, hi: i32) -> Self {
        if let Kind::Integer { min, max, .. } = &mut self.block.kind {
            *min = Some(lo);
            *max = Some(hi);
        }
        self
    }

    /// The start value of every element.
    pub fn start(mut self, value: i32) -> Self {
        if let Kind::Integer { start, .. } = &mut self.block.kind {
            *start = Some(vec![value]);
        }
        self
    }
}

impl<E: Item> Decl<Enum<E>> {
    /// An enumeration block of the type `E` describes (see [`crate::enumeration!`]).
    pub fn enumeration(pattern: &str) -> Self {
        let mut decl = Decl::new(
            pattern,
            Kind::Enumeration {
                // Set by Table::add, which numbers the enumeration types in order of first use.
                enumeration: usize::MAX,
                start: None,
            },
        )
        .discrete();
        decl.enumeration = Some(Enumeration::of::<E>());
        decl
    }

    /// The start item of every element.
    pub fn start(mut self, value: E) -> Self {
        if let Kind::Enumeration { start, .. } = &mut self.block.kind {
            *start = Some(vec![value.item()]);
        }
        self
    }
}

impl Decl<bool> {
    /// A Boolean block named `pattern`.
    pub fn boolean(pattern: &str) -> Self {
        Decl::new(pattern, Kind::Boolean { start: None }).discrete()
    }

    /// The start value of every element.
    pub fn start(mut self, value: bool) -> Self {
        self.block.kind = Kind::Boolean {
            start: Some(vec![value]),
        };
        self
    }
}

impl Decl<String> {
    /// A String block named `pattern`.
    pub fn string(pattern: &str) -> Self {
        Decl::new(pattern, Kind::String { start: None }).discrete()
    }

    /// The start value of every element.
    pub fn start(mut self, value: &str) -> Self {
        self.block.kind = Kind::String {
            start: Some(vec![value.to_owned()]),
        };
        self
    }
}

fn storage_index(s: Storage) -> usize {
    match s {
        Storage::Real => 0,
        Storage::Integer => 1,
        Storage::Boolean => 2,
        Storage::String => 3,
    }
}

impl Table {
    /// An empty table.
    pub fn new() -> Self {
        Self::default()
    }

    /// Declares a block and returns the model's handle on it.
    ///
    /// # Panics
    /// On a declaration that contradicts itself (pattern without one `{}` per axis, or a start
    /// list of the wrong length): these are programming errors of the model, caught by its tests.
    pub fn add<T>(&mut self, decl: Decl<T>) -> Var<T> {
        let mut block = decl.block;
        if let (Some(e), Kind::Enumeration { enumeration, .. }) =
            (decl.enumeration, &mut block.kind)
        {
            *enumeration = match self
                .enumerations
                .iter()
                .position(|have| have.name == e.name)
            {
                Some(i) => i,
                None => {
                    self.enumerations.push(e);
                    self.enumerations.len() - 1
                }
            };
        }
        let placeholders = block.pattern.matches("{}").count();
        assert_eq!(
            placeholders,
            block.shape.len(),
            "variable pattern {:?} needs one {{}} per axis of shape {:?}",
            block.pattern,
            block.shape
        );
        let len = block.len();
        if let Some(n) = block.kind.start_len() {
            assert!(
                n == 1 || n == len,
                "variable {:?}: {n} start values for {len} elements",
                block.pattern
            );
        }
        let s = storage_index(block.kind.storage());
        block.slot = self.counts[s];
        block.first_vr = self.next_vr;
        self.counts[s] += len;
        self.next_vr += u32::try_from(len).expect("fewer than 2^32 variables");
        let slot = block.slot;
        let index = u32::try_from(self.blocks.len()).expect("fewer than 2^32 blocks");
        self.block_of.extend(std::iter::repeat_n(index, len));
        self.blocks.push(block);
        Var {
            block: self.blocks.len() - 1,
            slot,
            len,
            _type: PhantomData,
        }
    }

    /// Number of scalar variables (= number of value references).
    pub fn variable_count(&self) -> u32 {
        self.next_vr
    }

    /// The index of the block holding value reference `vr`, and the element index inside it.
    pub fn lookup(&self, vr: u32) -> Option<(usize, usize)> {
        let i = *self.block_of.get(usize::try_from(vr).ok()?)? as usize;
        Some((i, (vr - self.blocks[i].first_vr) as usize))
    }

    /// Every value at its start (0, false, "" or the first item where no start is declared).
    pub fn start_values(&self) -> Values {
        let mut v = Values {
            real: vec![0.0; self.counts[0]],
            integer: vec![0; self.counts[1]],
            boolean: vec![false; self.counts[2]],
            string: vec![String::new(); self.counts[3]],
        };
        fn fill<T: Clone>(dst: &mut [T], start: &Option<Vec<T>>) {
            if let Some(s) = start {
                if s.len() == 1 {
                    dst.fill(s[0].clone());
                } else {
                    dst.clone_from_slice(s);
                }
            }
        }
        for b in &self.blocks {
            let r = b.slot..b.slot + b.len();
            match &b.kind {
                Kind::Real { start, .. } => fill(&mut v.real[r], start),
                Kind::Integer { start, .. } => fill(&mut v.integer[r], start),
                Kind::Enumeration { start, .. } => {
                    v.integer[r.clone()].fill(1);
                    fill(&mut v.integer[r], start)
                }
                Kind::Boolean { start } => fill(&mut v.boolean[r], start),
                Kind::String { start } => fill(&mut v.string[r], start),
            }
        }
        v
    }

    /// Replaces the start value of one element, named as in the XML (`quadratic.centre[2]`),
    /// by a JSON value of its type (an enumeration also takes an item name). This is how an
    /// export sets parameter defaults; the binary applies the same overrides at instantiation.
    pub fn override_start(
        &mut self,
        name: &str,
        value: &serde_json::Value,
    ) -> Result<(), TableError> {
        let found = self.blocks.iter().enumerate().find_map(|(b, block)| {
            (0..block.len())
                .find(|&j| block.name(j) == name)
                .map(|j| (b, j))
        });
        let Some((b, j)) = found else {
            return Err(TableError::NoVariable { name: name.into() });
        };
        let enumerations = &self.enumerations;
        let block = &mut self.blocks[b];
        let len = block.len();
        if !matches!(block.causality, Causality::Parameter | Causality::Input) {
            return Err(TableError::NoStart {
                name: name.into(),
                causality: block.causality,
            });
        }
        fn put<T: Clone>(start: &mut Option<Vec<T>>, len: usize, j: usize, v: T) {
            let mut all = match start.take() {
                Some(s) if s.len() == len => s,
                Some(s) => vec![s[0].clone(); len],
                None => vec![v.clone(); len],
            };
            all[j] = v;
            *start = Some(all);
        }
        let bad = |what: &str| TableError::NotA {
            name: name.into(),
            value: value.clone(),
            what: what.into(),
        };
        match &mut block.kind {
            Kind::Real {
                start,
                min,
                max,
                unit,
                ..
            } => {
                let v = value
                    .as_f64()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| bad("a finite number"))?;
                check_range(v, *min, *max, *unit).map_err(|source| TableError::Start {
                    name: name.into(),
                    source,
                })?;
                put(start, len, j, v);
            }
            Kind::Integer { start, .. } => {
                let v = value
                    .as_i64()
                    .and_then(|v| i32::try_from(v).ok())
                    .ok_or_else(|| bad("an integer"))?;
                put(start, len, j, v);
            }
            Kind::Enumeration { enumeration, start } => {
                let e = &enumerations[*enumeration];
                let v = match value {
                    serde_json::Value::String(item) => e.value_of(item),
                    other => other
                        .as_i64()
                        .and_then(|v| i32::try_from(v).ok())
                        .filter(|&v| e.item_name(v).is_some()),
                };
                let items: Vec<&str> = e.items.iter().map(|i| i.0).collect();
                let v = v.ok_or_else(|| bad(&format!("one of {}", items.join(", "))))?;
                put(start, len, j, v);
            }
            Kind::Boolean { start } => {
                let v = value.as_bool().ok_or_else(|| bad("true or false"))?;
                put(start, len, j, v);
            }
            Kind::String { start } => {
                let v = value.as_str().ok_or_else(|| bad("a string"))?;
                put(start, len, j, v.to_owned());
            }
        }
        Ok(())
    }

    /// A stable fingerprint of the interface (names, types, causalities, shapes), for the GUID.
    pub fn fingerprint(&self) -> String {
        let mut s = String::new();
        for b in &self.blocks {
            s.push_str(&format!(
                "{}|{:?}|{}|{}|{}|{:?};",
                b.pattern,
                b.shape,
                b.kind.type_name(),
                b.causality,
                b.variability,
                b.kind
            ));
        }
        for e in &self.enumerations {
            s.push_str(&format!("{}:{:?};", e.name, e.items));
        }
        s
    }
}

/// Something a model declares into its [`Table`]: a [`Decl`] (one block), or a group of blocks
/// such as a parameter record (see [`crate::parameters!`]). [`crate::variables!`] calls it for
/// every field.
pub trait Declaration {
    /// The model's handle on what was declared.
    type Handle;
    /// Declares into `table` and returns the handle.
    fn declare_in(self, table: &mut Table) -> Self::Handle;
}

impl<T> Declaration for Decl<T> {
    type Handle = Var<T>;
    fn declare_in(self, table: &mut Table) -> Var<T> {
        table.add(self)
    }
}

/// The value checks of `fmi2SetReal`: finite, within min/max.
pub fn check_real(block: &Block, _: &Table, value: &f64) -> Result<(), ValueError> {
    if !value.is_finite() {
        return Err(ValueError::NotFinite { value: *value });
    }
    match &block.kind {
        Kind::Real { min, max, unit, .. } => check_range(*value, *min, *max, *unit),
        _ => Ok(()),
    }
}

/// A Real value against its declared min and max, the message in its unit: the one check of
/// `fmi2SetReal`, deserialised states and the start values an export sets.
pub fn check_range(
    value: f64,
    min: Option<f64>,
    max: Option<f64>,
    unit: Option<&str>,
) -> Result<(), ValueError> {
    // The unit is copied only on failure: this runs for every value set (hundreds per step).
    let unit = || unit.map(str::to_owned);
    if let Some(min) = min
        && value < min
    {
        return Err(ValueError::Below {
            value,
            min,
            unit: unit(),
        });
    }
    if let Some(max) = max
        && value > max
    {
        return Err(ValueError::Above {
            value,
            max,
            unit: unit(),
        });
    }
    Ok(())
}

/// The value checks of `fmi2SetInteger`: min/max, and enumeration items.
pub fn check_integer(block: &Block, table: &Table, value: &i32) -> Result<(), ValueError> {
    match &block.kind {
        Kind::Integer { min, max, .. }
            if min.is_some_and(|lo| *value < lo) || max.is_some_and(|hi| *value > hi) =>
        {
            return Err(ValueError::Outside {
                value: *value,
                min: *min,
                max: *max,
            });
        }
        Kind::Enumeration { enumeration, .. } => {
            let e = &table.enumerations[*enumeration];
            if e.item_name(*value).is_none() {
                let items: Vec<String> = e
                    .items
                    .iter()
                    .enumerate()
                    .map(|(i, (n, _))| format!("{} = {n}", i + 1))
                    .collect();
                return Err(ValueError::NotAnItem {
                    value: *value,
                    enumeration: e.name.to_string(),
                    items: items.join(", "),
                });
            }
        }
        _ => {}
    }
    Ok(())
}

/// Booleans and strings need no check beyond their type.
pub fn check_nothing<T>(_: &Block, _: &Table, _: &T) -> Result<(), ValueError> {
    Ok(())
}

/// A value a setter, a deserialised state or a start override refuses: the value and the bound
/// it breaks (the caller adds the variable's name).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ValueError {
    /// A Real that is NaN or infinite.
    #[error("{value} is not a finite number")]
    NotFinite {
        /// The value.
        value: f64,
    },
    /// A Real below its declared minimum (Debug formatting writes 1e-12, not 0.000000000001).
    #[error(
        "{value:?}{} is below the minimum {min:?}{}",
        in_unit(unit),
        in_unit(unit)
    )]
    Below {
        /// The value.
        value: f64,
        /// The declared minimum.
        min: f64,
        /// The declared unit, if any.
        unit: Option<String>,
    },
    /// A Real above its declared maximum.
    #[error(
        "{value:?}{} is above the maximum {max:?}{}",
        in_unit(unit),
        in_unit(unit)
    )]
    Above {
        /// The value.
        value: f64,
        /// The declared maximum.
        max: f64,
        /// The declared unit, if any.
        unit: Option<String>,
    },
    /// An Integer outside its declared min and max.
    #[error("{value} is outside {}", integer_range(*min, *max))]
    Outside {
        /// The value.
        value: i32,
        /// The declared minimum.
        min: Option<i32>,
        /// The declared maximum.
        max: Option<i32>,
    },
    /// An enumeration value that is no item's.
    #[error("{value} is not an item of {enumeration} ({items})")]
    NotAnItem {
        /// The value.
        value: i32,
        /// The enumeration type's name.
        enumeration: String,
        /// Its items, as `1 = name, 2 = name`.
        items: String,
    },
}

/// ` unit`, or nothing for a unitless value.
/// `[min, max]`, with an undeclared bound shown as the Integer type's own.
fn integer_range(min: Option<i32>, max: Option<i32>) -> String {
    format!("[{}, {}]", min.unwrap_or(i32::MIN), max.unwrap_or(i32::MAX))
}

fn in_unit(unit: &Option<String>) -> String {
    unit.as_deref().map(|u| format!(" {u}")).unwrap_or_default()
}

/// A declaration the table refuses: a start override of an export, or a model's declared
/// dependencies and names (the variable is named in every variant).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TableError {
    /// A start override names no variable.
    #[error("no variable named {name:?}")]
    NoVariable {
        /// The name, as in the XML.
        name: String,
    },
    /// A start override of a variable that has no settable start.
    #[error("{name} has causality {causality}: only parameters and inputs have a start to set")]
    NoStart {
        /// The variable.
        name: String,
        /// Its causality.
        causality: Causality,
    },
    /// A start override whose JSON value has the wrong type.
    #[error("{name}: {value} is not {what}")]
    NotA {
        /// The variable.
        name: String,
        /// The value given.
        value: serde_json::Value,
        /// What it must be (`a finite number`, `one of a, b`).
        what: String,
    },
    /// A start override out of the variable's range.
    #[error("{name}: {source}")]
    Start {
        /// The variable.
        name: String,
        /// The bound it breaks.
        source: ValueError,
    },
    /// Dependencies declared on a variable that is not an output.
    #[error("variable {variable}: dependencies declared, but it is not an output")]
    NotAnOutput {
        /// The variable's pattern.
        variable: String,
    },
    /// A dependency on a block index the table does not have.
    #[error("variable {variable}: depends on block {block}, which does not exist")]
    NoBlock {
        /// The variable's pattern.
        variable: String,
        /// The block index.
        block: usize,
    },
    /// A dependency on a variable of the wrong causality.
    #[error("variable {variable} depends on {on}, which is not {what}")]
    WrongCausality {
        /// The output's pattern.
        variable: String,
        /// The variable it depends on.
        on: String,
        /// What it must be: `an input`, `a parameter`.
        what: &'static str,
    },
    /// A row-by-row dependency between arrays of different first axes.
    #[error(
        "variable {variable} (shape {shape:?}) depends row by row on {on} (shape {on_shape:?}): both must be arrays over the same first axis"
    )]
    RowShape {
        /// The output's pattern.
        variable: String,
        /// Its shape.
        shape: Vec<usize>,
        /// The variable it depends on.
        on: String,
        /// That variable's shape.
        on_shape: Vec<usize>,
    },
    /// A unit the catalogue does not know.
    #[error("variable {variable}: unit {unit:?} is not in fmu-core's unit catalogue")]
    UnknownUnit {
        /// The variable.
        variable: String,
        /// The unit.
        unit: String,
    },
    /// An FMI 3.0 array name with a `{}` outside brackets.
    #[error("variable pattern {pattern:?}: an FMI 3.0 array name needs every {{}} inside [{{}}]")]
    ArrayName {
        /// The variable's pattern.
        pattern: String,
    },
    /// Two patterns with one FMI 3.0 name.
    #[error("variable pattern {pattern:?}: its FMI 3.0 name {name:?} is also that of {other}")]
    SameName {
        /// The variable's pattern.
        pattern: String,
        /// The FMI 3.0 name.
        name: String,
        /// The other pattern.
        other: String,
    },
}

#[cfg(test)]
mod row_tests {
    use super::*;

    fn block(shape: Vec<usize>) -> Block {
        Block {
            pattern: String::new(),
            shape,
            causality: Causality::Input,
            variability: Variability::Continuous,
            initial: None,
            description: String::new(),
            kind: Kind::Boolean { start: None },
            dependencies: Dependencies::default(),
            may_be_infinite: false,
            group: None,
            first_vr: 0,
            slot: 0,
        }
    }

    #[test]
    fn row_elements_are_the_elements_of_that_row() {
        for shape in [vec![], vec![5], vec![4, 3], vec![2, 3, 2], vec![3, 0]] {
            let b = block(shape.clone());
            for row in 0..6 {
                let scanned: Vec<usize> = (0..b.len()).filter(|&k| b.row(k) == row).collect();
                let ranged: Vec<usize> = b.row_elements(row).collect();
                assert_eq!(ranged, scanned, "shape {shape:?}, row {row}");
            }
        }
    }
}

#[cfg(test)]
mod value_error_tests {
    use super::ValueError;

    #[test]
    fn an_integer_out_of_range_names_its_bounds_as_numbers() {
        let both = ValueError::Outside {
            value: 0,
            min: Some(1),
            max: Some(256),
        };
        assert_eq!(both.to_string(), "0 is outside [1, 256]");
        let lower = ValueError::Outside {
            value: -1,
            min: Some(0),
            max: None,
        };
        assert_eq!(lower.to_string(), "-1 is outside [0, 2147483647]");
    }
}
