"""The FMI 3.0 misuse matrix, against the real FMU binaries through ctypes (fmi3_raw): every
fmi3 function called in every state where FMI 3.0 forbids it returns fmi3Error and logs a line
naming the function; NULL and foreign pointers, unknown and element value references, wrong
nValues, NaN, huge counts and inputs, absurd steps, a wrong token and a panic are handled with
the right status and a log line, and the process lives on. The functions shoal does not
support (Model Exchange, Scheduled Execution, Event and Configuration Mode, clocks, other
types) answer fmi3Error in every state. The variables are picked from each FMU's description."""

import math
from ctypes import byref, c_bool, c_char_p, c_double, c_int32, c_size_t, c_uint, c_uint8, c_void_p

import pytest

from conftest import registry

import fmi2_raw
from fmi3_raw import (ERROR, FATAL, LOGGER, OK, TYPES, WARNING, ClockUpdate, IntermediateUpdate, LogMessage,
                      Preemption, RawFmu3, array, field_fmi3_with_test_hooks, fmus20_fmi3, reals, vrs)  # noqa: F401

STATES = ["instantiated", "initialization", "stepMode", "terminated", "error", "fatal"]
# After an fmi3Error the instance is Terminated (FMI 3.0 section 2.3): "error" is that state.
ALIVE = set(STATES) - {"fatal"}
READ = ALIVE
WRITE = {"instantiated", "initialization", "stepMode"}
SUPPORTED = {
    "SetDebugLogging": ALIVE,
    "EnterInitializationMode": {"instantiated"},
    "ExitInitializationMode": {"initialization"},
    "Terminate": {"stepMode"},
    "Reset": ALIVE,
    "GetFloat64": READ, "GetInt32": READ, "GetInt64": READ, "GetBoolean": READ, "GetString": READ,
    "SetFloat64": WRITE, "SetInt32": WRITE, "SetInt64": WRITE, "SetBoolean": WRITE, "SetString": WRITE,
    "GetFMUState": ALIVE, "SetFMUState": ALIVE, "FreeFMUState": ALIVE,
    "SerializedFMUStateSize": ALIVE, "SerializeFMUState": ALIVE, "DeserializeFMUState": ALIVE,
    "DoStep": {"stepMode"},
}
# Getters and setters of the types no shoal variable has: the state is checked, then the value
# reference (a Float64 variable's) is refused naming its real type.
OTHER_TYPES = ["Float32", "Int8", "UInt8", "Int16", "UInt16", "UInt32", "UInt64"]
REFUSED_VALUES = [f"{k}{t}" for k in ("Get", "Set") for t in OTHER_TYPES + ["Binary", "Clock"]]
# Everything else shoal's Co-Simulation FMUs (hasEventMode="false", no clocks, no structural
# parameters) never allow.
NEVER = [
    "EnterEventMode", "EnterStepMode", "EnterConfigurationMode", "ExitConfigurationMode",
    "GetNumberOfVariableDependencies", "GetVariableDependencies", "GetDirectionalDerivative",
    "GetAdjointDerivative", "GetIntervalDecimal", "GetIntervalFraction", "GetShiftDecimal",
    "GetShiftFraction", "SetIntervalDecimal", "SetIntervalFraction", "SetShiftDecimal", "SetShiftFraction",
    "EvaluateDiscreteStates", "UpdateDiscreteStates", "EnterContinuousTimeMode", "CompletedIntegratorStep",
    "SetTime", "SetContinuousStates", "GetContinuousStateDerivatives", "GetEventIndicators",
    "GetContinuousStates", "GetNominalsOfContinuousStates", "GetNumberOfEventIndicators",
    "GetNumberOfContinuousStates", "GetOutputDerivatives", "ActivateModelPartition",
]
# Every function taking an instance: the 75 less GetVersion and the three instantiations.
assert len(SUPPORTED) + len(REFUSED_VALUES) + len(NEVER) + 1 == 75 - 4

FMUS = [*registry(), "field-hooks"]


