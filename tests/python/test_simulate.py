"""shoal's co-simulation master, driven through `shoal simulate`.

On a C FMU that shoal's runtime did not build (tests/fixtures/c-fmu, compiled here with cc):
Jacobi, Gauss-Seidel and step-then-propagate coupling against their closed forms, failure
reports, Ctrl-C, thread independence. On the exported FMUs: the paper's 3D scenario and the
time-varying one for 5 seeds (the calm lattice of issue 11), and the scenario file's error
messages.
"""

import csv
import json
import math
import os
import pathlib
import re
import signal
import subprocess
import sys
import time

import pytest

from conftest import ROOT, fixture_module, fmu_binaries, shoal, shoal_binary

sys.path.insert(0, str(ROOT / "tests" / "fixtures" / "c-fmu"))
import build as cfmu  # noqa: E402

SCENARIOS = ROOT / "examples" / "scenarios"


@pytest.fixture(scope="module")
def counter(tmp_path_factory) -> pathlib.Path:
    return cfmu.build(tmp_path_factory.mktemp("cfmu"))


def read_csv(path: pathlib.Path):
    with open(path) as f:
        rows = list(csv.reader(f))
    head = rows[0]
    return head, [[float(x) for x in r] for r in rows[1:]]


def column(path, name):
    head, rows = read_csv(path)
    i = head.index(name)
    return [r[0] for r in rows], [r[i] for r in rows]


def two_counters(dir: pathlib.Path, fmu: pathlib.Path, coupling: str, extra_b: str = "") -> pathlib.Path:
    """a: y = 1 + 2 t; b: y' = u with u = a.y."""
    return cfmu.two_counters(dir / f"two-{coupling}.toml", fmu, coupling=coupling, b_params=extra_b)


@pytest.mark.parametrize("coupling", ["jacobi", "gauss-seidel", "step-then-propagate"])
def test_c_fmu_coupling_matches_closed_form(tmp_path, counter, coupling):
    system = two_counters(tmp_path, counter, coupling)
    out = tmp_path / coupling
    shoal("simulate", str(system), "--out", str(out), "--quiet")
    t, yb = column(out / "results.csv", "b.y")
    _, ya = column(out / "results.csv", "a.y")
    _, steps = column(out / "results.csv", "b.steps")
    h = 0.1
    if coupling == "step-then-propagate":
        # OMSimulator's clock: t += h clipped at the stop time, while t < stop. Ten additions
        # of 0.1 make 0.9999999999999999, so an eleventh step of 1.1e-16 s ends at 1.0.
        clock = [0.0]
        while clock[-1] < 1.0:
            clock.append(min(clock[-1] + h, 1.0))
        assert len(clock) == 12 and clock[-2] < 1.0
    else:
        clock = [k * h for k in range(10)] + [1.0]
    assert t == clock
    expect_b = [0.0]
    for k in range(len(clock) - 1):
        # Jacobi: b integrates a's output at the start of the step; Gauss-Seidel: a's output
        # after a has stepped (the end of the step). Step-then-propagate is Jacobi here: a's y
        # does not feed through from an input (tests/master.rs has a chain where it does).
        ua = 1.0 + 2.0 * (clock[k] if coupling != "gauss-seidel" else clock[k + 1])
        expect_b.append(expect_b[-1] + (clock[k + 1] - clock[k]) * ua)
    assert max(abs(a - b) for a, b in zip(yb, expect_b)) < 1e-12, (yb, expect_b)
    assert max(abs(y - (1.0 + 2.0 * tt)) for y, tt in zip(ya, t)) < 1e-12
    assert steps == [float(k) for k in range(len(clock))]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["steps"] == len(clock) - 1
    assert summary["coupling"] == coupling


def test_c_fmu_failure_names_instance_function_time_and_log(tmp_path, counter):
    system = two_counters(tmp_path, counter, "jacobi", extra_b=", fail_time = 0.55")
    out = tmp_path / "fail"
    r = shoal("simulate", str(system), "--out", str(out), "--quiet", check=False)
    assert r.returncode == 1, r.stderr
    # The step from t = 0.6 is the first with t >= 0.55.
    assert "b failed in fmi2DoStep at t = 0.6" in r.stderr, r.stderr
    assert "fail_time 0.55 reached at t = 0.6" in r.stderr, r.stderr
    t, yb = column(out / "results.csv", "b.y")
    assert t[-1] == pytest.approx(0.6) and len(t) == 7  # every completed step was flushed
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed"
    assert "fmi2DoStep" in summary["failure"] and "fail_time" in summary["failure"]


