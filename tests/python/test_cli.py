"""The shoal CLI: export's argument errors (exit code 2, a message, nothing written), its atomic
writes, and `shoal check` catching broken FMUs that the tests build: an invalid
modelDescription.xml, a GUID mismatch, and a binary with a missing symbol."""

import os
import pathlib
import re
import shutil
import sys
import subprocess
import zipfile

import pytest

from conftest import ROOT, export, fmu_binaries, registry, shoal, shoal_binary
from fmi2_raw import SIGNATURES


def test_bad_agent_counts_and_folders_exit_2_and_write_nothing(tmp_path):
    for n in ("0", "100001"):
        r = shoal("export", "--out", str(tmp_path / "a"), "--agents", n, check=False)
        assert r.returncode == 2 and "--agents" in r.stderr, r.stderr
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    r = shoal("export", "--out", str(blocker / "sub"), check=False)
    assert r.returncode == 2 and str(blocker / "sub") in r.stderr
    r = shoal("export", "--out", str(tmp_path / "b"), "--set", "field:nonsense=1", check=False)
    assert r.returncode == 2 and "nonsense" in r.stderr
    r = shoal("export", "--out", str(tmp_path / "c"), "--set", "field:kind=cubic", check=False)
    assert r.returncode == 2 and "quadratic, gaussian, time_varying" in r.stderr
    r = shoal("export", "--out", str(tmp_path / "d"), "--set", "field:agent[1].F=3", check=False)
    assert r.returncode == 2 and "causality output" in r.stderr
    r = shoal("export", "--out", str(tmp_path / "e"), "--dim", "4", check=False)
    assert r.returncode == 2
    for d in ("a", "b", "c", "d", "e"):
        assert not (tmp_path / d).exists() or list((tmp_path / d).iterdir()) == []


def test_a_failed_export_leaves_no_partial_fmu(tmp_path):
    # A binaries folder with field's library but not flock's: export fails before writing.
    partial = tmp_path / "bin"
    partial.mkdir()
    from conftest import fmu_binaries
    shutil.copy(fmu_binaries() / "libfmu_field.so", partial)
    out = tmp_path / "out"
    r = shoal("export", "--out", str(out), "--binaries", str(partial), check=False)
    assert r.returncode == 2 and "libfmu_flock.so not found" in r.stderr
    assert list(out.iterdir()) == []


def test_overrides_reach_the_xml(tmp_path):
    export(tmp_path, "--agents", "2", "--field", "gaussian", "--set", "field:quadratic.centre[2]=-1.5")
    xml = zipfile.ZipFile(tmp_path / "field.fmu").read("modelDescription.xml").decode()
    assert re.search(r'name="quadratic.centre\[2\]"[^>]*>\s*<Real[^>]*start="-1.5"', xml)
    assert re.search(r'name="kind"[^>]*>\s*<Enumeration[^>]*start="2"', xml)
    names = zipfile.ZipFile(tmp_path / "field.fmu").namelist()
    assert {"modelDescription.xml", "binaries/linux64/field.so", "resources/config.json",
            "documentation/index.html"} <= set(names)
    doc = zipfile.ZipFile(tmp_path / "field.fmu").read("documentation/index.html").decode()
    assert "agent[2].hess[6]" in doc and "1/m2" in doc


