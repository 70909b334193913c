"""Per-step cost of flock.fmu through fmpy, as an importer steps it: two builds side by side.

Each step does what a master does with FMI 2.0 (fmpy's `FMU2Slave`): set every input (x, v,
grad, hess, F: 16 values per agent), `fmi2DoStep`, get every output (q_ref, p_ref, lambda2,
links, energy, min_distance). The flock.fmu of each build folder comes from one `shoal export
--agents N` (the same modelDescription.xml, only the binary differs); their instances step
alternately in one loop (which goes first alternates), so that the machine's noise falls on both
alike. The outputs of the two builds must agree bit for bit at every step; the medians of the
whole step and their ratio are printed as a markdown table.

    SHOAL_BIN=target/release/shoal .venv/bin/python benches/flock_fmpy_step.py \\
        --before OLD/target/fmu/release [--after target/fmu/release] [--agents 100 1000]
"""

import argparse
import math
import os
import pathlib
import statistics
import subprocess
import tempfile
import time

from fmpy import extract
from fmpy.fmi2 import FMU2Slave
from fmpy.model_description import read_model_description

ROOT = pathlib.Path(__file__).resolve().parents[1]


def export(out: pathlib.Path, agents: int, binaries: str) -> pathlib.Path:
    shoal = os.environ.get("SHOAL_BIN", str(ROOT / "target" / "release" / "shoal"))
    subprocess.run([shoal, "export", "--out", str(out), "--agents", str(agents),
                    "--binaries", binaries], check=True, capture_output=True)
    return out / "flock.fmu"


def slave(fmu: pathlib.Path, unzip: pathlib.Path, name: str):
    md = read_model_description(str(fmu))
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu), unzipdir=str(unzip)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    return md, s


def inputs_of(n: int) -> dict:
    """The agents on a cubic lattice at the desired distance d = 7 m, slightly perturbed, in a
    gentle field: the flock's working density (6 neighbours within r = 8.4 m inside)."""
    side = math.ceil(n ** (1 / 3))
    lattice = [(i % side, (i // side) % side, i // (side * side)) for i in range(n)]
    per_agent = {
        "x": [[7.0 * p[c] + 0.1 * math.sin(3 * i + c) for c in range(3)]
              for i, p in enumerate(lattice)],
        "v": [[0.0] * 3 for _ in range(n)],
        "grad": [[0.1 * math.sin(i + c) for c in range(3)] for i in range(n)],
        "hess": [[0.01] * 6 for _ in range(n)],
        "F": [[-1.0] for _ in range(n)],
    }
    values = {}
    for name, rows in per_agent.items():
        for i, row in enumerate(rows):
            if name == "F":
                values[f"agent[{i + 1}].F"] = row[0]
            else:
                for c, x in enumerate(row):
                    values[f"agent[{i + 1}].{name}[{c + 1}]"] = x
    return values


def bits(outputs) -> tuple:
    """Outputs compared bit for bit: the Reals by their hex form, so that a NaN, which equals
    nothing, would not pass either way."""
    reals, integers = outputs
    return [x.hex() for x in reals], list(integers)


def bench(n: int, steps: int, folders: dict, tmp: pathlib.Path) -> dict:
    """Median seconds per whole step (set, doStep, get) of each build's flock.fmu."""
    slaves, md = {}, None
    for key, folder in folders.items():
        md, slaves[key] = slave(export(tmp / f"{key}-{n}", n, folder), tmp / f"u-{key}-{n}", key)
    by_name = {v.name: v for v in md.modelVariables}
    values = inputs_of(n)
    # The value references a master computes once, before the loop.
    in_vrs = [by_name[name].valueReference for name in values]
    in_values = list(values.values())
    assert len(in_vrs) == sum(v.causality == "input" for v in md.modelVariables)
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    real_out = [v.valueReference for v in outputs if v.type == "Real"]
    int_out = [v.valueReference for v in outputs if v.type == "Integer"]
    h, t = 0.1, 0.0
    times = {key: [] for key in slaves}

    def step(s):
        a = time.perf_counter()
        s.setReal(in_vrs, in_values)
        s.doStep(t, h)
        out = (s.getReal(real_out), s.getInteger(int_out))
        return out, time.perf_counter() - a

    for k in range(steps):
        order = list(slaves) if k % 2 == 0 else list(slaves)[::-1]
        got = {}
        for key in order:
            got[key], dt = step(slaves[key])
            times[key].append(dt)
        first, *rest = (bits(o) for o in got.values())
        assert all(o == first for o in rest), f"the builds disagree at step {k}"
        t += h
    for s in slaves.values():
        s.terminate()
        s.freeInstance()
    return {key: statistics.median(x) for key, x in times.items()}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--before", required=True, help="FMU binaries of the old build")
    ap.add_argument("--after", default=os.environ.get(
        "SHOAL_FMU_BINARIES", str(ROOT / "target" / "fmu" / "release")),
        help="FMU binaries of the new build (default: SHOAL_FMU_BINARIES or target/fmu/release)")
    ap.add_argument("--agents", type=int, nargs="+", default=[100, 1000])
    ap.add_argument("--steps", type=int, default=60, help="steps per build and agent count")
    args = ap.parse_args()
    folders = {"before": args.before, "after": args.after}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.agents:
            med = bench(n, args.steps, folders, pathlib.Path(tmp))
            rows.append((n, med["before"], med["after"]))
    print(f"flock.fmu through fmpy {__import__('fmpy').__version__} FMU2Slave, {args.steps} "
          f"steps of 0.1 s per build, interleaved; load average {os.getloadavg()[0]:.1f}")
    print()
    print("| agents | before: median step | after: median step | before / after |")
    print("|---:|---:|---:|---:|")
    for n, b, a in rows:
        print(f"| {n} | {b * 1e3:.2f} ms | {a * 1e3:.2f} ms | {b / a:.2f}x |")


if __name__ == "__main__":
    main()
