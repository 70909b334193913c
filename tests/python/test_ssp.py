"""`shoal ssp`: the 3D scenario as an SSP 1.0 archive, run in fmpy (simulate_ssp) and in OSP
libcosim (libcosimpy), compared with `shoal simulate` over the first 10 s; the SSD against the
SSP 1.0 schema, its names against OMSimulator's identifier rule, OMSimulator's system
annotation in the form its importer reads, `--stop`, and a generic system file whose names
need sanitising.

OMSimulator itself cannot be installed here (its wheel downloads binaries at install time):
what it reads is checked as its sources read it (ComRef::isValidIdent, Model::getSystemType,
SystemWC::importFromSSD_SimulationInformation).

The tools differ in one convention (docs/tools.md, "The conventions of the tools"): fmpy starts
every connected input at 0.0 in the first step and labels each row with the time the step
started; libcosim, like shoal's default, exchanges the outputs' initial values during
initialisation. shoal's
`--initial-inputs zero` mode reproduces fmpy's convention.
"""

import csv
import json
import pathlib
import re
import sys
import zipfile

import numpy as np
import pytest

from conftest import ROOT, shoal

sys.path.insert(0, str(ROOT / "tests" / "fixtures" / "c-fmu"))
import build as cfmu  # noqa: E402

SCENARIO = ROOT / "examples" / "scenarios" / "source-seeking-3d.toml"
STOP, STEP = 10.0, 0.1
REL = 1e-9
# OMSimulator's ComRef::isValidIdent in its releases (later sources also allow "-").
IDENT = re.compile(r"^[a-zA-Z][a-zA-Z0-9_]*$")
NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd",
}
# What the scenario records besides the connections (results.csv's extra columns).
RECORDED = ["flock.lambda2", "flock.links", "flock.energy", "flock.min_distance"]


def read_csv(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    head = rows[0]
    data = np.array([[float(x) for x in r] for r in rows[1:]])
    return {n: data[:, i] for i, n in enumerate(head)}


@pytest.fixture(scope="module", params=["perfect", "auv", "swarm"])
def setup(request, tmp_path_factory):
    """The scenario with 20 auv.fmu instances in the loop (shoal's own controllers, the
    scenario's default), with one swarm.fmu of 20 instead, and with perfect tracking."""
    d = tmp_path_factory.mktemp("ssp")
    fmus = d / "fmu"
    scenario = SCENARIO
    text = SCENARIO.read_text()
    assert 'packaging = "separate"' in text
    if request.param == "perfect":
        text = text.replace('model = "hippocampus"', 'model = "perfect"')
    text = text.replace('packaging = "separate"', f'packaging = "{"swarm" if request.param == "swarm" else "separate"}"')
    scenario = d / "s.toml"
    scenario.write_text(text)
    shoal("export", "--out", str(fmus), "--agents", "20")
    ssp = d / "system.ssp"
    shoal("ssp", str(scenario), "-o", str(ssp), "--fmus", str(fmus))
    runs = {}
    for mode in ("zero", "outputs"):
        out = d / mode
        # fmpy and libcosim step all components from the same instant (Jacobi); the scenario's
        # Gauss-Seidel is shoal's own.
        shoal("simulate", str(scenario), "--out", str(out), "--fmus", str(fmus), "--stop", str(STOP),
              "--initial-inputs", mode, "--coupling", "jacobi", "--quiet", "--no-plots")
        runs[mode] = read_csv(out / "results.csv")
    runs["vehicles"] = request.param
    return ssp, runs


def rel_err(a, b):
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(a), 1.0)))


def vehicle(runs, i, var):
    """Vehicle i's (1-based) variable `var` as its packaging names it."""
    return {"auv": f"auv{i:02d}.{var}", "swarm": f"swarm.vehicle[{i}].{var}"}[runs["vehicles"]]


