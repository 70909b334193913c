"""The models of the registry (src/models.rs) beyond the swarm's three: reference.fmu, which
drives the helix so that no shipped scenario needs a master signal, and current.fmu, the ocean
current coupled to the vehicles in examples/scenarios/helix-in-a-tide.toml.

- every shipped scenario is written as SSP 1.0, and the two single-vehicle ones run in fmpy's
  SSP master as in shoal's (same convention: inputs start at zero, Jacobi);
- current.fmu's outputs in a run are its formula at the vehicle's position and time
  (fmu-current's own tests check the formula itself, at fixed points);
- the current reaches the vehicle: it tracks the helix worse than in still water, and the
  difference is the current's doing (a zero current gives the still-water run's bits).
"""

import csv
import math
import zipfile

import numpy as np
import pytest

from conftest import ROOT, shoal

SCENARIOS = ROOT / "examples" / "scenarios"
TIDE = SCENARIOS / "helix-in-a-tide.toml"


def read_csv(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    data = np.array([[float(x) for x in r] for r in rows[1:]])
    return {n: data[:, i] for i, n in enumerate(rows[0])}


def simulate(scenario, out, *args):
    shoal("simulate", str(scenario), "--out", str(out), "--quiet", "--no-plots", *args)
    return read_csv(out / "results.csv")


@pytest.mark.parametrize("scenario", sorted(SCENARIOS.glob("*.toml")), ids=lambda p: p.stem)
def test_every_shipped_scenario_is_written_as_ssp(scenario, tmp_path):
    ssp = tmp_path / "s.ssp"
    r = shoal("ssp", str(scenario), "-o", str(ssp), check=False)
    assert r.returncode == 0, r.stderr
    with zipfile.ZipFile(ssp) as z:
        names = set(z.namelist())
    assert "SystemStructure.ssd" in names and any(n.startswith("resources/") for n in names)


@pytest.mark.parametrize("scenario,fmus", [("helix", {"auv", "reference"}),
                                           ("helix-in-a-tide", {"auv", "reference", "current"})])
def test_single_vehicle_scenarios_run_in_fmpys_ssp_master_as_in_shoal(scenario, fmus, tmp_path):
    from fmpy.ssp.simulation import simulate_ssp
    from test_ssp import fmpy_parameters

    sc = SCENARIOS / f"{scenario}.toml"
    export = tmp_path / "fmu"
    shoal("export", "--out", str(export), "--agents", "1")
    ssp = tmp_path / "s.ssp"
    shoal("ssp", str(sc), "-o", str(ssp), "--fmus", str(export))
    with zipfile.ZipFile(ssp) as z:
        assert {n for n in z.namelist() if n.endswith(".fmu")} == {f"resources/{m}.fmu" for m in fmus}
    ours = simulate(sc, tmp_path / "zero", "--fmus", str(export), "--stop", "10",
                    "--initial-inputs", "zero", "--coupling", "jacobi")
    theirs = simulate_ssp(str(ssp), start_time=0.0, stop_time=10.0, step_size=0.1,
                          parameter_set=fmpy_parameters(ssp))
    # fmpy's row k holds the values after step k, labelled with the step's start time.
    compared = [n for n in theirs.dtype.names[1:] if n in ours]
    assert {"auv1.x[1]", "auv1.x[3]", "reference.q_ref[2]"} <= set(compared), compared
    if "current" in fmus:
        assert "current.agent[1].current[2]" in compared
    for name in compared:
        a, b = theirs[name], ours[name][1:1 + len(theirs[name])]
        assert np.max(np.abs(a - b) / np.maximum(np.abs(a), 1.0)) <= 1e-9, name
    # The vehicle did move along the helix (a run that stood still would agree too).
    assert np.ptp(ours["auv1.x[1]"]) > 0.5


def tide_parameters():
    """helix-in-a-tide.toml's [current] as numbers (the test reads the file, it keeps no copy)."""
    import tomllib
    c = tomllib.loads(TIDE.read_text())["current"]
    assert c["kind"] == "tidal"
    return c["velocity"], c["shear"], c["tide"]["amplitude"], c["tide"]["period"], c["tide"]["phase"]


def test_the_current_at_the_vehicle_is_current_fmus_formula(tmp_path):
    v0, shear, amp, period, phase = tide_parameters()
    r = simulate(TIDE, tmp_path / "tide", "--stop", str(period))
    t = r["time"]
    depth = r["auv1.x[3]"]
    for k in range(3):
        tide = amp[k] * np.sin(2 * math.pi * t / period + phase)
        got = r[f"current.agent[1].current[{k + 1}]"]
        # The row's output was computed with the depth the vehicle reported in the row before
        # (the inputs of a step are the outputs of the last exchange) or in its own row (the
        # initial exchange): either way within one step's climb of the formula at the row.
        at_row = v0[k] + shear[k] * depth + tide
        before = v0[k] + shear[k] * np.concatenate([depth[:1], depth[:-1]]) + tide
        err = np.minimum(np.abs(got - at_row), np.abs(got - before))
        assert np.max(err) <= 1e-12, (k, float(np.max(err)))
    # A whole tidal period: the E component takes both signs, to nearly its amplitude.
    e = r["current.agent[1].current[2]"]
    assert e.min() < -0.9 * amp[1] and e.max() > 0.9 * amp[1]


def test_the_current_reaches_the_vehicle_and_only_the_current(tmp_path):
    calm = simulate(SCENARIOS / "helix.toml", tmp_path / "calm", "--stop", "60")
    tide = simulate(TIDE, tmp_path / "tide", "--stop", "60")
    # Moving water pushes the vehicle off the helix (its loops reject it, but not exactly).
    drift = max(float(np.max(np.abs(tide[f"auv1.x[{k}]"] - calm[f"auv1.x[{k}]"]))) for k in (1, 2))
    assert drift > 1e-3, drift
    err = lambda r: float(np.sqrt(np.mean(r["auv1.track_error"][r["time"] >= 10] ** 2)))
    assert err(tide) > err(calm)
    # With every current parameter 0 the tide scenario is the still-water run, bit for bit.
    still = tmp_path / "still.toml"
    text = TIDE.read_text()
    for old in ("velocity = [0.02, 0.0, 0.0]", "shear = [0.01, 0.0, 0.0]", "amplitude = [0.0, 0.03, 0.0]"):
        assert old in text, old
        text = text.replace(old, old.split("=")[0] + "= [0.0, 0.0, 0.0]")
    still.write_text(text)
    zero = simulate(still, tmp_path / "zero", "--stop", "60")
    for k in (1, 2, 3):
        assert np.array_equal(zero[f"auv1.x[{k}]"], calm[f"auv1.x[{k}]"]), k


def test_a_current_needs_vehicles_and_a_positive_period(tmp_path):
    perfect = tmp_path / "perfect.toml"
    perfect.write_text((SCENARIOS / "source-seeking-3d.toml").read_text()
                       .replace('model = "hippocampus"', 'model = "perfect"')
                       + '\n[current]\nvelocity = [0.1, 0.0, 0.0]\n')
    r = shoal("simulate", str(perfect), "--out", str(tmp_path / "p"), check=False)
    assert r.returncode != 0 and "[current] acts on vehicles" in r.stderr, r.stderr
    bad = tmp_path / "bad.toml"
    bad.write_text(TIDE.read_text().replace("period = 100.0", "period = -5.0"))
    r = shoal("simulate", str(bad), "--out", str(tmp_path / "b"), check=False)
    assert r.returncode == 2 and "tide.period = -5.0 s: must be finite and > 0" in r.stderr, r.stderr
    assert str(bad) in r.stderr
    assert not (tmp_path / "b").exists(), "refused before anything is written"


def test_a_helix_reference_fmu_would_refuse_is_refused_before_anything_is_written(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text((SCENARIOS / "helix.toml").read_text().replace("radius = 3.0", "radius = -2.0"))
    r = shoal("simulate", str(bad), "--out", str(tmp_path / "out"), check=False)
    assert r.returncode == 2, r.stderr
    assert f"{bad}: [helix]: parameter helix.radius = -2.0 m: must be finite and >= 0" in r.stderr, r.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("table,old,new", [
    ("[current]", "velocity = [0.02, 0.0, 0.0]", "velocity = [0.02, 0.0, 0.0, 0.4]"),
    ("[helix]", "centre = [0.0, 0.0, 0.0]", "centre = [0.0, 0.0, 0.0, 9.0]"),
    ("[initial]", "positions = [[0.0, 3.0, 0.0]]", "positions = [[0.0, 3.0]]"),
])
def test_a_triple_of_another_length_is_refused_naming_its_line(tmp_path, table, old, new):
    """A fourth number is not dropped, a missing third not invented: the loader names the line."""
    text = TIDE.read_text()
    assert old in text, old
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace(old, new))
    line = next(i for i, l in enumerate(bad.read_text().splitlines(), 1) if l.startswith(new.split(" =")[0]))
    r = shoal("simulate", str(bad), "--out", str(tmp_path / "out"), check=False)
    assert r.returncode == 2 and f"line {line}" in r.stderr and "exactly 3 numbers" in r.stderr, (table, r.stderr)
    assert not (tmp_path / "out").exists()
