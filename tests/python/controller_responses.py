"""What shoal's controllers make auv.fmu do: the step and helix responses of the Hippocampus
cascade (inner and outer controller) and the step and circle responses of the planar unicycle,
run in fmpy through one exported auv.fmu whose resources/controller.json is replaced by the
controllers under test. The committed reference responses (tests/fixtures/controller-responses/)
are these responses of the committed controllers; `python tests/python/controller_responses.py`
writes them again (after a deliberate change of the controllers, with the reason in the commit).
"""

import csv
import json
import math
import pathlib
import sys

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

import circle

ROOT = pathlib.Path(__file__).resolve().parents[2]
REFERENCES = ROOT / "tests" / "fixtures" / "controller-responses"
CONTROLLERS = ROOT / "controllers"
# Keys of auv.fmu's controller file and the committed file of each.
FILES = {"inner": "inner.json", "outer": "outer.json", "planar_unicycle": "planar.json"}


def committed():
    """The committed controllers as auv.fmu's controller file."""
    return {key: json.loads((CONTROLLERS / name).read_text()) for key, name in FILES.items()}


def helix(t):
    """The issue's helix: radius 3 m, one turn in 200 s, sinking 1 cm/s; (position, velocity)."""
    w = 2 * math.pi / 200
    return ([3 * math.sin(w * t), 3 * math.cos(w * t), t / 100],
            [3 * w * math.cos(w * t), -3 * w * math.sin(w * t), 0.01])


def hold(target):
    """A reference held at `target` from t = 0 (the vehicle starts at rest at the origin)."""
    return lambda t: (list(target), [0.0, 0.0, 0.0])


def step(offset, velocity):
    """A straight path at `velocity` [m/s] from `offset` [m]: for the vehicle at rest at the
    origin a step in position and speed at t = 0."""
    return lambda t: ([o + v * t for o, v in zip(offset, velocity)], list(velocity))


# name: (vehicle model, reference, start, duration [s], communication step [s], recorded every
# n-th step). The cascade at its outer period (33 ms), the unicycle at its Ts (10 ms). A held
# reference is station keeping for the Hippocampus (fmu-auv's station.rs, on the inner loop); the
# outer controller acts on a moving one (the step and the helix).
RUNS = {
    "cascade-hold": ("hippocampus", hold([1.0, 0.5, 0.5]), [0.0, 0.0, 0.0], 20.0, 0.033, 3),
    "cascade-step": ("hippocampus", step([0.0, 0.5, 0.5], [0.3, 0.0, 0.0]), [0.0, 0.0, 0.0], 30.0,
                     0.033, 3),
    "cascade-helix": ("hippocampus", helix, helix(0.0)[0], 200.0, 0.033, 30),
    "planar-step": ("unicycle", hold([1.0, 0.5, 0.0]), [0.0, 0.0, 0.0], 20.0, 0.01, 10),
    # circle.py's 5 m circle at 0.5 m/s, centre (0, 5 m), starting tangent at the origin.
    "planar-circle": ("unicycle", circle.reference, [0.0, 0.0, 0.0], 63.0, 0.01, 50),
}
MODELS = {"hippocampus": 1, "unicycle": 2}


def unzipped(fmu, where, controllers):
    """Unzips `fmu` into `where` with `controllers` as its resources/controller.json."""
    d = extract(str(fmu), str(where))
    (pathlib.Path(d) / "resources" / "controller.json").write_text(json.dumps(controllers))
    return d


def response(unzipped_dir, md, name):
    """Runs `name` of RUNS; returns an array of rows (t, x[1], x[2], x[3]) at the recorded steps."""
    model, reference, start, duration, h, every = RUNS[name]
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipped_dir, modelIdentifier="auv", instanceName=name)
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setInteger([vr["model"]], [MODELS[model]])
    s.setReal([vr[f"x0[{k}]"] for k in (1, 2, 3)], start)
    s.exitInitializationMode()
    refs = [vr[f"q_ref[{k}]"] for k in (1, 2, 3)] + [vr[f"p_ref[{k}]"] for k in (1, 2, 3)]
    xs = [vr[f"x[{k}]"] for k in (1, 2, 3)]
    rows = []
    for k in range(round(duration / h)):
        q, p = reference(k * h)
        s.setReal(refs, q + p)
        s.doStep(k * h, h)  # fmpy raises on an error status
        if (k + 1) % every == 0:
            rows.append([(k + 1) * h, *s.getReal(xs)])
    s.terminate()
    s.freeInstance()
    return np.array(rows)


def responses(fmu, where, controllers):
    """Every run of RUNS with `controllers` in `fmu` (an exported auv.fmu)."""
    d = unzipped(fmu, where, controllers)
    md = read_model_description(str(fmu))
    return {name: response(d, md, name) for name in RUNS}


def reference(name):
    """The committed reference response `name` (rows t, x[1], x[2], x[3])."""
    with open(REFERENCES / f"{name}.csv") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["t", "x1", "x2", "x3"], (name, rows[0])
    return np.array([[float(v) for v in r] for r in rows[1:]])


def deviation(a, b):
    """The largest distance [m] between two responses at the same instants."""
    assert a.shape == b.shape and np.allclose(a[:, 0], b[:, 0]), (a.shape, b.shape)
    return float(np.max(np.linalg.norm(a[:, 1:] - b[:, 1:], axis=1)))


def write_references(fmu, where):
    REFERENCES.mkdir(parents=True, exist_ok=True)
    for name, rows in responses(fmu, where, committed()).items():
        with open(REFERENCES / f"{name}.csv", "w", newline="") as f:
            w = csv.writer(f, lineterminator="\n")
            w.writerow(["t", "x1", "x2", "x3"])
            w.writerows([[f"{v:.9g}" for v in r] for r in rows])
        print(f"wrote {REFERENCES / name}.csv ({len(rows)} rows)")


if __name__ == "__main__":
    # python tests/python/controller_responses.py AUV_FMU (exported by this build's `shoal export`)
    import tempfile

    if len(sys.argv) != 2:
        sys.exit("usage: controller_responses.py AUV_FMU")
    with tempfile.TemporaryDirectory() as tmp:
        write_references(pathlib.Path(sys.argv[1]), pathlib.Path(tmp) / "auv")
