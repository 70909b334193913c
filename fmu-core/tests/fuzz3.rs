//! The FMI 3.0 fuzz target of `fmu_core::fuzz3` on a model with variables of every FMI 3.0 type
//! shoal exports (Float64, Int32, enumerations as Int64, Boolean, String; scalars and arrays)
//! and every causality a setter meets: the three FMUs have no Boolean or String variable, so
//! only this model's run sets and reads them. Beside it, the regression tests of what the fuzz
//! found, through the same C functions.
//!
//! Needs the `fuzz` feature (a workspace test run has it): `cargo test -p fmu-core --features
//! fuzz --test fuzz3`; cases: `SHOAL_FUZZ_CASES` (docs/reliability.md "Fuzzing").

use std::ffi::{c_char, c_uint, c_void};
use std::ptr::null;

use fmu_core::table::Storage;
use fmu_core::table::check_real;
use fmu_core::{
    Context, Decl, Enum, ExportConfig, Func, Instance, Lifecycle, Model, ModelInfo, Table, Values,
    Var, fuzz, fuzz3, guid::guid,
};
use serde::{Deserialize, Serialize};

fmu_core::enumeration! {
    /// How the output is shaded.
    #[derive(Debug, Clone, Copy, PartialEq)]
    enum Shade = "Shade", "output shading" {
        Light = "light": "y as integrated",
        Dark = "dark": "y negated",
    }
}

/// The variable handles (this instance's configuration, never a stored state's: see `rebind`).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Handles {
    u: Var<f64>,
    gain: Var<f64>,
    offset: Var<f64>,
    shade: Var<Enum<Shade>>,
    label: Var<String>,
    tag: Var<String>,
    flags: Var<bool>,
    level: Var<i32>,
    y: Var<f64>,
    count: Var<i32>,
    any: Var<bool>,
    echo: Var<String>,
}

/// y' = gain u (3 elements) from offset[1]; count adds level every step; echo repeats tag; any
/// is flags[1] or flags[2]. A label of "fail" fails the step, flags[2] makes it warn.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Every {
    v: Handles,
    state: Vec<f64>,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
struct Cfg;

impl Model for Every {
    type Config = Cfg;
    type Error = String;
    const INFO: ModelInfo = ModelInfo {
        name: "test.every",
        identifier: "every",
        description: "a variable of every FMI 3.0 type",
        default_experiment: (0.0, 10.0, 0.1),
    };

    fn declare(_: &Cfg, t: &mut Table) -> Self {
        let v = Handles {
            u: t.add(
                Decl::real("u[{}]")
                    .shape(&[3])
                    .input()
                    .unit("m/s")
                    .min(-10.0)
                    .max(10.0)
                    .start(0.0),
            ),
            gain: t.add(
                Decl::real("gain")
                    .tunable()
                    .unit("1")
                    .min(0.0)
                    .max(5.0)
                    .start(1.0),
            ),
            offset: t.add(
                Decl::real("offset[{}]")
                    .shape(&[2])
                    .parameter()
                    .unit("m")
                    .starts(vec![1.0, -1.0]),
            ),
            shade: t.add(Decl::enumeration("shade").parameter().start(Shade::Light)),
            label: t.add(Decl::string("label").parameter().start("hello")),
            tag: t.add(Decl::string("tag").input().start("")),
            flags: t.add(Decl::boolean("flags[{}]").shape(&[2]).input().start(false)),
            level: t.add(Decl::integer("level").input().range(0, 5).start(1)),
            y: t.add(Decl::real("y[{}]").shape(&[3]).output().unit("m")),
            count: t.add(Decl::integer("count").output()),
            any: t.add(Decl::boolean("any").output()),
            echo: t.add(Decl::string("echo").output()),
        };
        Every {
            v,
            state: vec![0.0; 3],
        }
    }

    fn rebind(&mut self, live: &Self) {
        // As every model of shoal's: the handles are this instance's, not the stored state's.
        self.v.clone_from(&live.v);
    }

    fn check_state(&self, _: &Values) -> Result<(), String> {
        if self.state.len() == 3 && self.state.iter().all(|s| s.is_finite()) {
            Ok(())
        } else {
            Err(format!(
                "the state's y {:?} is not 3 finite values",
                self.state
            ))
        }
    }

    fn initialize(&mut self, v: &mut Values, _: &mut Context) -> Result<(), String> {
        self.state = vec![self.v.offset.of(v)[0]; 3];
        self.v.count.set(v, 0);
        Ok(())
    }

    fn outputs(&mut self, v: &mut Values, _: &mut Context) -> Result<(), String> {
        let h = &self.v;
        let sign = if h.shade.get(v) == Shade::Dark {
            -1.0
        } else {
            1.0
        };
        for (y, s) in h.y.of_mut(v).iter_mut().zip(&self.state) {
            *y = sign * s;
        }
        let any = h.flags.of(v).iter().any(|&b| b);
        h.any.set(v, any);
        let tag = h.tag.get(v);
        h.echo.set(v, tag);
        Ok(())
    }

    fn step(&mut self, v: &mut Values, h: f64, ctx: &mut Context) -> Result<(), String> {
        let hs = &self.v;
        if hs.label.get(v) == "fail" {
            return Err("label says fail".into());
        }
        let k = hs.gain.get(v);
        for (s, u) in self.state.iter_mut().zip(hs.u.of(v)) {
            *s += k * u * h;
        }
        let c = hs.count.get(v).saturating_add(hs.level.get(v));
        hs.count.set(v, c);
        if hs.flags.of(v)[1] {
            ctx.warn(format!("flags[2] set at t = {} s", ctx.time));
        }
        Ok(())
    }
}

