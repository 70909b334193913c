"""Issue 15, the FMU side, against the real binaries through ctypes: foreign, freed and garbage
FMU states are refused (F1, F2); periods and steps are bounded (F5); an overflowing output is an
error naming it (F8); a corrupted nvr is an error (F10); a start far from t = 0 computes what a
start at 0 does, or is refused (F12); a panic reaches the FMU log and not stderr (F17).

The cases that crashed or hung the process before run in a forked child, so that a regression
shows as a failed test with its signal instead of taking the test run down."""

import os
import struct
import subprocess
import sys
import traceback
from ctypes import addressof, byref, c_char, c_char_p, c_double, c_int, c_size_t, c_void_p

import pytest

from conftest import ROOT, shoal, registry
from fmi2_raw import ERROR, FATAL, OK, RawFmu, ints, reals, vrs

FMUS = registry()
HERE = os.path.dirname(os.path.abspath(__file__))


def in_child(body, timeout=300):
    """Runs body() in a forked child; fails with the child's signal, exit code or traceback."""
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(r)
        code = 0
        try:
            body()
        except BaseException:
            os.write(w, traceback.format_exc().encode())
            code = 1
        os._exit(code)
    os.close(w)
    import select
    ready, _, _ = select.select([r], [], [], timeout)
    if not ready:
        os.kill(pid, 9)
        os.waitpid(pid, 0)
        pytest.fail(f"the child did not finish within {timeout} s (a hang)")
    report = b""
    while chunk := os.read(r, 65536):
        report += chunk
    os.close(r)
    _, status = os.waitpid(pid, 0)
    if os.WIFSIGNALED(status):
        pytest.fail(f"the child died of signal {os.WTERMSIG(status)}")
    assert os.WEXITSTATUS(status) == 0, report.decode()


@pytest.fixture(scope="session")
def unpacked(fmus20, tmp_path_factory):
    loaded = {}

    def get(name):
        if name not in loaded:
            loaded[name] = RawFmu(fmus20 / f"{name}.fmu", tmp_path_factory.mktemp(f"hard-{name}"))
        return loaded[name]

    return get


def started(f, start=0.0):
    c = f.instantiate()
    assert c
    assert f.SetupExperiment(c, 0, 0.0, start, 0, 0.0) == OK
    assert f.EnterInitializationMode(c) == OK
    assert f.ExitInitializationMode(c) == OK
    return c


def serialized(f, c, state):
    size = c_size_t()
    assert f.SerializedFMUstateSize(c, state, byref(size)) == OK
    buf = (c_char * size.value)()
    assert f.SerializeFMUstate(c, state, buf, size.value) == OK
    return bytes(buf)


def refused(f, c, name, call):
    """call() returns fmi2Error with a log line of fmi2<name> saying the state is not ours; the
    instance is then reset, because the error state forbids some state functions."""
    mark = len(f.log)
    assert call() == ERROR, name
    lines = f.lines_since(mark)
    assert any(f"fmi2{name}" in m and "not an FMU state this instance handed out" in m
               for _, s, _, m in lines if s == ERROR), (name, lines)
    assert f.Reset(c) == OK
    assert f.SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == OK


def every_state_function_refuses(f, c, own, bad):
    """Every state function of f on instance c, given the state pointer value `bad` (`own` is a
    state of c, taken before `bad` was freed where it was, so the allocator cannot reuse it)."""
    blob = serialized(f, c, own)
    buf = (c_char * len(blob)).from_buffer_copy(blob)
    p = c_void_p(bad)
    refused(f, c, "SetFMUstate", lambda: f.SetFMUstate(c, p))
    refused(f, c, "FreeFMUstate", lambda: f.FreeFMUstate(c, byref(p)))
    assert p.value == bad, "a refused FreeFMUstate must leave the pointer alone"
    refused(f, c, "SerializedFMUstateSize", lambda: f.SerializedFMUstateSize(c, p, byref(c_size_t())))
    refused(f, c, "SerializeFMUstate", lambda: f.SerializeFMUstate(c, p, buf, len(blob)))
    refused(f, c, "GetFMUstate", lambda: f.GetFMUstate(c, byref(p)))
    # DeSerializeFMUstate treats *FMUstate as output only unless it is one of ours: a new state.
    # (A freed address may come back from the allocator for the new state: it is then ours.)
    q = c_void_p(bad)
    assert f.DeSerializeFMUstate(c, buf, len(blob), byref(q)) == OK
    assert q.value and q.value != own.value
    assert f.SetFMUstate(c, q) == OK
    assert serialized(f, c, q) == blob
    assert f.FreeFMUstate(c, byref(q)) == OK and not q.value


