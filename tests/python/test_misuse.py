"""The misuse matrix, against the real FMU binaries through ctypes: every fmi2 function
called in every state where FMI 2.0 forbids it returns fmi2Error and logs a line naming the
function; NULL pointers, unknown value references, NaN, bad steps and a panic are handled
with the right status, and the process lives on. Generic tests run on every exported FMU;
the variables they use are picked from each FMU's model description."""

import math
from ctypes import byref, c_char, c_char_p, c_double, c_int, c_size_t, c_void_p

import pytest

from conftest import registry

from fmi2_raw import DISCARD, ERROR, FATAL, OK, PANIC_ON_STEP, RawFmu, ints, panic_on_step, reals, vrs

STATES = ["instantiated", "initialization", "stepComplete", "terminated", "error", "fatal"]
LIVE = {"instantiated", "initialization", "stepComplete", "terminated"}
READ = {"initialization", "stepComplete", "terminated"}
WRITE = {"instantiated", "initialization", "stepComplete"}
# Legal states per function (FMI 2.0 section 4.2.4, with section 2.1.3's strict error state).
LEGAL = {
    "SetDebugLogging": set(STATES) - {"fatal"},
    "SetupExperiment": {"instantiated"},
    "EnterInitializationMode": {"instantiated"},
    "ExitInitializationMode": {"initialization"},
    "Terminate": {"stepComplete"},
    "Reset": set(STATES) - {"fatal"},
    "GetReal": READ, "GetInteger": READ, "GetBoolean": READ, "GetString": READ,
    "SetReal": WRITE, "SetInteger": WRITE, "SetBoolean": WRITE, "SetString": WRITE,
    "GetFMUstate": LIVE, "SerializedFMUstateSize": LIVE, "SerializeFMUstate": LIVE,
    "SetFMUstate": LIVE | {"error"}, "FreeFMUstate": LIVE | {"error"},
    "DeSerializeFMUstate": LIVE | {"error"},
    "GetDirectionalDerivative": set(), "SetRealInputDerivatives": set(),
    "GetRealOutputDerivatives": set(), "CancelStep": set(),
    "DoStep": {"stepComplete"},
    "GetStatus": {"stepComplete", "terminated"}, "GetRealStatus": {"stepComplete", "terminated"},
    "GetIntegerStatus": {"stepComplete", "terminated"},
    "GetBooleanStatus": {"stepComplete", "terminated"},
    "GetStringStatus": {"stepComplete", "terminated"},
}


# field-hooks: field.fmu built with its test hook, which can panic (for the fatal state).
FMUS = [*registry(), "field-hooks"]


@pytest.fixture(scope="session")
def unpacked(fmus20, field_with_test_hooks, tmp_path_factory):
    """Each FMU of the 20-agent export unpacked and loaded once for the whole session. Every
    test makes its own instances, and the binaries keep no globals, so sharing the library is
    what a host does too; unpacking per test would load one more copy per test (the binaries
    are never unloaded, `-z nodelete`) and write hundreds of megabytes."""
    loaded = {}

    def get(name):
        if name not in loaded:
            path = field_with_test_hooks if name == "field-hooks" else fmus20 / f"{name}.fmu"
            loaded[name] = RawFmu(path, tmp_path_factory.mktemp(f"unpacked-{name}"))
            loaded[name].test_hooks = name == "field-hooks"
        return loaded[name]

    return get


@pytest.fixture(params=FMUS)
def any_fmu(request, unpacked):
    return unpacked(request.param)


@pytest.fixture()
def fmu(unpacked):
    """field.fmu with its test hook, which panics on request (for the fatal state)."""
    return unpacked("field-hooks")


def pick(f, causality, types=("Real",), variability=None):
    for v in f.md.modelVariables:
        if v.causality == causality and v.type in types and (variability is None or v.variability == variability):
            return v.valueReference
    return None


def settable_real(f):
    """A Real input, else a tunable Real parameter (reference.fmu has no input): settable in
    every state where setting is legal."""
    vr = pick(f, "input")
    return vr if vr is not None else pick(f, "parameter", variability="tunable")


def states_of(f):
    return STATES if f.test_hooks else [s for s in STATES if s != "fatal"]


def reach(f, state):
    """A new instance in `state`, and a valid FMU state (pointer, serialized bytes) of it."""
    c = f.instantiate()
    assert c
    snap = c_void_p()
    assert f.GetFMUstate(c, byref(snap)) == OK
    size = c_size_t()
    assert f.SerializedFMUstateSize(c, snap, byref(size)) == OK
    buf = (c_char * size.value)()
    assert f.SerializeFMUstate(c, snap, buf, size.value) == OK
    if state != "instantiated":
        assert f.SetupExperiment(c, 0, 0.0, 0.0, 1, 100.0) == OK
        assert f.EnterInitializationMode(c) == OK
    if state in ("stepComplete", "terminated", "error", "fatal"):
        assert f.ExitInitializationMode(c) == OK
    if state == "terminated":
        assert f.Terminate(c) == OK
    if state == "error":
        assert f.DoStep(c, 0.0, -1.0, 1) == ERROR
    if state == "fatal":
        with panic_on_step():
            assert f.DoStep(c, 0.0, 0.1, 1) == FATAL
    return c, snap, buf


