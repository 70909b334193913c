"""shoal's controllers judged by what they do, not by their digits (issue 21): the committed ones
(controllers/*.json, shipped in auv.fmu) and the ones `shoal synthesize` makes under each OpenBLAS
kernel (blas_kernels.py). An H-infinity controller is not unique: the kernels' rounding takes the
interior-point solve to different, equally certified controllers (entries 1e5 apart in the inner
loop's A), so the tests ask what a controller guarantees and how the vehicle moves with it:
- every kernel's synthesis certifies the same gamma per loop (to 1e-3);
- at every grid point the frozen closed loop with the design plant and weights is stable and its
  independent H-infinity norm within the certified gamma, and the sampled-data loop as auv.fmu
  runs it (ZOH at the FMU's update period) has spectral radius < 1 (examples/judge.rs);
- the vehicle's step and helix (Hippocampus) and step and circle (unicycle) responses in auv.fmu
  stay within a stated distance of the committed reference responses (controller_responses.py),
  and controllers with their gains scaled by 0.8 or 1.25 do not.
The LMI gamma against the Riccati optimum per kernel is test_synthesis_crosscheck.py's.
"""

import copy
import json
import re
import subprocess

import numpy as np
import pytest

import blas_kernels
import controller_responses as cr
import design_examples
from conftest import ROOT, shoal_binary

LOOPS = ("inner", "outer", "planar")
# auv.fmu's controller-file key of each loop.
KEYS = {"inner": "inner", "outer": "outer", "planar": "planar_unicycle"}
SOURCES = ("committed", *blas_kernels.KERNELS)

# Largest distance [m] of a response from its reference, and why. Measured on this suite's
# three kernels against the committed controllers (spread), and with the committed controllers'
# C and D scaled by 0.8 and 1.25 (regression): the tolerance lies between, with a factor of at
# least 1.75 to either side.
TOLERANCE = {
    # Station keeping on the inner loop (since issue 20 a plan of turns at rest and straight
    # legs, 0.13 m short of the target at 20 s): inner gains scaled 0.36-0.44 mm.
    "cascade-hold": 1e-3,
    # Start from rest onto a path 0.5 m off at 0.3 m/s: spread 23 mm (the transient switches
    # from station keeping to the linear loop, at a moment the kernels move); inner or outer
    # gains scaled 0.36-1.7 m.
    "cascade-step": 0.1,
    # Spread 0.15 mm; outer gains scaled 22-26 mm.
    "cascade-helix": 5e-3,
    # Spread 1e-7 m; planar gains scaled 50-57 mm (step), 21-24 mm (circle).
    "planar-step": 1e-3,
    "planar-circle": 1e-3,
}
# Which runs a controller with scaled gains must fail: the helix hardly depends on the inner
# loop's gains, nor does the held reference, flown since issue 20 by station keeping's plan of
# turns at rest and straight legs (inner gains x 0.8 or 1.25: 0.36-0.44 mm, within its 1 mm).
AFFECTED = {
    "inner": ("cascade-step",),
    "outer": ("cascade-step", "cascade-helix"),
    "planar_unicycle": ("planar-step", "planar-circle"),
}


@pytest.fixture(scope="module")
def fresh(tmp_path_factory):
    """`shoal synthesize` of every loop under every kernel: {kernel: {loop: (file, gamma)}}."""
    out = {}
    for kernel in blas_kernels.KERNELS:
        where = tmp_path_factory.mktemp(f"synthesize-{kernel}")
        out[kernel] = {}
        for lp in LOOPS:
            path = where / f"{lp}.json"
            run = subprocess.run([str(shoal_binary()), "synthesize", "--loop", lp, "-o", str(path)],
                                 capture_output=True, text=True, env=blas_kernels.env(kernel),
                                 timeout=900)
            assert run.returncode == 0, f"{lp} loop under {kernel}: {run.stderr[-3000:]}"
            blas_kernels.check(kernel, run.stderr)
            gamma = float(re.search(r"loop: gamma (\d+\.\d+)", run.stdout).group(1))
            out[kernel][lp] = (path, gamma)
    return out


def files(source, fresh):
    """{loop: controller file} of `source` (committed, or a kernel's synthesis)."""
    if source == "committed":
        return {lp: ROOT / "controllers" / cr.FILES[KEYS[lp]] for lp in LOOPS}
    return {lp: fresh[source][lp][0] for lp in LOOPS}