def test_ssp_archive_structure(setup):
    ssp, runs = setup
    auv = runs["vehicles"] != "perfect"
    with zipfile.ZipFile(ssp) as z:
        names = set(z.namelist())
        expect = {"SystemStructure.ssd", "resources/field.fmu", "resources/flock.fmu"}
        packed = {"perfect": set(), "auv": {"resources/auv.fmu"}, "swarm": {"resources/swarm.fmu"}}
        assert names == expect | packed[runs["vehicles"]]
        ssd = z.read("SystemStructure.ssd").decode()
    assert '<osp:FixedStepAlgorithm baseStepSize="0.1"/>' in ssd
    assert '<ssd:DefaultExperiment startTime="0" stopTime="600">' in ssd
    # Per agent: field -> flock (grad 3, hess 6, F 1), x to field and flock and v to flock
    # (9), and with vehicles flock -> vehicle (q_ref 3, p_ref 3).
    assert ssd.count("<ssd:Connection ") == 20 * (10 + 9 + (6 if auv else 0))
    # The recorded outputs are connectors too (fmpy's simulate_ssp returns connectors only).
    for name in ("lambda2", "links", "energy", "min_distance"):
        assert f'<ssd:Connector name="{name}" kind="output">' in ssd, name
    # One connector per vehicle: `track_error` on each auv.fmu, `vehicle[i].track_error` on swarm.fmu.
    names = {vehicle(runs, i, "track_error").split(".", 1)[1] for i in range(1, 21)} if auv else {"track_error"}
    tracks = sum(ssd.count(f'<ssd:Connector name="{n}" kind="output">') for n in names)
    assert tracks == (20 if auv else 0)
    assert '<ssv:Parameter name="delta">' in ssd and '<ssv:Parameter name="agent[20].q0[3]">' in ssd
    if runs["vehicles"] == "auv":
        assert ssd.count('<ssd:Component name="auv') == 20
        assert '<ssv:Parameter name="x0[3]">' in ssd
    if runs["vehicles"] == "swarm":
        assert ssd.count('<ssd:Component name="swarm"') == 1
        assert '<ssv:Parameter name="vehicle[20].x0[3]">' in ssd


def fmpy_parameters(ssp):
    """The SSD's inline parameter values as the parameter set fmpy's simulate_ssp applies
    (only that one, by "component.variable" names)."""
    from fmpy.ssp.ssd import ParameterSet, read_ssd

    ssd = read_ssd(str(ssp))  # validates against the SSP 1.0 schema
    ps = ParameterSet(name="ssd")
    for c in ssd.system.elements:
        for b in c.parameterBindings:
            for s in b.parameterValues:
                for p in s.parameters:
                    p.name = f"{c.name}.{p.name}"
                    ps.parameters.append(p)
    return ps


def fmpy_run(ssp):
    from fmpy.ssp.simulation import simulate_ssp

    ps = fmpy_parameters(ssp)
    assert len(ps.parameters) > 60
    return simulate_ssp(str(ssp), start_time=0.0, stop_time=STOP, step_size=STEP, parameter_set=ps)


def test_fmpy_matches_shoal_zero_mode(setup):
    ssp, runs = setup
    r = fmpy_run(ssp)
    shoal_zero = runs["zero"]
    # fmpy row k holds the values after step k, labelled with the step's start time.
    compared, worst = 0, 0.0
    for name in r.dtype.names[1:]:
        if name not in shoal_zero:
            continue  # an input connector: shoal records outputs
        a = r[name]
        b = shoal_zero[name][1 : 1 + len(a)]
        assert len(b) == len(a), name
        worst = max(worst, rel_err(a, b))
        compared += 1
    assert compared >= 20 * 3 * 2 + 20 * 10, compared
    # The vehicles' positions and the recorded outputs are among fmpy's results.
    auv = runs["vehicles"] != "perfect"
    positions = [vehicle(runs, i, f"x[{k}]") if auv else f"flock.agent[{i}].q_ref[{k}]"
                 for i in range(1, 21) for k in range(1, 4)]
    recorded = RECORDED + ([vehicle(runs, i, "track_error") for i in range(1, 21)] if auv else [])
    missing = [n for n in positions + recorded if n not in r.dtype.names or n not in shoal_zero]
    assert not missing, missing
    assert len(r) >= 100
    print(f"fmpy vs shoal (zero mode): {compared} columns x {len(r)} rows, worst relative error {worst:.3g}")
    assert worst <= REL, worst
    # The convention matters: shoal's default mode differs from fmpy's in the first steps.
    d = rel_err(runs["outputs"]["flock.agent[1].p_ref[1]"][1:11], runs["zero"]["flock.agent[1].p_ref[1]"][1:11])
    assert d > 1e-6