@pytest.fixture(scope="session")
def unpacked(fmus20_fmi3, field_fmi3_with_test_hooks, tmp_path_factory):
    """Each FMU of the 20-agent FMI 3.0 export unpacked and loaded once (as in test_misuse.py)."""
    loaded = {}

    def get(name):
        if name not in loaded:
            path = field_fmi3_with_test_hooks if name == "field-hooks" else fmus20_fmi3 / f"{name}.fmu"
            loaded[name] = RawFmu3(path, tmp_path_factory.mktemp(f"unpacked3-{name}"))
            loaded[name].test_hooks = name == "field-hooks"
        return loaded[name]

    return get


@pytest.fixture(params=FMUS)
def any_fmu(request, unpacked):
    return unpacked(request.param)


@pytest.fixture()
def hooked(unpacked):
    """field.fmu with its test hook, which panics on request (for the fatal state)."""
    return unpacked("field-hooks")


def pick(f, causality, types=("Real",), variability=None, array_only=False):
    for v in f.variables:
        if v.causality == causality and v.type in types and (variability is None or v.variability == variability) \
                and (not array_only or v.count > 1):
            return v
    return None


def states_of(f):
    return STATES if f.test_hooks else [s for s in STATES if s != "fatal"]


def reach(f, state):
    """A new instance in `state`, and a valid FMU state (pointer, serialized bytes) of it."""
    c = f.instantiate()
    assert c, f.log[-3:]
    snap = c_void_p()
    assert f.GetFMUState(c, byref(snap)) == OK
    size = c_size_t()
    assert f.SerializedFMUStateSize(c, snap, byref(size)) == OK
    buf = (c_uint8 * size.value)()
    assert f.SerializeFMUState(c, snap, buf, size.value) == OK
    if state != "instantiated":
        assert f.EnterInitializationMode(c, False, 0.0, 0.0, True, 100.0) == OK
    if state in ("stepMode", "terminated", "error", "fatal"):
        assert f.ExitInitializationMode(c) in (OK, WARNING)
    if state == "terminated":
        assert f.Terminate(c) == OK
    if state == "error":
        assert f.do_step(c, 0.0, -1.0)[0] == ERROR
    if state == "fatal":
        with fmi2_raw.panic_on_step():
            assert f.do_step(c, 0.0, 0.1)[0] == FATAL
    return c, snap, buf


def one(f, types, causality=("input", "parameter", "output", "local"), settable=False):
    """A variable of one of `types` as (vr array, count), or (None, 0) when the FMU has none; with
    `settable`, one that may be set in every state of WRITE (an input or a tunable parameter)."""
    for v in f.variables:
        if v.type in types and v.causality in causality:
            if settable and not (v.causality == "input" or v.variability == "tunable"):
                continue
            return vrs(v.vr), v.count
    return None, 0


def get_then_set(f, c, type_, ref, n):
    """Sets a variable to what it holds (valid in every state where setting is legal)."""
    ctype = TYPES[type_]
    buf = (ctype * max(n, 1))()
    getattr(f.lib, f"fmi3Get{type_}")(c, ref, 1 if n else 0, buf, n)
    if type_ == "String":
        buf = array(c_char_p, *[(s or b"") for s in buf[:n]]) if n else buf
    return getattr(f.lib, f"fmi3Set{type_}")(c, ref, 1 if n else 0, buf, n)


