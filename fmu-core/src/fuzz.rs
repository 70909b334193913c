//! A property-based fuzz target for any model (feature `fuzz`, for the model crates' tests):
//! serialised states with bit flips, truncations, overwritten words and foreign headers, with
//! and without a recomputed checksum, and random sequences of the value setters and steps.
//!
//! The property is the runtime's promise: whatever the bytes or values, every call returns
//! (a status, no panic, no hang), and a state the instance accepts can be stepped. Each case
//! runs through the safe [`Instance`] API, where a panic is not caught and fails the case.
//!
//! The number of cases comes from `SHOAL_FUZZ_CASES` (default 32, so `cargo test` stays fast);
//! docs/reliability.md ("Fuzzing") gives the long run.

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

use crate::hash::fnv1a64;
use crate::instance::Instance;
use crate::model::Model;
use crate::status::Func;
use crate::table::Storage;
use crate::table::{check_integer, check_nothing, check_real};

/// Values near the edges of what a double, a period or a counter can hold.
pub(crate) const INTERESTING: [f64; 14] = [
    0.0,
    -0.0,
    1e-300,
    5e-324,
    -1.0,
    1e-12,
    1e300,
    -1e300,
    1e20,
    f64::MAX,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    1e9,
];

/// One way to damage a serialised state.
#[derive(Debug, Clone)]
pub enum Mutation {
    /// Flip these bits (byte index modulo the length, bit); optionally recompute the checksum.
    Flips(Vec<(usize, u8)>, bool),
    /// Keep only this many bytes (modulo the length).
    Truncate(usize),
    /// Overwrite 1, 2, 4 or 8 bytes at an offset with a raw word (or an interesting double),
    /// then recompute the checksum: what a crafted state looks like.
    Word(usize, u8, u64),
    /// Overwrite 8 bytes at an offset with one of the interesting doubles (NaN, inf, huge,
    /// tiny), checksum recomputed.
    Double(usize, usize),
    /// Overwrite one byte with a small number, checksum recomputed: an enum tag, an `Option`, a
    /// bool or a length of the payload turned into another one that still decodes.
    Byte(usize, u8),
    /// Replace the GUID with other bytes of the same length, checksum recomputed: a state of
    /// another model or export.
    Guid(Vec<u8>),
    /// Random bytes in place of the whole state.
    Garbage(Vec<u8>),
}

pub(crate) fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (
            prop::collection::vec((any::<usize>(), 0u8..8), 1..8),
            any::<bool>()
        )
            .prop_map(|(f, c)| Mutation::Flips(f, c)),
        any::<usize>().prop_map(Mutation::Truncate),
        (
            any::<usize>(),
            prop::sample::select(vec![1u8, 2, 4, 8]),
            // Small words too: enum tags, lengths and flags are where a crafted state bites.
            prop_oneof![any::<u64>(), 0..16u64]
        )
            .prop_map(|(at, w, v)| Mutation::Word(at, w, v)),
        (any::<usize>(), 0..INTERESTING.len()).prop_map(|(at, k)| Mutation::Double(at, k)),
        (any::<usize>(), 0u8..8).prop_map(|(at, v)| Mutation::Byte(at, v)),
        prop::collection::vec(any::<u8>(), 38).prop_map(Mutation::Guid),
        prop::collection::vec(any::<u8>(), 0..256).prop_map(Mutation::Garbage),
    ]
}

/// Recomputes the trailing FNV-1a checksum of the state format.
fn rechecksum(bytes: &mut [u8]) {
    if bytes.len() >= 8 {
        let body = bytes.len() - 8;
        let sum = fnv1a64(0, &bytes[..body]);
        bytes[body..].copy_from_slice(&sum.to_le_bytes());
    }
}

/// The damaged copy of `base`.
pub fn apply(base: &[u8], m: &Mutation) -> Vec<u8> {
    let mut b = base.to_vec();
    let n = b.len().max(1);
    match m {
        Mutation::Flips(flips, recompute) => {
            for &(at, bit) in flips {
                b[at % n] ^= 1 << bit;
            }
            if *recompute {
                rechecksum(&mut b);
            }
        }
        Mutation::Truncate(len) => b.truncate(len % n),
        Mutation::Word(at, width, value) => {
            let w = usize::from(*width).min(b.len().saturating_sub(8));
            let at = at % (b.len().saturating_sub(8 + w).max(1));
            b[at..at + w].copy_from_slice(&value.to_le_bytes()[..w]);
            rechecksum(&mut b);
        }
        Mutation::Double(at, k) => {
            if b.len() >= 16 {
                let at = at % (b.len() - 16);
                b[at..at + 8].copy_from_slice(&INTERESTING[*k].to_le_bytes());
                rechecksum(&mut b);
            }
        }
        Mutation::Byte(at, value) => {
            if b.len() > 8 {
                let at = at % (b.len() - 8);
                b[at] = *value;
                rechecksum(&mut b);
            }
        }
        Mutation::Guid(guid) => {
            // Magic (8), version (2), GUID length (2), then the GUID.
            let len = b.len().min(12 + guid.len());
            if len > 12 {
                b[12..len].copy_from_slice(&guid[..len - 12]);
                rechecksum(&mut b);
            }
        }
        Mutation::Garbage(bytes) => b = bytes.clone(),
    }
    b
}

/// Every value reference of `storage` in the instance's table.
fn references<M: Model>(i: &Instance<M>, storage: Storage) -> Vec<u32> {
    i.table()
        .blocks
        .iter()
        .filter(|b| b.kind.storage() == storage)
        .flat_map(|b| (0..b.len() as u32).map(move |j| b.first_vr + j))
        .collect()
}

