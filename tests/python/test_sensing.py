"""Concentration sensing through the whole toolchain (shoal's master, field.fmu, flock.fmu):

- `[flock] sensing = "estimated"` connects field.fmu's `agent[i].sensor` to flock.fmu and records
  what the flock used (`flock.agent[i].grad_used[k]`, `flock.agent[i].fit`); where the fit was the
  quadratic model, readings without noise give the field's own gradient (the 3D field is
  quadratic);
- `sensing = "exact"` keeps today's connections and columns;
- the sensor's noise is the seed's: one seed gives the same bytes twice, another seed others.
"""

import csv

import numpy as np

from conftest import ROOT, shoal

SCENARIO = ROOT / "examples" / "scenarios" / "source-seeking-3d.toml"


def scenario(tmp_path, name, flock="", field=""):
    """The 3D scenario for 30 s under perfect tracking, with lines added to [flock] and [field]."""
    text = SCENARIO.read_text()
    text = text.replace("\n[flock]\n", f"\n[flock]\n{flock}\n", 1)
    text = text.replace("\n[field]\n", f"\n[field]\n{field}\n", 1)
    text = text.replace('model = "hippocampus"', 'model = "perfect"')
    lines = ["stop = 30.0" if line.startswith("stop =") else line for line in text.splitlines()]
    path = tmp_path / f"{name}.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def run(tmp_path, name, **lines):
    out = tmp_path / name
    shoal("simulate", str(scenario(tmp_path, name, **lines)), "--out", str(out), "--quiet", "--no-plots")
    with open(out / "results.csv") as f:
        rows = list(csv.DictReader(f))
    return out, rows


def test_estimated_sensing_reads_the_sensor_and_recovers_the_quadratic_fields_gradient(tmp_path):
    _, rows = run(tmp_path, "estimated", flock='sensing = "estimated"')
    header = rows[0].keys()
    assert "flock.agent[20].grad_used[3]" in header and "flock.agent[20].fit" in header
    quadratic = 0
    # A row holds what the flock's step to it used, and field.fmu's outputs for the inputs it held
    # over that step: the readings' positions.
    for row in rows[1:]:
        for i in range(1, 21):
            if float(row[f"flock.agent[{i}].fit"]) != 2:
                continue
            quadratic += 1
            used = np.array([float(row[f"flock.agent[{i}].grad_used[{k}]"]) for k in (1, 2, 3)])
            truth = np.array([float(row[f"field.agent[{i}].grad[{k}]"]) for k in (1, 2, 3)])
            assert np.abs(used - truth).max() <= 1e-9 * max(1.0, np.abs(truth).max()), (i, used, truth)
    assert quadratic > 0


def test_sensing_set_by_item_number_connects_the_sensor_too(tmp_path):
    _, rows = run(tmp_path, "by-number", flock="set = { sensing = 2 }")
    assert "flock.agent[1].grad_used[1]" in rows[0]
    assert {float(r["flock.agent[1].fit"]) for r in rows[1:]} <= {0.0, 1.0, 2.0}


def test_exact_sensing_keeps_todays_columns(tmp_path):
    _, rows = run(tmp_path, "exact", flock='sensing = "exact"')
    assert not [c for c in rows[0] if "grad_used" in c or ".fit" in c or "sensor" in c]


def test_the_sensors_noise_is_the_seeds(tmp_path):
    def results(name, seed):
        out, _ = run(tmp_path, name, flock='sensing = "estimated"',
                     field=f"sensor_noise = 0.5\nsensor_seed = {seed}")
        return (out / "results.csv").read_bytes()

    first = results("a", 3)
    assert results("b", 3) == first
    assert results("c", 4) != first
