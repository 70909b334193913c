//! A fuzz target of the FMI 3.0 C ABI (feature `fuzz`, for the model crates' tests): random
//! sequences of all 75 `fmi3*` functions, called through the C function pointers that
//! [`crate::fuzz3_entry_points!`] emits in the test, as an importer calls an FMU binary. Every
//! function comes in any state, with value references of every kind (variables of the type and
//! of other types, elements inside arrays, `time`, unknown numbers), right and wrong `nValues`,
//! NULL where the standard allows it and where it forbids it, the interesting doubles (NaN,
//! infinities, huge, denormal), random step sizes and communication points, and FMU states
//! taken, set, freed, serialised into short and long buffers and deserialised from damaged
//! bytes (the mutations of [`crate::fuzz`]), on up to three instances at once.
//!
//! After every call the driver checks the runtime's promises:
//! - the status is an `fmi3Status` (a panic across the boundary aborts the test, a call that does
//!   not return within two minutes aborts it naming the call), and never fmi3Fatal: no model of
//!   shoal's panics on purpose, so a panic the runtime caught is a bug too;
//! - every fmi3Error on an instance with a log callback comes with an error line naming the
//!   function, and every argument of every callback is checked (a valid status, one of the FMU's
//!   categories and its status, UTF-8, only during a call on that instance);
//! - a call the FMI 3.0 state machine does not allow in the instance's state, or with an argument
//!   the standard forbids, is refused with fmi3Error, and after an fmi3Error nothing that would
//!   continue the simulation (a step, initialisation, termination, a setter) is accepted until
//!   fmi3Reset or fmi3SetFMUState;
//! - calls that must work do: getters of valid variables before initialisation, setters of
//!   settable variables with admissible values, the FMU-state functions on this instance's
//!   states, undamaged serialised states;
//! - a refused call changes nothing: a getter's buffer keeps its bytes, a refused setter or step
//!   leaves every value and the time as they were, nothing is written past `nValues` or `size`;
//! - a state that is accepted can be set and stepped, and a serialised state continues in a new
//!   instance exactly (bit for bit) as in the instance it came from.
//!
//! The number of cases comes from `SHOAL_FUZZ_CASES` (default 32); docs/reliability.md ("Fuzzing") gives
//! the long run.

mod api;
mod session;
mod shape;
mod sink;
mod states;
mod values;

pub use api::{Api, Count, Derivative, Getter, IntervalFraction, Mode, Setter, Vector};
pub use shape::{OTHER_TYPES, UNSUPPORTED};

use std::cell::RefCell;

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

use crate::fmi3::Fmi3Type;
use crate::fuzz::{self, INTERESTING, Mutation};
use crate::model::Model;
use session::{Args, Session, Stats};
use shape::Shape;

/// How the fuzzed instances are instantiated: what an importer reads from modelDescription.xml
/// and where it unpacked the FMU.
pub struct Target {
    /// `instantiationToken`.
    pub token: String,
    /// `resourcePath`, a native directory path (None: NULL, the default configuration).
    pub resource_path: Option<String>,
}

/// At most this many instances live at once in a case.
const MAX_LIVE: usize = 3;

/// A count far beyond any FMU's variables (2^40), passed with a small array: the runtime
/// promises to refuse it before it reads or allocates anything.
const HUGE: usize = 1 << 40;

/// Elements actually allocated behind a [`HUGE`] count.
const HUGE_ROOM: usize = 4;

// The fuzz input.

/// Which instance a call goes to.
#[derive(Debug, Clone, Copy)]
pub enum Slot {
    /// One of the live instances (modulo their number; NULL when there is none).
    Live(usize),
    /// A NULL instance pointer.
    Null,
}

/// A value reference in a getter or setter call.
#[derive(Debug, Clone, Copy)]
pub enum Ref {
    /// The n-th variable of the call's type (modulo their number); for a setter, of the
    /// variables of that type settable in every state (inputs, tunable parameters).
    Var(usize),
    /// The n-th variable of any type.
    Any(usize),
    /// An element inside an array variable (which FMI 3.0 cannot address).
    Inside(usize, usize),
    /// The independent variable `time`.
    Time,
    /// Any number.
    Raw(u32),
}