def call(f, name, c, snap, buf):
    """Calls fmi3<name> with arguments that are valid apart from the state."""
    real_in = pick(f, "input") or pick(f, "parameter", variability="tunable")
    out = pick(f, "output")
    x, nx = vrs(real_in.vr), real_in.count
    y, ny = vrs(out.vr), out.count
    fresh = c_void_p()
    d = (c_double * 64)()
    flags = [c_bool() for _ in range(5)]
    refs = {
        "Float64": (x, nx), "Int32": one(f, ("Integer",), settable=name.startswith("Set")),
        "Int64": one(f, ("Enumeration",), settable=name.startswith("Set")),
        "Boolean": one(f, ("Boolean",), settable=name.startswith("Set")),
        "String": one(f, ("String",), settable=name.startswith("Set")),
    }

    def get(t):
        ref, n = refs[t]
        return getattr(f.lib, f"fmi3Get{t}")(c, ref, 1 if n else 0, (TYPES[t] * max(n, 1))(), n)

    calls = {
        "SetDebugLogging": lambda: f.SetDebugLogging(c, True, 0, None),
        "EnterInitializationMode": lambda: f.EnterInitializationMode(c, False, 0.0, 0.0, False, 0.0),
        "ExitInitializationMode": lambda: f.ExitInitializationMode(c),
        "Terminate": lambda: f.Terminate(c),
        "Reset": lambda: f.Reset(c),
        **{f"Get{t}": (lambda t=t: get(t)) for t in refs},
        **{f"Set{t}": (lambda t=t: get_then_set(f, c, t, *refs[t])) for t in refs},
        "GetFMUState": lambda: f.GetFMUState(c, byref(fresh)),
        "SetFMUState": lambda: f.SetFMUState(c, snap),
        "FreeFMUState": lambda: f.FreeFMUState(c, byref(fresh)),
        "SerializedFMUStateSize": lambda: f.SerializedFMUStateSize(c, snap, byref(c_size_t())),
        "SerializeFMUState": lambda: f.SerializeFMUState(c, snap, buf, len(buf)),
        "DeserializeFMUState": lambda: f.DeserializeFMUState(c, buf, len(buf), byref(fresh)),
        "DoStep": lambda: f.do_step(c, 0.0, 0.1)[0],
        **{f"Get{t}": (lambda t=t: getattr(f.lib, f"fmi3Get{t}")(c, x, 1, (TYPES[t] * nx)(), nx))
           for t in OTHER_TYPES},
        **{f"Set{t}": (lambda t=t: getattr(f.lib, f"fmi3Set{t}")(c, x, 1, (TYPES[t] * nx)(), nx))
           for t in OTHER_TYPES},
        "GetBinary": lambda: f.GetBinary(c, x, 1, (c_size_t * nx)(), (c_void_p * nx)(), nx),
        "SetBinary": lambda: f.SetBinary(c, x, 1, (c_size_t * nx)(), (c_void_p * nx)(), nx),
        "GetClock": lambda: f.GetClock(c, x, 1, (c_bool * 1)()),
        "SetClock": lambda: f.SetClock(c, x, 1, (c_bool * 1)()),
        "EnterEventMode": lambda: f.EnterEventMode(c),
        "EnterStepMode": lambda: f.EnterStepMode(c),
        "EnterConfigurationMode": lambda: f.EnterConfigurationMode(c),
        "ExitConfigurationMode": lambda: f.ExitConfigurationMode(c),
        "GetNumberOfVariableDependencies": lambda: f.GetNumberOfVariableDependencies(c, out.vr, byref(c_size_t())),
        "GetVariableDependencies": lambda: f.GetVariableDependencies(
            c, out.vr, (c_size_t * 4)(), vrs(0, 0, 0, 0), (c_size_t * 4)(), (c_uint * 4)(), 4),
        "GetDirectionalDerivative": lambda: f.GetDirectionalDerivative(c, y, 1, x, 1, reals(*[1.0] * nx), nx, d, ny),
        "GetAdjointDerivative": lambda: f.GetAdjointDerivative(c, y, 1, x, 1, reals(*[1.0] * ny), ny, d, nx),
        "GetIntervalDecimal": lambda: f.GetIntervalDecimal(c, y, 1, d, (c_uint * 1)()),
        "GetIntervalFraction": lambda: f.GetIntervalFraction(c, y, 1, None, None, None),
        "GetShiftDecimal": lambda: f.GetShiftDecimal(c, y, 1, d),
        "GetShiftFraction": lambda: f.GetShiftFraction(c, y, 1, None, None),
        "SetIntervalDecimal": lambda: f.SetIntervalDecimal(c, y, 1, d),
        "SetIntervalFraction": lambda: f.SetIntervalFraction(c, y, 1, None, None),
        "SetShiftDecimal": lambda: f.SetShiftDecimal(c, y, 1, d),
        "SetShiftFraction": lambda: f.SetShiftFraction(c, y, 1, None, None),
        "EvaluateDiscreteStates": lambda: f.EvaluateDiscreteStates(c),
        "UpdateDiscreteStates": lambda: f.UpdateDiscreteStates(c, *[byref(b) for b in flags], byref(c_double())),
        "EnterContinuousTimeMode": lambda: f.EnterContinuousTimeMode(c),
        "CompletedIntegratorStep": lambda: f.CompletedIntegratorStep(c, True, byref(flags[0]), byref(flags[1])),
        "SetTime": lambda: f.SetTime(c, 0.0),
        "SetContinuousStates": lambda: f.SetContinuousStates(c, d, 0),
        "GetContinuousStateDerivatives": lambda: f.GetContinuousStateDerivatives(c, d, 0),
        "GetEventIndicators": lambda: f.GetEventIndicators(c, d, 0),
        "GetContinuousStates": lambda: f.GetContinuousStates(c, d, 0),
        "GetNominalsOfContinuousStates": lambda: f.GetNominalsOfContinuousStates(c, d, 0),
        "GetNumberOfEventIndicators": lambda: f.GetNumberOfEventIndicators(c, byref(c_size_t())),
        "GetNumberOfContinuousStates": lambda: f.GetNumberOfContinuousStates(c, byref(c_size_t())),
        "GetOutputDerivatives": lambda: f.GetOutputDerivatives(c, y, 1, (c_int32 * ny)(*[1] * ny), d, ny),
        "ActivateModelPartition": lambda: f.ActivateModelPartition(c, 0, 0.0),
    }
    return calls[name]()


