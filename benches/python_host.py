"""What the pythonfmu support (src/python_host.rs) costs at start-up, side by side in one
run, alternating the commands, median of --runs wall times of one-step runs (start-up dominates):

- a generic system file of shoal's own auv.fmu (nothing needs libpython): --baseline (a shoal
  without the check, e.g. main's) against --shoal: the cost of reading the FMU's ELF symbols;
- examples/pythonfmu/station.toml: --shoal running itself again (python3's sysconfig query,
  exec) against --shoal with LD_PRELOAD set by hand.

    .venv/bin/python benches/python_host.py --baseline OLD_CHECKOUT/target/release/shoal [--runs 21]
"""

import argparse
import os
import pathlib
import shutil
import statistics
import subprocess
import sys
import sysconfig
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]


def wall(cmd, env) -> float:
    t = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, env=env)
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--shoal", default=os.environ.get("SHOAL_BIN", str(ROOT / "target" / "release" / "shoal")))
    ap.add_argument("--baseline", required=True)
    ap.add_argument("--runs", type=int, default=21)
    a = ap.parse_args()
    env = {k: v for k, v in os.environ.items() if k not in ("LD_PRELOAD", "SHOAL_LIBPYTHON_PRELOADED")}
    env["PATH"] = str(pathlib.Path(sys.executable).parent) + os.pathsep + env["PATH"]
    if sys.prefix != sys.base_prefix:
        env["VIRTUAL_ENV"] = sys.prefix
    v = sysconfig.get_config_var
    preloaded = {**env, "LD_PRELOAD": os.path.join(v("LIBDIR"), v("INSTSONAME"))}
    with tempfile.TemporaryDirectory() as tmp:
        d = pathlib.Path(tmp)
        subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f",
                        str(ROOT / "examples" / "pythonfmu" / "tidal_current.py"), "-d", str(d / "fmu")],
                       check=True, capture_output=True)
        subprocess.run([a.shoal, "export", "--out", str(d / "fmu"), "--agents", "1"], check=True,
                       capture_output=True, env=env)
        station = d / "station.toml"
        station.write_text((ROOT / "examples" / "pythonfmu" / "station.toml").read_text()
                           .replace("stop = 200.0", "stop = 0.1"))
        auv_only = d / "auv.toml"
        auv_only.write_text('name = "auv"\nrecord = ["auv.x[1]"]\n[experiment]\nstop = 0.1\nstep = 0.1\n'
                            '[[component]]\nname = "auv"\nfmu = "fmu/auv.fmu"\n')
        cases = {
            "auv.fmu only, baseline": ([a.baseline, "simulate", str(auv_only)], env),
            "auv.fmu only, with the check": ([a.shoal, "simulate", str(auv_only)], env),
            "pythonfmu, LD_PRELOAD by hand": ([a.shoal, "simulate", str(station)], preloaded),
            "pythonfmu, shoal runs itself again": ([a.shoal, "simulate", str(station)], env),
        }
        times = {k: [] for k in cases}
        for i in range(a.runs):
            for name, (cmd, e) in cases.items():
                times[name].append(wall(cmd + ["--out", str(d / f"o{i}"), "--quiet", "--no-plots"], e))
            shutil.rmtree(d / f"o{i}")
    med = {k: statistics.median(t) for k, t in times.items()}
    for k, m in med.items():
        print(f"{k:38s} median {m * 1e3:7.1f} ms over {a.runs} runs")
    print(f"ELF check on auv.fmu: {(med['auv.fmu only, with the check'] - med['auv.fmu only, baseline']) * 1e3:+.1f} ms")
    print(f"running again: {(med['pythonfmu, shoal runs itself again'] - med['pythonfmu, LD_PRELOAD by hand']) * 1e3:+.1f} ms")


if __name__ == "__main__":
    main()