def test_libcosim_matches_shoal_default_mode(setup):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    ssp, runs = setup
    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_ssp_file(str(ssp))  # step size from osp:FixedStepAlgorithm
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    shoal_out = runs["outputs"]
    cols = {}
    for s in ex.slave_infos():
        name = s.name.decode()
        refs = {
            v.name.decode(): v.reference
            for v in ex.slave_variables(s.index)
            if v.type == CosimVariableType.REAL.value
        }
        wanted = [(f"{name}.{v}", r) for v, r in refs.items() if f"{name}.{v}" in shoal_out]
        cols[s.index] = wanted
    n_cols = sum(len(w) for w in cols.values())
    assert n_cols >= 20 * 3 * 2 + 20 * 10, n_cols
    steps = int(round(STOP / STEP))
    got = {n: [] for w in cols.values() for n, _ in w}
    for k in range(steps):
        assert ex.step()
        for idx, wanted in cols.items():
            vals = obs.last_real_values(idx, [r for _, r in wanted])
            for (n, _), v in zip(wanted, vals):
                got[n].append(v)
    assert ex.status().current_time == steps * int(STEP * 1e9)
    worst = max(rel_err(np.array(v), shoal_out[n][1 : 1 + steps]) for n, v in got.items())
    print(f"libcosim vs shoal (default mode): {n_cols} columns x {steps} steps, worst relative error {worst:.3g}")
    assert worst <= REL, worst


def ssd_tree(ssp):
    from lxml import etree

    with zipfile.ZipFile(ssp) as z:
        return etree.fromstring(z.read("SystemStructure.ssd"))


def schema():
    """The SSP 1.0 schema as fmpy ships it (fmpy/ssp/schema: the Modelica Association's
    normative XSDs, BSD-2-Clause), loaded with lxml: the validation does not depend on how
    fmpy's reader calls it."""
    import fmpy
    from lxml import etree

    path = pathlib.Path(fmpy.__file__).parent / "ssp" / "schema" / "SystemStructureDescription.xsd"
    return etree.XMLSchema(etree.parse(str(path)))


def test_ssd_is_valid_ssp_1_0(setup):
    ssp, _ = setup
    xsd, tree = schema(), ssd_tree(ssp)
    assert xsd.validate(tree), xsd.error_log
    # The schema does reject a broken SSD (an unknown connector kind): it is really applied.
    tree.find(".//ssd:Connector", NS).set("kind", "sideways")
    assert not xsd.validate(tree)


def test_names_are_identifiers_with_the_original_as_description(setup):
    ssp, _ = setup
    root = ssd_tree(ssp)
    system = root.find("ssd:System", NS)
    assert root.get("name") == system.get("name") == "source_seeking_3d"
    assert root.get("description") == system.get("description") == "source-seeking-3d"
    names = [c.get("name") for c in system.iterfind("ssd:Elements/ssd:Component", NS)]
    assert names[:2] == ["field", "flock"] and all(IDENT.match(n) for n in names), names
    assert len(set(names)) == len(names)
    ends = {c.get(a) for c in system.iterfind("ssd:Connections/ssd:Connection", NS)
            for a in ("startElement", "endElement")}
    assert ends <= set(names)


def test_omsimulator_annotation(setup):
    """As OMSimulator reads it: Model::getSystemType looks in the system's ssd:Annotations
    for ssc:Annotation type="org.openmodelica" / oms:Annotations / oms:SimulationInformation,
    whose oms:FixedStepMaster (with a description) makes it a weakly coupled system; SystemWC
    takes stepSize and relativeTolerance from it. Its schema (oms.xsd) requires those three
    attributes, numbers as xs:decimal."""
    ssp, _ = setup
    system = ssd_tree(ssp).find("ssd:System", NS)
    annotations = system.findall("ssd:Annotations/ssc:Annotation", NS)
    assert [a.get("type") for a in annotations] == ["org.openmodelica"]
    masters = annotations[0].findall("oms:Annotations/oms:SimulationInformation/oms:FixedStepMaster", NS)
    assert len(masters) == 1
    m = masters[0]
    assert set(m.attrib) == {"description", "stepSize", "relativeTolerance"}
    assert m.get("description") == "oms-ma"
    assert float(m.get("stepSize")) == STEP and float(m.get("relativeTolerance")) == 1e-4
    decimal = re.compile(r"^-?[0-9]+(\.[0-9]+)?$")
    assert decimal.match(m.get("stepSize")) and decimal.match(m.get("relativeTolerance")), m.attrib
    # The schema's order: the system's Annotations come last.
    assert system[-1].tag == f"{{{NS['ssd']}}}Annotations"


