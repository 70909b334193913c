"""shoal's own controllers (controllers/*.json, built into `shoal export`): auv.fmu ships them by
default, the issue's helix through the exported FMU in fmpy meets the bars, and the committed
inner and outer files are what `shoal synthesize` regenerates."""

import json
import math
import zipfile

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from conftest import ROOT, export, shoal

MATRICES = ("A", "B", "C", "D")


def helix(t):
    w = 2 * math.pi / 200
    return ([3 * math.sin(w * t), 3 * math.cos(w * t), t / 100],
            [3 * w * math.cos(w * t), -3 * w * math.sin(w * t), 0.01])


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


def close(fresh, committed, rel=1e-6):
    """Every grid point's A, B, C, D to `rel` of the committed matrix's largest entry."""
    assert fresh["scheduling"] == committed["scheduling"] and fresh["grid"] == committed["grid"]
    assert len(fresh["points"]) == len(committed["points"])
    for a, b in zip(fresh["points"], committed["points"]):
        assert a["index"] == b["index"]
        for m in MATRICES:
            x, y = np.array(a[m]), np.array(b[m])
            assert x.shape == y.shape, (b["index"], m)
            if y.size:
                assert np.abs(x - y).max() <= rel * max(np.abs(y).max(), 1e-300), (b["index"], m)


def test_committed_inner_and_outer_controllers_are_what_synthesize_regenerates(tmp_path, monkeypatch):
    # One OpenBLAS thread, as `make` runs everything: the clarabel solve is then reproducible
    # bit for bit; with threaded OpenBLAS the inner loop's interior-point path (AlmostSolved at
    # gamma 9.04) ends on a different, equally certified, controller (entries 15 % apart).
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "1")
    for loop in ("inner", "outer"):
        out = tmp_path / f"{loop}.json"
        run = shoal("synthesize", "--loop", loop, "-o", str(out))
        assert "gamma" in run.stdout, run.stdout
        with open(out) as f:
            fresh = json.load(f)
        with open(ROOT / "controllers" / f"{loop}.json") as f:
            committed = json.load(f)
        for key in set(committed) - {"points"}:
            assert fresh[key] == committed[key], (loop, key)
        close(fresh, committed)
