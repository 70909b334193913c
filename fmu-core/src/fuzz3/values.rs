//! The getters, setters and steps of a [`Session`]: every value reference and count, the
//! buffers' patterns, and what a refused call must leave as it was.

use std::ffi::{CStr, CString, c_char};
use std::ptr::{null, null_mut};

use super::session::{Clock, Expect, Session, succeeded};
use super::shape::{
    Cell, getter, int64_value, integer_value, real_value, settable, setter, string_value,
};
use super::{Access, HUGE, HUGE_ROOM, Values3, When};
use crate::abi3::{Fmi3Instance, Fmi3Status};
use crate::fmi3::Fmi3Type;
use crate::model::Model;
use crate::status::{Fmi3Func as F3, Lifecycle, Status};
use crate::table::{check_integer, check_real};

impl<M: Model> Session<'_, M> {
    // --- Values ---

    /// The value references of an access, `nValueReferences`, and `nValues`.
    pub(super) fn references(
        &self,
        a: &Access,
        setting: bool,
    ) -> (Vec<u32>, usize, Option<usize>, usize) {
        let vrs: Vec<u32> = a
            .refs
            .iter()
            .map(|&r| self.shape.resolve(r, a.ty, setting))
            .collect();
        let nvr = if a.nulls & 4 != 0 { HUGE } else { vrs.len() };
        let total = self.shape.values_of(&vrs, a.ty);
        let exact = total.unwrap_or(vrs.len());
        let n = match a.count {
            Values3::Exact => exact,
            Values3::Off(d) => exact.saturating_add_signed(isize::from(d)),
            Values3::Huge => HUGE,
        };
        (vrs, nvr, total, n)
    }

    /// Why a getter or setter call must be refused for its references, counts or NULLs.
    pub(super) fn access_refusal(
        a: &Access,
        vrs: &[u32],
        nvr: usize,
        total: Option<usize>,
        n: usize,
    ) -> Option<String> {
        if nvr == HUGE || n == HUGE {
            Some("nValueReferences or nValues is 2^40, no count of this FMU's variables".into())
        } else if a.nulls & 1 != 0 && nvr > 0 {
            Some("valueReferences is NULL".into())
        } else if a.nulls & 2 != 0 && n > 0 {
            Some("values is NULL".into())
        } else if total.is_none() {
            Some(format!(
                "one of the value references {vrs:?} names no {} variable",
                a.ty.name()
            ))
        } else if total != Some(n) {
            Some(format!(
                "nValues = {n}, but the variables have {total:?} values"
            ))
        } else {
            None
        }
    }

    /// A getter into a buffer of `T` prefilled with [`Cell::FILL`] (and one more as a guard):
    /// nothing may be written past `nValues`, nothing at all when the call fails.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn get_cells<T: Cell>(
        &mut self,
        k: Option<usize>,
        f: F3,
        e: &Expect,
        vrs: &[u32],
        nvr: usize,
        n: usize,
        nulls: u8,
        run: impl FnOnce(Fmi3Instance, *const u32, usize, *mut T, usize) -> Fmi3Status,
    ) -> (Status, Vec<T>) {
        let room = if n == HUGE { HUGE_ROOM } else { n };
        let mut buf = vec![T::FILL; room + 1];
        let vp = if nulls & 1 != 0 { null() } else { vrs.as_ptr() };
        let bp = if nulls & 2 != 0 {
            null_mut()
        } else {
            buf.as_mut_ptr()
        };
        let status = self.call(k, f, e, |c| run(c, vp, nvr, bp, n));
        let name = f.c_name();
        assert!(buf[room].same(T::FILL), "{name} wrote past nValues = {n}");
        if !succeeded(status) {
            assert!(
                buf.iter().all(|x| x.same(T::FILL)),
                "{name} returned {status:?} but wrote into the values array"
            );
        }
        buf.truncate(room);
        (status, buf)
    }

    pub(super) fn get(&mut self, k: Option<usize>, a: &Access) {
        let (vrs, nvr, total, n) = self.references(a, false);
        let refusal = Self::access_refusal(a, &vrs, nvr, total, n);
        let f = getter(a.ty);
        // Before initialisation getters return start values and run no model code.
        let instantiated = self.state(k) == Some(Lifecycle::Instantiated);
        let e = self.expect(k, f, refusal, instantiated);
        let api = self.api;
        let time = k.and_then(|k| self.live[k].clock).map(|c| c.time);
        // SAFETY (every closure below): `nvr` references behind `vp` (or a count the runtime
        // refuses first), `n` writable values behind `bp` (likewise), or NULL.
        match a.ty {
            Fmi3Type::Float64 => {
                let (status, out) = self.get_cells::<f64>(
                    k,
                    f,
                    &e,
                    &vrs,
                    nvr,
                    n,
                    a.nulls,
                    |c, vp, nvr, bp, n| unsafe { (api.get_float64)(c, vp, nvr, bp, n) },
                );
                // `time` reads the communication point.
                if succeeded(status)
                    && let Some(t) = time
                {
                    let mut at = 0;
                    for &vr in &vrs {
                        if vr == self.shape.time {
                            assert!(
                                out[at].same(t),
                                "fmi3GetFloat64 of time gave {} where the instance's time is {t} s",
                                out[at]
                            );
                        }
                        at += self.shape.var(vr).map_or(1, |v| v.len);
                    }
                }
            }
            Fmi3Type::Int32 => {
                self.get_cells::<i32>(
                    k,
                    f,
                    &e,
                    &vrs,
                    nvr,
                    n,
                    a.nulls,
                    |c, vp, nvr, bp, n| unsafe { (api.get_int32)(c, vp, nvr, bp, n) },
                );
            }
            Fmi3Type::Int64 => {
                self.get_cells::<i64>(
                    k,
                    f,
                    &e,
                    &vrs,
                    nvr,
                    n,
                    a.nulls,
                    |c, vp, nvr, bp, n| unsafe { (api.get_int64)(c, vp, nvr, bp, n) },
                );
            }
            Fmi3Type::Boolean => {
                let (status, out) = self.get_cells::<u8>(
                    k,
                    f,
                    &e,
                    &vrs,
                    nvr,
                    n,
                    a.nulls,
                    |c, vp, nvr, bp, n| unsafe {
                        (api.get_boolean)(c, vp, nvr, bp.cast::<bool>(), n)
                    },
                );
                if succeeded(status) {
                    assert!(
                        out.iter().all(|&b| b <= 1),
                        "fmi3GetBoolean wrote {out:?}: a C bool is 0 or 1"
                    );
                }
            }
            Fmi3Type::String => {
                let (status, out) = self.get_cells::<*const c_char>(
                    k,
                    f,
                    &e,
                    &vrs,
                    nvr,
                    n,
                    a.nulls,
                    |c, vp, nvr, bp, n| unsafe { (api.get_string)(c, vp, nvr, bp, n) },
                );
                if succeeded(status) {
                    for p in out {
                        assert!(
                            !p.is_null() && !p.same(Cell::FILL),
                            "fmi3GetString returned fmi3OK without a string"
                        );
                        // SAFETY: the FMU's string, valid until the next call on the instance.
                        let s = unsafe { CStr::from_ptr(p) };
                        assert!(s.to_str().is_ok(), "fmi3GetString returned non-UTF-8 {s:?}");
                    }
                }
            }
        }
    }

    pub(super) fn set(&mut self, k: Option<usize>, a: &Access, seeds: &[(u8, u64)]) {
        let (vrs, nvr, total, n) = self.references(a, true);
        let mut refusal = Self::access_refusal(a, &vrs, nvr, total, n);
        let f = setter(a.ty);
        let state = self.state(k);
        let shape = self.shape;
        let room = if n == HUGE { HUGE_ROOM } else { n };
        // The element every value goes to, when the call names whole variables of its type.
        let elements = if refusal.is_none() {
            shape.elements(&vrs)
        } else {
            vec![None; room]
        };
        if refusal.is_none() && vrs.contains(&shape.time) {
            refusal = Some("time is the independent variable, which FMI 3.0 forbids to set".into());
        }
        let seed = |i: usize| seeds[i % seeds.len()];
        let target = |i: usize| {
            elements
                .get(i)
                .copied()
                .flatten()
                .map(|(b, j)| (shape.block(b), j))
        };
        let table = &shape.table;
        let start_real = |i: usize| target(i).map_or(0.0, |(b, j)| shape.start.real[b.slot + j]);
        let start_int = |i: usize| target(i).map_or(0, |(b, j)| shape.start.integer[b.slot + j]);
        // The value buffers (the one of the call's type is filled) and each element's check.
        let mut reals = Vec::new();
        let mut ints = Vec::new();
        let mut longs = Vec::new();
        let mut bools = Vec::new();
        let mut strings: Vec<Option<CString>> = Vec::new();
        let mut checks = Vec::with_capacity(room);
        for i in 0..room {
            let block = target(i).map(|(b, _)| b);
            let check = match a.ty {
                Fmi3Type::Float64 => {
                    let v = real_value(seed(i), block, start_real(i));
                    reals.push(v);
                    block.map_or(Ok(()), |b| check_real(b, table, &v).map_err(Refused::Value))
                }
                Fmi3Type::Int32 => {
                    let v = integer_value(seed(i), block, table, start_int(i));
                    ints.push(v);
                    block.map_or(Ok(()), |b| {
                        check_integer(b, table, &v).map_err(Refused::Value)
                    })
                }
                Fmi3Type::Int64 => {
                    let v = int64_value(seed(i), block, table, start_int(i));
                    longs.push(v);
                    match i32::try_from(v) {
                        Ok(item) => block.map_or(Ok(()), |b| {
                            check_integer(b, table, &item).map_err(Refused::Value)
                        }),
                        Err(_) => Err(Refused::Int64 { value: v }),
                    }
                }
                Fmi3Type::Boolean => {
                    let (sel, bits) = seed(i);
                    // Any byte: a C bool holding 2 or 255 is what a careless importer passes.
                    bools.push(if sel % 2 == 0 {
                        bits as u8
                    } else {
                        (bits % 2) as u8
                    });
                    Ok(())
                }
                Fmi3Type::String => {
                    let s = string_value(seed(i));
                    let check = match &s {
                        None => Err(Refused::NullString),
                        Some(t) if t.to_str().is_err() => Err(Refused::NotUtf8),
                        Some(_) => Ok(()),
                    };
                    strings.push(s);
                    check
                }
            };
            checks.push(check);
        }
        if refusal.is_none() {
            for (i, check) in checks.into_iter().enumerate() {
                let Some((block, j)) = target(i) else {
                    continue;
                };
                if let Some(s) = state
                    && !settable(block, s)
                {
                    refusal = Some(format!("\"{}\" cannot be set in {s:?}", block.name(j)));
                } else if let Err(e) = check {
                    refusal = Some(format!("\"{}\": {e}", block.name(j)));
                }
                if refusal.is_some() {
                    break;
                }
            }
        }
        let e = self.expect(k, f, refusal, true);
        // What a refused call must leave as it was (a call that must succeed needs no record).
        let before = if matches!(e, Expect::Accepted) {
            None
        } else {
            self.observe(k)
        };
        let vp = if a.nulls & 1 != 0 {
            null()
        } else {
            vrs.as_ptr()
        };
        let values = a.nulls & 2 != 0;
        let api = self.api;
        let string_ptrs: Vec<*const c_char> = strings
            .iter()
            .map(|s| s.as_ref().map_or(null(), |s| s.as_ptr()))
            .collect();
        fn ptr<T>(null_it: bool, v: &[T]) -> *const T {
            if null_it { null() } else { v.as_ptr() }
        }
        // SAFETY (each arm): `nvr` references behind `vp`, `n` values behind the pointer (or
        // counts the runtime refuses before reading), or NULL; strings NUL-terminated or NULL.
        let status = self.call(k, f, &e, |c| unsafe {
            match a.ty {
                Fmi3Type::Float64 => (api.set_float64)(c, vp, nvr, ptr(values, &reals), n),
                Fmi3Type::Int32 => (api.set_int32)(c, vp, nvr, ptr(values, &ints), n),
                Fmi3Type::Int64 => (api.set_int64)(c, vp, nvr, ptr(values, &longs), n),
                Fmi3Type::Boolean => {
                    (api.set_boolean)(c, vp, nvr, ptr(values, &bools).cast::<bool>(), n)
                }
                Fmi3Type::String => (api.set_string)(c, vp, nvr, ptr(values, &string_ptrs), n),
            }
        });
        if !succeeded(status)
            && let (Some(k), Some(before)) = (k, before)
            && let Some(after) = self.observe(Some(k))
            && let Some(name) = shape.difference(&before.values, &after.values)
        {
            panic!("{} returned {status:?} but changed \"{name}\"", f.c_name());
        }
    }

    /// The getters and setters of types without variables: every value reference is refused.
    pub(super) fn other_type(&mut self, k: Option<usize>, f: F3, a: &Access) {
        let vrs: Vec<u32> = a
            .refs
            .iter()
            .map(|&r| self.shape.resolve(r, a.ty, false))
            .collect();
        let nvr = if a.nulls & 4 != 0 { HUGE } else { vrs.len() };
        let refusal = if nvr == HUGE {
            Some("nValueReferences is 2^40".to_owned())
        } else if a.nulls & 1 != 0 && nvr > 0 {
            Some("valueReferences is NULL".to_owned())
        } else if nvr > 0 {
            Some(format!("this FMU has no variables of {}", f.c_name()))
        } else {
            None
        };
        let e = self.expect(k, f, refusal, true);
        // The runtime reads no value: the arrays hold a pattern that must stay as it is.
        const PATTERN: u64 = 0x5eed_5eed_5eed_5eed;
        let room = vrs.len().max(1) * 2;
        let mut words = vec![PATTERN; room];
        let mut sizes = vec![PATTERN as usize; room];
        let (w, sz) = (words.as_mut_ptr(), sizes.as_mut_ptr());
        let wc = w.cast_const();
        let vp = if a.nulls & 1 != 0 {
            null()
        } else {
            vrs.as_ptr()
        };
        let n = vrs.len();
        let api = self.api;
        // SAFETY (each arm): `nvr` references behind `vp` (or a count the runtime refuses first),
        // and `room` >= 2 n aligned words behind `w` and `sz` for any element type.
        let status = self.call(k, f, &e, |c| unsafe {
            match f {
                F3::GetFloat32 => (api.get_float32)(c, vp, nvr, w.cast(), n),
                F3::GetInt8 => (api.get_int8)(c, vp, nvr, w.cast(), n),
                F3::GetUInt8 => (api.get_uint8)(c, vp, nvr, w.cast(), n),
                F3::GetInt16 => (api.get_int16)(c, vp, nvr, w.cast(), n),
                F3::GetUInt16 => (api.get_uint16)(c, vp, nvr, w.cast(), n),
                F3::GetUInt32 => (api.get_uint32)(c, vp, nvr, w.cast(), n),
                F3::GetUInt64 => (api.get_uint64)(c, vp, nvr, w.cast(), n),
                F3::GetBinary => (api.get_binary)(c, vp, nvr, sz, w.cast(), n),
                F3::GetClock => (api.get_clock)(c, vp, nvr, w.cast()),
                F3::SetFloat32 => (api.set_float32)(c, vp, nvr, wc.cast(), n),
                F3::SetInt8 => (api.set_int8)(c, vp, nvr, wc.cast(), n),
                F3::SetUInt8 => (api.set_uint8)(c, vp, nvr, wc.cast(), n),
                F3::SetInt16 => (api.set_int16)(c, vp, nvr, wc.cast(), n),
                F3::SetUInt16 => (api.set_uint16)(c, vp, nvr, wc.cast(), n),
                F3::SetUInt32 => (api.set_uint32)(c, vp, nvr, wc.cast(), n),
                F3::SetUInt64 => (api.set_uint64)(c, vp, nvr, wc.cast(), n),
                F3::SetBinary => (api.set_binary)(c, vp, nvr, sz, wc.cast(), n),
                F3::SetClock => (api.set_clock)(c, vp, nvr, wc.cast()),
                other => unreachable!("{other:?} is no getter or setter of OTHER_TYPES"),
            }
        });
        assert!(
            words.iter().all(|&x| x == PATTERN) && sizes.iter().all(|&x| x == PATTERN as usize),
            "{} returned {status:?} and wrote into the importer's arrays",
            f.c_name()
        );
    }

    // --- Steps ---

    pub(super) fn step(&mut self, k: Option<usize>, when: When, h: f64, nulls: u8) -> Status {
        let clock = k.and_then(|k| self.live[k].clock);
        let now = clock.map(|c| c.time);
        let t = match when {
            When::Now => now.unwrap_or(0.0),
            When::Near => now.map_or(0.0, |t| t + 1e-12 * (1.0 + t.abs())),
            When::Far => now.map_or(1.0, |t| t + 1e-3 * (1.0 + t.abs())),
            When::At(t) => t,
        };
        let refusal = if nulls & 15 != 0 {
            Some("an out argument is NULL".to_owned())
        } else if !(h.is_finite() && h > 0.0) {
            Some(format!(
                "communicationStepSize {h} is not positive and finite"
            ))
        } else if !t.is_finite() {
            Some(format!("currentCommunicationPoint {t} is not finite"))
        } else if matches!(when, When::Far) && now.is_some() {
            Some(format!(
                "currentCommunicationPoint {t} s is not the instance's time {now:?} s"
            ))
        } else if let Some(stop) = clock.and_then(|c| c.stop)
            && t + h > stop + 1e-6 * (1.0 + stop.abs())
        {
            Some(format!(
                "a step from {t} s by {h} s passes stopTime {stop} s"
            ))
        } else {
            None
        };
        // A step refused before the model runs must change nothing.
        let before = if refusal.is_some() || self.gate(k, F3::DoStep).is_some() {
            self.observe(k)
        } else {
            None
        };
        let e = self.expect(k, F3::DoStep, refusal, false);
        let mut flags = [u8::FILL; 3];
        let mut last = f64::FILL;
        let fp = flags.as_mut_ptr();
        let out = |bit: u8, p: *mut u8| {
            if nulls & bit != 0 {
                null_mut()
            } else {
                p.cast::<bool>()
            }
        };
        let (p0, p1, p2) = (
            out(1, fp),
            out(2, fp.wrapping_add(1)),
            out(4, fp.wrapping_add(2)),
        );
        let pl = if nulls & 8 != 0 {
            null_mut()
        } else {
            &mut last as *mut f64
        };
        let api = self.api;
        // SAFETY: the out pointers are writable or NULL.
        let status = self.call(k, F3::DoStep, &e, |c| unsafe {
            (api.do_step)(c, t, h, false, p0, p1, p2, pl)
        });
        if succeeded(status) {
            assert_eq!(
                flags, [0; 3],
                "fmi3DoStep's eventHandlingNeeded, terminateSimulation, earlyReturn after fmi3OK (a C bool is 0 or 1; shoal's are false)"
            );
            assert!(
                last.same(t + h),
                "fmi3DoStep from {t} s by {h} s: lastSuccessfulTime {last} s"
            );
            if let Some(k) = k {
                self.live[k].clock = clock.map(|c| Clock { time: t + h, ..c });
            }
        } else if let (Some(before), Some(after)) = (before, self.observe(k)) {
            let changed = self.shape.difference(&before.values, &after.values);
            assert!(
                changed.is_none() && before.time.same(after.time),
                "a refused fmi3DoStep changed {changed:?} or the time ({} s to {} s)",
                before.time,
                after.time
            );
        }
        status
    }
}

/// Why a setter must refuse one value of a fuzzed call: the log line names it.
#[derive(Debug, thiserror::Error)]
enum Refused {
    /// The table's value check.
    #[error(transparent)]
    Value(crate::table::ValueError),
    /// An Int64 enumeration value beyond Int32.
    #[error("{value} does not fit the Int32 items are stored in")]
    Int64 {
        /// The value.
        value: i64,
    },
    /// A NULL string.
    #[error("a string value is NULL")]
    NullString,
    /// A string that is not UTF-8.
    #[error("a string value is not UTF-8")]
    NotUtf8,
}
