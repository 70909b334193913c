"""Throughput of a study on Dask distributed against the same runs one after another, the
engine's per-task overhead, and the measurements behind the on-paper estimate of a
10,000-run study of a 200-AUV scenario.

    PYTHONPATH=python python benches/study_throughput.py [--runs 40] [--stop 60] [--workers 2]

1. A study of RUNS seeds of the 3D scenario (20 Hippocampus AUVs, STOP s simulated each), once
   on the LocalCluster (`python -m shoal_study`, WORKERS worker processes) and once with
   `--sequential`, same FMUs; wall time of each whole invocation, and the two study.csv compared
   (every outcome the same double).
2. Engine overhead per task: TINY perfect-tracking runs of 0.1 s, executed in-process one after
   another and through one Dask worker (a LocalCluster already up): (Dask - in-process) / TINY.
3. One 200-AUV run of the 3D scenario (20 s simulated) through the study's runner: wall time
   with its outcomes, and the results.csv size, scaled to 600 s for the estimate.
Load averages are printed before and after each part (the machine is shared).
"""

import argparse
import csv
import json
import os
import pathlib
import resource
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "python"))
from shoal_study import runner  # noqa: E402

SCENARIO = ROOT / "examples" / "scenarios" / "source-seeking-3d.toml"


def load() -> str:
    return "load average %.2f %.2f %.2f" % os.getloadavg()


def shoal() -> pathlib.Path:
    return pathlib.Path(os.environ.get("SHOAL_BIN", ROOT / "target" / "release" / "shoal")).resolve()


def study_file(d: pathlib.Path, runs: int, stop: float) -> pathlib.Path:
    p = d / "bench.toml"
    p.write_text(f'scenario = "{SCENARIO}"\nstop = {stop}\n[seeds]\nfrom = 1\nto = {runs}\n')
    return p


