"""shoal's own planar unicycle controller (controllers/planar.json, `shoal synthesize --loop planar`)
against the published one (the reference file's `planar_unicycle`), through the exported auv.fmu in
fmpy: the same FMU build, the same 5 m / 0.5 m/s circle, only resources/controller.json differs.
That the committed file behaves as `shoal synthesize --loop planar` makes it is
test_controller_behaviour.py's."""

import json

import numpy as np
from fmpy import extract, read_model_description

from circle import circle_rms
from conftest import REFERENCE_CONTROLLERS, ROOT, shoal

PLANAR = ROOT / "controllers" / "planar.json"


def unzip_with_planar(fmu, where, planar):
    """Unzips `fmu` and puts `planar` (None: leave the exported file) in as `planar_unicycle`."""
    d = extract(fmu, str(where))
    if planar is not None:
        path = f"{d}/resources/controller.json"
        with open(path) as f:
            doc = json.load(f)
        doc["planar_unicycle"] = planar
        with open(path, "w") as f:
            json.dump(doc, f)
    return d


def test_shoal_planar_controller_tracks_the_circle_no_worse_than_the_published(fmus20, tmp_path):
    # fmus20 is exported with the reference file, so its planar_unicycle is the published one.
    fmu = str(fmus20 / "auv.fmu")
    md = read_model_description(fmu)
    with open(REFERENCE_CONTROLLERS) as f:
        published = json.load(f)["planar_unicycle"]
    with open(PLANAR) as f:
        ours = json.load(f)
    assert ours != published
    pub_dir = unzip_with_planar(fmu, tmp_path / "published", None)
    with open(f"{pub_dir}/resources/controller.json") as f:
        assert json.load(f)["planar_unicycle"] == published
    our_dir = unzip_with_planar(fmu, tmp_path / "shoal", ours)
    rms_pub, max_pub = circle_rms(pub_dir, md, "published")
    rms_ours, max_ours = circle_rms(our_dir, md, "shoal")
    print(f"circle 5 m at 0.5 m/s, after 10 s: shoal RMS {rms_ours * 1e3:.3f} mm (max "
          f"{max_ours * 1e3:.3f} mm), published RMS {rms_pub * 1e3:.3f} mm (max {max_pub * 1e3:.3f} mm)")
    # The published controller's figure in this run (2.08 mm measured) shows the run is the one
    # of test_auv_fmu; the bar of issue 4 is 2x, its goal 1x.
    assert rms_pub < 5e-3, rms_pub
    assert rms_ours <= 2.0 * rms_pub, (rms_ours, rms_pub)
    assert rms_ours <= rms_pub, (rms_ours, rms_pub)


def test_planar_scenario_runs_from_zero_initial_inputs(tmp_path):
    """Issue 15 F4: with `--initial-inputs zero` every unicycle's first reference is the origin,
    up to 25 m away; the planar controller drove the state non-finite at t = 0.1-0.8 s. Now the
    vehicles close on it driving (unicycle::guide_towards) and the run completes."""
    out = tmp_path / "zero"
    run = shoal("simulate", str(ROOT / "examples" / "scenarios" / "planar-two-sources.toml"),
                "--initial-inputs", "zero", "--stop", "20", "--out", str(out), "--quiet",
                "--no-plots", check=False, timeout=600)
    assert run.returncode == 0, run.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed", summary.get("failure")
    with open(out / "results.csv") as f:
        head = f.readline().strip().split(",")
    data = np.loadtxt(out / "results.csv", delimiter=",", skiprows=1)
    assert data.shape[0] >= 200 and np.isfinite(data).all()
    col = {n: i for i, n in enumerate(head)}
    speeds = [np.hypot(data[:, col[f"auv{k:02d}.v[1]"]], data[:, col[f"auv{k:02d}.v[2]"]])
              for k in range(1, 28)]
    errors = [data[:, col[f"auv{k:02d}.track_error"]] for k in range(1, 28)]
    print(f"planar, zero initial inputs, 20 s: top speed {max(s.max() for s in speeds):.2f} m/s, "
          f"largest final tracking error {max(e[-1] for e in errors):.3f} m")
    # Driving, not spinning: no vehicle faster than twice the guide's 0.5 m/s.
    assert max(s.max() for s in speeds) < 1.0
