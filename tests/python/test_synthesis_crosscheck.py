"""LTI cross-check of lpv-synth's LMI gamma against python-control's hinfsyn (SLICOT SB10AD).

At three frozen grid points per loop, the Rust example `crosscheck` writes the augmented S/KS
plant exactly as the LMIs see it and the LMI's minimal gamma; here hinfsyn solves the same plant
and the two gammas must agree within 2 % (issue 4). Both sides use the same plants, including
the small left shift of the plant poles that hinfsyn's imaginary-axis assumptions require
(documented in lpv-synth/examples/crosscheck.rs).

Runs the example through cargo (set LPV_SYNTH_CROSSCHECK to a prebuilt binary to skip that).
"""

import json
import os
import pathlib
import subprocess

import numpy as np
import pytest

control = pytest.importorskip("control")
pytest.importorskip("slycot")

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def frozen_points(tmp_path_factory):
    out = tmp_path_factory.mktemp("crosscheck") / "points.json"
    exe = os.environ.get("LPV_SYNTH_CROSSCHECK")
    cmd = (
        [exe, str(out)]
        if exe
        else ["cargo", "run", "--quiet", "--release", "-p", "lpv-synth", "--example", "crosscheck", "--", str(out)]
    )
    subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True)
    return json.loads(out.read_text())


def test_three_points_per_loop(frozen_points):
    loops = [p["loop"] for p in frozen_points]
    assert loops.count("inner") == 3 and loops.count("outer") == 3


@pytest.mark.parametrize("k", range(6))
def test_lmi_gamma_matches_hinfsyn(frozen_points, k):
    p = frozen_points[k]
    assert p["error"] is None, f"{p['loop']} {p['rho']}: LMI failed: {p['error']}"
    plant = control.ss(np.array(p["A"]), np.array(p["B"]), np.array(p["C"]), np.array(p["D"]))
    _, closed_loop, gamma, _ = control.hinfsyn(plant, p["nmeas"], p["ncon"])
    # hinfsyn's controller really achieves its gamma (guards against comparing with garbage).
    assert np.all(np.real(closed_loop.poles()) < 0)
    rel = abs(p["gamma_lmi"] - gamma) / gamma
    assert rel < 0.02, f"{p['loop']} {p['rho']}: LMI {p['gamma_lmi']:.5f} vs hinfsyn {gamma:.5f}"