/// Steps a few times and reads every value: each call must return.
fn drive<M: Model>(i: &mut Instance<M>) {
    let reals = references(i, Storage::Real);
    let ints = references(i, Storage::Integer);
    for _ in 0..3 {
        let _ = i.do_step(i.time(), 0.01);
        let mut out = vec![0.0; reals.len()];
        let _ = i.get(Func::GetReal, Storage::Real, &reals, &mut out);
        let mut out = vec![0; ints.len()];
        let _ = i.get(Func::GetInteger, Storage::Integer, &ints, &mut out);
    }
}

/// Deserialises a damaged state into `i`; when it is accepted, restores it and steps on.
pub fn exercise_state<M: Model>(i: &mut Instance<M>, bytes: &[u8]) {
    if let Ok(snapshot) = i.deserialize(bytes) {
        if i.restore(&snapshot).is_ok() {
            drive(i);
        }
    } else {
        let _ = i.reset();
    }
}

/// One call of a random sequence.
#[derive(Debug, Clone)]
pub enum Op {
    /// `fmi2SetReal` of one value reference.
    Real(u32, f64),
    /// `fmi2SetInteger` of one value reference.
    Integer(u32, i32),
    /// `fmi2SetBoolean` of one value reference.
    Boolean(u32, bool),
    /// `fmi2SetString` of one value reference.
    String(u32, String),
    /// Enter and exit initialisation mode.
    Initialise,
    /// `fmi2DoStep` by this many seconds.
    Step(f64),
    /// `fmi2Reset`.
    Reset,
}

/// A double: any bit pattern, an interesting one, or an everyday one.
pub(crate) fn real() -> impl Strategy<Value = f64> {
    prop_oneof![
        any::<f64>(),
        prop::sample::select(INTERESTING.to_vec()),
        -10.0..10.0f64
    ]
}

fn op(variables: u32) -> impl Strategy<Value = Op> {
    let vr = 0..variables + 3;
    let real = real();
    prop_oneof![
        6 => (vr.clone(), real).prop_map(|(v, x)| Op::Real(v, x)),
        2 => (vr.clone(), prop_oneof![any::<i32>(), -2..5i32]).prop_map(|(v, x)| Op::Integer(v, x)),
        1 => (vr.clone(), any::<bool>()).prop_map(|(v, x)| Op::Boolean(v, x)),
        1 => (vr, "\\PC{0,8}").prop_map(|(v, x)| Op::String(v, x)),
        1 => Just(Op::Initialise),
        2 => prop::sample::select(vec![0.01, 0.1, 1.0, 1e-9, 1e6]).prop_map(Op::Step),
        1 => Just(Op::Reset),
    ]
}

/// Applies a random sequence of setter calls, initialisation, steps and resets.
pub fn exercise_setters<M: Model>(i: &mut Instance<M>, ops: &[Op]) {
    for op in ops {
        let _ = match op {
            Op::Real(v, x) => i.set(Func::SetReal, Storage::Real, &[*v], &[*x], check_real),
            Op::Integer(v, x) => i.set(
                Func::SetInteger,
                Storage::Integer,
                &[*v],
                &[*x],
                check_integer,
            ),
            Op::Boolean(v, x) => i.set(
                Func::SetBoolean,
                Storage::Boolean,
                &[*v],
                &[*x],
                check_nothing,
            ),
            Op::String(v, x) => i.set(
                Func::SetString,
                Storage::String,
                &[*v],
                std::slice::from_ref(x),
                check_nothing,
            ),
            Op::Initialise => i
                .enter_initialization_mode()
                .and_then(|_| i.exit_initialization_mode()),
            Op::Step(h) => i.do_step(i.time(), *h),
            Op::Reset => i.reset(),
        };
    }
    drive(i);
}

pub(crate) fn cases() -> u32 {
    std::env::var("SHOAL_FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(32)
}

/// Fuzzes the states of `make()`'s instances: the base state is taken after initialisation
/// and `steps` steps of 0.01 s; each case deserialises a damaged copy into a fresh instance.
pub fn fuzz_states<M: Model>(make: impl Fn() -> Instance<M>, steps: usize) {
    let mut i = make();
    i.enter_initialization_mode().expect("initialisation");
    i.exit_initialization_mode().expect("initialisation");
    for _ in 0..steps {
        i.do_step(i.time(), 0.01).expect("a step of the base run");
    }
    let snapshot = i.snapshot(Func::GetFMUstate).expect("a snapshot");
    let base = i
        .serialize(Func::SerializeFMUstate, &snapshot)
        .expect("serialisable");
    let mut runner = TestRunner::new(Config {
        cases: cases(),
        failure_persistence: None,
        ..Config::default()
    });
    runner
        .run(&mutation(), |m| {
            let bytes = apply(&base, &m);
            let mut j = make();
            exercise_state(&mut j, &bytes);
            Ok(())
        })
        .unwrap();
}

/// Fuzzes the value setters of `make()`'s instances with random call sequences.
pub fn fuzz_setters<M: Model>(make: impl Fn() -> Instance<M>) {
    let first = make();
    let variables = first.table().variable_count();
    let mut runner = TestRunner::new(Config {
        cases: cases(),
        failure_persistence: None,
        ..Config::default()
    });
    runner
        .run(&prop::collection::vec(op(variables), 1..40), |ops| {
            let mut i = make();
            exercise_setters(&mut i, &ops);
            Ok(())
        })
        .unwrap();
}
