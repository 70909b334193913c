"""Master overhead per FMU-step with a do-nothing FMU, side by side in one run:
shoal's master, fmpy's FMU2Slave loop and OSP libcosim (libcosimpy), on the same C FMU
(tests/fixtures/c-fmu: two additions per step).

    python benches/master_overhead.py [--shoal target/release/shoal] [--instances 1000]

shoal and libcosim run a system of K unconnected instances; fmpy steps one instance in a Python
loop. Each tool runs two lengths and the difference is divided by the extra FMU-steps, so
loading and instantiation cost drops out.
"""

import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "fixtures" / "c-fmu"))
import build as cfmu  # noqa: E402


def system_file(d: pathlib.Path, fmu: pathlib.Path, k: int, steps: int, connected: bool) -> pathlib.Path:
    p = d / f"bench-{k}-{steps}-{int(connected)}.toml"
    conns = ""
    if connected:
        w = len(str(k))
        conns = "".join(f'[[connection]]\nfrom = "src.y"\nto = "c{i:0{w}d}.u"\n' for i in range(1, k + 1))
    src = f'[[component]]\nname = "src"\nfmu = "{fmu}"\n' if connected else ""
    p.write_text(f"""name = "bench"
[experiment]
stop = {steps * 0.001}
step = 0.001
{src}
[[component]]
name = "c"
fmu = "{fmu}"
copies = {k}
{conns}""")
    return p


def shoal_wall(shoal: str, sysfile: pathlib.Path, out: pathlib.Path) -> float:
    subprocess.run([shoal, "simulate", str(sysfile), "--out", str(out), "--quiet"], check=True,
                   capture_output=True)
    return json.loads((out / "summary.json").read_text())["wall_time_s"]


def per_step_shoal(shoal, d, fmu, k, connected, n1=200, n2=2200):
    t1 = min(shoal_wall(shoal, system_file(d, fmu, k, n1, connected), d / "o1") for _ in range(3))
    t2 = min(shoal_wall(shoal, system_file(d, fmu, k, n2, connected), d / "o2") for _ in range(3))
    fmu_steps = (k + connected) * (n2 - n1)
    return (t2 - t1) / fmu_steps


def per_step_fmpy(fmu, n1=2000, n2=22000):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu))
    d = extract(str(fmu))
    s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier="counter", instanceName="c")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    t, h = 0.0, 0.001

    def run(n):
        nonlocal t
        t0 = time.perf_counter()
        for _ in range(n):
            s.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            t += h
        return time.perf_counter() - t0

    a = min(run(n1) for _ in range(3))
    b = min(run(n2) for _ in range(3))
    s.terminate()
    s.freeInstance()
    return (b - a) / (n2 - n1)


def per_step_libcosim(shoal, d, fmu, k, n1=200, n2=2200):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.ERROR)
    sysfile = system_file(d, fmu, k, n2, False)
    ssp = d / f"bench-{k}.ssp"
    subprocess.run([shoal, "ssp", str(sysfile), "-o", str(ssp)], check=True, capture_output=True)

    def run(n):
        ex = CosimExecution.from_ssp_file(str(ssp))
        ex.step(1)  # initialisation happens in the first step
        t0 = time.perf_counter()
        assert ex.step(n)
        return time.perf_counter() - t0

    a = min(run(n1) for _ in range(3))
    b = min(run(n2) for _ in range(3))
    return (b - a) / (k * (n2 - n1))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--shoal", default=os.environ.get("SHOAL_BIN", str(ROOT / "target" / "release" / "shoal")))
    ap.add_argument("--instances", type=int, default=1000)
    ap.add_argument("--libcosim-instances", type=int, default=100)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        d = pathlib.Path(tmp)
        fmu = cfmu.build(d)
        res = {
            "shoal_ns": per_step_shoal(a.shoal, d, fmu, a.instances, False) * 1e9,
            "shoal_connected_ns": per_step_shoal(a.shoal, d, fmu, a.instances, True) * 1e9,
            "fmpy_ns": per_step_fmpy(fmu) * 1e9,
            "libcosim_ns": per_step_libcosim(a.shoal, d, fmu, a.libcosim_instances) * 1e9,
        }
    print(f"per FMU-step, do-nothing C FMU ({os.cpu_count()} cores):")
    print(f"  shoal master, {a.instances} instances, unconnected : {res['shoal_ns']:8.1f} ns")
    print(f"  shoal master, {a.instances} instances, 1 input each: {res['shoal_connected_ns']:8.1f} ns")
    print(f"  fmpy FMU2Slave.doStep loop                    : {res['fmpy_ns']:8.1f} ns")
    print(f"  libcosimpy, {a.libcosim_instances} instances              : {res['libcosim_ns']:8.1f} ns")
    print(json.dumps(res))


if __name__ == "__main__":
    main()
