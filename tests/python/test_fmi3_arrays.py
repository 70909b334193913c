"""FMI 3.0 arrays against FMI 2.0 scalars, on the same binary: an instance of the FMI 3.0
export driven through the fmi3 functions (whole variables, one call per type) and one of the
FMI 2.0 export driven through the fmi2 functions (every scalar by its own value reference),
given the same inputs and steps, hold the same doubles, integers, booleans and strings, element
by element in row-major order. FMI 2.0's scalars are the independent truth here: they predate the
FMI 3.0 layer and are validated by fmpy and the other checkers. The FMI 3.0 description's
variables are checked against the contract's rule applied to the FMI 2.0 one."""

from ctypes import byref, c_char_p, c_double, c_int, c_void_p

import pytest

from conftest import registry

import fmi2_raw
from fmi3_raw import OK, WARNING, RawFmu3, TYPES, fmus20_fmi3, variables_from_fmi2  # noqa: F401


@pytest.mark.parametrize("name", registry())
def test_arrays_hold_what_the_scalars_hold(fmus20, fmus20_fmi3, tmp_path, name):
    f2 = fmi2_raw.RawFmu(fmus20 / f"{name}.fmu", tmp_path / "fmi2")
    f3 = RawFmu3(fmus20_fmi3 / f"{name}.fmu", tmp_path / "fmi3")
    assert f3.md.fmiVersion == "3.0"
    # The contract: one variable per block, named without indices, valued by its first element's
    # FMI 2.0 reference, plus the independent variable after all of them.
    def key(v):
        return v.name, v.vr, v.type, v.causality, v.variability, v.count

    assert [key(v) for v in f3.variables if v.name != "time"] == [key(v) for v in variables_from_fmi2(f2.md)]
    time = f3.var["time"]
    assert (time.vr, time.causality) == (len(f2.md.modelVariables), "independent")
    c2, c3 = f2.instantiate(), f3.instantiate()
    assert c2 and c3
    assert f2.SetupExperiment(c2, 0, 0.0, 0.0, 1, 100.0) == OK and f2.EnterInitializationMode(c2) == OK
    assert f3.EnterInitializationMode(c3, False, 0.0, 0.0, True, 100.0) == OK
    assert f2.ExitInitializationMode(c2) in (OK, WARNING) and f3.ExitInitializationMode(c3) in (OK, WARNING)
    inputs = [v for v in f3.variables if v.causality == "input" and v.type == "Real"]
    # reference.fmu has no input: its outputs are a function of time, compared all the same.
    assert inputs or not [v for v in f3.variables if v.causality == "input"], name
    compared = 0
    for step in range(5):
        # Perturb every Real input a little, differently per element, through both interfaces.
        for v in inputs:
            scalars = fmi2_raw.vrs(*range(v.vr, v.vr + v.count))
            now = (c_double * v.count)()
            assert f2.GetReal(c2, scalars, v.count, now) == OK
            new = [x + 1e-3 * (k + 1) * (step + 1) for k, x in enumerate(now)]
            if f2.SetReal(c2, scalars, v.count, fmi2_raw.reals(*new)) != OK:
                pytest.fail(f"{name}: fmi2SetReal of {v.name} refused {new}: {f2.log[-1]}")
            assert f3.set(c3, [v.name], new) == OK, f3.log[-1]
        assert f2.DoStep(c2, 0.1 * step, 0.1, 1) in (OK, WARNING)
        assert f3.do_step(c3, 0.1 * step, 0.1)[0] in (OK, WARNING)
        status, (t,) = f3.get(c3, ["time"])
        assert (status, t) == (OK, 0.1 * step + 0.1)
        for v in f3.variables:
            if v.name == "time":
                continue
            scalars = fmi2_raw.vrs(*range(v.vr, v.vr + v.count))
            if v.type == "Real":
                out2 = (c_double * v.count)()
                assert f2.GetReal(c2, scalars, v.count, out2) == OK
                expected = list(out2)
            elif v.type in ("Integer", "Enumeration"):
                out2 = (c_int * v.count)()
                assert f2.GetInteger(c2, scalars, v.count, out2) == OK
                expected = list(out2)
            elif v.type == "Boolean":
                out2 = (c_int * v.count)()
                assert f2.GetBoolean(c2, scalars, v.count, out2) == OK
                expected = [bool(b) for b in out2]
            else:
                out2 = (c_char_p * v.count)()
                assert f2.GetString(c2, scalars, v.count, out2) == OK
                expected = list(out2)
            status, got = f3.get(c3, [v.name])
            assert status == OK, f3.log[-1]
            assert got == expected, (name, v.name, step)
            compared += v.count
    # All variables in one fmi3GetFloat64 call: the blocks one after the other.
    reals = [v for v in f3.variables if v.type == "Real"]
    status, together = f3.get(c3, [v.name for v in reals])
    assert status == OK
    one_by_one = [x for v in reals for x in f3.get(c3, [v.name])[1]]
    assert together == one_by_one
    assert compared == 5 * sum(v.count for v in f3.variables if v.name != "time")
    # And the FMU states of both interfaces serialise to the same bytes.
    s2, s3 = c_void_p(), c_void_p()
    assert f2.GetFMUstate(c2, byref(s2)) == OK and f3.GetFMUState(c3, byref(s3)) == OK
    n2, n3 = fmi2_raw.c_size_t(), fmi2_raw.c_size_t()
    assert f2.SerializedFMUstateSize(c2, s2, byref(n2)) == OK and f3.SerializedFMUStateSize(c3, s3, byref(n3)) == OK
    b2, b3 = (fmi2_raw.c_char * n2.value)(), (TYPES["UInt8"] * n3.value)()
    assert f2.SerializeFMUstate(c2, s2, b2, n2.value) == OK and f3.SerializeFMUState(c3, s3, b3, n3.value) == OK
    assert bytes(b2) == bytes(b3)
    f2.FreeFMUstate(c2, byref(s2))
    f3.FreeFMUState(c3, byref(s3))
    f2.FreeInstance(c2)
    f3.FreeInstance(c3)