/// The `nValues` of a call.
#[derive(Debug, Clone, Copy)]
pub enum Values3 {
    /// The number of elements the value references name.
    Exact,
    /// That number off by this much (at least 0).
    Off(i8),
    /// [`HUGE`].
    Huge,
}

/// The arguments of a getter or setter. `nulls`: bit 0 passes `valueReferences` as NULL, bit 1
/// `values`, bit 2 passes [`HUGE`] as `nValueReferences`.
#[derive(Debug, Clone)]
pub struct Access {
    /// The type of the function called.
    pub ty: Fmi3Type,
    /// The value references.
    pub refs: Vec<Ref>,
    /// `nValues`.
    pub count: Values3,
    /// Which pointers are NULL or counts huge.
    pub nulls: u8,
}

/// A communication point of `fmi3DoStep`.
#[derive(Debug, Clone, Copy)]
pub enum When {
    /// The instance's time.
    Now,
    /// Within the runtime's tolerance of it (1e-12 relative).
    Near,
    /// Far from it (1e-3 relative, at least 1 ms).
    Far,
    /// This time.
    At(f64),
}

/// An FMU-state pointer a call passes.
#[derive(Debug, Clone, Copy)]
pub enum StateRef {
    /// One of the states this instance handed out (live or freed), modulo their number.
    Own(usize),
    /// One of the states any instance of the case handed out.
    Anyone(usize),
    /// A pointer that is no state (never dereferenced by the runtime: looked up).
    Garbage(usize),
    /// NULL.
    Null,
}

/// The buffer `fmi3SerializeFMUState` gets.
#[derive(Debug, Clone, Copy)]
pub enum Room {
    /// As large as `fmi3SerializedFMUStateSize` says.
    Exact,
    /// That many bytes too short.
    Short(u8),
    /// That many bytes larger.
    Spare(u8),
    /// NULL, with the exact size.
    Null,
}

/// The categories of `fmi3SetDebugLogging`.
#[derive(Debug, Clone)]
pub enum Categories {
    /// `nCategories` = 0, `categories` NULL: all of them.
    All,
    /// These of the FMU's categories (indices into [`CATEGORIES`], modulo).
    Known(Vec<usize>),
    /// A category the FMU does not declare.
    Unknown,
    /// `categories` NULL with `nCategories` = 2.
    NullArray,
    /// One category that is a NULL pointer.
    NullElement,
}

/// `stopTime` of `fmi3EnterInitializationMode`.
#[derive(Debug, Clone, Copy)]
pub enum Stop {
    /// `startTime` plus this.
    After(f64),
    /// This time.
    At(f64),
}

/// The arguments of `fmi3EnterInitializationMode`.
#[derive(Debug, Clone, Copy)]
pub struct Experiment {
    /// `tolerance` (None: `toleranceDefined` false).
    pub tolerance: Option<f64>,
    /// `startTime`.
    pub start: f64,
    /// `stopTime` (None: `stopTimeDefined` false).
    pub stop: Option<Stop>,
}

/// `instanceName`.
#[derive(Debug, Clone, Copy)]
pub enum Name {
    /// A plain name.
    Plain,
    /// "".
    Empty,
    /// Bytes that are not UTF-8.
    NotUtf8,
    /// NULL.
    Null,
}

/// `instantiationToken`.
#[derive(Debug, Clone, Copy)]
pub enum Token {
    /// The model's.
    Right,
    /// Another export's.
    Wrong,
    /// NULL.
    Null,
}

/// `resourcePath`.
#[derive(Debug, Clone, Copy)]
pub enum Resources {
    /// The target's.
    Right,
    /// NULL (the default configuration).
    Null,
    /// A folder that does not exist.
    Missing,
}

/// `requiredIntermediateVariables`.
#[derive(Debug, Clone)]
pub enum Required {
    /// None.
    None,
    /// NULL with `nRequiredIntermediateVariables` > 0.
    Null(usize),
    /// These value references (no variable of shoal's has intermediateUpdate="true").
    Some(Vec<u32>),
}

