"""`shoal export --fmi 3`: the FMI 3.0 FMUs pass fmpy's validator, and fmpy runs them with the
same doubles, to the bit, as the FMI 2.0 export of the same configuration (the same binary behind
two standards: FMI 3.0 arrays are the FMI 2.0 scalars of their block, in row-major order)."""

import importlib.util
import math
import pathlib
import re
import shutil
import subprocess
import zipfile

import pytest
from fmpy import extract, simulate_fmu
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from fmpy.model_description import read_model_description
from fmpy.validation import validate_fmu

from conftest import export, shoal, registry

FMUS = tuple(registry())
FIXTURES = pathlib.Path(__file__).resolve().parents[1] / "fixtures"


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    """FMI 2.0 and FMI 3.0 exports of one configuration, by (agents, dim), made once."""
    made = {}

    def get(agents: int, dim: int) -> tuple[pathlib.Path, pathlib.Path]:
        if (agents, dim) not in made:
            args = ("--agents", str(agents), "--dim", str(dim))
            two = export(tmp_path_factory.mktemp(f"fmi2-{agents}-{dim}"), *args)
            three = export(tmp_path_factory.mktemp(f"fmi3-{agents}-{dim}"), *args, "--fmi", "3")
            made[agents, dim] = (two, three)
        return made[agents, dim]

    return get


@pytest.mark.parametrize("agents,dim", [(1, 3), (20, 3), (20, 2), (300, 3)])
def test_fmpy_validates_the_fmi3_fmus(pair, agents, dim):
    two, three = pair(agents, dim)
    for name in FMUS:
        fmu = three / f"{name}.fmu"
        assert validate_fmu(str(fmu)) == [], name
        md = read_model_description(str(fmu))
        assert md.fmiVersion == "3.0"
        with zipfile.ZipFile(fmu) as z3, zipfile.ZipFile(two / f"{name}.fmu") as z2:
            names = set(z3.namelist())
            assert f"binaries/x86_64-linux/{name}.so" in names
            assert not any(n.startswith("binaries/linux64/") for n in names)
            # One binary, two standards; the same resources and documentation.
            assert z3.read(f"binaries/x86_64-linux/{name}.so") == z2.read(f"binaries/linux64/{name}.so")
            for entry in sorted(n for n in names if n.startswith(("resources/", "documentation/"))):
                assert z3.read(entry) == z2.read(entry), entry
        # The FMI 2.0 GUID is the FMI 3.0 instantiation token.
        assert md.instantiationToken == read_model_description(str(two / f"{name}.fmu")).guid


def test_variable_counts_and_arrays(pair):
    two, three = pair(20, 3)
    md2 = read_model_description(str(two / "flock.fmu"))
    md3 = read_model_description(str(three / "flock.fmu"))
    arrays = {v.name: v for v in md3.modelVariables}
    x = arrays["agent.x"]
    assert [d.start for d in x.dimensions] == [20, 3]
    assert x.causality == "input"
    assert arrays["time"].causality == "independent"
    # Every FMI 3.0 element is an FMI 2.0 scalar, and every scalar is covered once.
    elements = sum(math.prod(d.start for d in v.dimensions) for v in md3.modelVariables if v.name != "time")
    assert elements == len(md2.modelVariables)
    assert md2.modelVariables[x.valueReference].name == "agent[1].x[1]"


def test_shoal_check_runs_the_fmi3_fmus(pair):
    """The short run happens in FMI 3.0 too, and reads as many Float64 output values (whole
    arrays) as the FMI 2.0 run of the same export reads Real outputs."""
    two, three = pair(20, 3)
    for name in FMUS:
        r = shoal("check", str(three / f"{name}.fmu"))
        out = r.stdout + r.stderr
        assert "no problems found" in out, out
        assert "FMI 3.0" in out and "75 exported fmi3 functions checked" in out, out
        ran = re.search(r"ran InstantiateCoSimulation, .*10 DoSteps of ([0-9.e-]+) s .*; "
                        r"\d+ Float64 outputs \((\d+) values\) finite", out)
        assert ran, out
        r2 = shoal("check", str(two / f"{name}.fmu"))
        ran2 = re.search(r"10 DoSteps of ([0-9.e-]+) s, .*; (\d+) Real outputs finite", r2.stdout)
        assert ran2, r2.stdout
        assert ran.groups() == ran2.groups(), (out, r2.stdout)