def test_c_fmu_bad_parameter_names_component_and_variable(tmp_path, counter):
    system = two_counters(tmp_path, counter, "jacobi", extra_b=", gian = 1.0")
    r = shoal("simulate", str(system), "--out", str(tmp_path / "o"), "--quiet", check=False)
    assert r.returncode == 2
    assert 'component "b"' in r.stderr and '"gian"' in r.stderr, r.stderr


def many_counters(dir: pathlib.Path, fmu: pathlib.Path, copies: int, stop: float, step: float) -> pathlib.Path:
    p = dir / f"many-{copies}.toml"
    conns = "\n".join(
        f'[[connection]]\nfrom = "src.y"\nto = "c{i:0{len(str(copies))}d}.u"\n' for i in range(1, copies + 1)
    )
    p.write_text(f"""
name = "many-counters"

[experiment]
stop = {stop}
step = {step}

[[component]]
name = "src"
fmu = "{fmu}"
params = {{ rate = 0.5 }}

[[component]]
name = "c"
fmu = "{fmu}"
copies = {copies}
params = {{ rate = 0.25, gain = 1.0 }}

{conns}
""")
    return p


def test_threads_do_not_change_results(tmp_path, counter):
    system = many_counters(tmp_path, counter, 16, 2.0, 0.01)
    outs = []
    for threads in (1, 2, 8):
        out = tmp_path / f"t{threads}"
        shoal("simulate", str(system), "--out", str(out), "--quiet", "--threads", str(threads))
        outs.append((out / "results.csv").read_bytes())
    assert outs[0] == outs[1] == outs[2]
    head, rows = read_csv(tmp_path / "t1" / "results.csv")
    assert len(rows) == 201 and "src.y" in head


@pytest.mark.parametrize("who", ["copies", "src"])
@pytest.mark.parametrize("threads", [1, 2, 8])
def test_a_failure_beside_a_parallel_stage_stops_the_run_on_any_thread_count(tmp_path, counter, threads, who):
    # The copies form a parallel stage; in Jacobi coupling the workers step it while the
    # calling thread steps "src". Either every copy or "src" fails at the step from t = 0.4.
    system = many_counters(tmp_path, counter, 8, 1.0, 0.1)
    text = system.read_text()
    if who == "copies":
        text = text.replace("rate = 0.25, gain = 1.0", "rate = 0.25, gain = 1.0, fail_time = 0.35")
    else:
        text = text.replace("rate = 0.5", "rate = 0.5, fail_time = 0.35")
    system.write_text(text)
    out = tmp_path / "fail"
    r = shoal("simulate", str(system), "--out", str(out), "--quiet", "--threads", str(threads),
              check=False, timeout=60)
    assert r.returncode == 1, r.stderr
    name = r"c\d" if who == "copies" else "src"
    assert re.search(name + r" failed in fmi2DoStep at t = 0.4", r.stderr), r.stderr
    assert "fail_time 0.35 reached at t = 0.4" in r.stderr, r.stderr
    t, _ = column(out / "results.csv", "src.y")
    assert len(t) == 5 and t[-1] == pytest.approx(0.4)  # every completed step was flushed
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["threads"] == threads


def test_ctrl_c_flushes_results_and_summary(tmp_path, counter):
    system = many_counters(tmp_path, counter, 2, 1e9, 0.001)
    out = tmp_path / "int"
    p = subprocess.Popen(
        # 1e12 steps: far beyond the default bound, so it is raised (the run is interrupted).
        [str(shoal_binary()), "simulate", str(system), "--out", str(out), "--quiet",
         "--max-steps", "10000000000000"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    csv_path = out / "results.csv"
    deadline = time.time() + 20
    while time.time() < deadline and not (csv_path.is_file() and csv_path.stat().st_size > 0):
        time.sleep(0.05)
    time.sleep(0.3)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=30)
    assert p.returncode == 1, err
    assert "interrupted at t =" in err, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["steps"] > 0
    head, rows = read_csv(csv_path)  # every row complete: the file ends on a full line
    assert len(rows) == summary["steps"] + 1 and all(len(r) == len(head) for r in rows)


def scenario_copy(dir: pathlib.Path, name: str, replace: dict) -> pathlib.Path:
    text = (SCENARIOS / name).read_text()
    for a, b in replace.items():
        assert a in text, a
        text = text.replace(a, b)
    p = dir / name
    p.write_text(text)
    return p


def run_parallel(jobs: dict, workers: int = 2) -> dict:
    """Runs `shoal simulate` for every job (key -> (scenario file, output folder, extra
    arguments)), `workers` at a time on one thread each; returns key -> (summary, folder)."""
    env = {**os.environ, "SHOAL_FMU_BINARIES": str(fmu_binaries())}
    pending, running, done = list(jobs.items()), {}, {}
    while pending or running:
        while pending and len(running) < workers:
            key, (sc, out, extra) = pending.pop(0)
            cmd = [str(shoal_binary()), "simulate", str(sc), "--out", str(out), "--quiet",
                   "--threads", "1", *extra]
            running[key] = (subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                             text=True, env=env), out)
        for key, (proc, out) in list(running.items()):
            if proc.poll() is None:
                continue
            _, err = proc.communicate()
            assert proc.returncode == 0, f"{key}: {err}"
            done[key] = (json.loads((out / "summary.json").read_text()), out)
            del running[key]
        time.sleep(0.2)
    return done


