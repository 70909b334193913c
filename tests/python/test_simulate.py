"""shoal's co-simulation master, driven through `shoal simulate`.

On a C FMU that shoal's runtime did not build (tests/fixtures/c-fmu, compiled here with cc):
Jacobi and Gauss-Seidel coupling against their closed forms, failure reports, Ctrl-C, thread
independence. On the exported FMUs: the paper's 3D scenario (perfect tracking) for 5 seeds,
and the scenario file's error messages.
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

from conftest import ROOT, fmu_binaries, shoal, shoal_binary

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
    p = dir / f"two-{coupling}.toml"
    p.write_text(f"""
name = "two-counters"
record = ["b.y", "b.steps"]

[experiment]
stop = 1.0
step = 0.1
coupling = "{coupling}"

[[component]]
name = "a"
fmu = "{fmu}"
params = {{ rate = 2.0, x0 = 1.0 }}

[[component]]
name = "b"
fmu = "{fmu}"
params = {{ rate = 0.0, gain = 1.0 {extra_b} }}

[[connection]]
from = "a.y"
to = "b.u"
""")
    return p


@pytest.mark.parametrize("coupling", ["jacobi", "gauss-seidel"])
def test_c_fmu_coupling_matches_closed_form(tmp_path, counter, coupling):
    system = two_counters(tmp_path, counter, coupling)
    out = tmp_path / coupling
    shoal("simulate", str(system), "--out", str(out), "--quiet")
    t, yb = column(out / "results.csv", "b.y")
    _, ya = column(out / "results.csv", "a.y")
    _, steps = column(out / "results.csv", "b.steps")
    assert len(t) == 11 and t[-1] == 1.0
    h = 0.1
    expect_b = [0.0]
    for k in range(10):
        # Jacobi: b integrates a's output at the start of the step; Gauss-Seidel: a's output
        # after a has stepped (the end of the step).
        ua = 1.0 + 2.0 * (k * h if coupling == "jacobi" else (k + 1) * h)
        expect_b.append(expect_b[-1] + h * ua)
    assert max(abs(a - b) for a, b in zip(yb, expect_b)) < 1e-12, (yb, expect_b)
    assert max(abs(y - (1.0 + 2.0 * tt)) for y, tt in zip(ya, t)) < 1e-12
    assert steps == [float(k) for k in range(11)]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["steps"] == 10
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


@pytest.mark.parametrize("seed", [1, 2, 3, 4, 5])
def test_source_seeking_3d_with_hippocampus_vehicles(tmp_path, seed):
    """20 auv.fmu instances with shoal's own controllers in the loop (the scenario as shipped)."""
    sc = scenario_copy(tmp_path, "source-seeking-3d.toml", {"seed = 1": f"seed = {seed}"})
    out = tmp_path / "run"
    shoal("simulate", str(sc), "--out", str(out), "--quiet", "--no-plots", "--threads", "2")
    s = json.loads((out / "summary.json").read_text())
    assert s["vehicles"] == "hippocampus"
    print(f"seed {seed}: centroid {s['centroid_distance_to_source'][0]:.3f} m, closest pair "
          f"{s['min_pairwise_distance']:.2f} m, lambda2 {s['lambda2_final']:.3f}, "
          f"{s['real_time_factor']:.0f}x real time")
    check_3d_outcome(s)


@pytest.mark.parametrize("seed", [1, 2, 3, 4, 5])
def test_source_seeking_3d_perfect_tracking(tmp_path, seed):
    """The same gains with perfect tracking (x = q_ref, v = p_ref)."""
    sc = scenario_copy(tmp_path, "source-seeking-3d.toml",
                       {"seed = 1": f"seed = {seed}", 'model = "hippocampus"': 'model = "perfect"'})
    out = tmp_path / "run"
    shoal("simulate", str(sc), "--out", str(out), "--quiet", "--no-plots")
    s = json.loads((out / "summary.json").read_text())
    assert s["vehicles"] == "perfect"
    check_3d_outcome(s)


def test_scenario_unknown_key_names_file_line_and_key(tmp_path):
    sc = scenario_copy(tmp_path, "source-seeking-3d.toml", {"k2 = 0.05": "k2 = 0.05\nkk2 = 3"})
    r = shoal("simulate", str(sc), "--out", str(tmp_path / "o"), "--quiet", check=False)
    assert r.returncode == 2
    assert str(sc) in r.stderr and "line" in r.stderr and "kk2" in r.stderr, r.stderr


def test_scenario_bad_value_names_key(tmp_path):
    sc = scenario_copy(tmp_path, "source-seeking-3d.toml", {'coupling = "jacobi"': 'coupling = "jakobi"'})
    r = shoal("simulate", str(sc), "--out", str(tmp_path / "o"), "--quiet", check=False)
    assert r.returncode == 2
    assert "coupling" in r.stderr and "jakobi" in r.stderr and "line" in r.stderr, r.stderr