@pytest.mark.parametrize("name", sorted(SUPPORTED))
def test_illegal_states_return_error_and_log(any_fmu, name):
    fmu = any_fmu
    checked = 0
    states = states_of(fmu)
    for state in states:
        c, snap, buf = reach(fmu, state)
        mark = len(fmu.log)
        status = call(fmu, name, c, snap, buf)
        lines = fmu.lines_since(mark)
        if state in SUPPORTED[name]:
            assert status in (OK, WARNING), f"fmi3{name} in {state}: {status} {lines}"
        else:
            assert status == ERROR, f"fmi3{name} in {state} returned {status}"
            assert any(f"fmi3{name}: not allowed in state" in m and s == ERROR for _, s, _, m in lines), \
                (state, lines)
            checked += 1
        fmu.FreeFMUState(c, byref(snap))
        fmu.FreeInstance(c)
    assert checked == len([s for s in states if s not in SUPPORTED[name]])


@pytest.mark.parametrize("name", REFUSED_VALUES + NEVER)
def test_unsupported_functions_are_errors_in_every_state(any_fmu, name):
    fmu = any_fmu
    real = pick(fmu, "input") or pick(fmu, "parameter", variability="tunable")
    for state in states_of(fmu):
        c, snap, buf = reach(fmu, state)
        mark = len(fmu.log)
        assert call(fmu, name, c, snap, buf) == ERROR, (name, state)
        lines = fmu.lines_since(mark)
        assert any(m.startswith(f"fmi3{name}: ") and s == ERROR and cat == "logStatusError"
                   for _, s, cat, m in lines), (state, lines)
        if name in REFUSED_VALUES and state in (READ if name.startswith("Get") else WRITE):
            wanted = name[3:]
            assert any(f'is Float64 variable "{real.name}", not {wanted}' in m for _, _, _, m in lines), lines
        fmu.FreeFMUState(c, byref(snap))
        fmu.FreeInstance(c)


def test_null_and_foreign_instances_are_errors_not_crashes(any_fmu, unpacked):
    fmu = any_fmu
    for name in sorted(SUPPORTED) + REFUSED_VALUES + NEVER:
        assert call(fmu, name, None, None, (c_uint8 * 8)()) == ERROR, name
    fmu.FreeInstance(None)
    assert fmu.GetVersion() == b"3.0"
    # An FMI 2.0 instance of the same binary, and an FMI 3.0 instance of another FMU loaded in
    # the same process, are foreign pointers.
    for name in ("fmi2Instantiate", "fmi2FreeInstance"):
        getattr(fmu.lib, name).restype, getattr(fmu.lib, name).argtypes = fmi2_raw.SIGNATURES[name]
    uri = (fmu.dir / "resources").as_uri().encode()
    fmi2_instance = fmu.lib.fmi2Instantiate(b"two", 1, fmu.token, uri, byref(fmi2_raw.CALLBACKS), 0, 1)
    assert fmi2_instance
    other = unpacked("flock" if fmu.md.coSimulation.modelIdentifier != "flock" else "auv")
    theirs = other.instantiate()
    assert theirs
    for c in (fmi2_instance, theirs):
        for name in ("DoStep", "GetFloat64", "Reset", "GetFMUState", "Terminate", "EnterInitializationMode"):
            assert call(fmu, name, c, None, (c_uint8 * 8)()) == ERROR, name
    fmu.FreeInstance(fmi2_instance)  # not an FMI 3.0 instance: ignored, still alive
    fmu.FreeInstance(theirs)  # another FMU's: ignored, still alive
    other_status = other.do_step(theirs, 0.0, 0.1)[0]
    assert other_status == ERROR  # (not initialised) answered by its own FMU, not a crash
    fmu.lib.fmi2FreeInstance(fmi2_instance)
    other.FreeInstance(theirs)