def read_columns(run: pathlib.Path):
    """The run's results.csv as (time, {column: values}) with numpy arrays."""
    import numpy as np

    with open(run / "results.csv", newline="") as f:
        head = next(csv.reader(f))
    data = np.loadtxt(run / "results.csv", delimiter=",", skiprows=1, ndmin=2)
    return data[:, 0], {name: data[:, i] for i, name in enumerate(head)}


def agent_arrays(run: pathlib.Path, n: int):
    """Time, p_ref, vehicle positions and velocities as (steps, n, 3) arrays (the references
    themselves under perfect tracking)."""
    import numpy as np

    t, c = read_columns(run)
    stack = lambda names: np.stack([np.stack([c[f"{m}[{k}]"] for k in (1, 2, 3)], 1) for m in names], 1)
    p = stack([f"flock.agent[{i}].p_ref" for i in range(1, n + 1)])
    vehicles = sorted({k.split(".")[0] for k in c if re.fullmatch(r"auv\d+\.x\[1\]", k)})
    if vehicles:
        x, v = stack([f"{a}.x" for a in vehicles]), stack([f"{a}.v" for a in vehicles])
    else:
        x, v = stack([f"flock.agent[{i}].q_ref" for i in range(1, n + 1)]), p
    return t, p, x, v


def calm_figures(run: pathlib.Path, n: int, source, r: float, v_max: float = 0.0) -> dict:
    """The calm-lattice figures of issue 11: over t >= 300 s the median (over agents) RMS
    |p_ref| and vehicle speed, the share of samples with |p_ref| at the speed limit; the final
    centroid distance to the source and the time from which it stays within 0.5 m; the 5th and
    95th percentiles of the final edge lengths (vehicle pairs closer than r)."""
    import numpy as np

    t, p, x, v = agent_arrays(run, n)
    late = t >= 300.0
    speed_p, speed_v = np.linalg.norm(p[late], axis=2), np.linalg.norm(v[late], axis=2)
    centroid = np.linalg.norm(x.mean(axis=1) - np.asarray(source), axis=1)
    outside = np.nonzero(centroid > 0.5)[0]
    within_from = t[0] if len(outside) == 0 else (t[outside[-1] + 1] if outside[-1] + 1 < len(t) else math.inf)
    final = x[-1]
    pairs = np.linalg.norm(final[:, None] - final[None], axis=2)[np.triu_indices(n, 1)]
    edges = pairs[pairs < r]
    return {
        "rms_p_ref": float(np.median(np.sqrt((speed_p ** 2).mean(axis=0)))),
        "rms_speed": float(np.median(np.sqrt((speed_v ** 2).mean(axis=0)))),
        "at_limit": float((speed_p >= v_max * (1 - 1e-9)).mean()) if v_max > 0 else 0.0,
        "centroid_final": float(centroid[-1]),
        "within_0_5_from": float(within_from),
        "edge_p5": float(np.percentile(edges, 5)),
        "edge_p95": float(np.percentile(edges, 95)),
    }


def check_3d_outcome(s):
    """The paper's 3D outcome (issue 6): the centroid within 0.5 m of (1, 8, 5), no two agents
    ever closer than 1 m, the final proximity graph connected."""
    assert s["status"] == "completed"
    assert s["agents"] == 20 and len(s["final_positions"]) == 20
    assert s["centroid_distance_to_source"][0] < 0.5, s["centroid_distance_to_source"]
    assert s["min_pairwise_distance"] > 1.0, s["min_pairwise_distance"]
    assert s["lambda2_final"] > 0.0
    assert s["simulated_time_s"] == 600.0 and s["real_time_factor"] > 1.0
    assert s["theorem2_margin"] < 0  # the paper's condition cannot hold for gamma_out >= 1


SEEDS = [1, 2, 3, 4, 5]
D_3D, R_3D, SOURCE_3D = 7.0, 8.4, (1.0, 8.0, 5.0)


