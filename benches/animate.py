"""What `shoal simulate --animate` (flock.gif) adds to a run, against the run alone and against
the PNG plots: a scenario (default the 600 s 3D one with perfect tracking, 20 agents, 6001 rows)
run in turn with `--no-plots`, `--no-plots --animate` and with the plots, on the same FMUs,
--repeat times. Reports the medians of the process's CPU time (user + sys) and wall time: on a
busy machine CPU time is the steadier of the two.

    python benches/animate.py [--shoal target/release/shoal] [--repeat 5]
        [--scenario examples/scenarios/source-seeking-3d.toml] [--vehicles perfect|scenario]
"""

import argparse
import os
import pathlib
import statistics
import subprocess
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]

VARIANTS = {
    "run alone (--no-plots)": ["--no-plots"],
    "run + flock.gif (--no-plots --animate)": ["--no-plots", "--animate"],
    "run + PNG plots": [],
}


def timed(cmd):
    """(CPU s, wall s) of one process."""
    start = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    err = proc.stderr.read().decode()
    proc.stderr.close()
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed: {err}")
    return usage.ru_utime + usage.ru_stime, wall


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--shoal", default=str(ROOT / "target" / "release" / "shoal"))
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--scenario", default=str(ROOT / "examples" / "scenarios" / "source-seeking-3d.toml"))
    ap.add_argument("--vehicles", choices=["perfect", "scenario"], default="perfect")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        sc = tmp / "scenario.toml"
        text = pathlib.Path(a.scenario).read_text()
        if a.vehicles == "perfect":
            text = text.replace('model = "hippocampus"', 'model = "perfect"')
            text = text.replace('model = "unicycle"', 'model = "perfect"')
        sc.write_text(text)
        # One export for every run: the first run's.
        subprocess.run([a.shoal, "simulate", str(sc), "--out", str(tmp / "first"), "--quiet", "--no-plots",
                        "--stop", "0.1"], check=True, capture_output=True)
        fmus = tmp / "first" / "fmu"
        times = {v: [] for v in VARIANTS}
        for r in range(a.repeat):
            for name, extra in VARIANTS.items():
                out = tmp / f"run-{r}-{len(extra)}"
                times[name].append(timed([a.shoal, "simulate", str(sc), "--out", str(out), "--fmus", str(fmus),
                                          "--quiet", *extra]))
        gif = out.parent / f"run-{a.repeat - 1}-2" / "flock.gif"
        print(f"{pathlib.Path(a.scenario).name}, vehicles {a.vehicles}, median of {a.repeat} runs each, interleaved:")
        base = statistics.median(c for c, _ in times["run alone (--no-plots)"])
        for name, t in times.items():
            cpu = statistics.median(c for c, _ in t)
            wall = statistics.median(w for _, w in t)
            print(f"  {name:40s} CPU {cpu:6.2f} s (+{cpu - base:5.2f} s)   wall {wall:6.2f} s")
        print(f"  flock.gif: {gif.stat().st_size / 1e6:.2f} MB")


if __name__ == "__main__":
    main()
