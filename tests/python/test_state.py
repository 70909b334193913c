"""FMU state round trips through fmpy, for every FMU: get/set replays bit-identically;
serialize, free the instance, deserialize into a new one and continue equals the
uninterrupted run; foreign, truncated or corrupted buffers are refused."""

import numpy as np
import pytest

from conftest import registry
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave


@pytest.fixture(params=registry())
def env(request, fmus20, tmp_path):
    fmu = str(fmus20 / f"{request.param}.fmu")
    md = read_model_description(fmu)
    d = extract(fmu, str(tmp_path / "x"))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    inputs = [v.valueReference for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    return md, d, vr, inputs, outputs


def new(env, name="s"):
    md, d, vr, _, _ = env
    s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName=name)
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    if "source[1].velocity[1]" in vr:
        # field.fmu: the time-varying kind, so that the outputs depend on the time state.
        s.setInteger([vr["kind"]], [3])
        s.setReal([vr["source[1].velocity[1]"], vr["source[2].amplitude_rate"]], [0.3, -0.004])
    if "tide.period" in vr:
        # current.fmu: a tide (kind 2) of 10 s with shear, so that the outputs depend on the time
        # and the inputs.
        s.setInteger([vr["kind"]], [2])
        s.setReal([vr["tide.amplitude[1]"], vr["tide.period"], vr["shear[1]"]], [0.2, 10.0, 0.01])
    s.exitInitializationMode()
    return s


def steps(env, s, j0, n, h=0.1):
    """Steps j0 .. j0+n-1 of one run: t = j h, so a continued run sees the very same times."""
    _, _, _, inputs, outputs = env
    rows = []
    for j in range(j0, j0 + n):
        t = j * h
        s.setReal(inputs, list(np.cos(np.arange(len(inputs)) + 0.3 * t) * 2.0))
        s.doStep(t, h)
        rows.append(s.getReal(outputs))
    return np.array(rows)


def test_get_step_set_step_is_bit_identical(env):
    s = new(env)
    state = s.getFMUstate()
    first = steps(env, s, 0, 100)
    s.setFMUstate(state)
    again = steps(env, s, 0, 100)
    assert first.tobytes() == again.tobytes()
    assert np.isfinite(first).all()
    assert np.ptp(first, axis=0).max() > 0, "outputs must change over the run for this to mean anything"
    s.freeFMUstate(state)
    s.terminate()
    s.freeInstance()


def test_serialize_free_new_deserialize_continue(env):
    reference = new(env, "ref")
    whole = steps(env, reference, 0, 200)
    reference.terminate()
    reference.freeInstance()

    a = new(env, "a")
    head = steps(env, a, 0, 100)
    state = a.getFMUstate()
    blob = a.serializeFMUstate(state)
    a.freeFMUstate(state)
    a.terminate()
    a.freeInstance()

    b = new(env, "b")
    restored = b.deSerializeFMUstate(blob)
    b.setFMUstate(restored)
    b.freeFMUstate(restored)
    tail = steps(env, b, 100, 100)
    assert np.concatenate([head, tail]).tobytes() == whole.tobytes()

    for bad in (blob[:-1], blob[:20], b"NOTSHOAL" + blob[8:], blob[:-9] + bytes([blob[-9] ^ 1]) + blob[-8:]):
        with pytest.raises(FMICallException):
            b.deSerializeFMUstate(bad)
        b.reset()
    b.freeInstance()