def call(f, name, c, snap, buf):
    """Calls fmi2<name> with arguments that are valid apart from the state."""
    x1 = vrs(settable_real(f))
    F1 = vrs(pick(f, "output"))
    int_vr, bool_vr = pick(f, "parameter", ("Integer", "Enumeration")), pick(f, "input", ("Boolean",))
    bool_vr = bool_vr if bool_vr is not None else pick(f, "parameter", ("Boolean",), "tunable")
    kind, n_int = (vrs(int_vr), 1) if int_vr is not None else (None, 0)
    flag, n_bool = (vrs(bool_vr), 1) if bool_vr is not None else (None, 0)
    out_d, out_i, out_s = (c_double * 1)(), (c_int * 1)(), (c_char_p * 1)()
    fresh = c_void_p()
    return {
        "SetDebugLogging": lambda: f.SetDebugLogging(c, 1, 0, None),
        "SetupExperiment": lambda: f.SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0),
        "EnterInitializationMode": lambda: f.EnterInitializationMode(c),
        "ExitInitializationMode": lambda: f.ExitInitializationMode(c),
        "Terminate": lambda: f.Terminate(c),
        "Reset": lambda: f.Reset(c),
        "GetReal": lambda: f.GetReal(c, F1, 1, out_d),
        "GetInteger": lambda: f.GetInteger(c, kind, n_int, out_i),
        "GetBoolean": lambda: f.GetBoolean(c, flag, n_bool, out_i),
        "GetString": lambda: f.GetString(c, None, 0, out_s),
        "SetReal": lambda: f.SetReal(c, x1, 1, reals(1.0)),
        "SetInteger": lambda: f.SetInteger(c, None, 0, None),
        "SetBoolean": lambda: f.SetBoolean(c, flag, n_bool, ints(0)),
        "SetString": lambda: f.SetString(c, None, 0, None),
        "GetFMUstate": lambda: f.GetFMUstate(c, byref(fresh)),
        "SetFMUstate": lambda: f.SetFMUstate(c, snap),
        "FreeFMUstate": lambda: f.FreeFMUstate(c, byref(fresh)),
        "SerializedFMUstateSize": lambda: f.SerializedFMUstateSize(c, snap, byref(c_size_t())),
        "SerializeFMUstate": lambda: f.SerializeFMUstate(c, snap, buf, len(buf)),
        "DeSerializeFMUstate": lambda: f.DeSerializeFMUstate(c, buf, len(buf), byref(fresh)),
        "GetDirectionalDerivative": lambda: f.GetDirectionalDerivative(c, F1, 1, x1, 1, reals(1.0), out_d),
        "SetRealInputDerivatives": lambda: f.SetRealInputDerivatives(c, x1, 1, ints(1), reals(0.0)),
        "GetRealOutputDerivatives": lambda: f.GetRealOutputDerivatives(c, F1, 1, ints(1), out_d),
        "DoStep": lambda: f.DoStep(c, 0.0, 0.1, 1),
        "CancelStep": lambda: f.CancelStep(c),
        "GetStatus": lambda: f.GetStatus(c, 0, byref(c_int())),
        "GetRealStatus": lambda: f.GetRealStatus(c, 2, byref(c_double())),
        "GetIntegerStatus": lambda: f.GetIntegerStatus(c, 0, byref(c_int())),
        "GetBooleanStatus": lambda: f.GetBooleanStatus(c, 3, byref(c_int())),
        "GetStringStatus": lambda: f.GetStringStatus(c, 1, byref(c_char_p())),
    }[name]()


@pytest.mark.parametrize("name", sorted(LEGAL))
def test_illegal_states_return_error_and_log(any_fmu, name):
    fmu = any_fmu
    checked = 0
    states = states_of(fmu)
    for state in states:
        c, snap, buf = reach(fmu, state)
        mark = len(fmu.log)
        status = call(fmu, name, c, snap, buf)
        lines = fmu.lines_since(mark)
        if state in LEGAL[name]:
            assert status in (OK, DISCARD), f"fmi2{name} in {state}: {status} {lines}"
        else:
            assert status == ERROR, f"fmi2{name} in {state} returned {status}"
            assert any(f"fmi2{name}" in m and s == ERROR for _, s, _, m in lines), (state, lines)
            checked += 1
        fmu.FreeFMUstate(c, byref(snap))
        fmu.FreeInstance(c)
    assert checked == len([s for s in states if s not in LEGAL[name]])