def grid_fmu(out: pathlib.Path, **defaults: float) -> pathlib.Path:
    """tests/fixtures/c-fmu3's grid.fmu, with fail_time/hang_time defaults (s) built in: `shoal
    check` sets no parameters. The XML's start says the same."""
    cfmu3 = cfmu3_module()
    xml = (FIXTURES / "c-fmu3" / "modelDescription.xml").read_text()
    for name, value in defaults.items():
        xml, n = re.subn(rf'(name="{name}"[^>]*start=")1e300"', rf'\g<1>{value}"', xml)
        assert n == 1, name
    return cfmu3.build(out, xml=xml, defines=tuple(f"{k.upper()}={v}" for k, v in defaults.items()))


def cfmu3_module():
    spec = importlib.util.spec_from_file_location("cfmu3_build", FIXTURES / "c-fmu3" / "build.py")
    m = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(m)
    return m


def test_shoal_check_runs_a_foreign_fmi3_fmu(tmp_path):
    r = shoal("check", str(grid_fmu(tmp_path)))
    assert "no problems found" in r.stdout, r.stdout + r.stderr
    # agent.y [2,3] is the one Float64 output; the DefaultExperiment's step is 0.1 s.
    assert ("10 DoSteps of 0.1 s (the DefaultExperiment's stepSize), Terminate, FreeInstance; "
            "1 Float64 outputs (6 values) finite") in r.stdout, r.stdout


def test_shoal_check_names_the_failing_fmi3_call_and_quotes_the_fmus_log(tmp_path):
    r = shoal("check", str(grid_fmu(tmp_path, fail_time=0.25)), check=False)
    assert r.returncode == 1, (r.stdout, r.stderr)
    # Steps 4 to 10 (from t = 0.3 s) fail; the FMU logs why at each.
    assert r.stderr.count("fmi3DoStep returned fmi3Error") == 7, r.stderr
    assert "FMU log: [ERROR] fmi3DoStep: t >= fail_time, failing as asked" in r.stderr, r.stderr
    assert "no problems found" not in r.stdout


def test_shoal_check_gives_up_on_an_fmi3_step_that_never_returns(tmp_path):
    fmu = grid_fmu(tmp_path, hang_time=0.15)
    try:
        r = shoal("check", str(fmu), "--timeout", "2", check=False, timeout=60)
    except subprocess.TimeoutExpired:
        pytest.fail("shoal check hung on an FMU whose fmi3DoStep never returns")
    assert r.returncode == 1, (r.returncode, r.stdout, r.stderr)
    assert "fmi3DoStep (step 3 of 10, t = 0.2 s, h = 0.1 s) did not return within 2 s" in r.stderr, r.stderr


@pytest.mark.parametrize("size, said", [("1000000000000", "3000000000000 values"),
                                        ("18446744073709551615", "more than 2^64 values"),
                                        ("100000000", "300000000 values")])
def test_array_sizes_are_bounded_before_anything_is_allocated(tmp_path, size, said):
    """Issue 21 F20: agent.y's first <Dimension start> raised. 1e12 made check abort allocating
    24 TB, 2^64-1 made a product wrap around, 1e8 grew simulate to gigabytes before it aborted.
    Both refuse the FMU now, naming the variable, the attribute, its value and the bound, within
    1 GiB of address space."""
    xml = (FIXTURES / "c-fmu3" / "modelDescription.xml").read_text()
    head = '<Float64 name="agent.y" valueReference="2" causality="output" variability="continuous">'
    xml, n = re.subn(rf'({re.escape(head)}\s*<Dimension start=)"2"', rf'\g<1>"{size}"', xml)
    assert n == 1
    fmu = cfmu3_module().build(tmp_path, xml=xml)
    want = (f'agent.y: <Dimension start="{size}"> <Dimension start="3">: {said}; '
            "shoal reads at most 16777216 of one FMU")
    r = shoal("check", str(fmu), check=False, timeout=120, mem=1 << 30)
    assert r.returncode == 1, (r.returncode, r.stderr[-2000:])
    assert f"{fmu}: modelDescription.xml: {want}" in r.stderr, r.stderr
    system = tmp_path / "grid.toml"
    system.write_text(f'name = "g"\n[experiment]\nstop = 0.2\nstep = 0.1\n'
                      f'[[component]]\nname = "g"\nfmu = "{fmu}"\n')
    r = shoal("simulate", str(system), "--out", str(tmp_path / "run"), "--quiet", check=False,
              timeout=120, mem=1 << 30)
    assert r.returncode == 2, (r.returncode, r.stderr[-2000:])
    assert f"{fmu}: modelDescription.xml (FMI 3.0): {want}" in r.stderr, r.stderr