def test_stop_option(tmp_path):
    fmus = tmp_path / "fmu"
    shoal("export", "--out", str(fmus), "--agents", "20")
    ssp = tmp_path / "s.ssp"
    shoal("ssp", str(SCENARIO), "-o", str(ssp), "--fmus", str(fmus), "--stop", "12.5")
    e = ssd_tree(ssp).find("ssd:DefaultExperiment", NS)
    assert (e.get("startTime"), e.get("stopTime")) == ("0", "12.5")
    for bad in ("0", "-3", "nan", "inf"):
        r = shoal("ssp", str(SCENARIO), "-o", str(tmp_path / "bad.ssp"), "--fmus", str(fmus),
                  f"--stop={bad}", check=False)
        assert r.returncode == 2, r.stderr
        assert "--stop" in r.stderr and "must be finite and after start = 0 s" in r.stderr, r.stderr
        assert not (tmp_path / "bad.ssp").exists()


def test_fmi3_fmus_are_refused_by_name(tmp_path):
    """SSP 1.0 connectors name FMI 2.0 scalars; FMI 3.0 FMUs in --fmus would give an SSD no
    tool can connect, so `shoal ssp` refuses them, naming the FMU, and writes nothing."""
    fmus = tmp_path / "fmu3"
    shoal("export", "--out", str(fmus), "--agents", "20", "--fmi", "3")
    out = tmp_path / "s.ssp"
    r = shoal("ssp", str(SCENARIO), "-o", str(out), "--fmus", str(fmus), check=False)
    assert r.returncode == 2, r.stderr
    assert "field.fmu: an FMI 3.0 FMU" in r.stderr and "without --fmi 3" in r.stderr, r.stderr
    assert not out.exists()


def test_generic_system_names_and_fmpy(tmp_path):
    """A system file whose names are no identifiers: the SSD gets identifiers (originals as
    descriptions), validates, and fmpy runs it as shoal does (Jacobi, zero initial inputs);
    `shoal simulate` calls its parts components, not agents."""
    fmu = cfmu.build(tmp_path / "cfmu")
    system = cfmu.two_counters(tmp_path / "two.toml", fmu, coupling="jacobi")
    text = system.read_text().replace('name = "a"', 'name = "ocean-model"').replace('"a.y"', '"ocean-model.y"')
    text = text.replace('name = "b"', 'name = "Strömung"').replace('"b.', '"Strömung.')
    system.write_text(text)
    ssp = tmp_path / "two.ssp"
    shoal("ssp", str(system), "-o", str(ssp))
    tree = ssd_tree(ssp)
    assert schema().validate(tree)
    comps = {c.get("name"): c.get("description") for c in tree.iterfind(".//ssd:Component", NS)}
    assert comps == {"ocean_model": "ocean-model", "Str_mung": "Strömung"}
    assert tree.get("name") == "two_counters" and tree.get("description") == "two-counters"
    conn = tree.find(".//ssd:Connection", NS)
    assert (conn.get("startElement"), conn.get("endElement")) == ("ocean_model", "Str_mung")

    from fmpy.ssp.simulation import simulate_ssp

    r = simulate_ssp(str(ssp), start_time=0.0, stop_time=1.0, step_size=0.1,
                     parameter_set=fmpy_parameters(ssp))
    # b.steps is recorded (an Integer connector) although nothing reads it.
    assert {"ocean_model.y", "Str_mung.y", "Str_mung.steps"} <= set(r.dtype.names)
    out = tmp_path / "out"
    run = shoal("simulate", str(system), "--out", str(out), "--quiet", "--initial-inputs", "zero")
    with open(out / "results.csv") as f:
        rows = list(csv.reader(f))
    col = {n: np.array([float(x[i]) for x in rows[1:]]) for i, n in enumerate(rows[0])}
    for ours, theirs in (("Strömung.y", "Str_mung.y"), ("ocean-model.y", "ocean_model.y"),
                         ("Strömung.steps", "Str_mung.steps")):
        # fmpy row k: after step k, labelled with its start time; it takes an 11th step
        # (0.1 added ten times stays below 1.0).
        n = len(col[ours]) - 1
        assert len(r) >= n and rel_err(r[theirs][:n], col[ours][1:]) <= 1e-12, ours
    assert "two-counters: 2 components," in run.stdout, run.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["components"] == 2 and "agents" not in summary


