"""field.fmu exported by `shoal export`, run by fmpy: valid, outputs equal to the formulas,
instances independent (also on 8 threads)."""

import shutil
import threading

import numpy as np
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from field_formulas import PAPER_3D, PAPER_PLANAR, gaussian, quadratic

N = 20


def test_fmpy_validation_finds_no_problem(fmus20, fmus1):
    for d in (fmus20, fmus1):
        assert validate_fmu(str(d / "field.fmu")) == []


def test_interface_is_the_design_contract(fmus20):
    md = read_model_description(str(fmus20 / "field.fmu"))
    by_name = {v.name: v for v in md.modelVariables}
    for i in range(1, N + 1):
        for k in range(1, 4):
            assert by_name[f"agent[{i}].x[{k}]"].causality == "input"
            assert by_name[f"agent[{i}].x[{k}]"].unit == "m"
            assert by_name[f"agent[{i}].grad[{k}]"].causality == "output"
        assert by_name[f"agent[{i}].F"].causality == "output"
        for k in range(1, 7):
            assert by_name[f"agent[{i}].hess[{k}]"].causality == "output"
    assert by_name["kind"].type == "Enumeration"
    items = [it.name for it in md.typeDefinitions[0].items]
    assert items == ["quadratic", "gaussian", "time_varying"]
    cs = md.coSimulation
    assert cs.canHandleVariableCommunicationStepSize and cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    assert not cs.needsExecutionTool
    assert md.variableNamingConvention == "structured"
    units = {u.name for u in md.unitDefinitions}
    assert {"m", "1/m", "1/m2", "1"} <= units
    for v in md.modelVariables:
        if v.causality == "parameter":
            assert v.description, f"{v.name} has no description"


def simulate_with_inputs(fmu, kind=None):
    """Drives all 20 query points along different paths; returns fmpy's result with inputs."""
    t = np.arange(0.0, 5.0 + 1e-9, 0.1)
    names = [f"agent[{i}].x[{k}]" for i in range(1, N + 1) for k in range(1, 4)]
    signals = np.zeros(len(t), dtype=[("time", float)] + [(n, float) for n in names])
    signals["time"] = t
    rng = np.random.default_rng(3)
    for n in names:
        a, w, c = rng.uniform(1, 10), rng.uniform(0.1, 2), rng.uniform(-20, 20)
        signals[n] = c + a * np.sin(w * t)
    outputs = names + [f"agent[{i}].F" for i in range(1, N + 1)]
    outputs += [f"agent[{i}].grad[{k}]" for i in range(1, N + 1) for k in range(1, 4)]
    outputs += [f"agent[{i}].hess[{k}]" for i in range(1, N + 1) for k in range(1, 7)]
    start = {"kind": kind} if kind else {}
    return simulate_fmu(str(fmu), stop_time=5.0, output_interval=0.1, input=signals,
                        output=outputs, start_values=start)


def check_against(result, formula):
    worst = 0.0
    for row in result:
        for i in range(1, N + 1):
            x = np.array([row[f"agent[{i}].x[{k}]"] for k in range(1, 4)])
            f, g, h = formula(x)
            got_g = np.array([row[f"agent[{i}].grad[{k}]"] for k in range(1, 4)])
            got_h = np.array([row[f"agent[{i}].hess[{k}]"] for k in range(1, 7)])
            scale = max(1.0, abs(f))
            worst = max(worst, abs(row[f"agent[{i}].F"] - f) / scale,
                        np.max(np.abs(got_g - g)) / max(1.0, np.max(np.abs(g))),
                        np.max(np.abs(got_h - h)) / max(1.0, np.max(np.abs(h))))
    assert worst <= 1e-12, worst
    return worst


def test_simulate_fmu_outputs_equal_the_formulas(fmus20):
    r = simulate_with_inputs(fmus20 / "field.fmu")
    assert len(r) == 51
    check_against(r, lambda x: quadratic(x, **PAPER_3D))
    r = simulate_with_inputs(fmus20 / "field.fmu", kind=2)
    check_against(r, lambda x: gaussian(x, PAPER_PLANAR))


def slave(unzipdir, md, name):
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    s.instantiate()
    return s


def test_two_instances_with_different_parameters_stay_independent(fmus20, tmp_path):
    fmu = str(fmus20 / "field.fmu")
    md = read_model_description(fmu)
    d = extract(fmu, str(tmp_path / "x"))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    a, b = slave(d, md, "a"), slave(d, md, "b")
    for s in (a, b):
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
    b.setReal([vr["quadratic.centre[1]"], vr["quadratic.centre[2]"]], [-4.0, 2.0])
    for s in (a, b):
        s.exitInitializationMode()
    x = [vr["agent[1].x[1]"], vr["agent[1].x[2]"], vr["agent[1].x[3]"]]
    a.setReal(x, [0.0, 0.0, 0.0])
    b.setReal(x, [0.0, 0.0, 0.0])
    fa = a.getReal([vr["agent[1].F"]])[0]
    fb = b.getReal([vr["agent[1].F"]])[0]
    assert fa == quadratic(np.zeros(3), **PAPER_3D)[0]
    assert fb == quadratic(np.zeros(3), centre=np.array([-4.0, 2.0, 5.0]), P=PAPER_3D["P"])[0]
    a.doStep(0.0, 0.1)
    assert b.getReal([vr["agent[1].F"]])[0] == fb
    for s in (a, b):
        s.terminate()
        s.freeInstance()


def run_instance(s, vr, k, out, barrier=None):
    """Steps an instantiated slave `s` through 200 steps; stores F of every agent per step."""
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setReal([vr["quadratic.weight[1]"]], [1.0 + k])
    s.exitInitializationMode()
    if barrier:
        barrier.wait()
    rows = []
    xs = [vr[f"agent[{i}].x[{c}]"] for i in range(1, N + 1) for c in range(1, 4)]
    fs = [vr[f"agent[{i}].F"] for i in range(1, N + 1)]
    for n in range(200):
        t = n * 0.05
        s.setReal(xs, [np.sin(0.1 * j + t + k) * 10 for j in range(len(xs))])
        rows.append(s.getReal(fs))
        s.doStep(t, 0.05)
    s.terminate()
    s.freeInstance()
    out[k] = rows


def test_eight_instances_on_eight_threads_equal_sequential(fmus20, tmp_path):
    fmu = str(fmus20 / "field.fmu")
    md = read_model_description(fmu)
    d = extract(fmu, str(tmp_path / "x"))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    sequential, parallel = {}, {}
    for k in range(8):
        run_instance(slave(d, md, f"s{k}"), vr, k, sequential)
    # fmpy loads the library with os.chdir (process-wide, not thread-safe): instantiate here,
    # step on the threads.
    slaves = [slave(d, md, f"t{k}") for k in range(8)]
    barrier = threading.Barrier(8)
    threads = [threading.Thread(target=run_instance, args=(slaves[k], vr, k, parallel, barrier))
               for k in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert parallel == sequential
    assert sequential[0] != sequential[1], "instances should differ by their parameter"
    shutil.rmtree(d, ignore_errors=True)