def test_annotations_with_element_content_are_read(tmp_path):
    """Issue 21 F29: FMI 3.0 <Annotation> is mixed content, any elements a tool defines
    (fmi3Annotation.xsd). rust-fmi's reader refused the file at the first such element; check
    and simulate now run it (rust-fmi reads a copy without them), as fmpy does, and the run is
    the plain grid.fmu's."""
    tool = ('<Annotations><Annotation type="com.example.tool">text <Tool version="1.2">'
            '<Setting name="x" value="1"/>more</Tool> after</Annotation></Annotations>')
    xml = (FIXTURES / "c-fmu3" / "modelDescription.xml").read_text()
    edits = [("</ModelStructure>", "</ModelStructure>\n  " + tool),
             ('start="0"/>\n    <Float64 name="agent.x0"',
              f'start="0">{tool}</Float64>\n    <Float64 name="agent.x0"'),
             ('<Float64 name="agent.y" valueReference="2" causality="output" variability="continuous">',
              '<Float64 name="agent.y" valueReference="2" causality="output" variability="continuous">'
              + tool)]
    for old, new in edits:
        assert xml.count(old) == 1, old
        xml = xml.replace(old, new)
    runs = {}
    for name, text in (("plain", None), ("annotated", xml)):
        fmu = cfmu3_module().build(tmp_path / name, xml=text)
        fmpy_steps = simulate_fmu(str(fmu), stop_time=0.5, output_interval=0.1, output=["steps"])
        assert list(fmpy_steps["steps"]) == [0, 1, 2, 3, 4, 5], name
        r = shoal("check", str(fmu), check=False)
        assert r.returncode == 0 and "no problems found" in r.stdout, (name, r.stdout, r.stderr)
        system = tmp_path / f"{name}.toml"
        system.write_text(f'name = "g"\nrecord = ["g.agent.y[2,3]", "g.steps"]\n'
                          f'[experiment]\nstop = 0.5\nstep = 0.1\n'
                          f'[[component]]\nname = "g"\nfmu = "{fmu}"\nparams = {{ gain = 2.0 }}\n')
        out = tmp_path / f"run-{name}"
        r = shoal("simulate", str(system), "--out", str(out), "--quiet", "--no-plots", check=False)
        assert r.returncode == 0, (name, r.stderr)
        runs[name] = (out / "results.csv").read_text()
    assert runs["annotated"] == runs["plain"] and runs["plain"].count("\n") == 7, runs


def test_export_refuses_an_unknown_standard(tmp_path):
    r = shoal("export", "--out", str(tmp_path), "--fmi", "4", check=False)
    assert r.returncode != 0
    assert "--fmi" in r.stderr and "4" in r.stderr and "must be 2 or 3" in r.stderr


class Run:
    """One FMU through fmpy in either standard, addressed by the FMI 3.0 variable names (whose
    value references are the FMI 2.0 references of their first elements)."""

    def __init__(self, fmu: pathlib.Path, tmp: pathlib.Path, t0: float = 0.0):
        md = read_model_description(str(fmu))
        self.fmi3 = md.fmiVersion.startswith("3")
        self.vars = {v.name: v for v in md.modelVariables}
        self.layout = {}
        if self.fmi3:
            for v in md.modelVariables:
                self.layout[v.name] = (v.valueReference, math.prod(d.start for d in v.dimensions), v.type)
        unzipped = extract(str(fmu), unzipdir=str(tmp))
        cls = FMU3Slave if self.fmi3 else FMU2Slave
        self.slave = cls(guid=md.guid, unzipDirectory=unzipped,
                         modelIdentifier=md.coSimulation.modelIdentifier, instanceName="run")
        self.slave.instantiate()
        if self.fmi3:
            self.slave.enterInitializationMode(startTime=t0)
        else:
            self.slave.setupExperiment(startTime=t0)
            self.slave.enterInitializationMode()
        self.t = t0

    def initialized(self):
        self.slave.exitInitializationMode()

    def set(self, layout, name, values):
        vr, n, kind = layout[name]
        assert len(values) == n, name
        if self.fmi3:
            {"Float64": self.slave.setFloat64, "Int32": self.slave.setInt32,
             "Enumeration": self.slave.setInt64, "Boolean": self.slave.setBoolean}[kind]([vr], values)
        else:
            vrs = list(range(vr, vr + n))
            {"Float64": self.slave.setReal, "Int32": self.slave.setInteger,
             "Enumeration": self.slave.setInteger, "Boolean": self.slave.setBoolean}[kind](vrs, values)

    def get(self, layout, name):
        vr, n, kind = layout[name]
        if self.fmi3:
            get = {"Float64": self.slave.getFloat64, "Int32": self.slave.getInt32,
                   "Enumeration": self.slave.getInt64, "Boolean": self.slave.getBoolean}[kind]
            return list(get([vr], nValues=n))
        vrs = list(range(vr, vr + n))
        get = {"Float64": self.slave.getReal, "Int32": self.slave.getInteger,
               "Enumeration": self.slave.getInteger, "Boolean": self.slave.getBoolean}[kind]
        return list(get(vrs))

    def step(self, h):
        self.slave.doStep(self.t, h)
        self.t += h

    def close(self):
        self.slave.terminate()
        self.slave.freeInstance()


