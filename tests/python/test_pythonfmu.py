"""examples/pythonfmu: ocean models written with pythonfmu, coupled to auv.fmu through generic
system files, run by `shoal simulate` and by a short fmpy master loop with shoal's conventions.

pythonfmu's binary leaves libpython unlinked (pythonfmu issues #202 and #206): shoal finds the
user's libpython and runs itself again with LD_PRELOAD (src/python_host.rs). Every run here
starts without LD_PRELOAD, as a user's shell would, unless the test is about LD_PRELOAD.
"""

import csv
import json
import math
import os
import pathlib
import shutil
import subprocess
import sys
import sysconfig
import tomllib
import zipfile

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from conftest import ROOT, fmu_binaries, shoal_binary

EXAMPLE = ROOT / "examples" / "pythonfmu"
MODELS = {"TidalCurrent": "tidal_current.py", "HelixReference": "helix_reference.py"}
GUARD = "SHOAL_LIBPYTHON_PRELOADED"


def user_env(**extra: str) -> dict:
    """The environment of a user whose venv (this test's Python) is active: python3 on PATH,
    VIRTUAL_ENV, no LD_PRELOAD."""
    env = {k: v for k, v in os.environ.items() if k not in ("LD_PRELOAD", GUARD, "VIRTUAL_ENV")}
    env["SHOAL_FMU_BINARIES"] = str(fmu_binaries())
    env["PATH"] = str(pathlib.Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    if sys.prefix != sys.base_prefix:
        env["VIRTUAL_ENV"] = sys.prefix
    env.update(extra)
    return env


def run_shoal(*args: str, env: dict) -> subprocess.CompletedProcess:
    return subprocess.run([str(shoal_binary()), *args], capture_output=True, text=True, env=env,
                          timeout=600)


def libpython() -> pathlib.Path:
    """This Python's shared library (the one shoal should find)."""
    v = sysconfig.get_config_var
    for d in (v("LIBDIR"), os.path.join(v("LIBDIR"), v("MULTIARCH") or ""), v("LIBPL")):
        p = pathlib.Path(d) / v("INSTSONAME")
        if p.is_file():
            return p
    pytest.skip("this Python has no shared libpython")


def build_model(script: pathlib.Path, dest: pathlib.Path) -> None:
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d", str(dest)],
                   check=True, capture_output=True, text=True)


@pytest.fixture(scope="module")
def example(tmp_path_factory) -> pathlib.Path:
    """examples/pythonfmu as a user builds it: the system files, with fmu/ beside them holding
    the pythonfmu FMUs and shoal's auv.fmu."""
    d = tmp_path_factory.mktemp("pythonfmu")
    for f in ("station.toml", "helix.toml"):
        shutil.copy(EXAMPLE / f, d / f)
    for script in MODELS.values():
        build_model(EXAMPLE / script, d / "fmu")
    r = run_shoal("export", "--out", str(d / "fmu"), "--agents", "1", env=user_env())
    assert r.returncode == 0, r.stderr
    return d


def read_csv(path: pathlib.Path) -> dict:
    with open(path) as f:
        rows = list(csv.reader(f))
    data = np.array([[float(x) for x in r] for r in rows[1:]])
    return {n: data[:, i] for i, n in enumerate(rows[0])}


@pytest.fixture(scope="module")
def runs(example) -> dict:
    """`shoal simulate` of both system files, from a shell without LD_PRELOAD."""
    out = {}
    for name in ("station", "helix"):
        r = run_shoal("simulate", str(example / f"{name}.toml"), "--out", str(example / f"out-{name}"),
                      "--quiet", "--no-plots", env=user_env())
        assert r.returncode == 0, r.stderr
        out[name] = (r, read_csv(example / f"out-{name}" / "results.csv"),
                     json.loads((example / f"out-{name}" / "summary.json").read_text()))
    return out