def test_bad_arguments_name_what_is_wrong(any_fmu):
    fmu = any_fmu
    x = pick(fmu, "input") or pick(fmu, "parameter", variability="tunable")
    arr = pick(fmu, "output", array_only=True) or pick(fmu, "input", array_only=True)
    y = pick(fmu, "output")
    fixed = pick(fmu, "parameter", ("Real",), "fixed")
    nx = x.count

    def fresh():
        c, snap, _ = reach(fmu, "stepMode")
        fmu.FreeFMUState(c, byref(snap))
        return c

    def get64(c, refs, n, out=True):
        return fmu.GetFloat64(c, refs, len(refs) if refs is not None else 1, (c_double * n)() if out else None, n)

    cases = [
        ("GetFloat64", lambda c: fmu.GetFloat64(c, None, 1, (c_double * 1)(), 1), "NULL"),
        ("GetFloat64", lambda c: get64(c, vrs(y.vr), y.count, out=False), "NULL"),
        ("SetFloat64", lambda c: fmu.SetFloat64(c, vrs(x.vr), 1, None, nx), "NULL"),
        ("SetString", lambda c: fmu.SetString(c, vrs(0), 1, None, 1), "NULL"),
        ("GetFloat64", lambda c: get64(c, vrs(10**6), 1), "unknown value reference 1000000"),
        ("GetFloat64", lambda c: get64(c, vrs(arr.vr + 1), 1), f'inside array variable "{arr.name}"'),
        ("GetFloat64", lambda c: get64(c, vrs(arr.vr), arr.count - 1), f"nValues = {arr.count - 1}"),
        ("SetFloat64", lambda c: fmu.SetFloat64(c, vrs(x.vr), 1, reals(*[0.0] * (nx + 1)), nx + 1),
         f"nValues = {nx + 1}"),
        ("GetFloat64", lambda c: fmu.GetFloat64(c, vrs(y.vr), 2**40, (c_double * 1)(), 1), "corrupted"),
        ("GetFloat64", lambda c: fmu.GetFloat64(c, vrs(y.vr), 1, (c_double * 1)(), 2**62), "corrupted"),
        ("SetFloat64", lambda c: fmu.SetFloat64(c, vrs(x.vr), 1, reals(*[math.nan] * nx), nx),
         "NaN is not a finite number"),
        ("SetFloat64", lambda c: fmu.SetFloat64(c, vrs(x.vr), 1, reals(*[math.inf] * nx), nx), "not a finite number"),
        ("SetFloat64", lambda c: fmu.SetFloat64(c, vrs(y.vr), 1, reals(*[0.0] * y.count), y.count),
         "causality output"),
        ("GetInt32", lambda c: fmu.GetInt32(c, vrs(y.vr), 1, (c_int32 * y.count)(), y.count), "not Int32"),
        ("GetFloat32", lambda c: fmu.GetFloat32(c, vrs(y.vr), 1, (TYPES["Float32"] * y.count)(), y.count),
         "not Float32"),
        ("DoStep", lambda c: fmu.do_step(c, 0.0, 0.0)[0], "positive"),
        ("DoStep", lambda c: fmu.do_step(c, 0.0, -0.5)[0], "positive"),
        ("DoStep", lambda c: fmu.do_step(c, 0.0, math.nan)[0], "positive"),
        ("DoStep", lambda c: fmu.do_step(c, 0.0, math.inf)[0], "positive"),
        ("DoStep", lambda c: fmu.do_step(c, 3.0, 0.1)[0], "does not match"),
        ("DoStep", lambda c: fmu.do_step(c, 0.0, 150.0)[0], "stopTime"),
        ("DoStep", lambda c: fmu.DoStep(c, 0.0, 0.1, True, None, None, None, None), "is NULL"),
        ("SetDebugLogging", lambda c: fmu.SetDebugLogging(c, True, 1, (c_char_p * 1)(b"logNoSuchThing")),
         "logNoSuchThing"),
    ]
    if fixed is not None:
        cases.append(("SetFloat64", lambda c: get_then_set(fmu, c, "Float64", vrs(fixed.vr), fixed.count),
                      "fixed parameter"))
    for name, f, text in cases:
        c = fresh()
        mark = len(fmu.log)
        assert f(c) == ERROR, (name, text)
        lines = fmu.lines_since(mark)
        assert any(m.startswith(f"fmi3{name}: ") and text in m for _, _, _, m in lines), (name, text, lines)
        fmu.FreeInstance(c)


