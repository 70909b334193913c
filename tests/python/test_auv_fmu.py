"""auv.fmu exported by `shoal export --controller`, in fmpy: valid, the docs/design.md §3 interface,
external mode identical to the plant's Rust API over 30 s at a 1 ms communication step, and
the planar unicycle tracking a 5 m circle at 0.5 m/s with the published planar controller."""

import math
import os
import subprocess

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from circle import circle_rms
from conftest import ROOT


def test_fmpy_validation_finds_no_problem(fmus20):
    assert validate_fmu(str(fmus20 / "auv.fmu")) == []


def test_interface_is_the_design_contract(fmus20):
    md = read_model_description(str(fmus20 / "auv.fmu"))
    v = {x.name: x for x in md.modelVariables}
    for k in range(1, 4):
        for name in ("q_ref", "p_ref", "current", "tau_cmd"):
            assert v[f"{name}[{k}]"].causality == "input"
        for name in ("x", "v", "euler", "tau"):
            assert v[f"{name}[{k}]"].causality == "output"
        for name in ("x0", "euler0"):
            assert v[f"{name}[{k}]"].causality == "parameter"
    for k in range(1, 7):
        assert v[f"nu[{k}]"].causality == "output"
    assert v["f_cmd"].causality == "input"
    assert v["f"].causality == "output" and v["track_error"].causality == "output"
    assert v["x[1]"].unit == "m" and v["euler[1]"].unit == "rad" and v["f"].unit == "N"
    assert v["tau[1]"].unit == "N.m" and v["current[1]"].unit == "m/s"
    types = {t.name: [i.name for i in t.items] for t in md.typeDefinitions}
    assert types[v["model"].declaredType.name] == ["hippocampus", "unicycle"]
    assert types[v["control"].declaredType.name] == ["internal", "external"]


def slave(fmus20, tmp_path, name="auv"):
    fmu = str(fmus20 / "auv.fmu")
    md = read_model_description(fmu)
    vr = {x.name: x.valueReference for x in md.modelVariables}
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu, str(tmp_path / name)),
                  modelIdentifier="auv", instanceName=name)
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    return s, vr


def open_loop_reference():
    exe = os.environ.get("SHOAL_OPEN_LOOP", ROOT / "target" / "release" / "examples" / "open_loop")
    if not os.path.isfile(exe):
        pytest.fail(f"{exe} not found: `make build` builds it")
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    return np.array([[float(c) for c in line.split(",")] for line in out.splitlines()[1:]])


def test_external_mode_equals_the_rust_plant_api(fmus20, tmp_path):
    reference = open_loop_reference()
    s, vr = slave(fmus20, tmp_path)
    s.setInteger([vr["control"]], [2])  # external
    s.setReal([vr["euler0[1]"], vr["euler0[2]"], vr["euler0[3]"]], [0.05, -0.1, 0.3])
    s.exitInitializationMode()
    inputs = [vr["f_cmd"], vr["tau_cmd[1]"], vr["tau_cmd[2]"], vr["tau_cmd[3]"]]
    outputs = [vr[f"x[{k}]"] for k in (1, 2, 3)] + [vr[f"euler[{k}]"] for k in (1, 2, 3)]
    rows = []
    for k in range(30_000):
        t = k * 1e-3
        s.setReal(inputs, [1.5 + math.sin(0.3 * t), 0.002 * math.sin(0.7 * t),
                           0.02 * math.cos(0.2 * t), 0.01 * math.sin(0.1 * t + 0.5)])
        s.doStep(t, 1e-3)
        if (k + 1) % 100 == 0:
            rows.append(s.getReal(outputs))
    s.terminate()
    s.freeInstance()
    rows = np.array(rows)
    assert rows.shape == reference[:, 1:].shape
    assert rows.tobytes() == reference[:, 1:].tobytes(), np.max(np.abs(rows - reference[:, 1:]))
    # The path depends on R: it is neither a straight line nor confined to a plane of the axes.
    assert np.ptp(rows[:, 0]) > 0.1 and np.ptp(rows[:, 1]) > 0.1 and np.ptp(rows[:, 2]) > 0.01


def test_unicycle_tracks_the_circle_with_the_published_planar_controller(fmus20, tmp_path):
    fmu = str(fmus20 / "auv.fmu")
    rms, _ = circle_rms(extract(fmu, str(tmp_path / "uni")), read_model_description(fmu), "uni")
    assert rms < 5e-3, rms
