"""Studies on Dask distributed (python/shoal_study): the real `dask scheduler` and `dask worker`
processes on localhost, a worker killed mid-study, Ctrl-C and resume, the LocalCluster default,
the errors, and the outcomes against independent truth."""

import csv
import json
import math
import os
import pathlib
import signal
import subprocess
import sys
import time

import numpy as np
import psutil
import pytest

from conftest import ROOT, fmu_binaries, shoal_binary

sys.path.insert(0, str(ROOT / "python"))
from shoal_study import outcomes, report, runner  # noqa: E402
from shoal_study.errors import StudyError  # noqa: E402
from shoal_study.study import load  # noqa: E402

SCENARIO_3D = ROOT / "examples" / "scenarios" / "source-seeking-3d.toml"
VENV_BIN = pathlib.Path(sys.executable).parent
# The shortest 3D runs that still move the flock: 20 s (about 1 s of one core each).
SHORT = 20.0


def env():
    return {**os.environ, "PYTHONPATH": str(ROOT / "python"), "SHOAL_BIN": str(shoal_binary()),
            "SHOAL_FMU_BINARIES": str(fmu_binaries())}


def write_study(dir: pathlib.Path, body: str, name="s.toml") -> pathlib.Path:
    p = dir / name
    p.write_text(f'scenario = "{SCENARIO_3D}"\nstop = {SHORT}\n' + body)
    return p


def study_cmd(study, out, *args, plots=False):
    return [sys.executable, "-m", "shoal_study", str(study), "--out", str(out),
            *([] if plots else ["--no-plots"]), *args]


def run_study(study, out, *args, check=True, plots=False):
    r = subprocess.run(study_cmd(study, out, *args, plots=plots), capture_output=True, text=True, env=env(),
                       timeout=600)
    if check:
        assert r.returncode == 0, r.stderr
    return r


def table(out) -> list[dict]:
    with open(out / "study.csv") as f:
        return list(csv.DictReader(f))


def without_wall_time(rows):
    return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in rows]


def outcome_mtimes(out) -> dict:
    return {p.parent.name: p.stat().st_mtime_ns for p in (out / "runs").glob("*/outcome.json")}


def attempts(out) -> list[str]:
    return [line.split()[1] for line in (out / "attempts.log").read_text().splitlines()]


TWELVE = "[seeds]\nfrom = 1\nto = 6\n[[axis]]\nkey = \"flock.k2\"\nvalues = [0.05, 0.1]\n"


def kill_mid_run(worker, out, driver) -> str:
    """Kills `worker` (a `dask worker --no-nanny` process) while it is running a run, whatever
    the machine's load: once attempts.log names a run of its pid that has no outcome, the worker is
    stopped (SIGSTOP: it can no longer finish the run, whose rename into runs/ is its own), the
    outcome looked for again (it may have been renamed just before), and the worker killed, or let
    go on to its next run. Returns the run cut off."""
    deadline = time.monotonic() + 300
    log = out / "attempts.log"
    while True:
        assert driver.poll() is None and time.monotonic() < deadline, driver.communicate()
        # Whole lines only: the worker may be writing the last one.
        lines = [line.split() for line in (log.read_text() if log.is_file() else "").split("\n")[:-1]]
        mine = [line[1] for line in lines if int(line[3]) == worker.pid]
        if mine and runner.read_outcome(out / "runs" / mine[-1]) is None:
            worker.send_signal(signal.SIGSTOP)
            if runner.read_outcome(out / "runs" / mine[-1]) is None:
                worker.kill()
                return mine[-1]
            worker.send_signal(signal.SIGCONT)
        time.sleep(0.05)  # polls the log; no assumption on how long anything takes