/// The arguments of `fmi3InstantiateCoSimulation`.
#[derive(Debug, Clone)]
pub struct Instantiation {
    /// `instanceName`.
    pub name: Name,
    /// `instantiationToken`.
    pub token: Token,
    /// `resourcePath`.
    pub resources: Resources,
    /// `visible`.
    pub visible: bool,
    /// `loggingOn`.
    pub logging: bool,
    /// `eventModeUsed`.
    pub event_mode_used: bool,
    /// `earlyReturnAllowed`.
    pub early_return: bool,
    /// `requiredIntermediateVariables`.
    pub required: Required,
    /// Whether `logMessage` is given (NULL otherwise, with a NULL `instanceEnvironment`).
    pub callback: bool,
}

/// One step of a case.
#[derive(Debug, Clone)]
pub enum Op {
    /// `fmi3InstantiateCoSimulation`.
    Instantiate(Instantiation),
    /// `fmi3InstantiateModelExchange` (true) or `fmi3InstantiateScheduledExecution`, with or
    /// without a log callback: always NULL.
    InstantiateOther(bool, bool),
    /// `fmi3FreeInstance`.
    Free(Slot),
    /// `fmi3GetVersion`.
    Version,
    /// `fmi3SetDebugLogging`.
    Logging(Slot, bool, Categories),
    /// `fmi3Reset` unless the instance is in Instantiated, `fmi3EnterInitializationMode` from
    /// 0 s without a stop time, then `fmi3ExitInitializationMode`: back to Step Mode.
    Start(Slot),
    /// Out of an fmi3Error (or Terminated) as an importer gets out: `fmi3SetFMUState` of the
    /// instance's latest state taken in Step Mode, or [`Op::Start`] when it has none.
    Recover(Slot),
    /// `fmi3EnterInitializationMode`.
    EnterInit(Slot, Experiment),
    /// `fmi3ExitInitializationMode`.
    ExitInit(Slot),
    /// `fmi3Terminate`.
    Terminate(Slot),
    /// `fmi3Reset`.
    Reset(Slot),
    /// A getter of a type shoal has variables of.
    Get(Slot, Access),
    /// A setter of such a type, with value seeds (selector, bits), cycled over `nValues`.
    Set(Slot, Access, Vec<(u8, u64)>),
    /// A getter or setter of a type shoal has no variables of (index into [`OTHER_TYPES`]).
    OtherType(Slot, usize, Access),
    /// `fmi3DoStep`; bits 0-3 of the mask pass `eventHandlingNeeded`, `terminateSimulation`,
    /// `earlyReturn`, `lastSuccessfulTime` as NULL.
    Step(Slot, When, f64, u8),
    /// `fmi3GetFMUState` into `*FMUState` (or a NULL `FMUState` when true).
    GetState(Slot, StateRef, bool),
    /// `fmi3SetFMUState`.
    SetState(Slot, StateRef),
    /// `fmi3FreeFMUState` (a NULL `FMUState` when true).
    FreeState(Slot, StateRef, bool),
    /// `fmi3SerializedFMUStateSize` (a NULL `size` when true).
    Size(Slot, StateRef, bool),
    /// `fmi3SerializeFMUState`.
    Serialize(Slot, StateRef, Room),
    /// `fmi3DeserializeFMUState` of the n-th serialised state of the case, damaged or not, into
    /// `*FMUState`; bit 0 of the mask passes `serializedState` as NULL, bit 1 `FMUState`.
    Deserialize(Slot, usize, Option<Mutation>, StateRef, u8),
    /// One of the functions the FMU does not support (index into [`UNSUPPORTED`]), with NULL
    /// pointer arguments (true) or valid ones.
    Unsupported(Slot, usize, bool),
    /// Serialises the instance's state, deserialises it into a new instance, and steps both
    /// this many times: they must agree bit for bit.
    RoundTrip(Slot, usize),
}

fn slot() -> impl Strategy<Value = Slot> {
    prop_oneof![19 => any::<usize>().prop_map(Slot::Live), 1 => Just(Slot::Null)]
}