def invoke(study, out, fmus, *args) -> tuple[float, float]:
    """Wall time and CPU time [s] of one study invocation, with every process under it (the
    workers and their shoal runs are reaped in turn, so their times reach us)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT / "python")}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "shoal_study", str(study), "--out", str(out), "--fmus",
                    str(fmus), "--no-plots", *args], check=True, env=env, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def without_wall(path):
    with open(path) as f:
        return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in csv.DictReader(f)]


def tasks(d: pathlib.Path, n: int, scenario: dict, fmus: pathlib.Path, tag: str) -> list[dict]:
    runs = d / f"runs-{tag}"
    runs.mkdir()
    out = []
    for i in range(n):
        sc = json.loads(json.dumps(scenario))
        sc["initial"]["seed"] = i + 1
        out.append({"run_id": f"{tag}{i:05d}", "runs_dir": str(runs), "scenario": sc, "shoal": str(shoal()),
                    "fmus": str(fmus), "threads": 1, "timeout": 600.0, "keep_csv": False,
                    "attempts_log": str(d / "attempts.log")})
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=40)
    ap.add_argument("--stop", type=float, default=60.0)
    ap.add_argument("--workers", type=int, default=os.cpu_count())
    ap.add_argument("--tiny", type=int, default=40)
    a = ap.parse_args()
    import tomllib

    with tempfile.TemporaryDirectory() as tmp:
        d = pathlib.Path(tmp)
        fmus = d / "fmu"
        subprocess.run([str(shoal()), "export", "--out", str(fmus), "--agents", "20"], check=True,
                       stdout=subprocess.DEVNULL)
        study = study_file(d, a.runs, a.stop)
        print(f"1. {a.runs} runs of {a.stop:g} s, 20 AUVs: {load()}")
        # Cores used = CPU time / wall time: what the machine gave the study.
        t_dask, cpu_dask = invoke(study, d / "dask", fmus, "--workers", str(a.workers))
        print(f"   LocalCluster, {a.workers} workers: {t_dask:.1f} s ({a.runs / t_dask * 60:.1f} runs/min), "
              f"{cpu_dask:.1f} s of CPU = {cpu_dask / t_dask:.2f} cores; {load()}")
        t_seq, cpu_seq = invoke(study, d / "seq", fmus, "--sequential")
        print(f"   one after another:        {t_seq:.1f} s ({a.runs / t_seq * 60:.1f} runs/min), "
              f"{cpu_seq:.1f} s of CPU = {cpu_seq / t_seq:.2f} cores; {load()}")
        same = without_wall(d / "dask" / "study.csv") == without_wall(d / "seq" / "study.csv")
        print(f"   speed-up {t_seq / t_dask:.2f}x; study.csv equal (all but wall time): {same}")
        # Per-run wall times tell whether the workers had a core each: on an idle machine a
        # run takes as long on a worker as alone; on a loaded one it stretches.
        for tag, total, n in (("dask", t_dask, a.workers), ("seq", t_seq, 1)):
            with open(d / tag / "study.csv") as f:
                walls = [float(r["wall_time_s"]) for r in csv.DictReader(f)]
            print(f"   {tag}: a run takes {sum(walls) / len(walls):.2f} s on average; the runs fill "
                  f"{sum(walls) / (n * total) * 100:.0f} % of {n} worker(s) x the study's wall time")

        base = tomllib.loads(SCENARIO.read_text())
        base["vehicles"]["model"] = "perfect"
        base["experiment"]["stop"] = 0.1
        from distributed import Client, LocalCluster

        print(f"2. engine overhead, {a.tiny} perfect-tracking runs of 0.1 s: {load()}")
        seq_tasks = tasks(d, a.tiny, base, fmus, "s")
        t0 = time.perf_counter()
        for t in seq_tasks:
            runner.execute(t)
        t_in = time.perf_counter() - t0
        with LocalCluster(n_workers=1, threads_per_worker=1, host="127.0.0.1", dashboard_address=None) as cluster, \
                Client(cluster) as client:
            client.submit(sum, [1]).result()  # the worker is up
            dask_tasks = tasks(d, a.tiny, base, fmus, "d")
            t0 = time.perf_counter()
            client.gather(client.map(runner.execute, dask_tasks, pure=False))
            t_d = time.perf_counter() - t0
        per = (t_d - t_in) / a.tiny
        print(f"   in-process {t_in / a.tiny * 1000:.1f} ms per run, one Dask worker {t_d / a.tiny * 1000:.1f} ms "
              f"per run: overhead {per * 1000:.1f} ms per task; {load()}")

        print(f"3. one 200-AUV run of 20 s: {load()}")
        fmus200 = d / "fmu200"
        subprocess.run([str(shoal()), "export", "--out", str(fmus200), "--agents", "200"], check=True,
                       stdout=subprocess.DEVNULL)
        big = tomllib.loads(SCENARIO.read_text())
        big["agents"] = 200
        big["experiment"]["stop"] = 20.0
        big["initial"]["min"] = [-40.0, -40.0, -20.0]
        big["initial"]["max"] = [40.0, 40.0, 20.0]
        (t,) = tasks(d, 1, big, fmus200, "b")
        t["keep_csv"] = True
        t0 = time.perf_counter()
        row = runner.execute(t)
        wall = time.perf_counter() - t0
        csv_mb = (pathlib.Path(t["runs_dir"]) / t["run_id"] / "results.csv").stat().st_size / 1e6
        print(f"   {row['status']}: {wall:.1f} s of wall time (shoal's own {row['wall_time_s']:.1f} s), "
              f"results.csv {csv_mb:.0f} MB; {load()}")
        scale = 600.0 / 20.0
        core_h = 10_000 * wall * scale / 3600
        print(f"   600 s each, 10,000 runs: {wall * scale:.0f} s per run, {core_h:.0f} core-hours, "
              f"{csv_mb * scale:.0f} MB of CSV per run (parsed, then deleted)")


if __name__ == "__main__":
    main()