def rewrite(src: pathlib.Path, dst: pathlib.Path, edit) -> pathlib.Path:
    """Copies an FMU, passing each member through edit(name, bytes) -> bytes or None (drop)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = edit(item.filename, zin.read(item.filename))
            if data is not None:
                zout.writestr(item, data)
    return dst


def test_check_passes_a_good_fmu(fmus20):
    for name in registry():
        r = shoal("check", str(fmus20 / f"{name}.fmu"))
        assert "no problems found" in r.stdout and "10 DoSteps" in r.stdout


def test_check_catches_an_invalid_model_description(fmus20, tmp_path):
    def dup(name, data):
        if name == "modelDescription.xml":
            return data.replace(b'name="agent[2].F"', b'name="agent[1].F"', 1)
        return data
    bad = rewrite(fmus20 / "field.fmu", tmp_path / "dup.fmu", dup)
    r = shoal("check", str(bad), check=False)
    assert r.returncode == 1 and "UniqueName" in r.stderr and "agent[1].F" in r.stderr


def test_check_catches_a_guid_mismatch(fmus20, tmp_path):
    def guid(name, data):
        if name == "modelDescription.xml":
            return re.sub(rb'guid="[^"]*"', b'guid="{00000000-0000-0000-0000-000000000000}"', data, count=1)
        return data
    bad = rewrite(fmus20 / "field.fmu", tmp_path / "guid.fmu", guid)
    r = shoal("check", str(bad), check=False)
    assert r.returncode == 1 and "GUID mismatch" in r.stderr and "fmi2Instantiate" in r.stderr


def test_check_catches_a_missing_symbol(fmus20, tmp_path):
    # A C library with 33 of the 34 functions (each a do-nothing stub returning fmi2Error).
    src = tmp_path / "broken.c"
    lines = ["#include <stddef.h>"]
    for name in SIGNATURES:
        if name == "fmi2CancelStep":
            continue
        if name in ("fmi2GetTypesPlatform", "fmi2GetVersion"):
            lines.append(f'const char* {name}(void) {{ return "x"; }}')
        elif name == "fmi2Instantiate":
            lines.append(f"void* {name}() {{ return NULL; }}")
        elif name == "fmi2FreeInstance":
            lines.append(f"void {name}() {{}}")
        else:
            lines.append(f"int {name}() {{ return 3; }}")
    src.write_text("\n".join(lines) + "\n")
    lib = tmp_path / "field.so"
    subprocess.run(["cc", "-shared", "-fPIC", "-o", str(lib), str(src)], check=True)
    so = lib.read_bytes()

    def swap(name, data):
        return so if name == "binaries/linux64/field.so" else data
    bad = rewrite(fmus20 / "field.fmu", tmp_path / "nosym.fmu", swap)
    r = shoal("check", str(bad), check=False)
    assert r.returncode == 1 and "fmi2CancelStep" in r.stderr and "lacks 1" in r.stderr

    def drop(name, data):
        return None if name.startswith("binaries/") else data
    bad = rewrite(fmus20 / "field.fmu", tmp_path / "nobin.fmu", drop)
    r = shoal("check", str(bad), check=False)
    assert r.returncode == 1 and "binaries/linux64/field.so is missing" in r.stderr


def test_check_of_a_file_that_is_not_an_fmu(tmp_path):
    f = tmp_path / "x.fmu"
    f.write_text("hello")
    r = shoal("check", str(f), check=False)
    assert r.returncode == 1 and "not a zip archive" in r.stderr
    r = shoal("check", str(tmp_path / "missing.fmu"), check=False)
    assert r.returncode == 2 and "cannot open" in r.stderr


def test_output_into_a_closed_pipe_is_not_a_crash(tmp_path):
    """`shoal synthesize ... | head -0`: stdout is gone before the first line; the controller is
    still written and the exit code is 0 (it used to panic on the broken pipe, exit 101)."""
    out = tmp_path / "planar.json"
    p = subprocess.Popen([str(shoal_binary()), "synthesize", "--loop", "planar", "-o", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         env={**os.environ, "OPENBLAS_NUM_THREADS": "1"})
    p.stdout.close()
    err = p.stderr.read().decode()
    assert p.wait(timeout=120) == 0, err
    assert "panicked" not in err, err
    assert out.stat().st_size > 1000


def test_export_cost_grows_linearly_with_the_agents(tmp_path):
    """Issue 15 F16: an export of 20,000 agents within 15 s of CPU time (a resource limit, not
    a stopwatch: the process is killed by SIGXCPU beyond it). Linear cost needs about 4 s; the
    quadratic dependency listing needed 32 s (and 120 s for 40,000 agents)."""
    import resource

    def cpu_limit():
        resource.setrlimit(resource.RLIMIT_CPU, (15, 15))

    # swarm.fmu (issue 24) holds 43 variables per vehicle, 860,000 at 20,000: its own export,
    # under the same bound, beside the others'.
    others = ",".join(m for m in registry() if m != "swarm")
    for only, fmu, name in [(others, "flock.fmu", "agent[20000].q_ref[3]"),
                            ("swarm", "swarm.fmu", "vehicle[20000].x[3]")]:
        out = tmp_path / fmu
        r = subprocess.run([str(shoal_binary()), "export", "--out", str(out), "--agents", "20000", "--only", only],
                           capture_output=True, text=True, preexec_fn=cpu_limit,
                           env={**os.environ, "SHOAL_FMU_BINARIES": str(fmu_binaries())})
        assert r.returncode == 0, f"{fmu}: rc {r.returncode}: {r.stderr[-500:]}"
        with zipfile.ZipFile(out / fmu) as z:
            xml = z.read("modelDescription.xml").decode()
        assert f'name="{name}"' in xml
        assert sorted(p.name for p in out.iterdir()) == sorted(f"{m}.fmu" for m in only.split(","))


def hanging_fmu(out: pathlib.Path) -> pathlib.Path:
    """tests/fixtures/c-fmu's counter with fmi2DoStep replaced by one that never returns: the
    object's own fmi2DoStep is renamed (objcopy) and a spinning one linked in its place."""
    import sys
    fixture = pathlib.Path(__file__).resolve().parents[1] / "fixtures" / "c-fmu"
    sys.path.insert(0, str(fixture))
    import build as cfmu
    cc = shutil.which("cc") or shutil.which("gcc")
    objcopy = shutil.which("objcopy")
    if cc is None or objcopy is None:
        pytest.fail("cc and objcopy (Debian gcc, binutils: `make deps`) are needed")
    inc = str(cfmu.fmi_headers())
    obj = out / "counter.o"
    subprocess.run([cc, "-O2", "-fPIC", "-c", "-I", inc, "-o", str(obj),
                    str(fixture / "counter.c")], check=True)
    subprocess.run([objcopy, "--redefine-sym", "fmi2DoStep=counter_do_step", str(obj)], check=True)
    hang = out / "hang.c"
    hang.write_text('#include "fmi2Functions.h"\n'
                    "static volatile int spin = 1;\n"
                    "fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean n) {\n"
                    "    (void)c; (void)t; (void)h; (void)n;\n"
                    "    while (spin) {}\n"
                    "    return fmi2OK;\n}\n")
    so = out / "counter.so"
    subprocess.run([cc, "-O2", "-shared", "-fPIC", "-I", inc, "-o", str(so), str(obj), str(hang)],
                   check=True)
    fmu = out / "counter.fmu"
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
        z.write(fixture / "modelDescription.xml", "modelDescription.xml")
        z.write(so, "binaries/linux64/counter.so")
    return fmu


