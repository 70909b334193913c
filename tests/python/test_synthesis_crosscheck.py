"""LTI cross-check of lpv-synth's LMI gamma against python-control's hinfsyn (SLICOT SB10AD).

At three frozen grid points per loop, the Rust example `crosscheck` writes the augmented S/KS
plant exactly as the LMIs see it and the LMI's minimal gamma; here hinfsyn solves the same plant
and the two gammas must agree within 2 % (issue 4). Both sides use the same plants, including
the small left shift of the plant poles that hinfsyn's imaginary-axis assumptions require
(documented in hippocampus-design/examples/crosscheck.rs). Every test runs once per OpenBLAS kernel
(blas_kernels.py): the LMI's interior-point path depends on the kernel's rounding, its answer
must not.

Runs the example through cargo (set LPV_SYNTH_CROSSCHECK to a prebuilt binary to skip that).
"""

import json
import pathlib
import subprocess

import numpy as np
import pytest

import blas_kernels
import design_examples

control = pytest.importorskip("control")
pytest.importorskip("slycot")

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module", params=blas_kernels.KERNELS)
def frozen_points(request, tmp_path_factory):
    out = tmp_path_factory.mktemp("crosscheck") / "points.json"
    run = subprocess.run([*design_examples.command("crosscheck", "LPV_SYNTH_CROSSCHECK"), str(out)],
                         cwd=ROOT, capture_output=True, text=True, env=blas_kernels.env(request.param))
    assert run.returncode == 0, run.stderr
    blas_kernels.check(request.param, run.stderr)
    return json.loads(out.read_text())


LOOPS = ("inner", "paper-outer", "outer", "planar")


def test_three_points_per_loop(frozen_points):
    loops = [p["loop"] for p in frozen_points]
    assert all(loops.count(name) == 3 for name in LOOPS), loops


def hinfsyn(p):
    """hinfsyn on the plant after a diagonal (LAPACK gebal) state scaling, which does not change
    the problem; returns (gamma, whether hinfsyn's own closed loop is stable)."""
    from scipy.linalg import matrix_balance

    a = np.array(p["A"])
    _, (s, _) = matrix_balance(a, permute=False, separate=True)
    t, ti = np.diag(s), np.diag(1.0 / s)
    plant = control.ss(ti @ a @ t, ti @ np.array(p["B"]), np.array(p["C"]) @ t, np.array(p["D"]))
    _, closed_loop, gamma, _ = control.hinfsyn(plant, p["nmeas"], p["ncon"])
    return gamma, bool(np.all(np.real(closed_loop.poles()) < 0))


@pytest.mark.parametrize("k", range(6))
def test_lmi_gamma_matches_hinfsyn(frozen_points, k):
    # The inner loop and the paper's G_out: hinfsyn's controller really achieves its gamma
    # (guards against comparing with garbage), and the gammas agree.
    p = [q for q in frozen_points if q["loop"] in LOOPS[:2]][k]
    assert p["error"] is None, f"{p['loop']} {p['rho']}: LMI failed: {p['error']}"
    gamma, stable = hinfsyn(p)
    assert stable
    rel = abs(p["gamma_lmi"] - gamma) / gamma
    assert rel < 0.02, f"{p['loop']} {p['rho']}: LMI {p['gamma_lmi']:.5f} vs hinfsyn {gamma:.5f}"


def riccati_optimum(p, hi):
    """The smallest gamma (to 1e-6 relative, by bisection below `hi`) for which SB10AD in its
    fixed-gamma mode (job 4) returns a controller whose closed loop is stable."""
    from scipy.linalg import matrix_balance
    from slycot import sb10ad

    a = np.array(p["A"])
    _, (s, _) = matrix_balance(a, permute=False, separate=True)
    t, ti = np.diag(s), np.diag(1.0 / s)
    a, b, c, d = ti @ a @ t, ti @ np.array(p["B"]), np.array(p["C"]) @ t, np.array(p["D"])

    def achievable(g):
        try:
            out = sb10ad(a.shape[0], b.shape[1], c.shape[0], p["ncon"], p["nmeas"], g, a, b, c, d, job=4)
        except Exception:
            return False
        return bool(np.all(np.real(np.linalg.eigvals(out[5])) < 0))

    assert achievable(hi)
    lo = 0.0
    while hi - lo > 1e-6 * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if achievable(mid) else (mid, hi)
    return hi


@pytest.mark.parametrize("loop", ["outer", "planar"])
def test_lmi_gamma_matches_the_riccati_optimum(frozen_points, loop):
    # shoal's outer loop (second-order sensitivity weight: a double pole at 0.055 rad/s beside the
    # shifted integrators at 0.001 rad/s; with R, S <= 1e5 I, see crosscheck.rs) and the planar
    # loop (behind its PI pre-compensator).
    # There hinfsyn's own gamma iteration returns closed loops that are not stable at some points
    # (outer 0.4 and 1.0 m/s, planar rho = 0), so the Riccati optimum is bisected with SB10AD's
    # fixed-gamma mode, each candidate's closed loop checked. Measured on the three kernels: outer
    # LMI 1.6832 / 1.6586-1.6588 / 1.5589-1.5597 against 1.6819 / 1.6517 / 1.5465 at 0.1 / 0.4 /
    # 1.0 m/s (+0.1 / +0.4 / +0.8-0.9 %); planar 0.9805-0.9809 / 0.9836-0.9840 / 0.9807-0.9809
    # against 0.9725 / 0.9726 / 0.9726 at rho = -0.2 / 0.1 / 0.2 (+0.8 to +1.2 %). Before
    # lpv-synth took a stage 1 that stalls within 5e-3 of its duality gap, those stalls were
    # retried at a 10x tighter Lyapunov bound on some kernels: up to +8.5 % (outer) and +7.5 %
    # (planar). The LMI gamma is never below what a stabilising controller achieves (soundness)
    # and within issue 4's 2 % of it.
    for p in (q for q in frozen_points if q["loop"] == loop):
        assert p["error"] is None, f"{loop} {p['rho']}: LMI failed: {p['error']}"
        opt = riccati_optimum(p, 1.05 * p["gamma_lmi"])
        rel = (p["gamma_lmi"] - opt) / opt
        print(f"{loop} {p['rho']}: LMI {p['gamma_lmi']:.4f}, Riccati optimum {opt:.4f} ({100 * rel:+.2f} %)")
        assert -1e-3 <= rel < 0.02, (loop, p["rho"], p["gamma_lmi"], opt)