fn access() -> impl Strategy<Value = Access> {
    let ty = prop_oneof![
        5 => Just(Fmi3Type::Float64),
        1 => Just(Fmi3Type::Int32),
        2 => Just(Fmi3Type::Int64),
        1 => Just(Fmi3Type::Boolean),
        1 => Just(Fmi3Type::String),
    ];
    let reference = prop_oneof![
        8 => any::<usize>().prop_map(Ref::Var),
        2 => any::<usize>().prop_map(Ref::Any),
        1 => (any::<usize>(), any::<usize>()).prop_map(|(a, j)| Ref::Inside(a, j)),
        1 => Just(Ref::Time),
        1 => any::<u32>().prop_map(Ref::Raw),
    ];
    let count = prop_oneof![
        16 => Just(Values3::Exact),
        3 => prop_oneof![-3i8..0, 1i8..4].prop_map(Values3::Off),
        1 => Just(Values3::Huge),
    ];
    let nulls = prop_oneof![24 => Just(0u8), 1 => Just(1u8), 1 => Just(2u8), 1 => Just(4u8)];
    let refs = prop_oneof![
        1 => prop::collection::vec(reference.clone(), 0..1),
        12 => prop::collection::vec(reference, 1..4),
    ];
    (ty, refs, count, nulls).prop_map(|(ty, refs, count, nulls)| Access {
        ty,
        refs,
        count,
        nulls,
    })
}

fn state_ref() -> impl Strategy<Value = StateRef> {
    prop_oneof![
        8 => any::<usize>().prop_map(StateRef::Own),
        2 => any::<usize>().prop_map(StateRef::Anyone),
        1 => any::<usize>().prop_map(StateRef::Garbage),
        2 => Just(StateRef::Null),
    ]
}

fn instantiation() -> impl Strategy<Value = Instantiation> {
    let name = prop_oneof![
        12 => Just(Name::Plain),
        1 => Just(Name::Empty),
        1 => Just(Name::NotUtf8),
        1 => Just(Name::Null),
    ];
    let token =
        prop_oneof![12 => Just(Token::Right), 1 => Just(Token::Wrong), 1 => Just(Token::Null)];
    let resources = prop_oneof![
        12 => Just(Resources::Right),
        1 => Just(Resources::Null),
        1 => Just(Resources::Missing),
    ];
    let required = prop_oneof![
        12 => Just(Required::None),
        1 => (1usize..3).prop_map(Required::Null),
        1 => prop::collection::vec(any::<u32>(), 1..3).prop_map(Required::Some),
    ];
    (
        name,
        token,
        resources,
        any::<bool>(),
        any::<bool>(),
        prop::bool::weighted(0.05),
        any::<bool>(),
        required,
        prop::bool::weighted(0.85),
    )
        .prop_map(
            |(
                name,
                token,
                resources,
                visible,
                logging,
                event_mode_used,
                early_return,
                required,
                callback,
            )| {
                Instantiation {
                    name,
                    token,
                    resources,
                    visible,
                    logging,
                    event_mode_used,
                    early_return,
                    required,
                    callback,
                }
            },
        )
}

fn experiment() -> impl Strategy<Value = Experiment> {
    let start = prop_oneof![8 => Just(0.0), 1 => fuzz::real()];
    let stop = prop_oneof![
        3 => prop::sample::select(vec![0.0, 0.05, 1.0, 10.0, 1e6]).prop_map(Stop::After),
        1 => fuzz::real().prop_map(Stop::At),
    ];
    let tolerance = prop_oneof![Just(1e-6), fuzz::real()];
    (
        prop::option::weighted(0.2, tolerance),
        start,
        prop::option::weighted(0.4, stop),
    )
        .prop_map(|(tolerance, start, stop)| Experiment {
            tolerance,
            start,
            stop,
        })
}