def fmpy_run(system: pathlib.Path, columns: list[str], tmp: pathlib.Path) -> dict:
    """The system file run by fmpy's FMU2Slave with shoal's conventions (docs/scenarios.md, "The
    master"): Jacobi coupling; parameters set after fmi2SetupExperiment; connected inputs given the
    outputs' initial values in initialisation mode (one pass per component: here every
    component is its own stage); communication points start + k h; rows at the time the values
    hold."""
    sf = tomllib.loads(system.read_text())
    e = sf["experiment"]
    start, stop, h = e.get("start", 0.0), e["stop"], e["step"]
    assert e.get("coupling") == "jacobi" and e.get("initial_inputs", "outputs") == "outputs"
    units = []
    for c in sf["component"]:
        path = system.parent / c["fmu"]
        md = read_model_description(path)
        s = FMU2Slave(guid=md.guid, unzipDirectory=extract(path, str(tmp / c["name"])),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=c["name"])
        s.instantiate()
        s.setupExperiment(startTime=start, stopTime=stop)
        vr = {v.name: v.valueReference for v in md.modelVariables}
        for k, v in c.get("params", {}).items():
            s.setReal([vr[k]], [float(v)])
        s.enterInitializationMode()
        units.append((c["name"], s, vr))
    by_name = {n: (s, vr) for n, s, vr in units}
    wanted = sorted(set(columns) | {c["from"] for c in sf.get("connection", [])})
    inputs = {n: [(c["to"].split(".", 1)[1], c["from"]) for c in sf.get("connection", [])
                  if c["to"].split(".", 1)[0] == n] for n, _, _ in units}

    def get(name):
        s, vr = by_name[name]
        mine = [w for w in wanted if w.split(".", 1)[0] == name]
        values = s.getReal([vr[w.split(".", 1)[1]] for w in mine]) if mine else []
        return dict(zip(mine, values))

    def set_inputs(name, bus):
        s, vr = by_name[name]
        if inputs[name]:
            s.setReal([vr[to] for to, _ in inputs[name]], [bus[src] for _, src in inputs[name]])

    bus = {}
    for n, _, _ in units:
        bus.update(get(n))
    for _ in units:
        for n, _, _ in units:
            set_inputs(n, bus)
            bus.update(get(n))
    for _, s, _ in units:
        s.exitInitializationMode()
    for n, _, _ in units:
        bus.update(get(n))
    rows = [[start] + [bus[c] for c in columns]]
    steps = math.ceil((stop - start) / h - 1e-9)
    for k in range(steps):
        t = start + k * h
        step = stop - t if k + 1 == steps else h
        pending = {}
        for n, s, _ in units:
            set_inputs(n, bus)
            s.doStep(currentCommunicationPoint=t, communicationStepSize=step)
            pending.update(get(n))
        bus.update(pending)
        rows.append([stop if k + 1 == steps else start + (k + 1) * h] + [bus[c] for c in columns])
    for _, s, _ in units:
        s.terminate()
        s.freeInstance()
    data = np.array(rows)
    return {"time": data[:, 0], **{c: data[:, i + 1] for i, c in enumerate(columns)}}


def tide_formula(p: dict, t: np.ndarray) -> tuple:
    """The tidal ellipse as a complex number N + iE: the residual plus the major axis's
    direction times (major cos a + i minor sin a)."""
    a = 2 * np.pi / p.get("period", 44714.16) * t + p.get("phase", 0.0)
    w = (p.get("residual_north", 0.0) + 1j * p.get("residual_east", 0.0)
         + np.exp(1j * p.get("direction", 0.0)) * (p["major"] * np.cos(a) + 1j * p["minor"] * np.sin(a)))
    return w.real, w.imag


def test_shoal_loads_pythonfmu_fmus_without_ld_preload(runs):
    """Both runs complete; shoal says once that it ran itself again, and with which library."""
    for name, (r, _, summary) in runs.items():
        assert summary["status"] == "completed" and summary["steps"] == 2000, name
        lines = [line for line in r.stderr.splitlines() if "running again with LD_PRELOAD" in line]
        assert len(lines) == 1, r.stderr
        assert "needs libpython" in lines[0] and "_Py_NoneStruct" in lines[0]
        assert f"LD_PRELOAD={libpython()}" in lines[0], lines[0]


def test_tidal_current_reaches_auv_and_auv_holds_station(runs):
    """The current columns are the tidal ellipse (an independent formula), and auv.fmu holds its
    station in it within 5 cm once settled (t >= 60 s), with thrust against the current."""
    _, res, _ = runs["station"]
    params = tomllib.loads((EXAMPLE / "station.toml").read_text())["component"][0]["params"]
    north, east = tide_formula(params, res["time"])
    assert np.max(np.abs(res["tide.current[1]"] - north)) < 1e-12
    assert np.max(np.abs(res["tide.current[2]"] - east)) < 1e-12
    assert np.all(res["tide.current[3]"] == 0.0)
    assert np.min(np.hypot(north, east)) > 0.035  # a current of 3.5 cm/s or more all the time
    settled = res["time"] >= 60.0
    off = np.sqrt((res["auv.x[1]"] - 1.0) ** 2 + (res["auv.x[2]"] - 2.0) ** 2 + (res["auv.x[3]"] - 0.5) ** 2)
    print(f"station: largest distance from the station after 60 s {off[settled].max():.4f} m")
    assert off[settled].max() < 0.05
    # Holding against the current takes thrust; the drag of 3.5 cm/s is small but not zero.
    assert np.mean(np.abs(res["auv.f"][settled])) > 1e-3


