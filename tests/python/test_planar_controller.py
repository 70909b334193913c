"""shoal's own planar unicycle controller (controllers/planar.json, `shoal synthesize --loop planar`)
against the published one (the reference file's `planar_unicycle`), through the exported auv.fmu in
fmpy: the same FMU build, the same 5 m / 0.5 m/s circle, only resources/controller.json differs.
And the committed file is what `shoal synthesize --loop planar` regenerates."""

import json

import numpy as np
from fmpy import extract, read_model_description

from circle import circle_rms
from conftest import REFERENCE_CONTROLLERS, ROOT, shoal

PLANAR = ROOT / "controllers" / "planar.json"
MATRICES = ("A", "B", "C", "D")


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


def endpoints(k, rho):
    """The discrete controller at rho: {A, B, C, D} of K0 + rho K1."""
    return {m: np.array(k[m + "k0"]) + rho * np.array(k[m + "k1"]) for m in MATRICES}


def test_committed_planar_controller_is_what_synthesize_regenerates(fmus20, tmp_path):
    out = tmp_path / "planar.json"
    run = shoal("synthesize", "--loop", "planar", "-o", str(out))
    assert "gamma" in run.stdout and "sampled-data loop stable" in run.stdout, run.stdout
    with open(out) as f:
        fresh = json.load(f)
    with open(PLANAR) as f:
        committed = json.load(f)
    assert set(fresh) == set(committed)
    for key in ("Ts", "d", "m", "Iz"):
        assert fresh[key] == committed[key], key
    # Entries to 1e-6 relative to the largest entry of the same matrix, at both grid endpoints
    # (rho = -0.2, 0.2: the exact discretised controllers the affine law interpolates). The
    # clarabel solve is bit-reproducible with OPENBLAS_NUM_THREADS=1 on one machine; a different
    # OpenBLAS threading or kernel moves entries by about 4e-7 of their matrix's scale. D and the
    # rho part of C are numerical zeros (about 1e-11): the floor 1e-6 of the largest entry of the
    # whole controller keeps their rounding noise from counting.
    floor = 1e-6 * max(np.abs(v).max() for rho in (-0.2, 0.2) for v in endpoints(committed, rho).values())
    for rho in (-0.2, 0.2):
        a, b = endpoints(fresh, rho), endpoints(committed, rho)
        for m in MATRICES:
            scale = max(np.abs(b[m]).max(), floor)
            err = np.abs(a[m] - b[m]).max()
            assert err <= 1e-6 * scale, (m, rho, err, scale)
    # And the behaviour: the circle RMS in the same FMU within 1 %.
    fmu = str(fmus20 / "auv.fmu")
    md = read_model_description(fmu)
    r_fresh, _ = circle_rms(unzip_with_planar(fmu, tmp_path / "fresh", fresh), md, "fresh")
    r_comm, _ = circle_rms(unzip_with_planar(fmu, tmp_path / "committed", committed), md, "committed")
    assert abs(r_fresh - r_comm) <= 0.01 * r_comm, (r_fresh, r_comm)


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