def test_real_scheduler_two_workers_one_killed_equals_the_sequential_study(tmp_path):
    study = write_study(tmp_path, TWELVE)
    sched_file = tmp_path / "scheduler.json"
    procs = []
    # The workers get no PYTHONPATH: the driver ships the package (Client.upload_file).
    bare = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    try:
        procs.append(subprocess.Popen(
            [str(VENV_BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", "0",
             "--no-dashboard", "--scheduler-file", str(sched_file)],
            env=bare, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        for _ in range(600):
            if sched_file.is_file() and sched_file.stat().st_size > 0:
                break
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:"), address
        workers = [subprocess.Popen(
            [str(VENV_BIN / "dask"), "worker", address, "--host", "127.0.0.1", "--nthreads", "1",
             "--no-nanny", "--no-dashboard"],
            env=bare, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) for _ in range(2)]
        procs += workers
        # Both workers up before the study starts (they take seconds to import on a loaded machine).
        from distributed import Client
        with Client(address, timeout="60s") as c:
            c.wait_for_workers(2, timeout=120)
        out = tmp_path / "dist"
        driver = subprocess.Popen(study_cmd(study, out, "--scheduler", address), env=env(),
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        cut_off = kill_mid_run(workers[0], out, driver)
        _, err = driver.communicate(timeout=300)
        assert driver.returncode == 0, err
        assert "2 workers" in err, err
    finally:
        for p in procs:
            p.kill()
            p.wait()
    dist = table(out)
    assert len(dist) == 12 and all(r["status"] == "completed" for r in dist), dist
    # The killed worker's run was cut off and run again elsewhere.
    assert attempts(out).count(cut_off) >= 2, (cut_off, attempts(out), err)
    assert len(attempts(out)) > 12, (attempts(out), err)
    assert sorted(set(attempts(out))) == sorted(r["run_id"] for r in dist)
    seq = tmp_path / "seq"
    run_study(study, seq, "--sequential")
    assert without_wall_time(table(seq)) == without_wall_time(dist)


def freeze(procs):
    """SIGSTOPs each of `procs` that still runs; returns those held."""
    held = []
    for p in procs:
        try:
            p.suspend()
            held.append(p)
        except psutil.NoSuchProcess:
            pass
    return held


def thaw(procs):
    for p in procs:
        try:
            p.resume()
        except psutil.NoSuchProcess:
            pass


def test_interrupt_and_resume_on_the_local_cluster_default(tmp_path):
    # Runs enough that they cannot all end while the driver is being interrupted (10 short
    # runs all ended before it, on a quiet machine too).
    study = write_study(tmp_path, "[seeds]\nfrom = 1\nto = 40\n")
    out = tmp_path / "out"
    driver = subprocess.Popen(study_cmd(study, out), env=env(), stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while len(outcome_mtimes(out) if (out / "runs").is_dir() else {}) < 3:
        assert driver.poll() is None and time.monotonic() < deadline, driver.communicate()
        time.sleep(0.05)
    # The cluster's workers (and their shoal runs) are held while the interrupt is delivered:
    # on a loaded machine the driver finished all its runs before a bare SIGINT took effect.
    held = freeze(psutil.Process(driver.pid).children(recursive=True))
    driver.send_signal(signal.SIGINT)
    thaw(held)
    _, err = driver.communicate(timeout=120)
    assert driver.returncode == 130, err
    # The default: a LocalCluster of one worker per core.
    assert f"{os.cpu_count()} workers" in err, err
    assert "interrupted" in err and "resume" in err, err
    before = outcome_mtimes(out)
    written = table(out)
    assert 3 <= len(written) < 40, written
    assert {r["run_id"] for r in written} <= set(before)
    n_attempts = len(attempts(out))
    r = run_study(study, out)
    assert f"{len(before)} already done" in r.stderr, r.stderr
    final = table(out)
    assert len(final) == 40 and all(r["status"] == "completed" for r in final)
    # No run completed before the interrupt ran again.
    assert {k: v for k, v in outcome_mtimes(out).items() if k in before} == before
    assert not set(attempts(out)[n_attempts:]) & set(before)
    # The resumed table equals one study run in one go.
    seq = tmp_path / "seq"
    run_study(study, seq, "--sequential")
    assert without_wall_time(table(seq)) == without_wall_time(final)


def test_failed_and_timed_out_runs_are_recorded_and_the_study_goes_on(tmp_path):
    study = write_study(tmp_path, '[[axis]]\nkey = "flock.k2"\nvalues = [0.05, "high"]\n')
    out = tmp_path / "out"
    run_study(study, out, "--sequential", plots=True)
    for png in ("success_rate.png", "outcomes.png"):
        assert (out / png).stat().st_size > 10_000, png
    rows = {r["flock.k2"]: r for r in table(out)}
    assert rows["0.05"]["status"] == "completed"
    bad = rows["high"]
    assert bad["status"] == "failed" and bad["success"] == "0"
    assert "k2" in bad["reason"] and "high" in bad["reason"], bad["reason"]
    assert f"runs/{bad['run_id']}/scenario.toml" in bad["reason"], bad["reason"]
    s = json.loads((out / "summary.json").read_text())
    assert s["runs_failed"] == 1 and [c["failed"] for c in s["cells"]] == [0, 1]
    # A rerun skips both (recorded), --retry-failed runs the failed one again.
    assert "2 already done" in run_study(study, out, "--sequential").stderr
    assert "1 to run" in run_study(study, out, "--sequential", "--retry-failed").stderr

    slow = write_study(tmp_path, "timeout = 0.01\n", name="slow.toml")
    run_study(slow, tmp_path / "slow", "--sequential")
    (row,) = table(tmp_path / "slow")
    assert row["status"] == "failed" and "timed out after 0.01 s" in row["reason"], row


def test_an_unreachable_scheduler_is_an_error_naming_it(tmp_path):
    study = write_study(tmp_path, "")
    r = run_study(study, tmp_path / "o", "--scheduler", "tcp://127.0.0.1:9", check=False)
    assert r.returncode == 2 and "--scheduler tcp://127.0.0.1:9: cannot reach" in r.stderr, r.stderr


@pytest.mark.parametrize("body, line, key", [
    ("[seeds]\nfrom = 1\nto = 2\nstep = 1\n", 6, "seeds.step"),
    ('[[axis]]\nkey = "flock.k2"\nvalues = [1.0]\n[[axis]]\nkey = "flock.c"\nvalue = [1.0]\n', 8, "axis.value"),
    ('[[axis]]\nkey = "flock.kk2"\nvalues = [1.0]\n', 4, "axis.key"),
    ('[[axis]]\nkey = "field.sources[1].velocity"\nvalues = [1.0]\n', 4, "axis.key"),
    ('[sample]\ncount = 2\nbox = { "flock.k2" = [0.2, 0.1] }\n', None, "sample.box.flock.k2"),
    ("stopp = 3\n", 3, "stopp"),
    ("[success]\nbelow = { centroid_distance = 0.5 }\n", 4, "success.below"),
    ("[success]\nabove = 3\n", 4, "success.above"),
    ("[axis]\nkey = \"flock.k2\"\n", 3, "axis"),
])
def test_study_errors_name_file_line_and_key(tmp_path, body, line, key):
    study = write_study(tmp_path, body)
    with pytest.raises(StudyError) as e:
        load(study)
    msg = str(e.value)
    assert str(study) in msg and f"key {key}" in msg, msg
    if line is not None:
        assert f"line {line}" in msg, msg
    r = run_study(study, tmp_path / "o", check=False)
    assert r.returncode == 2 and msg in r.stderr, r.stderr


def test_derived_scenarios_ids_and_set_tables(tmp_path):
    study = write_study(tmp_path, TWELVE + '[sample]\ncount = 2\nseed = 3\nbox = { "vehicles.set.new_param" = [0.0, 1.0] }\n')
    s = load(study)
    assert len(s.runs) == 24 and len({r.run_id for r in s.runs}) == 24
    r = s.runs[6]  # seeds outermost, then the axes, the sample points innermost
    assert r.scenario["initial"]["seed"] == 2 and r.scenario["flock"]["k2"] == 0.1
    assert r.scenario["experiment"]["stop"] == SHORT
    assert 0.0 <= r.scenario["vehicles"]["set"]["new_param"] <= 1.0
    # The same study file derives the same runs (ids are hashes of the derived scenario).
    assert [x.run_id for x in load(study).runs] == [x.run_id for x in s.runs]


def test_wilson_interval_solves_its_defining_equation():
    # The Wilson bounds are the p with (k/n - p)^2 = z^2 p (1 - p) / n.
    z = report.Z95
    for k, n in [(0, 10), (3, 10), (10, 10), (7, 20), (1, 1)]:
        for p in report.wilson(k, n):
            assert (k / n - p) ** 2 == pytest.approx(z * z * p * (1 - p) / n, abs=1e-12)
    lo, hi = report.wilson(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.27753279986, abs=1e-9)


def test_failed_criteria_name_the_outcome_its_value_and_the_bound():
    crit = {"below": {"centroid_distance_m": 0.5}, "at_least": {"closest_pair_after_20s_m": 3.5},
            "at_most": {"time_to_0_5m_s": 120.0}, "above": {}, "connected": True}
    row = {"status": "completed", "centroid_distance_m_1": 0.2, "centroid_distance_m_2": 0.7,
           "closest_pair_after_20s_m": 3.5, "time_to_0_5m_s": math.nan, "groups_connected": 1}
    assert outcomes.failed_criteria(row, crit) == [
        "centroid_distance_m_2 = 0.7, not below 0.5", "time_to_0_5m_s = nan, not at most 120"]
    assert outcomes.failed_criteria({"status": "failed"}, crit) == ["status = failed"]
    row.update(centroid_distance_m_2=0.1, time_to_0_5m_s=119.0)
    assert outcomes.success(row, crit)


def test_study_rows_carry_each_runs_summary(tmp_path):
    study = write_study(tmp_path, "[seeds]\nvalues = [4]\nkey = \"initial.seed\"\n",)
    out = tmp_path / "out"
    run_study(study, out, "--sequential")
    (row,) = table(out)
    s = json.loads((out / "runs" / row["run_id"] / "summary.json").read_text())
    assert float(row["closest_pair_after_20s_m"]) == s["min_pairwise_distance_after_20s"]
    assert float(row["centroid_distance_m_1"]) == s["centroid_distance_to_source"][0]
    assert float(row["lambda2_min"]) == s["lambda2_min"]
    assert not (out / "runs" / row["run_id"] / "results.csv").exists()
    derived = (out / "runs" / row["run_id"] / "scenario.toml").read_text()
    assert "seed = 4" in derived and f"stop = {SHORT}" in derived


def test_shipped_studies_load_and_the_table_prints(tmp_path):
    k2 = load(ROOT / "examples" / "studies" / "k2-3d.toml")
    assert len(k2.runs) == 30 and [a.key for a in k2.axes] == ["flock.k2"]
    assert k2.success == outcomes.default_success(k2.base)
    # coupling-3d needs flock.coupling in the base scenario (the calm-swarm issue's key): until
    # the scenario has it, the study says so by file, line and key.
    coupling = ROOT / "examples" / "studies" / "coupling-3d.toml"
    if "coupling" in k2.base["flock"]:
        s = load(coupling)
        assert len(s.runs) == 40 and s.axes[0].values == ["measured", "reference"]
    else:
        with pytest.raises(StudyError, match=r"coupling-3d.toml, line 21, key axis.key: key 'flock.coupling'"):
            load(coupling)
    from shoal_study import markdown
    summary = {"cells": [{"cell": {"flock.k2": 0.05}, "runs": 4, "successes": 3, "success_rate": 0.75,
                          "wilson95": list(report.wilson(3, 4)),
                          "outcomes": {"centroid_distance_m_1": {"median": 0.2, "q10": 0.1, "q90": 0.3, "n": 4}}}]}
    text = markdown.table(summary)
    assert "| flock.k2 = 0.05 | 4 | 3/4 [0.30, 0.95] | 0.2 (0.1-0.3) |" in text, text


ROBUSTNESS = ["robustness-3d", "robustness-time-varying", "robustness-planar"]


@pytest.mark.parametrize("name", ROBUSTNESS)
def test_each_robustness_study_runs_on_three_seeds_and_reads_shoals_figures(tmp_path, name):
    """The 40-seed studies (issue 20 item 4) on seeds 1-3 with a 30 s stop: each run's
    summary.json holds every figure the criteria bound, the rows carry them under the study's
    names, and the Markdown table lists the unsuccessful runs with the criteria they failed."""
    shipped = ROOT / "examples" / "studies" / f"{name}.toml"
    full = load(shipped)
    assert len(full.runs) == 40 and full.seeds.values == list(range(1, 41))
    text = shipped.read_text().replace("to = 40", "to = 3")
    text = text.replace('scenario = "../scenarios/', f'stop = 30.0\nscenario = "{ROOT}/examples/scenarios/')
    study = tmp_path / f"{name}.toml"
    study.write_text(text)
    out = tmp_path / "out"
    run_study(study, out, "--sequential")
    rows = table(out)
    assert len(rows) == 3 and all(r["status"] == "completed" for r in rows), rows
    bounded = [n for side in outcomes.SIDES for n in full.success[side]]
    summary_names = {"closest_pair_after_5s_m": "min_pairwise_distance_after_5s",
                     "closest_pair_after_20s_m": "min_pairwise_distance_after_20s",
                     "centroid_distance_m": "centroid_distance_to_source",
                     "centroid_distance_max_second_half_m": "centroid_distance_max_second_half",
                     "median_rms_p_ref_second_half_m_s": "median_rms_p_ref_second_half",
                     "median_rms_speed_second_half_m_s": "median_rms_speed_second_half",
                     "time_to_0_5m_s": "time_to_0_5m_s", "components_final": "components_final"}
    for r in rows:
        s = json.loads((out / "runs" / r["run_id"] / "summary.json").read_text())
        for n in bounded:
            assert summary_names[n] in s, (n, sorted(s))
            cols = [k for k in r if k == n or k.startswith(n + "_")]
            assert cols, (n, sorted(r))
            if n != "time_to_0_5m_s":  # null while the flock is not there yet
                assert all(math.isfinite(float(r[c])) for c in cols), (n, r)
        assert s["d_safe"] == 1.0 and s["time_below_d_safe_s"] >= 0.0
        assert math.isfinite(s["max_reference_lag_after_20s"])
        # The row's verdict is the criteria's on the row's own numbers.
        assert r["success"] == str(int(not r["failed_criteria"]))
    from shoal_study import markdown
    summary = json.loads((out / "summary.json").read_text())
    # A summary kept in the repository (docs/studies) names no folder of the machine it ran on.
    here = pathlib.Path.cwd().resolve()
    assert here not in pathlib.Path(summary["scenario"]).resolve().parents or \
        not pathlib.Path(summary["scenario"]).is_absolute(), summary["scenario"]
    md = markdown.table(summary)
    for r in rows:
        if r["success"] == "0":
            assert f"- initial.seed = {r['initial.seed']}: {r['failed_criteria']}" in md, md


def test_both_packagings_give_each_seed_the_same_outcome(tmp_path):
    """examples/studies/packaging-3d.toml on two seeds and 20 s: the runs of a seed under
    `vehicles.packaging = separate` and `swarm` have the same figures, to the last digit."""
    shipped = ROOT / "examples" / "studies" / "packaging-3d.toml"
    assert len(load(shipped).runs) == 10
    text = shipped.read_text().replace("to = 5", "to = 2")
    text = text.replace('scenario = "../scenarios/', f'stop = 20.0\nscenario = "{ROOT}/examples/scenarios/')
    study = tmp_path / "packaging.toml"
    study.write_text(text)
    out = tmp_path / "out"
    run_study(study, out, "--sequential")
    rows = table(out)
    assert len(rows) == 4 and all(r["status"] == "completed" for r in rows), rows
    figures = [k for k in rows[0] if k not in ("index", "run_id", "vehicles.packaging", "wall_time_s",
                                                "real_time_factor", "setup_time_s")]
    for seed in ("1", "2"):
        a, b = [r for r in rows if r["initial.seed"] == seed]
        assert {a["vehicles.packaging"], b["vehicles.packaging"]} == {"separate", "swarm"}
        assert [a[k] for k in figures] == [b[k] for k in figures], seed
    # The figures are a run's, not empty columns: the centroid and the closest pair are there.
    assert {"centroid_distance_m_1", "closest_pair_m"} <= set(figures)
    assert all(math.isfinite(float(r["closest_pair_m"])) for r in rows)


def test_success_rate_heatmap_over_two_axes(tmp_path):
    """summary.json cells and the heatmap of a 2 x 2 grid with 3 seeds, from outcome rows."""
    study = load(write_study(tmp_path, TWELVE.replace("to = 6", "to = 3")
                             + '[[axis]]\nkey = "flock.c"\nvalues = [0.3, 0.6]\n'))
    assert len(study.runs) == 12
    done = {}
    for r in study.runs:
        # Success when the seed is odd and k2 = 0.1: cells (0.1, *) 2 of 3.
        near = r.params["initial.seed"] % 2 == 1 and r.params["flock.k2"] == 0.1
        done[r.run_id] = {"run_id": r.run_id, "status": "completed", "reason": "", "wall_time_s": 1.0,
                          "centroid_distance_m_1": 0.1 if near else 3.0, "closest_pair_m": 2.0,
                          "lambda2_final": 0.5}
    s = report.write_all(tmp_path, study, done, len(study.runs))
    rates = {(c["cell"]["flock.k2"], c["cell"]["flock.c"]): (c["successes"], c["runs"]) for c in s["cells"]}
    assert rates == {(0.05, 0.3): (0, 3), (0.05, 0.6): (0, 3), (0.1, 0.3): (2, 3), (0.1, 0.6): (2, 3)}
    cell = next(c for c in s["cells"] if c["cell"] == {"flock.k2": 0.1, "flock.c": 0.3})
    assert cell["wilson95"] == list(report.wilson(2, 3))
    assert cell["outcomes"]["centroid_distance_m_1"]["median"] == 0.1
    assert cell["outcomes"]["centroid_distance_m_1"]["q90"] == pytest.approx(0.1 + 0.8 * 2.9)
    assert json.loads((tmp_path / "summary.json").read_text())["runs_done"] == 12
    assert (tmp_path / "success_rate.png").stat().st_size > 10_000


def test_the_documented_study_file_loads(tmp_path):
    """The example of every table in python/shoal_study/study.py's docstring is a valid study."""
    from shoal_study import study as study_module
    doc = study_module.__doc__.split("```toml\n", 1)[1].split("```", 1)[0]
    doc = doc.replace('scenario = "../scenarios/source-seeking-3d.toml"', f'scenario = "{SCENARIO_3D}"')
    p = tmp_path / "documented.toml"
    p.write_text(doc)
    s = load(p)
    assert len(s.runs) == 20 * 2 * 10 and s.name == "k2-sweep"
    assert s.success == {"below": {"centroid_distance_m": 0.5},
                         "above": {"closest_pair_m": 1.0, "lambda2_final": 0.0},
                         "at_most": {}, "at_least": {}, "connected": False}
    assert all(0.1 <= r.params["flock.c"] <= 0.5 for r in s.runs)


@pytest.mark.parametrize("body, line, key, why", [
    ("timeout = inf\n", 3, "timeout", "inf is not a finite number"),
    ("timeout = nan\n", 3, "timeout", "nan is not a finite number"),
    ("timeout = 1e7\n", 3, "timeout", "is above 1000000.0"),
    ("threads = 100000\n", 3, "threads", "is above 1024"),
    ("[success]\nbelow = { centroid_distance_m = nan }\n", 4, "success.below.centroid_distance_m",
     "nan is not a finite number"),
    ('[[axis]]\nkey = "flock.k2"\nvalues = [0.05, -inf]\n', 5, "axis.values[2]", "-inf is not a finite number"),
    ('[sample]\ncount = 2\nbox = { "flock.c" = [-1e308, 1e308] }\n', None, "sample.box.flock.c",
     "is not a finite number"),
    ("[seeds]\nfrom = 1\nto = 1000000000\n", 5, "seeds.to", "1000000000 runs, more than the 100000"),
    ("[seeds]\nvalues = [1, 9223372036854775808]\n", 4, "seeds.values", "expected a list of seeds"),
    ('[[axis]]\nkey = "flock.k2"\nlinspace = [0.0, 1.0, 1000000000]\n', 5, "axis.linspace",
     "1000000000 runs, more than the 100000"),
    ('[sample]\ncount = 1000000000\nbox = { "flock.c" = [0.1, 0.5] }\n', 4, "sample.count",
     "1000000000 runs, more than the 100000"),
])
def test_study_numbers_are_finite_and_bounded_before_use(tmp_path, body, line, key, why):
    """Issue 21 F27/F28: a non-finite or unbounded number is an error naming the file, line and
    key, before any run is derived or anything allocated from it (`to = 1000000000` was a
    MemoryError traceback, `timeout = inf` an OverflowError per run and an orphaned partial
    folder, a nan bound made every run unsuccessful)."""
    study = write_study(tmp_path, body)
    t = time.monotonic()
    with pytest.raises(StudyError) as e:
        load(study)
    assert time.monotonic() - t < 5.0
    msg = str(e.value)
    assert str(study) in msg and f"key {key}" in msg and why in msg, msg
    if line is not None:
        assert f"line {line}" in msg, msg
    r = run_study(study, tmp_path / "o", check=False)
    assert r.returncode == 2 and msg in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert not (tmp_path / "o" / "runs" / ".partial").exists()


def test_the_product_of_the_axes_is_bounded_too(tmp_path):
    study = write_study(tmp_path, '[seeds]\nfrom = 1\nto = 1000\n[[axis]]\nkey = "flock.k2"\n'
                                  'linspace = [0.01, 1.0, 1000]\n')
    with pytest.raises(StudyError, match=r"s.toml: 1000000 runs \(seeds x \[\[axis\]\] values x sample "
                                         r"points\), more than the 100000"):
        load(study)


def test_a_hundred_thousand_seeds_derive_without_copying_the_base(tmp_path):
    """Issue 21 F28: 1e5 seeds took 19 s and 270 MB before the first line, a deep copy of the
    base scenario per run. The derived scenarios share the tables they do not change (and the
    run ids are those of a full copy: a study folder resumes as before)."""
    import copy

    from shoal_study.study import MAX_RUNS, run_id

    study = write_study(tmp_path, f'[seeds]\nfrom = 1\nto = {MAX_RUNS}\n[[axis]]\nkey = "flock.k2"\nvalues = [0.05]\n')
    t = time.monotonic()
    s = load(study)
    print(f"{len(s.runs)} runs derived in {time.monotonic() - t:.1f} s")
    assert len(s.runs) == 100_000
    r = s.runs[-1]
    assert r.scenario["field"] is s.base["field"] and r.scenario["vehicles"] is s.base["vehicles"]
    assert r.scenario["flock"] is not s.base["flock"]
    assert s.base["flock"]["k2"] == 0.1 and s.base["initial"]["seed"] == 1 and s.base["experiment"]["stop"] == 600.0
    for r in (s.runs[0], s.runs[77_777]):
        full = copy.deepcopy(s.base)
        full["initial"]["seed"], full["flock"]["k2"], full["experiment"]["stop"] = r.params["initial.seed"], 0.05, SHORT
        assert r.run_id == run_id(full) and r.scenario == full


def test_outcome_json_is_strict_json_with_null_for_no_value(tmp_path):
    """outcome.json held a bare NaN (time_to_0_5m_s of a 20 s run that never gets within
    0.5 m), which JSON parsers refuse; it holds null, and the study reads it back as NaN."""
    study = write_study(tmp_path, "[seeds]\nvalues = [2]\n")
    out = tmp_path / "out"
    run_study(study, out, "--sequential")
    (row,) = table(out)
    text = (out / "runs" / row["run_id"] / "outcome.json").read_text()

    def refuse(name):
        raise ValueError(f"outcome.json holds {name}")

    outcome = json.loads(text, parse_constant=refuse)
    assert outcome["time_to_0_5m_s"] is None and row["time_to_0_5m_s"] == "nan", (outcome, row)
    assert math.isnan(runner.read_outcome(out / "runs" / row["run_id"])["time_to_0_5m_s"])
    # A rerun reads the outcome back: the same table.
    run_study(study, out, "--sequential")
    assert without_wall_time(table(out)) == without_wall_time([row])


def test_an_attempt_that_raises_leaves_no_partial_folder(tmp_path):
    """A task the study loader would refuse (timeout = inf, an OverflowError in subprocess) left
    its partial folder behind; whatever ends an attempt early removes it."""
    runs = tmp_path / "runs"
    runs.mkdir()
    task = {"run_id": "0123456789abcdef", "runs_dir": str(runs), "scenario": {"name": "x"},
            "shoal": str(shoal_binary()), "fmus": None, "threads": 1, "timeout": math.inf,
            "keep_csv": False, "attempts_log": str(tmp_path / "attempts.log")}
    with pytest.raises(OverflowError):
        runner.execute(task)
    assert list((runs / ".partial").iterdir()) == []
    assert not (runs / task["run_id"]).exists()


def test_a_second_study_into_the_same_out_fails_at_once_and_the_first_completes(tmp_path):
    """Issue 21 F26: two studies into one --out shared (and deleted) one partial export folder,
    and one of them died. The study locks --out: a second one exits 2 at once, naming the
    first, and the first is not harmed."""
    first = write_study(tmp_path, "[seeds]\nfrom = 1\nto = 3\n", name="first.toml")
    second = write_study(tmp_path, "[seeds]\nfrom = 4\nto = 5\n", name="second.toml")
    out = tmp_path / "out"
    driver = subprocess.Popen(study_cmd(first, out, "--sequential"), env=env(), stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    # The first study holds the lock once it has started its first run.
    while not (out / "attempts.log").is_file():
        assert driver.poll() is None and time.monotonic() < deadline, driver.communicate()
        time.sleep(0.05)
    t = time.monotonic()
    r = run_study(second, out, "--sequential", check=False)
    assert time.monotonic() - t < 30
    assert r.returncode == 2, r.stderr
    assert f"--out {out}: another study is writing into it" in r.stderr and "first.toml" in r.stderr, r.stderr
    assert f"pid {driver.pid}" in r.stderr, r.stderr
    _, err = driver.communicate(timeout=300)
    assert driver.returncode == 0, err
    rows = table(out)
    assert len(rows) == 3 and all(x["status"] == "completed" for x in rows), rows
    assert {x["initial.seed"] for x in rows} == {"1", "2", "3"}
    # Once the first has ended, the second runs into the same folder.
    run_study(second, out, "--sequential")
    assert {x["initial.seed"] for x in table(out)} == {"4", "5"}


@pytest.mark.parametrize("name", ROBUSTNESS + ["coupling-3d"])
def test_the_guides_tables_are_the_studies_own(name):
    """No number of the guide's study tables is typed by hand: each block is what
    `python -m shoal_study.markdown --readme` writes from the whole study's summary.json, kept
    in docs/studies (issue 20 item 4). Each table stands on exactly one page of docs/."""
    from shoal_study import markdown
    summary = json.loads((ROOT / "docs" / "studies" / f"{name}.json").read_text())
    runs = len(load(ROOT / "examples" / "studies" / f"{name}.toml").runs)
    assert summary["study"] == name and summary["runs_done"] == runs, (summary["runs_done"], runs)
    pages = [p for p in sorted((ROOT / "docs").glob("*.md"))
             if markdown.BEGIN.format(name) in p.read_text()]
    assert len(pages) == 1, (name, pages)
    text = pages[0].read_text()
    assert markdown.replace_block(text, name, markdown.table(summary)) == text