@pytest.fixture(scope="module")
def runs_3d(tmp_path_factory):
    """The shipped 3D scenario (20 Hippocampus AUVs) and its perfect-tracking twin, seeds 1-5,
    run once for all the 3D tests, two at a time; (model, seed) -> (summary, folder, figures)."""
    jobs = {}
    for seed in SEEDS:
        for model in ("hippocampus", "perfect"):
            d = tmp_path_factory.mktemp(f"3d-{model}-{seed}")
            sc = scenario_copy(d, "source-seeking-3d.toml",
                               {"seed = 1": f"seed = {seed}", 'model = "hippocampus"': f'model = "{model}"'})
            jobs[(model, seed)] = (sc, d / "run", ["--no-plots"])
    runs = run_parallel(jobs)
    out = {}
    for key, (s, folder) in runs.items():
        f = calm_figures(folder, 20, SOURCE_3D, R_3D)
        print(f"3D {key[0]} seed {key[1]}: " + ", ".join(f"{k} {v:.4g}" for k, v in f.items())
              + f", closest pair after 20 s {s['min_pairwise_distance_after_20s']:.3f} m, "
              f"{s['real_time_factor']:.0f}x real time")
        out[key] = (s, folder, f)
    return out


@pytest.mark.parametrize("seed", SEEDS)
def test_source_seeking_3d_with_hippocampus_vehicles(runs_3d, seed):
    """20 auv.fmu instances with shoal's own controllers in the loop (the scenario as shipped)."""
    s = runs_3d[("hippocampus", seed)][0]
    assert s["vehicles"] == "hippocampus"
    check_3d_outcome(s)
    # The sampled loop with the vehicle identified from auv.fmu: eq. (9) unstable, the shipped
    # coupling stable.
    loop = s["sampled_loop"]
    assert loop["ordering"] == "gauss-seidel" and loop["vehicle"]["model"] == "hippocampus"
    assert len(loop["vehicle"]["axes"]) == 3 and loop["vehicle"]["source"].startswith("identified")
    assert all(a["rms"] < 0.1 * loop["vehicle"]["amplitude"] for a in loop["vehicle"]["axes"]), loop
    assert loop["measured"]["margin"] < 0 < loop["reference"]["margin"], loop


@pytest.mark.parametrize("seed", SEEDS)
def test_source_seeking_3d_perfect_tracking(runs_3d, seed):
    """The same gains with perfect tracking (x = q_ref, v = p_ref)."""
    s = runs_3d[("perfect", seed)][0]
    assert s["vehicles"] == "perfect"
    check_3d_outcome(s)


@pytest.mark.parametrize("seed", SEEDS)
def test_source_seeking_3d_lattice_is_calm(runs_3d, seed):
    """Issue 11: over t >= 300 s median RMS |p_ref| <= 0.03 m/s and vehicle speed <= 0.05 m/s
    (the scenario keeps no speed limit, so none is hit); eq. (9)'s coupling gave 0.28 m/s and
    0.33 m/s with 76 % of the time at the limit."""
    f = runs_3d[("hippocampus", seed)][2]
    assert f["rms_p_ref"] <= 0.03, f
    assert f["rms_speed"] <= 0.05, f
    assert f["at_limit"] <= 0.05, f


@pytest.mark.parametrize("seed", SEEDS)
def test_source_seeking_3d_centroid_settles_on_the_source(runs_3d, seed):
    """The vehicles' centroid ends within 0.25 m of (1, 8, 5) and stays within 0.5 m from 120 s
    on at the latest."""
    f = runs_3d[("hippocampus", seed)][2]
    assert f["centroid_final"] <= 0.25, f
    assert f["within_0_5_from"] <= 120.0, f


# Seed 3 used to fail here: two vehicles catching up with their references (up to 5.9 m behind at
# 20 s) passed 3.94 m apart at t = 56.5 s. With auv.fmu's turn feedforward and curve tracking
# (fmu-auv/src/cascade.rs, curve.rs) its closest pair after 20 s is 4.43 m.
@pytest.mark.parametrize("seed", SEEDS)
def test_source_seeking_3d_keeps_pairs_apart(runs_3d, seed):
    """No two vehicles closer than 0.6 d after 20 s."""
    s = runs_3d[("hippocampus", seed)][0]
    assert s["min_pairwise_distance_after_20s"] >= 0.6 * D_3D, s["min_pairwise_distance_after_20s"]


@pytest.mark.parametrize("seed", SEEDS)
def test_source_seeking_3d_final_edges_match_perfect_tracking(runs_3d, seed):
    """The final edge lengths' 5th and 95th percentiles within 0.05 d of the perfect-tracking
    run's."""
    f, ideal = runs_3d[("hippocampus", seed)][2], runs_3d[("perfect", seed)][2]
    for k in ("edge_p5", "edge_p95"):
        assert abs(f[k] - ideal[k]) <= 0.05 * D_3D, (k, f[k], ideal[k])