def test_a_step_too_small_for_the_time_is_refused(any_fmu):
    """At t = 1e20 s a double cannot hold t + 0.01 s: the step is refused, not taken as no step."""
    fmu = any_fmu
    c = fmu.instantiate()
    assert fmu.EnterInitializationMode(c, False, 0.0, 1e20, False, 0.0) == OK
    assert fmu.ExitInitializationMode(c) in (OK, WARNING)
    mark = len(fmu.log)
    status, *_, last = fmu.do_step(c, 1e20, 0.01)
    assert (status, last) == (ERROR, 1e20)
    assert any(m.startswith("fmi3DoStep: ") and "cannot be resolved" in m for _, _, _, m in fmu.lines_since(mark))
    fmu.FreeInstance(c)


def test_instantiation_refuses_with_a_log_line(any_fmu, fmus1, tmp_path):
    fmu = any_fmu

    def refused(text, **kwargs):
        mark = len(fmu.log)
        assert not fmu.instantiate(**kwargs)
        assert any(m.startswith("fmi3InstantiateCoSimulation: ") and text in m and s == ERROR
                   for _, s, _, m in fmu.lines_since(mark)), (text, fmu.lines_since(mark))

    refused("instantiationToken mismatch", token=b"{not-the-token}")
    refused("eventModeUsed = true", event_mode_used=True)
    refused("instanceName is NULL", name=None)
    if fmu.md.coSimulation.modelIdentifier == "field":
        # The 20-agent field.fmu needs its resources and says so (flock.fmu's and auv.fmu's
        # 20-agent configurations are their defaults).
        refused("resourcePath is NULL", resources=False)
    mark = len(fmu.log)
    assert not fmu.lib.fmi3InstantiateCoSimulation(b"x", None, fmu.resource_path(), False, True, False, False,
                                                   None, 0, None, LOGGER, IntermediateUpdate())
    assert any("instantiationToken is NULL" in m for _, _, _, m in fmu.lines_since(mark))
    mark = len(fmu.log)
    assert not fmu.lib.fmi3InstantiateCoSimulation(b"x", fmu.token, fmu.resource_path(), False, True, False, False,
                                                   vrs(0), 1, None, LOGGER, IntermediateUpdate())
    assert any("nRequiredIntermediateVariables = 1" in m for _, _, _, m in fmu.lines_since(mark))
    for kind in ("ModelExchange", "ScheduledExecution"):
        mark = len(fmu.log)
        f = getattr(fmu.lib, f"fmi3Instantiate{kind}")
        extra = [ClockUpdate(), Preemption(), Preemption()] if kind == "ScheduledExecution" else []
        assert not f(b"x", fmu.token, fmu.resource_path(), False, True, None, LOGGER, *extra)
        assert any(m.startswith(f"fmi3Instantiate{kind}: ") and "Co-Simulation only" in m
                   for _, _, _, m in fmu.lines_since(mark))
    # A NULL logger is allowed (nothing is logged), and so is a NULL resourcePath for an FMU of
    # the default configuration (field.fmu's, whose one agent needs no resources).
    assert fmu.lib.fmi3InstantiateCoSimulation(b"x", b"{bad}", None, False, True, False, False, None, 0, None,
                                               LogMessage(), IntermediateUpdate()) is None
    if fmu.md.coSimulation.modelIdentifier != "field":
        return
    one = RawFmu3(fmus1 / f"{fmu.md.coSimulation.modelIdentifier}.fmu", tmp_path / "one")
    c = one.instantiate(resources=False)
    assert c
    assert one.EnterInitializationMode(c, False, 0.0, 0.0, False, 0.0) == OK
    assert one.ExitInitializationMode(c) in (OK, WARNING)
    one.FreeInstance(c)