fn op() -> impl Strategy<Value = Op> {
    let categories = prop_oneof![
        6 => Just(Categories::All),
        3 => prop::collection::vec(any::<usize>(), 1..3).prop_map(Categories::Known),
        1 => Just(Categories::Unknown),
        1 => Just(Categories::NullArray),
        1 => Just(Categories::NullElement),
    ];
    let when = prop_oneof![
        12 => Just(When::Now),
        2 => Just(When::Near),
        1 => Just(When::Far),
        1 => fuzz::real().prop_map(When::At),
    ];
    // Step sizes every model either takes or refuses as too much work (their bound is 1e7
    // sub-steps per step): no size between 1 s and 1e6 s, which would run for minutes.
    let h = prop_oneof![
        8 => prop::sample::select(vec![0.01, 0.1, 1.0, 1e-9, 1e6]),
        1 => prop::sample::select(INTERESTING.to_vec()),
    ];
    let step_nulls = prop_oneof![15 => Just(0u8), 1 => 1u8..16];
    let room = prop_oneof![
        8 => Just(Room::Exact),
        2 => (1u8..=255).prop_map(Room::Short),
        2 => (1u8..=255).prop_map(Room::Spare),
        1 => Just(Room::Null),
    ];
    let seeds = prop::collection::vec((any::<u8>(), any::<u64>()), 1..8);
    let deserialize_nulls = prop_oneof![12 => Just(0u8), 1 => Just(1u8), 1 => Just(2u8)];
    prop_oneof![
        1 => instantiation().prop_map(Op::Instantiate),
        1 => (any::<bool>(), any::<bool>()).prop_map(|(me, cb)| Op::InstantiateOther(me, cb)),
        1 => slot().prop_map(Op::Free),
        1 => Just(Op::Version),
        1 => (slot(), any::<bool>(), categories).prop_map(|(s, on, c)| Op::Logging(s, on, c)),
        // An fmi3Error leaves the instance refusing all but a few calls: Start (with its
        // fmi3Reset) brings it back often enough that most calls meet a live instance.
        8 => slot().prop_map(Op::Start),
        2 => (slot(), experiment()).prop_map(|(s, e)| Op::EnterInit(s, e)),
        2 => slot().prop_map(Op::ExitInit),
        1 => slot().prop_map(Op::Terminate),
        2 => slot().prop_map(Op::Reset),
        10 => slot().prop_map(Op::Recover),
        8 => (slot(), access()).prop_map(|(s, a)| Op::Get(s, a)),
        8 => (slot(), access(), seeds).prop_map(|(s, a, v)| Op::Set(s, a, v)),
        1 => (slot(), 0..OTHER_TYPES.len(), access()).prop_map(|(s, k, a)| Op::OtherType(s, k, a)),
        8 => (slot(), when, h, step_nulls).prop_map(|(s, w, h, n)| Op::Step(s, w, h, n)),
        2 => (slot(), state_ref(), prop::bool::weighted(0.05)).prop_map(|(s, r, n)| Op::GetState(s, r, n)),
        2 => (slot(), state_ref()).prop_map(|(s, r)| Op::SetState(s, r)),
        1 => (slot(), state_ref(), prop::bool::weighted(0.1)).prop_map(|(s, r, n)| Op::FreeState(s, r, n)),
        1 => (slot(), state_ref(), prop::bool::weighted(0.1)).prop_map(|(s, r, n)| Op::Size(s, r, n)),
        2 => (slot(), state_ref(), room).prop_map(|(s, r, b)| Op::Serialize(s, r, b)),
        3 => (
            slot(),
            any::<usize>(),
            prop::option::weighted(0.7, fuzz::mutation()),
            state_ref(),
            deserialize_nulls
        )
            .prop_map(|(s, k, m, r, n)| Op::Deserialize(s, k, m, r, n)),
        1 => (slot(), 0..UNSUPPORTED.len(), any::<bool>()).prop_map(|(s, k, n)| Op::Unsupported(s, k, n)),
        1 => (slot(), 1usize..4).prop_map(|(s, n)| Op::RoundTrip(s, n)),
    ]
}
/// Fuzzes the FMI 3.0 functions of `api` (see [`crate::fuzz3_entry_points!`]) on instances of
/// `target`: `SHOAL_FUZZ_CASES` random sequences of up to 48 calls each.
pub fn fuzz_abi<M: Model>(api: &Api<M>, target: &Target) {
    let shape = Shape::of::<M>(target);
    let args = Args::new(target);
    let stats = RefCell::new(Stats::default());
    let base = Session::new(&stats, api, &shape, &args, Vec::new()).base_states();
    assert_eq!(base.len(), 5, "the base run's states");
    let mut runner = TestRunner::new(Config {
        cases: fuzz::cases(),
        failure_persistence: None,
        ..Config::default()
    });
    runner
        .run(&prop::collection::vec(op(), 1..48), |ops| {
            stats.borrow_mut().cases += 1;
            let mut s = Session::new(&stats, api, &shape, &args, base.clone());
            let first = s.instantiate_valid();
            s.start(Some(first));
            for op in &ops {
                s.apply(op);
            }
            Ok(())
        })
        .unwrap();
    eprintln!("{}", stats.borrow().report());
}