def test_scenario_unknown_key_names_file_line_and_key(tmp_path):
    sc = scenario_copy(tmp_path, "source-seeking-3d.toml", {"gamma_out = 4.06": "gamma_out = 4.06\nkk2 = 3"})
    r = shoal("simulate", str(sc), "--out", str(tmp_path / "o"), "--quiet", check=False)
    assert r.returncode == 2
    assert str(sc) in r.stderr and "line" in r.stderr and "kk2" in r.stderr, r.stderr


def test_scenario_bad_value_names_key(tmp_path):
    sc = scenario_copy(tmp_path, "source-seeking-3d.toml", {'coupling = "gauss-seidel"': 'coupling = "jakobi"'})
    r = shoal("simulate", str(sc), "--out", str(tmp_path / "o"), "--quiet", check=False)
    assert r.returncode == 2
    assert "coupling" in r.stderr and "jakobi" in r.stderr and "line" in r.stderr, r.stderr


D_PLANAR, R_PLANAR = 4.0, 4.4
SOURCES_PLANAR = ((-3.0, 12.0, 0.0), (17.0, 5.0, 0.0))


@pytest.fixture(scope="module")
def runs_planar(tmp_path_factory):
    """The shipped planar scenario (27 unicycles) and its perfect-tracking twin, seeds 1-5, and
    one perfect-tracking run of 3000 s at the scenario's step (0.1 s), run once for all the
    planar tests; (model, seed) -> (summary, folder, figures)."""
    jobs = {}
    for seed in SEEDS:
        for model in ("unicycle", "perfect"):
            d = tmp_path_factory.mktemp(f"planar-{model}-{seed}")
            sc = scenario_copy(d, "planar-two-sources.toml",
                               {"seed = 7": f"seed = {seed}", 'model = "unicycle"': f'model = "{model}"'})
            jobs[(model, seed)] = (sc, d / "run", ["--no-plots"])
    d = tmp_path_factory.mktemp("planar-perfect-long")
    sc = scenario_copy(d, "planar-two-sources.toml", {"seed = 7": "seed = 1", 'model = "unicycle"': 'model = "perfect"'})
    jobs[("perfect-3000s", 1)] = (sc, d / "run", ["--no-plots", "--stop", "3000"])
    out = {}
    for key, (s, folder) in run_parallel(jobs).items():
        f = calm_figures(folder, 27, SOURCES_PLANAR[0], R_PLANAR, v_max=0.3)
        print(f"planar {key[0]} seed {key[1]}: groups {s['group_sizes']}, centroids "
              f"{[round(c, 3) for c in s['centroid_distance_to_source']]} m, closest pair after 20 s "
              f"{s['min_pairwise_distance_after_20s']:.3f} m, rms |p_ref| {f['rms_p_ref']:.4g} m/s, "
              f"rms speed {f['rms_speed']:.4g} m/s, at the limit {f['at_limit']:.3f}")
        out[key] = (s, folder, f)
    return out


