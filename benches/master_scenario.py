"""The 3D scenario's wall time and real-time factor in shoal's master, fmpy's simulate_ssp and
libcosimpy, side by side on the same FMUs and SSP, for both packagings of the vehicles (N
auv.fmu, one swarm.fmu); and shoal's scaling with the number of vehicles.

    python benches/master_scenario.py [--shoal target/release/shoal] [--stop 20]
        [--perfect | --controller FILE] [--scaling 20,100,1000] [--packagings separate,swarm]

The vehicles are auv.fmu instances (or one swarm.fmu) with shoal's own controllers (the
scenario's default); with --controller they run that controller file instead, with --perfect
the scenario runs with perfect tracking (field.fmu + flock.fmu only, one packaging).
"""

import argparse
import json
import os
import pathlib
import re
import subprocess
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "examples" / "scenarios" / "source-seeking-3d.toml"


def scenario(d: pathlib.Path, agents: int, controller, perfect, packaging="separate") -> pathlib.Path:
    text = SCENARIO.read_text()
    text = re.sub(r"^agents = \d+", f"agents = {agents}", text, flags=re.M)
    if perfect:
        text = text.replace('model = "hippocampus"', 'model = "perfect"')
    else:
        text = text.replace('packaging = "separate"', f'packaging = "{packaging}"')
        if controller:
            text = text.replace('model = "hippocampus"', f'model = "hippocampus"\ncontroller = "{controller}"')
    # Room for many agents: the box grows with the cube root of N.
    scale = (agents / 20) ** (1 / 3)
    text = text.replace("min = [-20.0, -20.0, -10.0]", f"min = [{-20 * scale}, {-20 * scale}, {-10 * scale}]")
    text = text.replace("max = [20.0, 20.0, 10.0]", f"max = [{20 * scale}, {20 * scale}, {10 * scale}]")
    p = d / f"s{agents}-{packaging}.toml"
    p.write_text(text)
    return p


def run_shoal(shoal, sc, fmus, out, stop, threads):
    subprocess.run([shoal, "simulate", str(sc), "--out", str(out), "--fmus", str(fmus), "--stop", str(stop),
                    "--threads", str(threads), "--quiet", "--no-plots"], check=True, capture_output=True)
    s = json.loads((out / "summary.json").read_text())
    return s["wall_time_s"], s["wall_time_s"] - s["setup_time_s"]


def run_fmpy(ssp, stop, step):
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import ParameterSet, read_ssd

    ssd = read_ssd(str(ssp))
    ps = ParameterSet(name="ssd")
    for c in ssd.system.elements:
        for b in c.parameterBindings:
            for s in b.parameterValues:
                for p in s.parameters:
                    p.name = f"{c.name}.{p.name}"
                    ps.parameters.append(p)
    t0 = time.perf_counter()
    simulate_ssp(str(ssp), start_time=0.0, stop_time=stop, step_size=step, parameter_set=ps)
    return time.perf_counter() - t0


def run_libcosim(ssp, stop):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.ERROR)
    t0 = time.perf_counter()
    ex = CosimExecution.from_ssp_file(str(ssp))
    assert ex.simulate_until(int(round(stop * 1e9)))
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--shoal", default=os.environ.get("SHOAL_BIN", str(ROOT / "target" / "release" / "shoal")))
    ap.add_argument("--stop", type=float, default=20.0)
    ap.add_argument("--controller")
    ap.add_argument("--perfect", action="store_true")
    ap.add_argument("--scaling", default="20,100,1000")
    ap.add_argument("--scaling-stop", type=float, default=5.0)
    ap.add_argument("--packagings", default="separate,swarm")
    a = ap.parse_args()
    packagings = ["separate"] if a.perfect else a.packagings.split(",")
    print(f"load average before: {os.getloadavg()}, {os.cpu_count()} cores")
    vehicles = ("perfect tracking" if a.perfect else
                "controller " + a.controller if a.controller else "shoal's controllers")
    with tempfile.TemporaryDirectory() as tmp:
        d = pathlib.Path(tmp)
        fmus = d / "fmu"
        extra = ["--controller", a.controller] if a.controller and not a.perfect else []
        subprocess.run([a.shoal, "export", "--out", str(fmus), "--agents", "20", *extra], check=True, capture_output=True)
        rows, stepping = [], []
        for packaging in packagings:
            sc = scenario(d, 20, a.controller, a.perfect, packaging)
            ssp = d / f"s-{packaging}.ssp"
            subprocess.run([a.shoal, "ssp", str(sc), "-o", str(ssp), "--fmus", str(fmus)], check=True, capture_output=True)
            w1, s1 = run_shoal(a.shoal, sc, fmus, d / "o1", a.stop, 1)
            w2, s2 = run_shoal(a.shoal, sc, fmus, d / "o2", a.stop, 2)
            rows += [
                (f"shoal, 1 thread, {packaging}", w1),
                (f"shoal, 2 threads, {packaging}", w2),
                (f"fmpy simulate_ssp, {packaging}", run_fmpy(ssp, a.stop, 0.1)),
                (f"libcosimpy, {packaging}", run_libcosim(ssp, a.stop)),
            ]
            stepping.append((packaging, s1, s2))
        print(f"3D scenario, 20 agents, {vehicles}, {a.stop} s simulated, step 0.1 s (wall includes loading):")
        print("| tool | wall [s] | real-time factor |\n|---|---:|---:|")
        for name, wall in rows:
            print(f"| {name} | {wall:.3f} | {a.stop / wall:.1f}x |")
        for packaging, s1, s2 in stepping:
            print(f"  shoal stepping only, {packaging}: 1 thread {s1:.3f} s ({a.stop / s1:.1f}x), "
                  f"2 threads {s2:.3f} s ({a.stop / s2:.1f}x)")
        print(f"scaling (shoal, {vehicles}, {a.scaling_stop} s simulated), stepping per vehicle and simulated second:")
        print("| N | threads | " + " | ".join(f"{p} [ms]" for p in packagings) +
              (" | separate / swarm |" if len(packagings) == 2 else " |"))
        print("|---:|---:|" + "---:|" * (len(packagings) + (len(packagings) == 2)))
        for n in [int(x) for x in a.scaling.split(",")]:
            f = d / f"fmu{n}"
            subprocess.run([a.shoal, "export", "--out", str(f), "--agents", str(n), *extra], check=True, capture_output=True)
            for threads in (1, 2):
                per = []
                for packaging in packagings:
                    s = scenario(d, n, a.controller, a.perfect, packaging)
                    w, st = run_shoal(a.shoal, s, f, d / f"so{n}", a.scaling_stop, threads)
                    per.append(st / a.scaling_stop / n * 1e3)
                ratio = f" {per[0] / per[1]:.2f}x |" if len(per) == 2 else ""
                print(f"| {n} | {threads} | " + " | ".join(f"{x:.3f}" for x in per) + " |" + ratio)
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
