"""`shoal ssp`: the 3D scenario as an SSP 1.0 archive, run in fmpy (simulate_ssp) and in OSP
libcosim (libcosimpy), compared with `shoal simulate` over the first 10 s.

The tools differ in one convention (README, "Co-simulation"): fmpy starts every connected input
at 0.0 in the first step and labels each row with the time the step started; libcosim, like
shoal's default, exchanges the outputs' initial values during initialisation. shoal's
`--initial-inputs zero` mode reproduces fmpy's convention.
"""

import csv
import json
import pathlib
import zipfile

import numpy as np
import pytest

from conftest import ROOT, shoal

SCENARIO = ROOT / "examples" / "scenarios" / "source-seeking-3d.toml"
STOP, STEP = 10.0, 0.1
REL = 1e-9


def read_csv(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    head = rows[0]
    data = np.array([[float(x) for x in r] for r in rows[1:]])
    return {n: data[:, i] for i, n in enumerate(head)}


@pytest.fixture(scope="module", params=["perfect", "auv"])
def setup(request, tmp_path_factory):
    """The scenario with 20 auv.fmu instances in the loop (shoal's own controllers, the
    scenario's default), and with perfect tracking."""
    d = tmp_path_factory.mktemp("ssp")
    fmus = d / "fmu"
    scenario = SCENARIO
    if request.param == "perfect":
        scenario = d / "s.toml"
        scenario.write_text(SCENARIO.read_text().replace('model = "hippocampus"', 'model = "perfect"'))
    shoal("export", "--out", str(fmus), "--agents", "20")
    ssp = d / "system.ssp"
    shoal("ssp", str(scenario), "-o", str(ssp), "--fmus", str(fmus))
    runs = {}
    for mode in ("zero", "outputs"):
        out = d / mode
        # fmpy and libcosim step all components from the same instant (Jacobi); the scenario's
        # Gauss-Seidel is shoal's own.
        shoal("simulate", str(scenario), "--out", str(out), "--fmus", str(fmus), "--stop", str(STOP),
              "--initial-inputs", mode, "--coupling", "jacobi", "--quiet", "--no-plots")
        runs[mode] = read_csv(out / "results.csv")
    runs["vehicles"] = request.param
    return ssp, runs


def rel_err(a, b):
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(a), 1.0)))


def test_ssp_archive_structure(setup):
    ssp, runs = setup
    auv = runs["vehicles"] == "auv"
    with zipfile.ZipFile(ssp) as z:
        names = set(z.namelist())
        expect = {"SystemStructure.ssd", "resources/field.fmu", "resources/flock.fmu"}
        assert names == (expect | {"resources/auv.fmu"} if auv else expect)
        ssd = z.read("SystemStructure.ssd").decode()
    assert '<osp:FixedStepAlgorithm baseStepSize="0.1"/>' in ssd
    assert '<ssd:DefaultExperiment startTime="0" stopTime="600">' in ssd
    # Per agent: field -> flock (grad 3, hess 6, F 1), x to field and flock and v to flock
    # (9), and with vehicles flock -> vehicle (q_ref 3, p_ref 3).
    assert ssd.count("<ssd:Connection ") == 20 * (10 + 9 + (6 if auv else 0))
    assert '<ssv:Parameter name="delta">' in ssd and '<ssv:Parameter name="agent[20].q0[3]">' in ssd
    if auv:
        assert ssd.count('<ssd:Component name="auv') == 20
        assert '<ssv:Parameter name="x0[3]">' in ssd


def fmpy_run(ssp):
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import ParameterSet, read_ssd

    ssd = read_ssd(str(ssp))  # validates against the SSP 1.0 schema
    # simulate_ssp applies only the parameter set it is given, by "component.variable" names.
    ps = ParameterSet(name="ssd")
    for c in ssd.system.elements:
        for b in c.parameterBindings:
            for s in b.parameterValues:
                for p in s.parameters:
                    p.name = f"{c.name}.{p.name}"
                    ps.parameters.append(p)
    assert len(ps.parameters) > 60
    return simulate_ssp(str(ssp), start_time=0.0, stop_time=STOP, step_size=STEP, parameter_set=ps)


def test_fmpy_matches_shoal_zero_mode(setup):
    ssp, runs = setup
    r = fmpy_run(ssp)
    shoal_zero = runs["zero"]
    # fmpy row k holds the values after step k, labelled with the step's start time.
    compared, worst = 0, 0.0
    for name in r.dtype.names[1:]:
        if name not in shoal_zero:
            continue  # an input connector: shoal records outputs
        a = r[name]
        b = shoal_zero[name][1 : 1 + len(a)]
        assert len(b) == len(a), name
        worst = max(worst, rel_err(a, b))
        compared += 1
    assert compared >= 20 * 3 * 2 + 20 * 10, compared
    assert len(r) >= 100
    print(f"fmpy vs shoal (zero mode): {compared} columns x {len(r)} rows, worst relative error {worst:.3g}")
    assert worst <= REL, worst
    # The convention matters: shoal's default mode differs from fmpy's in the first steps.
    d = rel_err(runs["outputs"]["flock.agent[1].p_ref[1]"][1:11], runs["zero"]["flock.agent[1].p_ref[1]"][1:11])
    assert d > 1e-6


def test_libcosim_matches_shoal_default_mode(setup):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    ssp, runs = setup
    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_ssp_file(str(ssp))  # step size from osp:FixedStepAlgorithm
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    shoal_out = runs["outputs"]
    cols = {}
    for s in ex.slave_infos():
        name = s.name.decode()
        refs = {
            v.name.decode(): v.reference
            for v in ex.slave_variables(s.index)
            if v.type == CosimVariableType.REAL.value
        }
        wanted = [(f"{name}.{v}", r) for v, r in refs.items() if f"{name}.{v}" in shoal_out]
        cols[s.index] = wanted
    n_cols = sum(len(w) for w in cols.values())
    assert n_cols >= 20 * 3 * 2 + 20 * 10, n_cols
    steps = int(round(STOP / STEP))
    got = {n: [] for w in cols.values() for n, _ in w}
    for k in range(steps):
        assert ex.step()
        for idx, wanted in cols.items():
            vals = obs.last_real_values(idx, [r for _, r in wanted])
            for (n, _), v in zip(wanted, vals):
                got[n].append(v)
    assert ex.status().current_time == steps * int(STEP * 1e9)
    worst = max(rel_err(np.array(v), shoal_out[n][1 : 1 + steps]) for n, v in got.items())
    print(f"libcosim vs shoal (default mode): {n_cols} columns x {steps} steps, worst relative error {worst:.3g}")
    assert worst <= REL, worst
