"""swarm.fmu: N Hippocampus vehicles in one FMU, against N auv.fmu.

- in fmpy, each vehicle of a swarm.fmu gives the bits of an auv.fmu with the same parameters,
  start pose and inputs, in the internal cascade (Hippocampus and unicycle) and external mode,
  over steps that are not multiples of the controller periods;
- through FMI 3.0 its per-vehicle blocks are arrays (`vehicle.x`, N x 3) holding the same bits;
- a state of a swarm of another size is refused, naming both sizes;
- in shoal, `packaging = "swarm"` runs every shipped scenario with vehicles to the same doubles
  as `"separate"` (columns `swarm.vehicle[i].x[k]` against `auv0i.x[k]`).

The validators and misuse matrices run on swarm.fmu as on every FMU of the registry
(test_binaries, test_misuse, test_misuse3, test_state, test_fmi3, ...).
"""

import csv
import math
import re

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

from conftest import ROOT, shoal

N = 5
SCENARIOS = ROOT / "examples" / "scenarios"


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    out = tmp_path_factory.mktemp("swarm")
    shoal("export", "--out", str(out), "--agents", str(N))
    return out


def instance(path, tmp, name, params):
    """An initialised FMI 2.0 instance of `path` with `params` set (an enumeration by its item's
    name)."""
    md = read_model_description(str(path))
    var = {v.name: v for v in md.modelVariables}
    items = {t.name: [i.name for i in t.items] for t in md.typeDefinitions}
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path), str(tmp / name)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    for k, value in params.items():
        if isinstance(value, str):
            s.setInteger([var[k].valueReference], [items[var[k].declaredType.name].index(value) + 1])
        else:
            s.setReal([var[k].valueReference], [value])
    s.enterInitializationMode()
    s.exitInitializationMode()
    return s, {n: v.valueReference for n, v in var.items()}


def pose(i):
    """Vehicle i's start pose: spread out, headings all round the compass."""
    return [3.0 * i, -2.0 * i, 1.0 + 0.5 * i], [0.0, 0.0, -3.0 + 1.4 * i]


def reference(i, t):
    """A reference that moves: a circle of its own for each vehicle."""
    x0, _ = pose(i)
    w = 0.2 + 0.05 * i
    q = [x0[0] + 2.0 * math.cos(w * t), x0[1] + 2.0 * math.sin(w * t), x0[2] + 0.01 * t]
    p = [-2.0 * w * math.sin(w * t), 2.0 * w * math.cos(w * t), 0.01]
    return q, p


OUTPUTS = [f"x[{k}]" for k in (1, 2, 3)] + [f"euler[{k}]" for k in (1, 2, 3)] + \
    [f"nu[{k}]" for k in range(1, 7)] + ["f", "track_error", "saturated_time"] + \
    [f"tau[{k}]" for k in (1, 2, 3)] + [f"v[{k}]" for k in (1, 2, 3)]


@pytest.mark.parametrize("model,control", [("hippocampus", "internal"), ("hippocampus", "external"),
                                           ("unicycle", "internal")])
def test_each_vehicle_of_a_swarm_has_the_bits_of_its_own_auv_fmu(fmus, tmp_path, model, control):
    shared = {"model": model, "control": control}
    swarm_params = dict(shared)
    for i in range(N):
        x0, e0 = pose(i)
        for k in range(3):
            swarm_params[f"vehicle[{i + 1}].x0[{k + 1}]"] = x0[k]
            swarm_params[f"vehicle[{i + 1}].euler0[{k + 1}]"] = e0[k]
    swarm, svr = instance(fmus / "swarm.fmu", tmp_path, "swarm", swarm_params)
    alone = []
    for i in range(N):
        x0, e0 = pose(i)
        params = dict(shared)
        params.update({f"x0[{k + 1}]": x0[k] for k in range(3)})
        params.update({f"euler0[{k + 1}]": e0[k] for k in range(3)})
        alone.append(instance(fmus / "auv.fmu", tmp_path, f"auv{i}", params))
    t, steps = 0.0, 0
    # 7 ms steps: not a multiple of the 1 ms, 33 ms or planar periods' alignment.
    h = 0.007
    while t < 12.0:
        for i, (a, avr) in enumerate(alone):
            q, p = reference(i, t)
            names = [f"q_ref[{k}]" for k in (1, 2, 3)] + [f"p_ref[{k}]" for k in (1, 2, 3)]
            values = q + p
            if control == "external":
                names += ["f_cmd", "tau_cmd[1]", "tau_cmd[2]", "tau_cmd[3]"]
                values += [0.3 + 0.1 * i, 0.001 * math.sin(t), -0.002, 0.003 * i]
            a.setReal([avr[n] for n in names], values)
            swarm.setReal([svr[f"vehicle[{i + 1}].{n}"] for n in names], values)
        swarm.doStep(t, h)
        for a, _ in alone:
            a.doStep(t, h)
        t += h
        steps += 1
        if steps % 50 == 0 or t >= 12.0:
            for i, (a, avr) in enumerate(alone):
                mine = a.getReal([avr[n] for n in OUTPUTS])
                theirs = swarm.getReal([svr[f"vehicle[{i + 1}].{n}"] for n in OUTPUTS])
                assert [x.hex() for x in theirs] == [x.hex() for x in mine], (i, t)
    # The vehicles moved, each its own way.
    xs = [a.getReal([avr["x[1]"]])[0] for a, avr in alone]
    assert len({round(x, 6) for x in xs}) == N
    assert max(abs(x - pose(i)[0][0]) for i, x in enumerate(xs)) > 0.05
    for s, _ in alone + [(swarm, None)]:
        s.terminate()
        s.freeInstance()