def test_error_state_is_left_only_by_reset_or_a_stored_state(any_fmu):
    fmu = any_fmu
    c, snap, _ = reach(fmu, "error")
    assert fmu.DoStep(c, 0.0, 0.1, 1) == ERROR
    assert fmu.SetFMUstate(c, snap) == OK  # snapshot was taken in the instantiated state
    assert fmu.SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == OK
    c2, _, _ = reach(fmu, "error")
    assert fmu.Reset(c2) == OK
    assert fmu.EnterInitializationMode(c2) == OK
    fmu.FreeInstance(c)
    fmu.FreeInstance(c2)


def test_null_component_is_an_error_not_a_crash(any_fmu):
    fmu = any_fmu
    for name in sorted(LEGAL):
        assert call(fmu, name, None, None, (c_char * 8)()) == ERROR, name
    fmu.FreeInstance(None)
    assert fmu.GetVersion() == b"2.0"
    assert fmu.GetTypesPlatform() == b"default"


def test_null_arrays_unknown_references_nan_and_bad_steps(any_fmu):
    fmu = any_fmu
    x_in, y_out = settable_real(fmu), pick(fmu, "output")
    x_name = next(v.name for v in fmu.md.modelVariables if v.valueReference == x_in)
    fixed = pick(fmu, "parameter", ("Real", "Integer", "Enumeration"), "fixed")
    fixed_v = next(v for v in fmu.md.modelVariables if v.valueReference == fixed)
    set_fixed = (lambda c: fmu.SetReal(c, vrs(fixed), 1, reals(float(fixed_v.start)))) if fixed_v.type == "Real" \
        else (lambda c: fmu.SetInteger(c, vrs(fixed), 1, ints(int(fixed_v.start))))
    set_name = "SetReal" if fixed_v.type == "Real" else "SetInteger"
    def fresh():
        c, snap, _ = reach(fmu, "stepComplete")
        fmu.FreeFMUstate(c, byref(snap))
        return c

    cases = [
        ("GetReal", lambda c: fmu.GetReal(c, None, 1, (c_double * 1)()), "NULL"),
        ("GetReal", lambda c: fmu.GetReal(c, vrs(0), 1, None), "NULL"),
        ("SetReal", lambda c: fmu.SetReal(c, None, 2, reals(1.0, 2.0)), "NULL"),
        ("SetString", lambda c: fmu.SetString(c, vrs(0), 1, None), "NULL"),
        ("GetReal", lambda c: fmu.GetReal(c, vrs(10**6), 1, (c_double * 1)()), "unknown value reference 1000000"),
        ("SetReal", lambda c: fmu.SetReal(c, vrs(x_in), 1, reals(math.nan)), x_name),
        ("SetReal", lambda c: fmu.SetReal(c, vrs(x_in), 1, reals(math.inf)), "not a finite number"),
        ("SetReal", lambda c: fmu.SetReal(c, vrs(y_out), 1, reals(0.0)), "causality output"),
        (set_name, set_fixed, "fixed parameter"),
        ("GetInteger", lambda c: fmu.GetInteger(c, vrs(y_out), 1, (c_int * 1)()), "not Integer"),
        ("DoStep", lambda c: fmu.DoStep(c, 0.0, 0.0, 1), "positive"),
        ("DoStep", lambda c: fmu.DoStep(c, 0.0, -0.5, 1), "positive"),
        ("DoStep", lambda c: fmu.DoStep(c, 0.0, math.nan, 1), "positive"),
        ("DoStep", lambda c: fmu.DoStep(c, 3.0, 0.1, 1), "does not match"),
        ("DoStep", lambda c: fmu.DoStep(c, 0.0, 150.0, 1), "stopTime"),
        ("SetDebugLogging", lambda c: fmu.SetDebugLogging(c, 1, 1, (c_char_p * 1)(b"logNoSuchThing")), "logNoSuchThing"),
        ("GetRealStatus", lambda c: fmu.GetRealStatus(c, 9, byref(c_double())), "fmi2StatusKind 9"),
    ]
    for name, f, text in cases:
        c = fresh()
        mark = len(fmu.log)
        assert f(c) == ERROR, (name, text)
        lines = fmu.lines_since(mark)
        assert any(f"fmi2{name}" in m and text in m for _, _, _, m in lines), (name, text, lines)
        fmu.FreeInstance(c)


