"""flock.fmu exported by `shoal export`, in fmpy: valid, the docs/design.md §3 interface, and the paper's
3D source seeking with perfect tracking (x = q_ref, v = p_ref fed back, the field computed here
from its formulas) converging on the source as a connected lattice."""

import zipfile

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from conftest import ROOT, shoal
from field_formulas import PAPER_3D, quadratic

N = 20


def test_fmpy_validation_finds_no_problem(fmus20):
    assert validate_fmu(str(fmus20 / "flock.fmu")) == []


def test_interface_is_the_design_contract(fmus20):
    md = read_model_description(str(fmus20 / "flock.fmu"))
    v = {x.name: x for x in md.modelVariables}
    for i in range(1, N + 1):
        for k in range(1, 4):
            for name in ("x", "v", "grad"):
                assert v[f"agent[{i}].{name}[{k}]"].causality == "input"
            for name in ("q_ref", "p_ref", "q0", "p0"):
                assert f"agent[{i}].{name}[{k}]" in v
            assert v[f"agent[{i}].q_ref[{k}]"].causality == "output"
            assert v[f"agent[{i}].q0[{k}]"].causality == "parameter"
        for k in range(1, 7):
            assert v[f"agent[{i}].hess[{k}]"].causality == "input"
    for name in ("lambda2", "links", "energy", "min_distance"):
        assert v[name].causality == "output"
    for name in ("d", "r", "epsilon", "a", "b", "h", "c", "k1", "k2"):
        assert v[name].causality == "parameter" and v[name].description


def perfect_tracking(fmu, unzipped, coupling=None, steps=2000):
    """flock.fmu alone with x = q_ref, v = p_ref fed back and the field computed here; returns
    the q_ref of every step, the last lambda2, min_distance and d."""
    md = read_model_description(fmu)
    vr = {x.name: x.valueReference for x in md.modelVariables}
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier="flock", instanceName="flock")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    rng = np.random.default_rng(11)
    # Random start in a 40 m cube whose centre is 25 m from the source, at rest.
    centre = PAPER_3D["centre"] + 25.0 * np.array([1.0, 1.0, 1.0]) / np.sqrt(3.0)
    q0 = centre + rng.uniform(-20, 20, size=(N, 3))
    s.setReal([vr[f"agent[{i}].q0[{k}]"] for i in range(1, N + 1) for k in range(1, 4)], list(q0.ravel()))
    if coupling is not None:
        s.setInteger([vr["coupling"]], [coupling])
    s.exitInitializationMode()
    idx = lambda name, n: [vr[f"agent[{i}].{name}[{k}]"] for i in range(1, N + 1) for k in range(1, n + 1)]
    q_ref, p_ref = idx("q_ref", 3), idx("p_ref", 3)
    x_in, v_in, g_in, h_in = idx("x", 3), idx("v", 3), idx("grad", 3), idx("hess", 6)
    h, t, qs = 0.1, 0.0, []
    for _ in range(steps):
        q = np.array(s.getReal(q_ref)).reshape(N, 3)
        p = np.array(s.getReal(p_ref))
        qs.append(q)
        g, H = zip(*[quadratic(qi, **PAPER_3D)[1:] for qi in q])
        s.setReal(x_in + v_in + g_in + h_in, list(q.ravel()) + list(p) + list(np.ravel(g)) + list(np.ravel(H)))
        s.doStep(t, h)
        t += h
    qs.append(np.array(s.getReal(q_ref)).reshape(N, 3))
    lambda2, dmin, d = s.getReal([vr["lambda2"], vr["min_distance"], vr["d"]])
    s.terminate()
    s.freeInstance()
    return np.array(qs), lambda2, dmin, d


def test_perfect_tracking_finds_the_source(fmus20, tmp_path):
    fmu = str(fmus20 / "flock.fmu")
    qs, lambda2, dmin, d = perfect_tracking(fmu, extract(fmu, str(tmp_path / "x")))
    assert np.linalg.norm(qs[-1].mean(axis=0) - PAPER_3D["centre"]) < 0.5
    assert lambda2 > 0
    assert dmin > 0.7 * d


