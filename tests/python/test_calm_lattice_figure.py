"""examples/calm_lattice.py, the figure `make demo` writes: median |p_ref| and vehicle speed over
time for runs side by side, from their results.csv."""

import subprocess
import sys

from conftest import ROOT, shoal

SCENARIO = ROOT / "examples" / "scenarios" / "source-seeking-3d.toml"


def test_the_figure_shows_each_run_from_its_results(tmp_path):
    import numpy as np

    sys.path.insert(0, str(ROOT / "examples"))
    from calm_lattice import read_results

    perfect = tmp_path / "perfect.toml"
    perfect.write_text(SCENARIO.read_text().replace('model = "hippocampus"', 'model = "perfect"'))
    runs = {"reference": SCENARIO, "perfect": perfect}
    for label, sc in runs.items():
        shoal("simulate", str(sc), "--out", str(tmp_path / label), "--stop", "20", "--quiet", "--no-plots")
    # The speeds it plots are the norms of the CSV's columns: vehicle velocities where there are
    # vehicles, the references themselves under perfect tracking.
    t, p, v = read_results(tmp_path / "reference" / "results.csv")
    assert p.shape == v.shape == (len(t), 20)
    assert np.all(np.isfinite(p)) and np.all(v >= 0)
    t, p, v = read_results(tmp_path / "perfect" / "results.csv")
    assert v is None and p.shape == (201, 20)
    out = tmp_path / "calm.png"
    subprocess.run([sys.executable, str(ROOT / "examples" / "calm_lattice.py"), str(out),
                    *(f"{k}={tmp_path / k}" for k in runs)], check=True)
    from PIL import Image

    with Image.open(out) as im:
        assert im.size == (800, 600)
    bad = subprocess.run([sys.executable, str(ROOT / "examples" / "calm_lattice.py"), str(out), "nolabel"],
                         capture_output=True, text=True)
    assert bad.returncode != 0 and "LABEL=RUN_DIR" in bad.stderr