def test_fmi3_arrays_hold_each_vehicles_bits(fmus, tmp_path):
    """The FMI 3.0 swarm.fmu, driven through its arrays, against the FMI 2.0 one driven element
    by element: the same bits (one binary, two standards)."""
    from fmpy.fmi3 import FMU3Slave

    out = tmp_path / "fmi3"
    shoal("export", "--out", str(out), "--agents", str(N), "--fmi", "3")
    path = str(out / "swarm.fmu")
    md = read_model_description(path)
    v = {x.name: x.valueReference for x in md.modelVariables}
    assert {"vehicle.x", "vehicle.q_ref", "vehicle.p_ref", "vehicle.x0", "vehicle.nu"} <= set(v)
    s3 = FMU3Slave(guid=md.guid, unzipDirectory=extract(path, str(tmp_path / "x3")),
                   modelIdentifier="swarm", instanceName="s")
    s3.instantiate()
    s3.enterInitializationMode(startTime=0.0)
    starts = [pose(i) for i in range(N)]
    s3.setFloat64([v["vehicle.x0"]], [c for x0, _ in starts for c in x0])
    s3.setFloat64([v["vehicle.euler0"]], [c for _, e0 in starts for c in e0])
    s3.exitInitializationMode()
    params = {}
    for i, (x0, e0) in enumerate(starts):
        for k in range(3):
            params[f"vehicle[{i + 1}].x0[{k + 1}]"] = x0[k]
            params[f"vehicle[{i + 1}].euler0[{k + 1}]"] = e0[k]
    s2, vr2 = instance(fmus / "swarm.fmu", tmp_path, "s2", params)
    t, h = 0.0, 0.01
    for _ in range(800):
        refs = [reference(i, t) for i in range(N)]
        q = [c for r in refs for c in r[0]]
        p = [c for r in refs for c in r[1]]
        s3.setFloat64([v["vehicle.q_ref"], v["vehicle.p_ref"]], q + p)
        names = [f"vehicle[{i + 1}].{n}[{k}]" for n in ("q_ref", "p_ref") for i in range(N) for k in (1, 2, 3)]
        s2.setReal([vr2[n] for n in names],
                   [c for i in range(N) for c in refs[i][0]] + [c for i in range(N) for c in refs[i][1]])
        s3.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        s2.doStep(t, h)
        t += h
    x3 = s3.getFloat64([v["vehicle.x"]], nValues=3 * N)
    nu3 = s3.getFloat64([v["vehicle.nu"]], nValues=6 * N)
    x2 = s2.getReal([vr2[f"vehicle[{i + 1}].x[{k}]"] for i in range(N) for k in (1, 2, 3)])
    nu2 = s2.getReal([vr2[f"vehicle[{i + 1}].nu[{k}]"] for i in range(N) for k in range(1, 7)])
    assert [x.hex() for x in x3] == [x.hex() for x in x2]
    assert [x.hex() for x in nu3] == [x.hex() for x in nu2]
    moved = [math.dist(x3[3 * i:3 * i + 3], starts[i][0]) for i in range(N)]
    assert min(moved) > 0.1, moved
    for s in (s2, s3):
        s.terminate()
        s.freeInstance()


def test_a_state_of_another_swarm_size_is_refused(tmp_path):
    small, large = tmp_path / "s3", tmp_path / "s4"
    shoal("export", "--out", str(small), "--agents", "3")
    shoal("export", "--out", str(large), "--agents", "4")
    s3, _ = instance(small / "swarm.fmu", tmp_path, "a", {})
    s3.doStep(0.0, 0.01)
    blob = s3.serializeFMUstate(s3.getFMUstate())
    s4, _ = instance(large / "swarm.fmu", tmp_path, "b", {})
    # Another size is another interface, so another GUID: fmu-core refuses the state by it
    # (the log line says "the FMU state belongs to GUID ...").
    with pytest.raises(FMICallException, match="fmi2DeSerializeFMUstate failed with status 3"):
        s4.setFMUstate(s4.deSerializeFMUstate(blob))
    s3.terminate()
    for s in (s3, s4):
        s.freeInstance()


def read_csv(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


@pytest.mark.parametrize("scenario,stop", [("source-seeking-3d", 15), ("planar-two-sources", 15),
                                           ("time-varying", 15), ("helix-in-a-tide", 20)])
def test_both_packagings_give_the_same_doubles(tmp_path, scenario, stop):
    runs = {}
    for packaging in ("separate", "swarm"):
        out = tmp_path / packaging
        shoal("simulate", str(SCENARIOS / f"{scenario}.toml"), "--out", str(out), "--stop", str(stop),
              "--packaging", packaging, "--quiet", "--no-plots")
        runs[packaging] = read_csv(out / "results.csv")
    (hs, rs), (hw, rw) = runs["separate"], runs["swarm"]
    vehicles = sorted({m.group(1) for h in hs for m in [re.match(r"(auv\d+)\.", h)] if m})
    width = len(vehicles[-1]) - 3
    rename = {}
    for h in hw:
        m = re.match(r"swarm\.vehicle\[(\d+)\]\.(.*)", h)
        rename[h] = f"auv{int(m.group(1)):0{width}d}.{m.group(2)}" if m else h
    assert sorted(rename[h] for h in hw) == sorted(hs)
    assert any(h.startswith("swarm.vehicle[") for h in hw)
    column = {rename[h]: j for j, h in enumerate(hw)}
    assert len(rs) == len(rw) and len(rs) > 10
    for a, b in zip(rs, rw):
        assert [b[column[h]] for h in hs] == a