def test_status_queries(any_fmu):
    fmu = any_fmu
    c, snap, _ = reach(fmu, "stepComplete")
    assert fmu.DoStep(c, 0.0, 0.25, 1) == OK
    t = c_double()
    assert fmu.GetRealStatus(c, 2, byref(t)) == OK and t.value == 0.25
    b = c_int(7)
    assert fmu.GetBooleanStatus(c, 3, byref(b)) == OK and b.value == 0
    assert fmu.GetStatus(c, 0, byref(c_int())) == DISCARD
    fmu.FreeFMUstate(c, byref(snap))
    fmu.FreeInstance(c)


def test_a_panic_is_fatal_and_the_process_lives(fmu):
    c, snap, _ = reach(fmu, "fatal")
    assert any(s == FATAL and "panicked" in m and PANIC_ON_STEP in m for _, s, _, m in fmu.log)
    assert fmu.DoStep(c, 0.0, 0.1, 1) == ERROR
    assert fmu.Reset(c) == ERROR
    fmu.FreeFMUstate(c, byref(snap))
    fmu.FreeInstance(c)
    # Another instance in the same process works.
    c2, snap2, _ = reach(fmu, "stepComplete")
    assert fmu.DoStep(c2, 0.0, 0.1, 1) == OK
    fmu.FreeFMUstate(c2, byref(snap2))
    fmu.FreeInstance(c2)


def test_instantiate_refuses_bad_arguments_with_a_log_line(fmu, fmus1, tmp_path):
    mark = len(fmu.log)
    assert not fmu.instantiate(guid=b"{not-the-guid}")
    assert any("GUID mismatch" in m for _, _, _, m in fmu.lines_since(mark))
    mark = len(fmu.log)
    assert not fmu.lib.fmi2Instantiate(b"x", 0, fmu.md.guid.encode(), fmu.resource_uri(), byref(fmu.callbacks), 0, 1)
    assert any("Co-Simulation only" in m for _, _, _, m in fmu.lines_since(mark))
    assert not fmu.lib.fmi2Instantiate(None, 1, fmu.md.guid.encode(), None, byref(fmu.callbacks), 0, 1)
    assert not fmu.lib.fmi2Instantiate(b"x", 1, fmu.md.guid.encode(), None, None, 0, 1)
    assert not fmu.lib.fmi2Instantiate(b"x", 1, None, None, byref(fmu.callbacks), 0, 1)
    # NULL resource location: the 20-agent FMU needs its resources and says so ...
    mark = len(fmu.log)
    assert not fmu.instantiate(resources=False)
    assert any("fmuResourceLocation is NULL" in m for _, _, _, m in fmu.lines_since(mark))
    # ... while an FMU with the default configuration works without them.
    one = RawFmu(fmus1 / "field.fmu", tmp_path / "one")
    c = one.instantiate(resources=False)
    assert c
    assert one.EnterInitializationMode(c) == OK and one.ExitInitializationMode(c) == OK
    out = (c_double * 1)()
    assert one.GetReal(c, vrs(one.vr["agent[1].F"]), 1, out) == OK
    assert out[0] == 141.5
    one.FreeInstance(c)


def test_logging_uses_the_callback_and_honours_set_debug_logging(fmu):
    c, snap, _ = reach(fmu, "stepComplete")
    # A non-convex quadratic is a warning at initialisation, logged under logStatusWarning.
    fmu.Reset(c)
    assert fmu.SetReal(c, vrs(fmu.vr["quadratic.weight[1]"]), 1, reals(-1.0)) == OK
    fmu.EnterInitializationMode(c)
    mark = len(fmu.log)
    assert fmu.ExitInitializationMode(c) == 1  # fmi2Warning
    lines = fmu.lines_since(mark)
    assert lines and lines[0][2] == "logStatusWarning" and "not positive definite" in lines[0][3]
    assert lines[0][0] == "raw"
    # With warnings switched off the same warning is silent; errors still come through.
    fmu.Reset(c)
    assert fmu.SetDebugLogging(c, 0, 1, (c_char_p * 1)(b"logStatusWarning")) == OK
    fmu.SetReal(c, vrs(fmu.vr["quadratic.weight[1]"]), 1, reals(-1.0))
    fmu.EnterInitializationMode(c)
    mark = len(fmu.log)
    fmu.ExitInitializationMode(c)
    assert fmu.lines_since(mark) == []
    assert fmu.DoStep(c, 0.0, -1.0, 1) == ERROR
    assert fmu.lines_since(mark)[0][2] == "logStatusError"
    fmu.FreeFMUstate(c, byref(snap))
    fmu.FreeInstance(c)


def test_the_product_binary_has_no_test_hook(unpacked):
    """The panic on request exists only in the tests' build: the exported field.fmu steps on."""
    f = unpacked("field")
    c, snap, _ = reach(f, "stepComplete")
    with panic_on_step():
        assert f.DoStep(c, 0.0, 0.1, 1) == OK
    f.FreeFMUstate(c, byref(snap))
    f.FreeInstance(c)