def certified_gamma(source, lp, fresh):
    """The gamma `source`'s controller for `lp` must meet: its own synthesis's, or for the
    committed file any kernel's synthesis's (they agree to 1e-3)."""
    if source == "committed":
        return max(fresh[k][lp][1] for k in blas_kernels.KERNELS)
    return fresh[source][lp][1]


def judge(lp, path, tmp_path):
    out = tmp_path / f"judge-{lp}.json"
    subprocess.run([*design_examples.command("judge", "LPV_SYNTH_JUDGE"), lp, str(path), str(out)],
                   cwd=ROOT, check=True, capture_output=True, text=True)
    return json.loads(out.read_text())


def test_every_kernel_certifies_the_same_gamma(fresh):
    for lp in LOOPS:
        gammas = {k: fresh[k][lp][1] for k in blas_kernels.KERNELS}
        print(f"{lp}: gamma {gammas}")
        assert max(gammas.values()) <= (1 + 1e-3) * min(gammas.values()), (lp, gammas)


@pytest.mark.parametrize("source", SOURCES)
@pytest.mark.parametrize("lp", ["inner", "outer"])
def test_grid_loops_are_stable_within_gamma_and_stable_sampled(fresh, source, lp, tmp_path):
    report = judge(lp, files(source, fresh)[lp], tmp_path)
    gamma = certified_gamma(source, lp, fresh)
    points = report["points"]
    worst = max(points, key=lambda p: p["norm"] if p["stable"] else np.inf)
    radius = max(p["sampled_radius"] for p in points)
    print(f"{source} {lp}: {len(points)} grid points, worst norm {worst['norm']} at {worst['rho']} "
          f"(gamma {gamma}), sampled at {report['period']} s: largest spectral radius {radius:.6f}")
    for p in points:
        assert p["stable"], (source, lp, p)
        assert p["norm"] <= gamma * (1 + 1e-3), (source, lp, p, gamma)
        assert p["sampled_radius"] < 1.0, (source, lp, p)


@pytest.mark.parametrize("source", SOURCES)
def test_planar_sampled_data_loop_is_stable(fresh, source, tmp_path):
    report = judge("planar", files(source, fresh)["planar"], tmp_path)
    radius = max(p["sampled_radius"] for p in report["points"])
    print(f"{source} planar: K0 + rho K1 at Ts = {report['period']} s, rho "
          f"{[round(p['rho'][0], 3) for p in report['points']]}: largest spectral radius {radius:.6f}")
    for p in report["points"]:
        assert p["sampled_radius"] < 1.0, (source, p)


def deviations(fmus1, where, controllers):
    got = cr.responses(fmus1 / "auv.fmu", where, controllers)
    return {run: cr.deviation(got[run], cr.reference(run)) for run in cr.RUNS}


@pytest.mark.parametrize("source", SOURCES)
def test_responses_match_the_references(fresh, fmus1, source, tmp_path):
    controllers = {KEYS[lp]: json.loads(f.read_text()) for lp, f in files(source, fresh).items()}
    dev = deviations(fmus1, tmp_path / "auv", controllers)
    print(f"{source}: largest distance from the reference response "
          + ", ".join(f"{run} {d * 1e3:.3f} mm" for run, d in dev.items()))
    for run, d in dev.items():
        assert d <= TOLERANCE[run], (source, run, d, TOLERANCE[run])


def scaled(controllers, key, factor):
    """`controllers` with the output matrices (C, D) of `key` times `factor`: the same poles,
    every gain scaled."""
    out = copy.deepcopy(controllers)
    c = out[key]
    if key == "planar_unicycle":
        for m in ("Ck0", "Ck1", "Dk0", "Dk1"):
            c[m] = (factor * np.array(c[m])).tolist()
    else:
        for p in c["points"]:
            p["C"] = (factor * np.array(p["C"])).tolist()
            p["D"] = (factor * np.array(p["D"])).tolist()
    return out


@pytest.mark.parametrize("factor", [0.8, 1.25])
@pytest.mark.parametrize("key", list(AFFECTED))
def test_the_comparison_fails_controllers_with_scaled_gains(fmus1, key, factor, tmp_path):
    dev = deviations(fmus1, tmp_path / "auv", scaled(cr.committed(), key, factor))
    print(f"{key} gains x {factor}: " + ", ".join(f"{run} {d * 1e3:.3f} mm" for run, d in dev.items()))
    for run in AFFECTED[key]:
        assert dev[run] > TOLERANCE[run], (key, factor, run, dev[run], TOLERANCE[run])