@pytest.mark.parametrize("owner", FMUS)
def test_f1_states_of_other_fmus_instances_freed_and_garbage_are_refused(unpacked, owner):
    others = [unpacked(n) for n in FMUS if n != owner]
    f = unpacked(owner)

    def body():
        c = started(f)
        own = c_void_p()
        assert f.GetFMUstate(c, byref(own)) == OK
        for other in others:
            co = started(other)
            foreign = c_void_p()
            assert other.GetFMUstate(co, byref(foreign)) == OK
            before = serialized(other, co, foreign)
            every_state_function_refuses(f, c, own, foreign.value)
            # The other FMU's state is untouched and still its own.
            assert serialized(other, co, foreign) == before
            assert other.FreeFMUstate(co, byref(foreign)) == OK
            other.FreeInstance(co)
        # A state of another instance of the same FMU: each instance has its own states.
        c2 = started(f)
        theirs = c_void_p()
        assert f.GetFMUstate(c2, byref(theirs)) == OK
        every_state_function_refuses(f, c, own, theirs.value)
        assert f.FreeFMUstate(c2, byref(theirs)) == OK
        f.FreeInstance(c2)
        # A freed state of this instance.
        freed = c_void_p()
        assert f.GetFMUstate(c, byref(freed)) == OK
        stale = freed.value
        assert f.FreeFMUstate(c, byref(freed)) == OK and not freed.value
        every_state_function_refuses(f, c, own, stale)
        # Garbage: an unmapped address, and a buffer of random bytes.
        every_state_function_refuses(f, c, own, 0xDEADBEEF)
        junk = (c_char * 256).from_buffer_copy(os.urandom(256))
        every_state_function_refuses(f, c, own, addressof(junk))
        assert f.FreeFMUstate(c, byref(own)) == OK
        f.FreeInstance(c)

    in_child(body)


@pytest.mark.parametrize("name", FMUS)
def test_f2_deserialize_ignores_garbage_in_its_output_argument(unpacked, name):
    f = unpacked(name)

    def body():
        c = started(f)
        own = c_void_p()
        assert f.GetFMUstate(c, byref(own)) == OK
        blob = serialized(f, c, own)
        buf = (c_char * len(blob)).from_buffer_copy(blob)
        for garbage in (0xDEADBEEF, 0x10, 2**63 + 12345):
            out = c_void_p(garbage)
            assert f.DeSerializeFMUstate(c, buf, len(blob), byref(out)) == OK
            assert out.value not in (None, garbage)
            assert serialized(f, c, out) == blob
            assert f.FreeFMUstate(c, byref(out)) == OK
        # One of its own states is overwritten in place.
        out = c_void_p(own.value)
        assert f.DoStep(c, 0.0, 0.1, 1) == OK
        assert f.DeSerializeFMUstate(c, buf, len(blob), byref(out)) == OK and out.value == own.value
        assert f.FreeFMUstate(c, byref(own)) == OK
        f.FreeInstance(c)

    in_child(body)


GETTERS = {
    "GetReal": (c_double, "Real"), "GetInteger": (c_int, "Integer"),
    "GetBoolean": (c_int, "Boolean"), "GetString": (c_char_p, "String"),
}
SETTERS = {
    "SetReal": (c_double, "Real"), "SetInteger": (c_int, "Integer"),
    "SetBoolean": (c_int, "Boolean"), "SetString": (c_char_p, "String"),
}


@pytest.mark.parametrize("name", FMUS)
def test_f10_a_huge_nvr_is_an_error_on_every_getter_and_setter(unpacked, name):
    f = unpacked(name)

    def body():
        c = started(f)
        vr = vrs(*range(8))
        for func, (ctype, _) in {**GETTERS, **SETTERS}.items():
            for nvr in (2**40, 2**62, 2**64 - 1):
                values = (ctype * 8)()
                if ctype is c_char_p:
                    values = (c_char_p * 8)(*([b"x"] * 8))
                mark = len(f.log)
                status = getattr(f, func)(c, vr, nvr, values)
                lines = f.lines_since(mark)
                assert status == ERROR, (func, nvr, status)
                assert any(f"fmi2{func}" in m and f"nvr = {nvr}" in m for _, _, _, m in lines), (func, lines)
                assert f.Reset(c) == OK
                assert f.EnterInitializationMode(c) == OK and f.ExitInitializationMode(c) == OK
        f.FreeInstance(c)

    in_child(body)


def md_var(f, name):
    return next(v for v in f.md.modelVariables if v.name == name)