def links_between_groups(s, r: float) -> int:
    """Links (pairs closer than r) at the end between agents of different source groups (each
    agent belongs to the group of its nearest source)."""
    import numpy as np

    p, src = np.asarray(s["final_positions"])[:, :2], np.asarray(s["sources"])[:, :2]
    group = np.argmin(np.linalg.norm(p[:, None] - src[None], axis=2), axis=1)
    near = np.linalg.norm(p[:, None] - p[None], axis=2) < r
    return int((near & (group[:, None] != group[None])).sum() // 2)


@pytest.mark.parametrize("model", ["unicycle", "perfect"])
@pytest.mark.parametrize("seed", SEEDS)
def test_planar_two_sources_form_two_separate_lattices(runs_planar, model, seed):
    """Fig. 9 (issue 11): two lattices with no link between them, each connected, each source
    inside its lattice, each group centroid within 1.0 m of its source, no pair closer than
    0.6 d after 20 s. With d = 7 (the scenario before issue 11) one lattice spans both sources."""
    s = runs_planar[(model, seed)][0]
    assert s["status"] == "completed" and s["agents"] == 27 and s["vehicles"] == model
    assert len(s["groups"]) == 2
    assert links_between_groups(s, R_PLANAR) == 0, s["final_positions"]
    for g, c in zip(s["groups"], s["centroid_distance_to_source"]):
        assert g["connected"] and g["source_hull_margin"] > 0.0, s["groups"]
        assert c <= 1.0, s["centroid_distance_to_source"]
    assert s["min_pairwise_distance_after_20s"] >= 0.6 * D_PLANAR, s["min_pairwise_distance_after_20s"]


def gaussian_gradient_and_hessian(x, centre, width):
    """grad and Hessian of F = -exp(-w |x - c|^2) (field.fmu's Gaussian source, amplitude 1) at
    the rows of x (planar)."""
    import numpy as np

    dx = x - np.asarray(centre)[:2]
    e = np.exp(-width * (dx * dx).sum(axis=1))
    grad = (2 * width * e)[:, None] * dx
    hess = 2 * width * e[:, None, None] * (np.eye(2)[None] - 2 * width * dx[:, :, None] * dx[:, None, :])
    return grad, hess


@pytest.mark.parametrize("seed", SEEDS)
def test_planar_offset_is_the_other_sources_pull(runs_planar, seed):
    """Issue 20 item 5 (docs/design.md §7): at rest the lattice forces cancel in a group's sum,
    so over the group at (17, 5) sum grad F1 + sum grad F2 = 0; the offset of its centroid is
    F1's pull over F2's summed stiffness, (sum H2)^-1 (-sum grad F1), pointing towards F1."""
    import numpy as np

    s = runs_planar[("perfect", seed)][0]
    final = np.asarray(s["final_positions"])[:, :2]
    (c1, w1), (c2, w2) = ((SOURCES_PLANAR[0], 0.01), (SOURCES_PLANAR[1], 0.02))
    near2 = np.linalg.norm(final - np.asarray(c2[:2]), axis=1) < np.linalg.norm(final - np.asarray(c1[:2]), axis=1)
    group = final[near2]
    g1, _ = gaussian_gradient_and_hessian(group, c1, w1)
    g2, _ = gaussian_gradient_and_hessian(group, c2, w2)
    # Not exactly 0 at 600 s: the residual is at most 4.5e-5 of the pull on seeds 1-5.
    assert np.linalg.norm(g1.sum(0) + g2.sum(0)) < 1e-3 * np.linalg.norm(g1.sum(0))
    offset = group.mean(axis=0) - np.asarray(c2[:2])
    # The lattice's shape put on the source, and F2 linearised about it.
    shape = np.asarray(c2[:2]) + group - group.mean(axis=0)
    g2_shape, h2_shape = gaussian_gradient_and_hessian(shape, c2, w2)
    predicted = np.linalg.solve(h2_shape.sum(0), -g1.sum(0) - g2_shape.sum(0))
    assert np.linalg.norm(offset - predicted) <= 0.02 * np.linalg.norm(offset), (offset, predicted)
    towards = (np.asarray(c1[:2]) - np.asarray(c2[:2])) / np.linalg.norm(np.asarray(c1[:2]) - np.asarray(c2[:2]))
    assert offset @ towards >= 0.9 * np.linalg.norm(offset) and 0.2 < np.linalg.norm(offset) < 1.0, offset
    print(f"planar seed {seed}: offset {np.linalg.norm(offset):.3f} m, predicted {np.linalg.norm(predicted):.3f} m")


@pytest.mark.parametrize("seed", SEEDS)
def test_planar_lattice_is_calm(runs_planar, seed):
    """Over t >= 300 s: median RMS |p_ref| <= 0.03 m/s, median RMS vehicle speed <= 0.05 m/s,
    |p_ref| at the 0.3 m/s limit in at most 5 % of the samples. Eq. (9)'s coupling sits at the
    limit (RMS |p_ref| 0.30 m/s)."""
    f = runs_planar[("unicycle", seed)][2]
    assert f["rms_p_ref"] <= 0.03, f
    assert f["rms_speed"] <= 0.05, f
    assert f["at_limit"] <= 0.05, f


def test_planar_perfect_tracking_settles_at_the_scenario_step(runs_planar):
    """Perfect tracking at h = 0.1 s has no limit cycle: over the last 500 s of 3000 s the RMS
    |p_ref| is below 1e-6 m/s (measured 2e-14 m/s). (Issue 11 measured a 6.28 rad/s limit
    cycle at this step with the scenario's former d = 7.)"""
    import numpy as np

    t, p, _, _ = agent_arrays(runs_planar[("perfect-3000s", 1)][1], 27)
    late = t >= 2500.0
    rms = np.sqrt((np.linalg.norm(p[late], axis=2) ** 2).mean(axis=0))
    assert rms.max() < 1e-6, rms.max()


@pytest.fixture(scope="module")
def runs_time_varying(tmp_path_factory):
    """The shipped time-varying scenario, seeds 1-5, and its perfect-tracking twin (seed 1), run
    once, two at a time; (model, seed) -> summary."""
    jobs = {}
    for model, seeds in (("hippocampus", SEEDS), ("perfect", [1])):
        for seed in seeds:
            d = tmp_path_factory.mktemp(f"tv-{model}-{seed}")
            sc = scenario_copy(d, "time-varying.toml",
                               {'model = "hippocampus"': f'model = "{model}"', "seed = 1": f"seed = {seed}"})
            jobs[(model, seed)] = (sc, d / "run", [])
    out = {}
    for key, (s, folder) in run_parallel(jobs).items():
        assert s["status"] == "completed" and s["vehicles"] == key[0]
        assert s["sources"][0] == pytest.approx([31.0, 8.0, 5.0])  # drifted 0.1 m/s for 300 s
        assert s["min_pairwise_distance"] > 1.0 and s["lambda2_final"] > 0.0
        for png in ("trajectories.png", "lambda2.png", "distance_to_source.png"):
            assert (folder / png).stat().st_size > 10_000
        print(f"time-varying {key[0]} seed {key[1]}: centroid at most "
              f"{s['centroid_distance_max_second_half'][0]:.3f} m from the moving source in the second half")
        out[key] = s
    return out


def test_time_varying_source_is_followed_with_perfect_tracking(runs_time_varying):
    assert runs_time_varying[("perfect", 1)]["centroid_distance_max_second_half"][0] < 0.5


@pytest.mark.parametrize("seed", SEEDS)
def test_time_varying_source_is_followed_by_the_hippocampus_flock(runs_time_varying, seed):
    # Issue 11: within 0.5 m in the second half (eq. 9's coupling with tethers: 1.34-1.80 m).
    s = runs_time_varying[("hippocampus", seed)]
    assert s["centroid_distance_max_second_half"][0] <= 0.5


def test_vehicle_threads_bit_identical(tmp_path):
    """20 auv.fmu instances (shoal's controllers) stepped on 1, 2 and 8 threads give
    byte-identical results."""
    sc = SCENARIOS / "source-seeking-3d.toml"
    fmus = tmp_path / "fmu"
    shoal("export", "--out", str(fmus), "--agents", "20")
    csvs = []
    for threads in (1, 2, 8):
        out = tmp_path / f"t{threads}"
        shoal("simulate", str(sc), "--out", str(out), "--fmus", str(fmus), "--stop", "3",
              "--threads", str(threads), "--quiet", "--no-plots")
        s = json.loads((out / "summary.json").read_text())
        assert s["status"] == "completed" and s["threads"] == threads and s["vehicles"] == "hippocampus"
        csvs.append((out / "results.csv").read_bytes())
    assert csvs[0] == csvs[1] == csvs[2]
    head, rows = read_csv(tmp_path / "t1" / "results.csv")
    assert "auv20.x[3]" in head and "flock.agent[20].q_ref[3]" in head and len(rows) == 31


def test_helix_reference_reaches_the_vehicle(tmp_path):
    """reference.fmu drives auv1's q_ref/p_ref with the helix (held over each step); the CSV
    shows its outputs at each row's time, and the summary carries the RMS tracking error after 10 s. (The
    published controller does not move the vehicle, docs/design.md §5: no outcome is asserted.)"""
    ref = ROOT / "controllers" / "reference" / "hippocampus-lpvtools-controllers.json"
    out = tmp_path / "hx"
    shoal("simulate", str(SCENARIOS / "helix.toml"), "--out", str(out), "--controller", str(ref),
          "--stop", "12", "--quiet")
    head, rows = read_csv(out / "results.csv")
    col = {n: i for i, n in enumerate(head)}
    # The issue's helix: N = 3 sin(2 pi t/200), E = 3 cos(2 pi t/200), D = t/100.
    w = 2 * math.pi / 200
    for row in rows[:: 10]:
        t = row[0]
        assert row[col["reference.q_ref[1]"]] == pytest.approx(3 * math.sin(w * t), abs=1e-12)
        assert row[col["reference.q_ref[2]"]] == pytest.approx(3 * math.cos(w * t), abs=1e-12)
        assert row[col["reference.q_ref[3]"]] == pytest.approx(t / 100, abs=1e-12)
        assert row[col["reference.p_ref[2]"]] == pytest.approx(-3 * w * math.sin(w * t), abs=1e-12)
    s = json.loads((out / "summary.json").read_text())
    errs = [row[col["auv1.track_error"]] for row in rows if row[0] >= 10.0]
    assert s["rms_tracking_error_after_10s"] == pytest.approx(math.sqrt(sum(e * e for e in errs) / len(errs)))
    assert (out / "helix.png").stat().st_size > 10_000 and (out / "tracking_error.png").stat().st_size > 10_000


def test_helix_scenario_with_shoals_controllers_meets_issue_4s_figure(tmp_path):
    """Issue 6: the helix scenario with the controllers auv.fmu ships by default, 200 s; the RMS
    tracking error after 10 s at most the figure issue 4 established through fmpy (0.0496 m,
    tests/python/test_default_controllers.py: the same helix, FMU and communication step 33 ms;
    here the master steps 0.1 s, so allow 10 %), and the figures of Figs. 5 and 6."""
    out = tmp_path / "hx"
    shoal("simulate", str(SCENARIOS / "helix.toml"), "--out", str(out), "--quiet")
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "completed"
    print(f"helix scenario: RMS after 10 s {s['rms_tracking_error_after_10s']:.4f} m")
    assert s["rms_tracking_error_after_10s"] <= 1.1 * 0.0496, s["rms_tracking_error_after_10s"]
    assert (out / "helix.png").stat().st_size > 10_000 and (out / "tracking_error.png").stat().st_size > 10_000


def test_a_column_name_with_a_comma_is_quoted_and_the_columns_stay_aligned(tmp_path):
    """Issue 21 F21: FMI 3.0's element names (`g.agent.y[1,2]`, the guide's form) went into
    results.csv's header bare: one field more than the rows, every later column shifted. The
    header is RFC 4180 now: csv readers get the names, and each column the values of the same
    variable recorded by its FMI 2.0 name."""
    grid = fixture_module("cfmu3_build", "c-fmu3").build(tmp_path / "fmu")

    def run(name, names):
        system = tmp_path / f"{name}.toml"
        system.write_text(f"""
name = "grid"
record = {json.dumps(names)}
[experiment]
stop = 1.0
step = 0.1
[[component]]
name = "g"
fmu = "{grid}"
params = {{ gain = 1.0, "rate[3]" = 5.0 }}
""")
        out = tmp_path / name
        shoal("simulate", str(system), "--out", str(out), "--quiet")
        with open(out / "results.csv", newline="") as f:
            rows = list(csv.reader(f))
        assert {len(r) for r in rows} == {len(rows[0])}, rows[:2]
        return (out / "results.csv").read_text().splitlines()[0], rows

    header, rows = run("fmi3", ["g.agent.y[1,2]", "g.agent.y[2,3]", "g.steps"])
    assert header == 'time,"g.agent.y[1,2]","g.agent.y[2,3]",g.steps', header
    _, by_fmi2 = run("fmi2", ["g.agent[1].y[2]", "g.agent[2].y[3]", "g.steps"])
    assert by_fmi2[0] == ["time", "g.agent[1].y[2]", "g.agent[2].y[3]", "g.steps"]
    assert rows[1:] == by_fmi2[1:] and len(rows) == 1 + 11


def test_the_summary_of_a_run_that_failed_early_skips_the_sampled_loop_check(tmp_path):
    """Issue 21 F22: 64 agents with k2 = 1e15 fail at t = 1.1 s (the energy overflows), and the
    summary's sampled-loop check then ran for more than 300 s (its eigenvalues do not converge)
    before summary.json was written. After a failed run it is skipped, saying why."""
    sc = scenario_copy(tmp_path, "source-seeking-3d.toml", {
        "agents = 20": "agents = 64", "k2 = 0.1": "k2 = 1e15", 'model = "hippocampus"': 'model = "perfect"',
        "min = [-20.0, -20.0, -10.0]": "min = [-40.0, -40.0, -20.0]",
        "max = [20.0, 20.0, 10.0]": "max = [40.0, 40.0, 20.0]"})
    out = tmp_path / "run"
    t = time.monotonic()
    r = shoal("simulate", str(sc), "--out", str(out), "--quiet", "--no-plots", check=False, timeout=120)
    wall = time.monotonic() - t
    assert r.returncode == 1 and "energy" in r.stderr, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "failed" and s["agents"] == 64
    assert s["sampled_loop"] == {"skipped": "the run failed (the check describes the scenario, and is made after a "
                                            "completed run only)"}, s["sampled_loop"]
    print(f"failed run with its summary in {wall:.1f} s")


def test_animate_on_a_system_file_is_refused_before_the_run(tmp_path, counter):
    """--animate on a system file wrote no flock.gif and said nothing; it is refused, saying why."""
    system = two_counters(tmp_path, counter, "jacobi")
    out = tmp_path / "o"
    r = shoal("simulate", str(system), "--out", str(out), "--quiet", "--animate", check=False)
    assert r.returncode == 2, r.stderr
    assert f"{system}: --animate draws a scenario's flock" in r.stderr and "without --animate" in r.stderr, r.stderr
    assert not out.exists()