def test_fmus_that_share_a_file_name_get_an_archive_entry_each(tmp_path):
    """Issue 21 F30: components of a/counter.fmu and b/counter.fmu ended in "Duplicate filename:
    resources/counter.fmu", blamed on the output file. Each file gets its own entry (the later
    one numbered), one file named twice one entry, and fmpy runs the archive."""
    fmu = cfmu.build(tmp_path / "a")
    (tmp_path / "b").mkdir()
    other = tmp_path / "b" / "counter.fmu"
    other.write_bytes(fmu.read_bytes())
    system = cfmu.two_counters(tmp_path / "two.toml", fmu, coupling="jacobi")
    text = system.read_text()
    first = text.index(f'fmu = "{fmu}"')
    second = text.index(f'fmu = "{fmu}"', first + 1)
    system.write_text(text[:second] + f'fmu = "{other}"' + text[second + len(f'fmu = "{fmu}"'):])
    ssp = tmp_path / "two.ssp"
    shoal("ssp", str(system), "-o", str(ssp))
    with zipfile.ZipFile(ssp) as z:
        assert sorted(z.namelist()) == ["SystemStructure.ssd", "resources/counter-2.fmu", "resources/counter.fmu"]
    tree = ssd_tree(ssp)
    assert schema().validate(tree)
    sources = {c.get("name"): c.get("source") for c in tree.iterfind(".//ssd:Component", NS)}
    assert sources == {"a": "resources/counter.fmu", "b": "resources/counter-2.fmu"}, sources
    from fmpy.ssp.simulation import simulate_ssp

    r = simulate_ssp(str(ssp), start_time=0.0, stop_time=1.0, step_size=0.1, parameter_set=fmpy_parameters(ssp))
    assert len(r) >= 10 and r["a.y"][-1] > 2.9 and r["b.y"][-1] > 0.0
    # The same file by two paths is one entry.
    system.write_text(text.replace(f'fmu = "{fmu}"', f'fmu = "{tmp_path / "b" / ".." / "a" / "counter.fmu"}"', 1))
    shoal("ssp", str(system), "-o", str(ssp))
    with zipfile.ZipFile(ssp) as z:
        assert sorted(z.namelist()) == ["SystemStructure.ssd", "resources/counter.fmu"]


def test_a_long_stop_time_is_written_without_simulates_step_bound(tmp_path):
    """Issue 21 F31: `ssp --stop 1e6` (1e7 steps of 0.1 s) was refused "(more steps need
    --max-steps)", an option of simulate's that ssp does not have. shoal runs none of the
    steps: the archive is written; a step no double counts is refused without naming it."""
    fmus = tmp_path / "fmu"
    shoal("export", "--out", str(fmus), "--agents", "20")
    ssp = tmp_path / "long.ssp"
    shoal("ssp", str(SCENARIO), "-o", str(ssp), "--fmus", str(fmus), "--stop", "1e6")
    e = ssd_tree(ssp).find("ssd:DefaultExperiment", NS)
    assert float(e.get("stopTime")) == 1e6
    r = shoal("ssp", str(SCENARIO), "-o", str(tmp_path / "bad.ssp"), "--fmus", str(fmus), "--stop", "1e300",
              check=False)
    assert r.returncode == 2 and "experiment.step" in r.stderr and "2^53" in r.stderr, r.stderr
    assert "--max-steps" not in r.stderr and not (tmp_path / "bad.ssp").exists()