def test_f5_periods_have_a_minimum_in_the_xml_and_the_binary(unpacked):
    f = unpacked("auv")
    for name in ("substep", "inner_period", "outer_period"):
        v = md_var(f, name)
        assert v.min is not None and float(v.min) == 1e-6, (name, v.min)
        c = f.instantiate()
        for bad in (1e-9, 1e-12, 5e-324):
            mark = len(f.log)
            assert f.SetReal(c, vrs(v.valueReference), 1, reals(bad)) == ERROR, (name, bad)
            assert any(name in m and "minimum" in m for _, _, _, m in f.lines_since(mark))
            assert f.Reset(c) == OK
        assert f.SetReal(c, vrs(v.valueReference), 1, reals(1e-6)) == OK
        f.FreeInstance(c)


def test_f5_a_step_of_unbounded_work_is_an_error(unpacked):
    auv, flock = unpacked("auv"), unpacked("flock")

    def body():
        for f, h in ((auv, 1e6), (auv, 1e300), (flock, 1e6), (flock, 1e300)):
            c = started(f)
            mark = len(f.log)
            assert f.DoStep(c, 0.0, h, 1) == ERROR, (f.md.modelName, h)
            assert any("fmi2DoStep" in m and "sub-steps" in m for _, _, _, m in f.lines_since(mark))
            f.FreeInstance(c)
        # With the finest period at its minimum, a 10 s step is the most it takes.
        c = auv.instantiate()
        assert auv.SetReal(c, vrs(auv.vr["inner_period"]), 1, reals(1e-6)) == OK
        assert auv.SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == OK
        assert auv.EnterInitializationMode(c) == OK and auv.ExitInitializationMode(c) == OK
        mark = len(auv.log)
        assert auv.DoStep(c, 0.0, 10.5, 1) == ERROR
        assert any("inner_period" in m for _, _, _, m in auv.lines_since(mark))
        auv.FreeInstance(c)

    in_child(body, timeout=120)


def fnv1a64(data: bytes) -> int:
    h = 0xCBF29CE484222325
    for b in data:
        h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def with_checksum(body: bytes) -> bytes:
    return body + struct.pack("<Q", fnv1a64(body))


def test_f5_a_deserialised_state_with_absurd_periods_is_refused(unpacked):
    f = unpacked("auv")

    def body():
        c = started(f)
        state = c_void_p()
        assert f.GetFMUstate(c, byref(state)) == OK
        blob = serialized(f, c, state)
        period = struct.pack("<d", 0.033)  # outer_period
        assert blob.count(period) == 1
        for absurd in (1e-300, 5e-324, 0.0, -1.0):
            crafted = with_checksum(blob[:-8].replace(period, struct.pack("<d", absurd)))
            buf = (c_char * len(crafted)).from_buffer_copy(crafted)
            out = c_void_p()
            mark = len(f.log)
            assert f.DeSerializeFMUstate(c, buf, len(crafted), byref(out)) == ERROR, absurd
            assert any("outer_period" in m for _, _, _, m in f.lines_since(mark))
            assert f.Reset(c) == OK
        f.FreeInstance(c)

    in_child(body, timeout=120)


def test_f5_export_refuses_a_period_below_the_minimum(tmp_path):
    r = shoal("export", "--out", str(tmp_path / "fmu"), "--agents", "1", "--set", "auv:substep=1e-12",
              check=False, timeout=600)
    assert r.returncode != 0
    assert "substep" in r.stderr and "1e-12" in r.stderr and "minimum" in r.stderr, r.stderr
    assert not (tmp_path / "fmu" / "auv.fmu").exists()


def outputs_after(f, c, start, h, n, inputs):
    reals_out = [v.valueReference for v in f.md.modelVariables
                 if v.causality == "output" and v.type == "Real"]
    rows = []
    for k in range(n):
        for vr, value in inputs.items():
            assert f.SetReal(c, vrs(vr), 1, reals(value)) == OK
        assert f.DoStep(c, start + k * h, h, 1) == OK, (start, k)
        out = (c_double * len(reals_out))()
        assert f.GetReal(c, vrs(*reals_out), len(reals_out), out) == OK
        rows.append(bytes(out))
    return rows