def test_helix_in_the_tidal_current_meets_issue_4s_figure(runs):
    """The helix flown in the current: RMS tracking error after 10 s within issue 4's figure
    (0.0496 m, measured in still water; tests/python/test_default_controllers.py)."""
    _, res, _ = runs["helix"]
    e = res["auv.track_error"][res["time"] >= 10.0]
    rms = float(np.sqrt(np.mean(e ** 2)))
    print(f"helix in the tidal current: RMS tracking error after 10 s {rms:.4f} m")
    assert rms <= 0.0496


@pytest.mark.parametrize("name", ["station", "helix"])
def test_results_agree_with_fmpy(example, runs, name, tmp_path):
    """The same coupling in fmpy gives every results.csv column to 1e-9."""
    _, res, _ = runs[name]
    columns = [c for c in res if c != "time"]
    ref = fmpy_run(example / f"{name}.toml", columns, tmp_path)
    assert len(ref["time"]) == len(res["time"]) == 2001
    assert np.array_equal(ref["time"], res["time"])
    worst = max(float(np.max(np.abs(ref[c] - res[c]))) for c in columns)
    print(f"{name}: largest difference shoal - fmpy over {len(columns)} columns: {worst:.3g}")
    assert worst <= 1e-9


def test_calm_water_python_helix_equals_shoals_helix_scenario(example, runs, tmp_path):
    """With the current set to zero, the helix from helix_reference.py flies auv.fmu exactly as
    shoal's own master-driven helix scenario does (same formula, same FMU): to 1e-12 m. And the
    tidal current moves the vehicle by centimetres, so it does reach it."""
    calm = tmp_path / "calm.toml"
    text = (example / "helix.toml").read_text()
    assert "params = { major = 0.05, minor = 0.02," in text
    calm.write_text(text.replace("params = { major = 0.05, minor = 0.02,", "params = { major = 0.0, minor = 0.0,")
                    .replace('fmu = "fmu/', f'fmu = "{example}/fmu/'))
    for args in (["simulate", str(calm), "--out", str(tmp_path / "calm")],
                 ["simulate", str(ROOT / "examples" / "scenarios" / "helix.toml"), "--out", str(tmp_path / "own"),
                  "--fmus", str(example / "fmu")]):
        r = run_shoal(*args, "--quiet", "--no-plots", env=user_env())
        assert r.returncode == 0, r.stderr
    a, b = read_csv(tmp_path / "calm" / "results.csv"), read_csv(tmp_path / "own" / "results.csv")
    assert np.array_equal(a["time"], b["time"])
    for k in (1, 2, 3):
        assert np.max(np.abs(a[f"helix.q_ref[{k}]"] - b[f"reference.q_ref[{k}]"])) < 1e-12
        assert np.max(np.abs(a[f"auv.x[{k}]"] - b[f"auv1.x[{k}]"])) < 1e-12
    _, tidal, _ = runs["helix"]
    drift = max(float(np.max(np.abs(tidal[f"auv.x[{k}]"] - a[f"auv.x[{k}]"]))) for k in (1, 2))
    assert drift > 0.01, drift


def test_without_a_python_the_error_names_cause_and_workaround(example, tmp_path):
    """No python3 to ask: the run stops before any FMU is loaded, saying why and what to type;
    that command (LD_PRELOAD set by hand) works, without running shoal again."""
    env = user_env(PATH=str(tmp_path))  # an empty folder: no python3
    env.pop("VIRTUAL_ENV", None)
    out = tmp_path / "o"
    r = run_shoal("simulate", str(example / "station.toml"), "--out", str(out), "--quiet", env=env)
    assert r.returncode == 1
    assert "TidalCurrent.fmu: binaries/linux64/TidalCurrent.so needs libpython" in r.stderr, r.stderr
    assert "cannot run python3 to find its libpython" in r.stderr, r.stderr
    assert "to run it by hand: LD_PRELOAD=/path/to/libpython3.X.so.1.0 " in r.stderr, r.stderr
    assert f"simulate {example / 'station.toml'} --out {out} --quiet" in r.stderr, r.stderr
    assert not out.exists()
    r = run_shoal("simulate", str(example / "station.toml"), "--out", str(out), "--quiet", "--no-plots",
                  env={**env, "LD_PRELOAD": str(libpython())})
    assert r.returncode == 0, r.stderr
    assert "running again" not in r.stderr, r.stderr
    assert (out / "results.csv").is_file()


