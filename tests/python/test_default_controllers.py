"""shoal's own controllers (controllers/*.json, built into `shoal export`): auv.fmu ships them by
default, and the issue's helix through the exported FMU in fmpy meets the bars. That the committed
files behave as `shoal synthesize` makes them is test_controller_behaviour.py's (an H-infinity
controller is not unique: comparing entries compared the CPUs' BLAS kernels)."""

import json
import math
import zipfile

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from conftest import ROOT, export
from controller_responses import helix


def test_default_export_ships_shoals_controllers_and_tracks_the_helix(tmp_path):
    out = export(tmp_path / "fmus", "--agents", "1")
    fmu = str(out / "auv.fmu")
    assert validate_fmu(fmu) == []
    with zipfile.ZipFile(fmu) as z:
        shipped = json.loads(z.read("resources/controller.json"))
    for key, name in (("inner", "inner"), ("outer", "outer"), ("planar_unicycle", "planar")):
        with open(ROOT / "controllers" / f"{name}.json") as f:
            assert shipped[key] == json.load(f), key
    assert shipped["outer"]["frame"] == "body"

    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu, str(tmp_path / "auv")),
                  modelIdentifier="auv", instanceName="helix")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setReal([vr[f"x0[{k}]"] for k in (1, 2, 3)], helix(0.0)[0])
    s.exitInitializationMode()
    refs = [vr[f"q_ref[{k}]"] for k in (1, 2, 3)] + [vr[f"p_ref[{k}]"] for k in (1, 2, 3)]
    xs = [vr[f"x[{k}]"] for k in (1, 2, 3)]
    h, n = 0.033, int(200 / 0.033)
    err = []
    for k in range(n):
        q, p = helix(k * h)
        s.setReal(refs, q + p)
        s.doStep(k * h, h)  # fmpy raises on an error status
        x = s.getReal(xs)
        e = math.dist(helix((k + 1) * h)[0], x)
        assert math.isfinite(e) and e < 1.0, ((k + 1) * h, e)
        err.append(((k + 1) * h, e))
    saturated = s.getReal([vr["saturated_time"]])[0] / (n * h)
    s.terminate()
    s.freeInstance()
    tail = np.array([e for t, e in err if t > 10.0])
    rms, worst = float(np.sqrt(np.mean(tail ** 2))), float(tail.max())
    late = np.array([e for t, e in err if t > 100.0])
    rms100 = float(np.sqrt(np.mean(late ** 2)))
    print(f"helix through auv.fmu: RMS after 10 s {rms:.4f} m, after 100 s {rms100:.4f} m, "
          f"max {worst:.4f} m, rotors saturated {100 * saturated:.2f} % of the time")
    # Issue 11 item 3's bars: the integral action on the centre of gravity's error removes the
    # steady 5.07 cm offset the loop had (RMS after 10 s 0.0495 m before).
    assert rms <= 0.02 and rms100 <= 0.005, (rms, rms100)
    assert worst <= 0.3 and saturated <= 0.01, (worst, saturated)