def bits(values):
    """Exact comparison, -0.0 and NaN payloads included."""
    return [float(v).hex() if isinstance(v, float) else v for v in values]


def both(pair, agents, dim, name, tmp_path):
    two, three = pair(agents, dim)
    r3 = Run(three / f"{name}.fmu", tmp_path / "3")
    r2 = Run(two / f"{name}.fmu", tmp_path / "2")
    return r2, r3, r3.layout


@pytest.mark.parametrize("agents,dim", [(20, 3), (300, 2)])
def test_field_values_and_gradient_are_the_fmi2_ones(pair, agents, dim, tmp_path):
    r2, r3, layout = both(pair, agents, dim, "field", tmp_path)
    # The Gaussian kind (an Enumeration: fmi3SetInt64 against fmi2SetInteger) at points spread
    # over the area.
    points = [[(i * 0.37) % 20 - 3, (i * 1.91) % 25, (i * 0.13) % 4] for i in range(agents)]
    flat = [c for p in points for c in p]
    for r in (r2, r3):
        r.set(layout, "kind", [2])
        r.set(layout, "agent.x", flat)
        r.initialized()
    for _ in range(3):
        for quantity in ("agent.F", "agent.grad", "agent.hess"):
            a, b = r2.get(layout, quantity), r3.get(layout, quantity)
            assert bits(a) == bits(b), quantity
            assert all(math.isfinite(v) for v in b)
        flat = [c + 0.25 for c in flat]
        for r in (r2, r3):
            r.set(layout, "agent.x", flat)
            r.step(0.1)
    # Not a trivially equal field: the F values differ between the points.
    assert len(set(r3.get(layout, "agent.F"))) > agents // 2
    for r in (r2, r3):
        r.close()


@pytest.mark.parametrize("agents,dim", [(20, 3), (300, 2)])
def test_flock_references_are_the_fmi2_ones(pair, agents, dim, tmp_path):
    r2, r3, layout = both(pair, agents, dim, "flock", tmp_path)
    for r in (r2, r3):
        r.initialized()
    h = 0.1
    for k in range(5):
        # As a master would: the agents' states and the field's samples in, references out.
        x = [((i * 2.3) % 15) + 0.1 * k if c == 0 else ((i * 1.7) % 12 if c == 1 else 0.5 * (c == 2))
             for i in range(agents) for c in range(3)]
        v = [0.05 * ((i + c) % 3) for i in range(agents) for c in range(3)]
        grad = [0.1 * math.sin(i + c) for i in range(agents) for c in range(3)]
        hess = [0.01 * (c + 1) for i in range(agents) for c in range(6)]
        F = [-math.cos(0.1 * i) for i in range(agents)]
        for r in (r2, r3):
            for name, values in [("agent.x", x), ("agent.v", v), ("agent.grad", grad),
                                 ("agent.hess", hess), ("agent.F", F)]:
                r.set(layout, name, values)
            r.step(h)
        for quantity in ("agent.q_ref", "agent.p_ref", "lambda2", "links", "energy", "min_distance"):
            assert bits(r2.get(layout, quantity)) == bits(r3.get(layout, quantity)), (k, quantity)
    q = r3.get(layout, "agent.q_ref")
    assert len(set(q)) > agents  # the references moved, and not all alike
    for r in (r2, r3):
        r.close()