def check_planar_outcome(s):
    """The flock-filter issue's planar criteria (600 s): two groups of at least 8, each source
    inside its group's hull with an agent within 0.6 d, no pair closer than 0.75 d after 20 s,
    every group and the whole graph connected."""
    d = 7.0
    assert s["status"] == "completed" and s["agents"] == 27
    assert len(s["groups"]) == 2
    for g in s["groups"]:
        assert g["size"] >= 8, s["groups"]
        assert g["source_hull_margin"] > 0.0, s["groups"]
        assert g["nearest_agent_distance"] <= 0.6 * d, s["groups"]
        assert g["connected"], s["groups"]
    assert s["min_pairwise_distance_after_20s"] >= 0.75 * d
    assert s["lambda2_final"] > 0.0


@pytest.mark.parametrize("seed", [1, 2, 3, 4, 5])
def test_planar_two_sources_with_unicycles(tmp_path, seed):
    """27 dynamic unicycles with shoal's own planar controller (the scenario as shipped)."""
    sc = scenario_copy(tmp_path, "planar-two-sources.toml", {"seed = 7": f"seed = {seed}"})
    out = tmp_path / "run"
    shoal("simulate", str(sc), "--out", str(out), "--quiet", "--no-plots")
    s = json.loads((out / "summary.json").read_text())
    assert s["vehicles"] == "unicycle"
    print(f"seed {seed}: groups {s['group_sizes']}, closest pair after 20 s "
          f"{s['min_pairwise_distance_after_20s']:.2f} m, lambda2 {s['lambda2_final']:.3f}")
    check_planar_outcome(s)


@pytest.mark.parametrize("seed", [1, 2, 3, 4, 5])
def test_planar_two_sources_perfect_tracking(tmp_path, seed):
    """The same gains with perfect tracking."""
    sc = scenario_copy(tmp_path, "planar-two-sources.toml",
                       {'model = "unicycle"': 'model = "perfect"', "seed = 7": f"seed = {seed}"})
    out = tmp_path / "run"
    shoal("simulate", str(sc), "--out", str(out), "--quiet", "--no-plots")
    s = json.loads((out / "summary.json").read_text())
    assert s["vehicles"] == "perfect"
    check_planar_outcome(s)


def time_varying(tmp_path, model, seed=1):
    sc = scenario_copy(tmp_path, "time-varying.toml",
                       {'model = "hippocampus"': f'model = "{model}"', "seed = 1": f"seed = {seed}"})
    out = tmp_path / "run"
    shoal("simulate", str(sc), "--out", str(out), "--quiet", "--threads", "2")
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "completed" and s["vehicles"] == model
    assert s["sources"][0] == pytest.approx([31.0, 8.0, 5.0])  # drifted 0.1 m/s for 300 s
    assert s["min_pairwise_distance"] > 1.0 and s["lambda2_final"] > 0.0
    for png in ("trajectories.png", "lambda2.png", "distance_to_source.png"):
        assert (out / png).stat().st_size > 10_000
    print(f"{model}: centroid at most {s['centroid_distance_max_second_half'][0]:.2f} m from the "
          f"moving source in the second half")
    return s["centroid_distance_max_second_half"][0]


def test_time_varying_source_is_followed_with_perfect_tracking(tmp_path):
    assert time_varying(tmp_path, "perfect") < 2.0


@pytest.mark.parametrize("seed", [1, 2, 3, 4, 5])
def test_time_varying_source_is_followed_by_the_hippocampus_flock(tmp_path, seed):
    # Issue 6: within 2 m after catching up. Measured 1.34-1.80 m over these seeds; without the
    # tethers (tether_q = tether_p = 0) 2.16-2.78 m.
    assert time_varying(tmp_path, "hippocampus", seed) < 2.0


def test_helix_is_refused_by_ssp(tmp_path):
    """The helix reference is a master signal, which SSP 1.0 cannot express."""
    ref = ROOT / "controllers" / "reference" / "hippocampus-lpvtools-controllers.json"
    sc = scenario_copy(tmp_path, "helix.toml",
                       {'# controller = "path/to/controller.json"': f'controller = "{ref}"'})
    r = shoal("ssp", str(sc), "-o", str(tmp_path / "h.ssp"), check=False)
    assert r.returncode == 2
    assert "auv1.q_ref[1] is driven by a master signal" in r.stderr, r.stderr
    assert not (tmp_path / "h.ssp").exists()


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
    """The master drives auv1's q_ref/p_ref with the helix (held over each step); the CSV shows
    them at each row's time, and the summary carries the RMS tracking error after 10 s. (The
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
        assert row[col["auv1.q_ref[1]"]] == pytest.approx(3 * math.sin(w * t), abs=1e-12)
        assert row[col["auv1.q_ref[2]"]] == pytest.approx(3 * math.cos(w * t), abs=1e-12)
        assert row[col["auv1.q_ref[3]"]] == pytest.approx(t / 100, abs=1e-12)
        assert row[col["auv1.p_ref[2]"]] == pytest.approx(-3 * w * math.sin(w * t), abs=1e-12)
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