def test_the_second_run_never_runs_a_third(example, tmp_path):
    """A process marked as already run again whose libpython did not load stops with the cause
    instead of looping."""
    r = run_shoal("simulate", str(example / "station.toml"), "--out", str(tmp_path / "o"), "--quiet",
                  env=user_env(**{GUARD: "/nonexistent/libpython3.so"}))
    assert r.returncode == 1
    assert "still not loaded after running again with LD_PRELOAD=/nonexistent/libpython3.so" in r.stderr, r.stderr
    assert "running again with" not in r.stderr.replace("after running again with", "")


def test_the_fmus_python_sees_the_venvs_packages(tmp_path):
    """A model importing numpy, which this venv has: the embedded interpreter gets the venv's
    site-packages (an interpreter inside shoal would otherwise see only its base installation)."""
    if sys.prefix == sys.base_prefix:
        pytest.skip("not running in a venv")
    (tmp_path / "numpy_pi.py").write_text(
        "import numpy\n"
        "from pythonfmu import Fmi2Causality, Fmi2Slave, Real\n\n\n"
        "class NumpyPi(Fmi2Slave):\n"
        "    def __init__(self, **kwargs):\n"
        "        super().__init__(**kwargs)\n"
        "        self.register_variable(Real('y', causality=Fmi2Causality.output,\n"
        "                                    getter=lambda: float(numpy.pi)))\n\n"
        "    def do_step(self, t, h):\n"
        "        return True\n")
    build_model(tmp_path / "numpy_pi.py", tmp_path)
    system = tmp_path / "np.toml"
    system.write_text('name = "np"\nrecord = ["a.y"]\n[experiment]\nstop = 0.2\nstep = 0.1\n'
                      '[[component]]\nname = "a"\nfmu = "NumpyPi.fmu"\n')
    r = run_shoal("simulate", str(system), "--out", str(tmp_path / "o"), "--quiet", "--no-plots", env=user_env())
    assert r.returncode == 0, r.stderr
    assert read_csv(tmp_path / "o" / "results.csv")["a.y"].tolist() == [math.pi] * 3


def test_shoal_check_loads_a_pythonfmu_fmu(example):
    """`shoal check` runs the FMU (instantiate, 10 steps) after running itself again; what it
    still reports is pythonfmu 0.7.0's own modelDescription gap, the one fmpy's validator finds
    too: the outputs are missing from ModelStructure/InitialUnknowns."""
    fmu = example / "fmu" / "TidalCurrent.fmu"
    r = run_shoal("check", str(fmu), env=user_env())
    assert "running again with LD_PRELOAD" in r.stderr, r.stderr
    assert "10 DoSteps" in r.stdout and "3 Real outputs finite" in r.stdout, r.stdout
    problems = [line for line in r.stderr.splitlines() if line.startswith(f"{fmu}: ")]
    assert problems and all("InitialUnknowns" in p for p in problems), r.stderr
    assert r.returncode == 1
    for model in MODELS:
        found = validate_fmu(str(example / "fmu" / f"{model}.fmu"))
        assert len(found) == 1 and "InitialUnknowns does not contain" in found[0], found


def relinked(fmu: pathlib.Path, needed: str, out: pathlib.Path) -> pathlib.Path:
    """`fmu` with its binary listing `needed` in DT_NEEDED (and this Python's LIBDIR as RUNPATH),
    made with patchelf: a pythonfmu that links libpython."""
    patchelf = pathlib.Path(sys.executable).parent / "patchelf"
    so = out.with_suffix(".so")
    with zipfile.ZipFile(fmu) as z, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as w:
        for item in z.infolist():
            data = z.read(item)
            if item.filename.startswith("binaries/linux64/"):
                so.write_bytes(data)
                subprocess.run([str(patchelf), "--add-needed", needed, "--set-rpath",
                                sysconfig.get_config_var("LIBDIR"), str(so)], check=True)
                data = so.read_bytes()
            w.writestr(item, data)
    return out