def test_coupling_is_an_enumeration_and_both_agree_under_perfect_tracking(fmus20, tmp_path):
    """coupling: measured (1, the paper's eq. 9) or reference (2, the default); fed x = q_ref,
    v = p_ref they give the same bits, through fmpy as in the crate's tests."""
    fmu = str(fmus20 / "flock.fmu")
    md = read_model_description(fmu)
    v = {x.name: x for x in md.modelVariables}
    assert v["coupling"].type == "Enumeration" and v["coupling"].causality == "parameter"
    items = {t.name: [i.name for i in t.items] for t in md.typeDefinitions}
    assert items[v["coupling"].declaredType.name] == ["measured", "reference"]
    assert v["coupling"].start == "2"
    assert v["delta"].unit == "m" and v["delta"].description
    unzipped = extract(fmu, str(tmp_path / "x"))
    measured, *_ = perfect_tracking(fmu, unzipped, coupling=1, steps=500)
    reference, *_ = perfect_tracking(fmu, unzipped, coupling=2, steps=500)
    assert np.array_equal(measured, reference)
    assert np.abs(measured[-1] - measured[0]).max() > 1.0  # they did move


def test_scenario_coupling_and_delta_reach_the_fmu_and_the_ssp(fmus20, tmp_path):
    """`[flock] coupling` and `delta` of a scenario: shoal ssp writes them as flock's parameters
    (the enumeration as its item value) when they differ from the export's start values; a
    wrong item is refused with the variable and the value named."""
    text = (ROOT / "examples" / "scenarios" / "source-seeking-3d.toml").read_text()
    assert 'coupling = "reference"' in text and "delta = 1.0" in text
    sc = tmp_path / "s.toml"
    sc.write_text(text.replace('coupling = "reference"', 'coupling = "measured"')
                  .replace('model = "hippocampus"', 'model = "perfect"'))
    shoal("ssp", str(sc), "-o", str(tmp_path / "s.ssp"), "--fmus", str(fmus20))
    ssd = zipfile.ZipFile(tmp_path / "s.ssp").read("SystemStructure.ssd").decode()
    flock = ssd[ssd.index('<ssd:Component name="flock"'):]
    flock = flock[:flock.index("</ssd:Component>")]
    assert '<ssv:Parameter name="coupling">' in flock and '<ssv:Integer value="1"/>' in flock.split('name="coupling"')[1][:80]
    assert '<ssv:Parameter name="delta">' in flock
    sc.write_text(text.replace('coupling = "reference"', 'coupling = "mesured"'))
    r = shoal("simulate", str(sc), "--out", str(tmp_path / "o"), "--quiet", "--stop", "1", check=False)
    assert r.returncode != 0 and "coupling" in r.stderr and "mesured" in r.stderr, r.stderr


def test_a_single_agents_min_distance_is_finite_and_documented(fmus1, tmp_path):
    """With one agent there is no pair: min_distance was +inf, a non-finite output OMSimulator
    refuses. It is the largest double, as its description says, and every output is finite."""
    import sys

    fmu = str(fmus1 / "flock.fmu")
    md = read_model_description(fmu)
    var = {x.name: x for x in md.modelVariables}
    assert "1.7976931348623157e308 (the largest double: no pair) for a single agent" in var["min_distance"].description
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu, str(tmp_path / "x")), modelIdentifier="flock",
                  instanceName="flock")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    outputs = [x for x in md.modelVariables if x.causality == "output" and x.type == "Real"]
    for t in (0.0, 0.1):
        values = dict(zip((x.name for x in outputs), s.getReal([x.valueReference for x in outputs])))
        assert values["min_distance"] == sys.float_info.max, values
        assert all(np.isfinite(v) for v in values.values()), values
        s.doStep(t, 0.1)
    s.terminate()
    s.freeInstance()