def test_auv_position_after_a_few_seconds_is_the_fmi2_one(pair, tmp_path):
    r2, r3, layout = both(pair, 1, 3, "auv", tmp_path)
    for r in (r2, r3):
        r.initialized()
    h = 0.05
    for k in range(int(3.0 / h)):
        for r in (r2, r3):
            r.set(layout, "q_ref", [1.0, 0.5, 0.3])
            r.set(layout, "p_ref", [0.2, 0.0, 0.0])
            r.step(h)
    for quantity in ("x", "v", "euler", "nu", "track_error"):
        assert bits(r2.get(layout, quantity)) == bits(r3.get(layout, quantity)), quantity
    x = r3.get(layout, "x")
    assert any(abs(c) > 1e-3 for c in x)  # it moved towards the reference
    for r in (r2, r3):
        r.close()


def test_shoal_check_reports_a_status_that_is_no_fmi3_status(tmp_path):
    """grid.fmu whose fmi3DoStep returns 7 (no fmi3Status): rust-fmi panics on it after the call
    returned; the check reports the panic with the call under way instead of dying."""
    fmu = grid_fmu(tmp_path)
    cc = shutil.which("cc") or shutil.which("gcc")
    objcopy = shutil.which("objcopy")
    if cc is None or objcopy is None:
        pytest.fail("cc and objcopy (Debian gcc, binutils: `make deps`) are needed")
    here, inc = FIXTURES / "c-fmu3", str(cfmu3_module().fmi_headers())
    obj = tmp_path / "grid.o"
    subprocess.run([cc, "-O2", "-fPIC", "-c", "-I", inc, "-o", str(obj), str(here / "grid.c")],
                   check=True)
    subprocess.run([objcopy, "--redefine-sym", "fmi3DoStep=grid_do_step", str(obj)], check=True)
    odd = tmp_path / "odd.c"
    odd.write_text('#include "fmi3Functions.h"\n'
                   "fmi3Status fmi3DoStep(fmi3Instance i, fmi3Float64 t, fmi3Float64 h, fmi3Boolean n,\n"
                   "    fmi3Boolean *e, fmi3Boolean *s, fmi3Boolean *r, fmi3Float64 *l) {\n"
                   "    (void)i; (void)t; (void)h; (void)n; *e = *s = *r = fmi3False; *l = t;\n"
                   "    return (fmi3Status)7;\n}\n")
    so = tmp_path / "grid.so"
    subprocess.run([cc, "-O2", "-shared", "-fPIC", "-I", inc, "-o", str(so), str(obj), str(odd),
                    str(here / "refused.c")], check=True)
    bad = tmp_path / "odd.fmu"
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(bad, "w") as zout:
        for item in zin.infolist():
            data = so.read_bytes() if item.filename.endswith("grid.so") else zin.read(item)
            zout.writestr(item, data)
    r = shoal("check", str(bad), check=False)
    assert r.returncode == 1, (r.returncode, r.stdout, r.stderr)
    assert "the importer failed during fmi3DoStep (step 1 of 10, t = 0 s, h = 0.1 s)" in r.stderr, r.stderr


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("coupling", [1, 2])
def test_flock_fmu_parts_two_coincident_vehicles_in_both_standards(pair, dim, coupling, tmp_path):
    """Issue 20 item 1 through the FMUs: two agents started at one point under perfect tracking
    (x = q_ref, v = p_ref fed back, a flat field), in either coupling, 2D and 3D, FMI 2.0 and
    3.0: with flock.fmu's default d_safe (1 m) they part beyond it, bit for bit alike in both
    standards; with d_safe = 0 (the paper's filter) the lattice cannot part them."""
    apart = {}
    for d_safe in (None, 0.0):
        r2, r3, layout = both(pair, 2, dim, "flock", tmp_path / f"{d_safe}")
        for r in (r2, r3):
            r.set(layout, "coupling", [coupling])
            r.set(layout, "agent.q0", [1.0, 2.0, 0.0] * 2)
            if d_safe is not None:
                r.set(layout, "d_safe", [d_safe])
            r.initialized()
        for _ in range(300):
            for r in (r2, r3):
                q, p = r.get(layout, "agent.q_ref"), r.get(layout, "agent.p_ref")
                r.set(layout, "agent.x", q)
                r.set(layout, "agent.v", p)
                r.set(layout, "agent.grad", [0.0] * 6)
                r.set(layout, "agent.hess", [0.0] * 12)
                r.step(0.1)
        q2, q3 = r2.get(layout, "agent.q_ref"), r3.get(layout, "agent.q_ref")
        assert bits(q2) == bits(q3)
        apart[d_safe] = math.dist(q3[:3], q3[3:])
        for r in (r2, r3):
            r.close()
    assert apart[None] > 1.0 and apart[0.0] < 1e-9, apart