def test_do_step_out_arguments(any_fmu):
    fmu = any_fmu
    c, snap, _ = reach(fmu, "stepMode")
    assert fmu.do_step(c, 0.0, 0.25) == (OK, False, False, False, 0.25)
    assert fmu.do_step(c, 0.25, 0.5)[4] == 0.75
    status, *_, last = fmu.do_step(c, 0.0, 0.1)
    assert (status, last) == (ERROR, 0.75)
    fmu.FreeFMUState(c, byref(snap))
    fmu.FreeInstance(c)


def test_a_panic_is_fatal_and_the_process_lives(hooked):
    fmu = hooked
    mark = len(fmu.log)
    c, snap, _ = reach(fmu, "fatal")
    assert any(s == FATAL and m.startswith("fmi3DoStep: the model panicked") and "only fmi3FreeInstance" in m
               for _, s, _, m in fmu.lines_since(mark))
    assert fmu.do_step(c, 0.0, 0.1)[0] == ERROR
    assert fmu.Reset(c) == ERROR
    fmu.FreeFMUState(c, byref(snap))
    fmu.FreeInstance(c)
    c2, snap2, _ = reach(fmu, "stepMode")
    assert fmu.do_step(c2, 0.0, 0.1)[0] == OK
    fmu.FreeFMUState(c2, byref(snap2))
    fmu.FreeInstance(c2)


def test_foreign_and_freed_fmu_states_are_refused(any_fmu):
    fmu = any_fmu
    c, snap, buf = reach(fmu, "stepMode")
    d, dsnap, _ = reach(fmu, "stepMode")
    mark = len(fmu.log)
    assert fmu.SetFMUState(c, dsnap) == ERROR  # another instance's
    assert any("is not an FMU state this instance handed out" in m for _, _, _, m in fmu.lines_since(mark))
    fmu.Reset(c)
    garbage = bytes(buf)[:8] + b"\x00" * (len(buf) - 8)
    mark = len(fmu.log)
    out = c_void_p()
    assert fmu.DeserializeFMUState(c, array(c_uint8, *garbage), len(garbage), byref(out)) == ERROR
    assert any(m.startswith("fmi3DeserializeFMUState: ") for _, _, _, m in fmu.lines_since(mark))
    for i, s in ((c, snap), (d, dsnap)):
        fmu.FreeFMUState(i, byref(s))
        fmu.FreeInstance(i)


def test_logging_honours_set_debug_logging(hooked):
    fmu = hooked
    c, snap, _ = reach(fmu, "instantiated")
    status, start = fmu.get(c, ["quadratic.weight"])  # Instantiated: the start values
    assert status == OK
    non_convex = [-1.0] + start[1:]
    assert fmu.set(c, ["quadratic.weight"], non_convex) == OK
    assert fmu.EnterInitializationMode(c, False, 0.0, 0.0, False, 0.0) == OK
    mark = len(fmu.log)
    assert fmu.ExitInitializationMode(c) == WARNING
    lines = fmu.lines_since(mark)
    assert lines and lines[0][2] == "logStatusWarning" and "not positive definite" in lines[0][3]
    assert fmu.Reset(c) == OK
    assert fmu.SetDebugLogging(c, False, 1, (c_char_p * 1)(b"logStatusWarning")) == OK
    fmu.set(c, ["quadratic.weight"], non_convex)
    fmu.EnterInitializationMode(c, False, 0.0, 0.0, False, 0.0)
    mark = len(fmu.log)
    fmu.ExitInitializationMode(c)
    assert fmu.lines_since(mark) == []
    assert fmu.do_step(c, 0.0, -1.0)[0] == ERROR
    assert fmu.lines_since(mark)[0][2] == "logStatusError"
    fmu.FreeFMUState(c, byref(snap))
    fmu.FreeInstance(c)