@pytest.mark.parametrize("name", FMUS)
def test_f12_a_start_at_1e9_s_computes_what_a_start_at_0_does(unpacked, name):
    f = unpacked(name)
    inputs = {"auv": {f.vr.get("q_ref[1]"): 1.5, f.vr.get("q_ref[2]"): -0.5, f.vr.get("q_ref[3]"): 0.3},
              "flock": {f.vr.get("agent[1].grad[1]"): 0.7, f.vr.get("agent[2].v[2]"): 0.2},
              "field": {f.vr.get("agent[1].x[1]"): 2.0},
              "current": {f.vr.get("agent[1].x[3]"): 2.0},
              "reference": {},
              "swarm": {f.vr.get("vehicle[1].q_ref[1]"): 1.5, f.vr.get("vehicle[2].q_ref[2]"): -0.5}}[name]
    n = 300 if name in ("auv", "swarm") else 50
    # reference.fmu's outputs are a function of absolute time (the helix at t): a start at 1e9 s
    # is another point of its trajectory, so only the error below applies to it.
    if name != "reference":
        runs = {}
        for start in (0.0, 1e9):
            c = started(f, start)
            runs[start] = outputs_after(f, c, start, 0.01, n, inputs)
            f.FreeInstance(c)
        assert runs[1e9] == runs[0.0]
    # Far enough from 0 that 0.01 s cannot be told apart: a clear error, not a vehicle standing still.
    for start in (1e15, 1e20):
        c = started(f, start)
        mark = len(f.log)
        assert f.DoStep(c, start, 0.01, 1) == ERROR
        assert any("cannot be resolved" in m for _, _, _, m in f.lines_since(mark))
        f.FreeInstance(c)
    if name != "reference":
        # At 1e15 s a step of 1/8 s is exact, and so are the results.
        exact = {}
        for start in (0.0, 1e15):
            c = started(f, start)
            exact[start] = outputs_after(f, c, start, 0.125, 8, inputs)
            f.FreeInstance(c)
        assert exact[1e15] == exact[0.0]


def test_f8_outputs_that_overflow_from_finite_inputs_are_errors(unpacked):
    cases = {
        # F = w (x - s)^2 with x = 1e300.
        "field": ({"agent[1].x[1]": 1e300}, False, "agent[1].F"),
        # E = V(q) + k2 sum F + p'p/2 after a step with a gradient of 1e300 (p' = -k2 grad in
        # either coupling; the measured velocity enters the default `reference` coupling only
        # through its tether, which is off by default).
        "flock": ({"agent[1].grad[1]": 1e300}, True, "energy"),
    }
    for name, (inputs, step, output) in cases.items():
        f = unpacked(name)
        c = f.instantiate()
        if name == "auv":
            assert f.SetInteger(c, vrs(f.vr["control"]), 1, ints(2)) == OK
        assert f.SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == OK
        assert f.EnterInitializationMode(c) == OK and f.ExitInitializationMode(c) == OK
        for var, value in inputs.items():
            assert f.SetReal(c, vrs(f.vr[var]), 1, reals(value)) == OK
        if step:
            assert f.DoStep(c, 0.0, 0.01, 1) == OK
        mark = len(f.log)
        out = (c_double * 1)()
        assert f.GetReal(c, vrs(f.vr[output]), 1, out) == ERROR, (name, out[0])
        lines = f.lines_since(mark)
        assert any(f'"{output}"' in m and "overflow" in m for _, _, _, m in lines), (name, lines)
        f.FreeInstance(c)
    # auv.fmu's |q_ref - x| with every component 1e300 (external control: the plant stays at rest)
    # would overflow too, but the step keeps q_ref in the vehicle's state, beyond the 1e12 a state
    # may hold: the step itself is the error, since fmu-core never steps into a state it could
    # not restore (fmi2SetFMUstate, fmi2DeSerializeFMUstate).
    f = unpacked("auv")
    c = f.instantiate()
    assert f.SetInteger(c, vrs(f.vr["control"]), 1, ints(2)) == OK
    assert f.SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == OK
    assert f.EnterInitializationMode(c) == OK and f.ExitInitializationMode(c) == OK
    for k in (1, 2, 3):
        assert f.SetReal(c, vrs(f.vr[f"q_ref[{k}]"]), 1, reals(1e300)) == OK
    mark = len(f.log)
    assert f.DoStep(c, 0.0, 0.01, 1) == ERROR
    lines = f.lines_since(mark)
    assert any("cannot continue from" in m and "1e300" in m for _, _, _, m in lines), lines
    f.FreeInstance(c)


PANIC = """
import pathlib, sys
sys.path.insert(0, {here!r})
from fmi2_raw import RawFmu, panic_on_step, FATAL, OK
f = RawFmu(pathlib.Path({fmu!r}), pathlib.Path({dir!r}))
c = f.instantiate()
assert f.EnterInitializationMode(c) == OK and f.ExitInitializationMode(c) == OK
with panic_on_step():
    assert f.DoStep(c, 0.0, 0.1, 1) == FATAL
print("\\n".join(m for _, _, _, m in f.log))
f.FreeInstance(c)
"""


def test_f17_a_model_panic_reaches_the_log_and_not_stderr(field_with_test_hooks, tmp_path):
    script = PANIC.format(here=HERE, fmu=str(field_with_test_hooks), dir=str(tmp_path / "x"))
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120,
                       env={**os.environ, "RUST_BACKTRACE": "full"})
    assert r.returncode == 0, r.stderr
    assert "panicked" in r.stdout and "SHOAL_TEST_PANIC_ON_STEP" in r.stdout and "fmu.rs" in r.stdout
    assert r.stderr == "", r.stderr