def test_check_gives_up_on_a_step_that_never_returns(tmp_path):
    """Issue 15 F5 (check side): a hung fmi2DoStep is reported as a problem, exit 1."""
    fmu = hanging_fmu(tmp_path)
    try:
        r = shoal("check", str(fmu), "--timeout", "2", check=False, timeout=60)
    except subprocess.TimeoutExpired:
        pytest.fail("shoal check hung on an FMU whose fmi2DoStep never returns")
    assert r.returncode == 1, (r.returncode, r.stdout, r.stderr)
    assert "fmi2DoStep (step 1 of 10" in r.stderr and "did not return within 2 s" in r.stderr, r.stderr


def test_a_slow_fmu_runs_out_of_time_with_the_cost_of_the_run_so_far(tmp_path):
    """Issue 21 (check's scaling): a slow FMU ran out of --timeout with no word on where the time
    went (a 100,000-agent flock.fmu took 47 s to initialise here and about 45 s a step, against
    the default 60 s). The report now says what each function's calls took; rust-fmi's reading
    of modelDescription.xml is not the FMU's code and is not counted. Here every fmi2DoStep
    sleeps 0.4 s."""
    sys.path.insert(0, str(ROOT / "tests" / "fixtures" / "c-fmu"))
    import build as cfmu
    fmu = cfmu.build(tmp_path, defines=("STEP_SLEEP=0.4",))
    r = shoal("check", str(fmu), "--timeout", "1", check=False, timeout=60)
    assert r.returncode == 1, (r.returncode, r.stdout, r.stderr)
    said = re.search(r"fmi2DoStep \(step (\d+) of 10, [^)]*\) did not return within 1 s \(--timeout\) "
                     r"of the FMU's code: the check gave up on the FMU; the run so far: "
                     r"fmi2DoStep(?: \((\d+) calls\))? ([0-9.]+) s; fmi2DoStep \(step \1 of 10, [^)]*\) "
                     r"running for ([0-9.]+) s", r.stderr)
    assert said, r.stderr
    step, done, took, running = int(said[1]), int(said[2] or 1), float(said[3]), float(said[4])
    assert done == step - 1 and took >= 0.4 * done - 0.05 and took + running >= 0.95, r.stderr


def test_export_for_a_scenario_writes_what_simulate_runs_and_describes_it(tmp_path):
    """`shoal export --for SCENARIO` exports what the scenario needs (issue 22 item 4: the study
    runner keeps no copy of it): its description names the agents, the field, the sources, the
    dimension, the start values and the standard; `shoal simulate --fmus` accepts the FMUs; the
    per-FMU options cannot be mixed in."""
    import json
    scenario = ROOT / "examples" / "scenarios" / "planar-two-sources.toml"
    r = shoal("export", "--for", str(scenario), "--out", str(tmp_path / "none"), "--describe")
    d = json.loads(r.stdout)
    assert d == {"models": ["field", "flock", "auv"], "agents": 27, "field_kind": "gaussian", "sources": 2, "dim": 2,
                 "starts": {"flock": {"coupling": "reference"}}, "controller": None, "fmi": "2.0"}, d
    assert not (tmp_path / "none").exists(), "--describe writes nothing"
    fmus = tmp_path / "fmus"
    shoal("export", "--for", str(scenario), "--out", str(fmus), "--binaries", str(fmu_binaries()))
    assert sorted(p.name for p in fmus.iterdir()) == ["auv.fmu", "field.fmu", "flock.fmu"]
    out = tmp_path / "run"
    shoal("simulate", str(scenario), "--out", str(out), "--fmus", str(fmus), "--stop", "1",
          "--no-plots", "--quiet")
    assert (out / "summary.json").is_file()
    r = shoal("export", "--for", str(scenario), "--out", str(fmus), "--agents", "3", check=False)
    assert r.returncode == 2 and "--agents" in r.stderr, r.stderr