fmu_core::fuzz3_entry_points!(Every);
use fmi3_exports::*;

fn token() -> String {
    let cfg = ExportConfig::<Every>::default();
    let (table, _) = cfg.declare().unwrap();
    guid::<Every>(&cfg, &table)
}

#[test]
fn random_fmi3_call_sequences_keep_the_runtime_promises() {
    let target = fuzz3::Target {
        token: token(),
        resource_path: None,
    };
    fuzz3::fuzz_abi(&fmi3_entry_points(), &target);
}

// The regression tests of the fuzz's findings.

const OK: c_uint = 0;
const ERROR: c_uint = 3;
/// u's value reference (the first variable).
const U: u32 = 0;

/// An instance in Instantiated, without a log callback.
fn instance() -> *mut c_void {
    let token = std::ffi::CString::new(token()).unwrap();
    // SAFETY: valid strings; no callback.
    let c = unsafe {
        fmi3InstantiateCoSimulation(
            c"regression".as_ptr(),
            token.as_ptr(),
            null::<c_char>(),
            false,
            false,
            false,
            false,
            null(),
            0,
            std::ptr::null_mut(),
            None,
            None,
        )
    };
    assert!(!c.is_null());
    c
}

/// fuzz3 finding: fmi3SetFloat64 of u = [1, NaN, 3] returned fmi3Error but had already written
/// u[1] = 1 (the setters stored each element as soon as it passed its check).
#[test]
fn a_refused_setter_writes_none_of_its_values() {
    let c = instance();
    let mut u = [7.0; 3];
    // SAFETY: arrays of the stated lengths; the instance is freed once.
    unsafe {
        assert_eq!(
            fmi3SetFloat64(c, [U].as_ptr(), 1, [1.0, f64::NAN, 3.0].as_ptr(), 3),
            ERROR
        );
        // The getters still answer after the error (FMI 3.0: Terminated).
        assert_eq!(fmi3GetFloat64(c, [U].as_ptr(), 1, u.as_mut_ptr(), 3), OK);
        fmi3FreeInstance(c);
    }
    assert_eq!(u, [0.0; 3], "u after the refused fmi3SetFloat64");
    // FMI 2.0's setters, one value reference per element, had the same flaw.
    let mut i = Instance::<Every>::new("fmi2", &token(), None, false).unwrap();
    let (vrs, values) = ([U, U + 1, U + 2], [1.0, f64::NAN, 3.0]);
    assert!(
        i.set(Func::SetReal, Storage::Real, &vrs, &values, check_real)
            .is_err()
    );
    assert_eq!(
        i.values().real[..3],
        [0.0; 3],
        "u after the refused fmi2SetReal"
    );
}

/// The bytes of a state of a new instance with its life-cycle state (the first byte of the
/// payload, postcard's variant index: see state_format.rs) replaced by Fatal and the checksum
/// recomputed: what the fuzz's `Byte` mutation made.
fn fatal_state_bytes(c: *mut c_void) -> Vec<u8> {
    let mut s = std::ptr::null_mut();
    let mut size = 0usize;
    // SAFETY: a live instance; out arguments writable; a buffer of the size asked.
    let bytes = unsafe {
        assert_eq!(fmi3GetFMUState(c, &mut s), OK);
        assert_eq!(fmi3SerializedFMUStateSize(c, s, &mut size), OK);
        let mut bytes = vec![0u8; size];
        assert_eq!(fmi3SerializeFMUState(c, s, bytes.as_mut_ptr(), size), OK);
        assert_eq!(fmi3FreeFMUState(c, &mut s), OK);
        bytes
    };
    // Magic (8), version (2), GUID length (2), GUID, payload length (8), then the payload.
    let lifecycle = 8 + 2 + 2 + token().len() + 8;
    assert_eq!(bytes[lifecycle], Lifecycle::Instantiated as u8);
    fuzz::apply(
        &bytes,
        &fuzz::Mutation::Byte(lifecycle, Lifecycle::Fatal as u8),
    )
}

/// fuzz3 finding: fmi3DeserializeFMUState accepted a state whose life-cycle state is Fatal,
/// which no fmi3GetFMUState hands out; set, it left the instance refusing everything but
/// fmi3FreeInstance, fmi3Reset included, though nothing had panicked.
#[test]
fn a_state_in_fatal_is_refused() {
    let c = instance();
    let bytes = fatal_state_bytes(c);
    let mut s = std::ptr::null_mut();
    // SAFETY: `bytes.len()` readable bytes, `s` writable; the instance is freed once.
    let status = unsafe {
        let status = fmi3DeserializeFMUState(c, bytes.as_ptr(), bytes.len(), &mut s);
        if status == OK {
            fmi3SetFMUState(c, s);
        }
        let reset = fmi3Reset(c);
        fmi3FreeInstance(c);
        assert_eq!(reset, OK, "fmi3Reset after the refused state");
        status
    };
    assert_eq!(status, ERROR, "fmi3DeserializeFMUState of a state in Fatal");
    // FMI 2.0 reads the same format: its instances refuse the state too.
    let mut i = Instance::<Every>::new("fmi2", &token(), None, false).unwrap();
    assert!(
        i.deserialize(&bytes).is_err(),
        "FMI 2.0 accepted a state in Fatal"
    );
}