@pytest.mark.parametrize("version", ["same", "other"])
def test_a_binary_that_links_libpython_is_preloaded_with_that_library(example, tmp_path, version):
    """Linking libpython is not enough: dlopen keeps it in the FMU's local scope, where the
    extension modules Python loads (math) do not see it. shoal preloads it all the same when it
    is the user's libpython, and refuses to mix in another version."""
    needed = libpython().name if version == "same" else "libpython3.99.so.1.0"
    fmu = relinked(example / "fmu" / "TidalCurrent.fmu", needed, tmp_path / "Linked.fmu")
    system = tmp_path / "linked.toml"
    system.write_text('name = "linked"\nrecord = ["tide.current[1]"]\n[experiment]\nstop = 1.0\nstep = 0.1\n'
                      f'[[component]]\nname = "tide"\nfmu = "{fmu}"\n')
    r = run_shoal("simulate", str(system), "--out", str(tmp_path / "o"), "--quiet", "--no-plots", env=user_env())
    assert f"it links {needed}" in r.stderr, r.stderr
    if version == "same":
        assert r.returncode == 0, r.stderr
        assert "running again with LD_PRELOAD" in r.stderr
        assert read_csv(tmp_path / "o" / "results.csv")["tide.current[1]"][0] == 0.05
    else:
        assert r.returncode == 1
        assert f"has {libpython()}: preloading another libpython than the one the FMU links" in r.stderr, r.stderr
        assert "to run it by hand: LD_PRELOAD=" in r.stderr


RAISER = ("from pythonfmu import Fmi2Causality, Fmi2Slave, Real\n\n\n"
          "class Raiser(Fmi2Slave):\n"
          "    def __init__(self, **kwargs):\n"
          "        super().__init__(**kwargs)\n"
          "        self.y = 0.0\n"
          "        self.register_variable(Real('y', causality=Fmi2Causality.output))\n\n"
          "    def do_step(self, t, h):\n"
          "        raise RuntimeError(f'the ocean boiled at t = {t} s')\n")


@pytest.fixture(scope="module")
def raiser(tmp_path_factory) -> pathlib.Path:
    """A pythonfmu model whose do_step raises: pythonfmu logs the exception with a NULL category
    and returns fmi2Fatal."""
    d = tmp_path_factory.mktemp("raiser")
    (d / "raiser.py").write_text(RAISER)
    build_model(d / "raiser.py", d)
    return d / "Raiser.fmu"


def test_a_model_raising_in_do_step_is_a_failure_not_a_crash(raiser, tmp_path):
    """Issue 21 F18: rust-fmi's FMI 2.0 logger read the NULL category as a C string (SIGSEGV
    inside fmi2DoStep) in check and simulate; and after fmi2Fatal nothing may be called, not
    even fmi2FreeInstance, which pythonfmu answers with a crash. fmpy reports fmi2Fatal; so do
    check and simulate now, with the exception pythonfmu logged, and simulate's summary.json."""
    with pytest.raises(Exception, match="fmi2DoStep failed with status 4"):
        md = read_model_description(raiser)
        s = FMU2Slave(guid=md.guid, unzipDirectory=extract(raiser, str(tmp_path / "fmpy")),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="r")
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        s.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.1)
    r = run_shoal("check", str(raiser), env=user_env())
    assert r.returncode == 1, (r.returncode, r.stderr[-2000:])
    assert f"{raiser}: fmi2DoStep returned fmi2Fatal (FMI 2.0 §2.1.3)\n" in r.stderr, r.stderr
    assert (f"{raiser}: after fmi2DoStep's fmi2Fatal the check called nothing more, not even "
            "fmi2FreeInstance") in r.stderr, r.stderr
    assert "FMU log: [ERROR] Fatal py exception encountered" in r.stderr, r.stderr
    assert r.stderr.count("fmi2DoStep returned") == 1  # no step after the fatal one
    system = tmp_path / "raiser.toml"
    system.write_text('name = "raiser"\nrecord = ["r.y"]\n[experiment]\nstop = 0.3\nstep = 0.1\n'
                      f'[[component]]\nname = "r"\nfmu = "{raiser}"\n')
    out = tmp_path / "out"
    r = run_shoal("simulate", str(system), "--out", str(out), "--quiet", "--no-plots", env=user_env())
    assert r.returncode == 1, (r.returncode, r.stderr[-2000:])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["steps"] == 0, summary
    assert summary["failure"].startswith("r failed in fmi2DoStep at t = 0 s (fmi2Fatal)"), summary
    assert "RuntimeError('the ocean boiled at t = 0.0 s')" in summary["failure"], summary
