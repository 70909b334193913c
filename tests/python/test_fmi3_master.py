"""shoal's master on FMI 3.0 Co-Simulation FMUs (issue 13 item 1, the importer side).

grid.fmu (tests/fixtures/c-fmu3) is a hand-written C FMU with array variables, independent of
shoal's runtime: its arrays must appear to the master as the FMI 2.0 scalars, travel whole per
fmi3Get/Set call, mix with FMI 2.0 FMUs (counter.fmu) in one system, and agree with fmpy and
with the closed form. Its error paths: no Co-Simulation interface, no binary.
"""

import csv
import json
import os
import signal
import subprocess
import time
import pathlib
import zipfile

import numpy as np
import pytest

from conftest import ROOT, fixture_module, fmu_binaries, shoal, shoal_binary


cfmu = fixture_module("cfmu2_build", "c-fmu")
cfmu3 = fixture_module("cfmu3_build", "c-fmu3")

H = 0.1


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> pathlib.Path:
    d = tmp_path_factory.mktemp("fmi3")
    cfmu.build(d)
    cfmu3.build(d)
    return d


def read(path: pathlib.Path) -> dict[str, list[float]]:
    with open(path) as f:
        rows = list(csv.reader(f))
    return {name: [float(r[i]) for r in rows[1:]] for i, name in enumerate(rows[0])}


def mixed_system(d: pathlib.Path, fmus: pathlib.Path, name: str = "mixed", g_params: str = "",
                 grid: pathlib.Path | None = None, stop: float = 1.0) -> pathlib.Path:
    """a (FMI 2.0 counter): y = 1 + 2 t. g (FMI 3.0 grid): agent.u[1,2] = a.y, gain 1,
    rate = (1, 2, 5), sign minus. c (FMI 2.0 counter): c.u = g.agent[2].y[3]."""
    p = d / f"{name}.toml"
    p.write_text(f"""
name = "{name}"
record = ["g.agent[1].y[1]", "g.agent[1].y[2]", "g.agent.y[2,3]", "g.steps", "c.y"]

[experiment]
stop = {stop}
step = {H}

[[component]]
name = "a"
fmu = "{fmus / 'counter.fmu'}"
params = {{ rate = 2.0, x0 = 1.0 }}

[[component]]
name = "g"
fmu = "{grid or fmus / 'grid.fmu'}"
params = {{ gain = 1.0, "rate[3]" = 5.0, "agent[2].x0[1]" = 7.0, sign = "minus" {g_params} }}

[[component]]
name = "c"
fmu = "{fmus / 'counter.fmu'}"
params = {{ rate = 0.0, gain = 1.0 }}

[[connection]]
from = "a.y"
to = "g.agent[1].u[2]"

[[connection]]
from = "g.agent[2].y[3]"
to = "c.u"
""")
    return p


def test_fmpy_validates_and_runs_the_fixture(fmus):
    from fmpy import simulate_fmu
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(fmus / "grid.fmu")) == []
    r = simulate_fmu(str(fmus / "grid.fmu"), stop_time=1.0, output_interval=H, output=["agent.y"])
    assert r["agent.y"].shape == (11, 2, 3)


def test_arrays_mixed_with_fmi2_match_the_closed_form(tmp_path, fmus):
    out = tmp_path / "out"
    shoal("simulate", str(mixed_system(tmp_path, fmus)), "--out", str(out), "--quiet")
    r = read(out / "results.csv")
    # Columns are named as the system file first names them: g.agent.y[2,3] (recorded) is
    # the connection source g.agent[2].y[3], one column.
    assert list(r) == ["time", "a.y", "g.agent[1].y[1]", "g.agent[1].y[2]", "g.agent[2].y[3]",
                       "g.steps", "c.y"]
    n = len(r["time"])
    assert n == 11
    # Jacobi: g integrates a.y at the start of each step, c integrates g.agent[2].y[3] likewise.
    x12, x23, yc = [0.0], [0.0], [0.0]
    for k in range(10):
        x12.append(x12[-1] + H * (2.0 + (1.0 + 2.0 * k * H)))  # rate[2] + gain * a.y
        x23.append(x23[-1] + H * 5.0)                         # rate[3] = 5, no input
        yc.append(yc[-1] + H * -x23[k])                       # sign minus
    for got, want in [(r["g.agent[1].y[2]"], [-x for x in x12]),
                      (r["g.agent[2].y[3]"], [-x for x in x23]), (r["c.y"], yc)]:
        assert max(abs(a - b) for a, b in zip(got, want)) < 1e-12, (got, want)
    # An unconnected element of the input array keeps its start (0): only rate[1] drives it.
    assert r["g.agent[1].y[1]"] == pytest.approx([-H * k for k in range(11)], abs=1e-12)
    assert r["g.steps"] == [float(k) for k in range(11)]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed"


def test_a_lone_fmi3_component_agrees_with_fmpy(tmp_path, fmus):
    from fmpy import simulate_fmu

    p = tmp_path / "lone.toml"
    p.write_text(f"""
name = "lone"
record = {json.dumps([f"g.agent[{i}].y[{k}]" for i in (1, 2) for k in (1, 2, 3)])}

[experiment]
stop = 1.0
step = {H}

[[component]]
name = "g"
fmu = "{fmus / 'grid.fmu'}"
params = {{ "rate[1]" = 0.25, "agent[2].x0[3]" = -1.5 }}
""")
    out = tmp_path / "out"
    shoal("simulate", str(p), "--out", str(out), "--quiet")
    r = read(out / "results.csv")
    x0 = np.zeros(6)
    x0[5] = -1.5
    f = simulate_fmu(str(fmus / "grid.fmu"), stop_time=1.0, step_size=H, output_interval=H,
                     output=["agent.y"], start_values={"rate": [0.25, 2.0, 3.0], "agent.x0": x0})
    y = f["agent.y"].reshape(len(f), 6)
    for j, (i, k) in enumerate((i, k) for i in (1, 2) for k in (1, 2, 3)):
        # To rounding: fmpy and shoal make the step sizes from the times differently.
        assert r[f"g.agent[{i}].y[{k}]"] == pytest.approx(list(y[:, j]), abs=1e-12, rel=0), (i, k)


def test_a_failing_fmi3_component_is_named_with_fmi3_function_and_its_log(tmp_path, fmus):
    out = tmp_path / "fail"
    p = mixed_system(tmp_path, fmus, g_params=", fail_time = 0.55")
    r = shoal("simulate", str(p), "--out", str(out), "--quiet", check=False)
    assert r.returncode == 1, r.stderr
    assert "g failed in fmi3DoStep at t = 0.6" in r.stderr, r.stderr
    # The FMU's own log line, filed under its instance although rust-fmi's FMI 3.0 logger
    # passes no instance.
    assert "fmi3DoStep: t >= fail_time, failing as asked" in r.stderr, r.stderr
    assert len(read(out / "results.csv")["time"]) == 7


def test_fmi3_variable_errors_name_the_variable(tmp_path, fmus):
    for bad, why in [('"agent[3].x0[1]" = 1.0', '"agent[3].x0[1]"'),
                     ('"rate[1]" = "x"', "rate[1]"),
                     ('sign = "sideways"', "not an item of Sign (items: plus=1, minus=-1)")]:
        p = mixed_system(tmp_path, fmus, g_params=", " + bad)
        p.write_text(p.read_text().replace(', sign = "minus" , sign', ", sign"))
        r = shoal("simulate", str(p), "--out", str(tmp_path / "o"), "--quiet", check=False)
        assert r.returncode == 2, r.stderr
        assert 'component "g"' in r.stderr and why in r.stderr, r.stderr


def test_a_hung_fmi3_component_is_given_up_on_naming_its_fmi3_call(tmp_path, fmus):
    """g never returns from the step from t = 2.1 s: the second Ctrl-C gives up, naming the
    FMI 3.0 function, with every completed row on disk."""
    p = mixed_system(tmp_path, fmus, g_params=", hang_time = 2.05", stop=5.0)
    out, err_path = tmp_path / "out", tmp_path / "stderr"
    env = {**os.environ, "SHOAL_FMU_BINARIES": str(fmu_binaries())}
    with open(err_path, "w") as err:
        proc = subprocess.Popen([str(shoal_binary()), "simulate", str(p), "--out", str(out), "--quiet"],
                                stdout=subprocess.DEVNULL, stderr=err, env=env)

    def wait_for(cond, seconds):
        deadline = time.time() + seconds
        while time.time() < deadline and not cond():
            time.sleep(0.005)
        return cond()

    def flushed_to_2s():
        try:
            return "\n2.0," in (out / "results.csv").read_text()
        except OSError:
            return False
    try:
        assert wait_for(flushed_to_2s, 30), "the rows up to t = 2 s never reached results.csv"
        proc.send_signal(signal.SIGINT)
        wait_for(lambda: "Ctrl-C again" in err_path.read_text(), 10)
        assert proc.poll() is None  # hung: the first Ctrl-C cannot stop it
        proc.send_signal(signal.SIGINT)
        rc = proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    err = err_path.read_text()
    assert rc == 1, err
    assert "no return from g in fmi3DoStep (from t = 2.1 s)" in err, err
    assert len(read(out / "results.csv")["time"]) == 22
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and "g in fmi3DoStep" in summary["failure"]


def repacked(fmus: pathlib.Path, d: pathlib.Path, xml=None, binary=True) -> pathlib.Path:
    return cfmu3.build(d, xml=xml, binary=binary)


def test_model_exchange_only_and_missing_binary_are_refused_naming_file_and_cause(tmp_path, fmus):
    xml = (ROOT / "tests" / "fixtures" / "c-fmu3" / "modelDescription.xml").read_text()
    me = xml.replace("<CoSimulation ", "<ModelExchange ").replace(
        ' canHandleVariableCommunicationStepSize="true" hasEventMode="false"', "")
    cases = [
        (repacked(fmus, tmp_path / "me", xml=me),
         "not a Co-Simulation FMU (FMI 3.0: no <CoSimulation>; it offers ModelExchange)"),
        (repacked(fmus, tmp_path / "nobin", binary=False),
         "binary binaries/x86_64-linux/grid.so missing"),
    ]
    for fmu, cause in cases:
        with zipfile.ZipFile(fmu) as z:
            assert "modelDescription.xml" in z.namelist()
        p = mixed_system(tmp_path, fmus, name=fmu.parent.name, grid=fmu)
        r = shoal("simulate", str(p), "--out", str(tmp_path / "o"), "--quiet", check=False)
        assert r.returncode == 2, r.stderr
        assert str(fmu) in r.stderr and cause in r.stderr, r.stderr


# --- shoal's own FMUs exported as FMI 3.0 (`shoal export --fmi 3`) -------------------------


@pytest.fixture(scope="module")
def auvs(tmp_path_factory) -> dict[str, pathlib.Path]:
    """auv.fmu for one vehicle, as FMI 2.0 and as FMI 3.0."""
    d = tmp_path_factory.mktemp("auv")
    for v in ("2", "3"):
        shoal("export", "--out", str(d / v), "--agents", "1", "--fmi", v)
    return {v: d / v / "auv.fmu" for v in ("2", "3")}


def station(d: pathlib.Path, auv: pathlib.Path, counter: pathlib.Path) -> pathlib.Path:
    """auv.fmu holding station in a current that an FMI 2.0 counter ramps up (0.01 m/s per s)."""
    p = d / "station.toml"
    p.write_text(f"""
name = "station"
record = ["auv.x[1]", "auv.x[2]", "auv.x[3]", "auv.v[1]", "auv.euler[3]", "auv.f", "auv.track_error"]

[experiment]
stop = 20.0
step = 0.1

[[component]]
name = "ramp"
fmu = "{counter}"
params = {{ rate = 0.01 }}

[[component]]
name = "auv"
fmu = "{auv}"
params = {{ "x0[1]" = 1.0, "x0[2]" = 2.0, "x0[3]" = 0.5, "q_ref[1]" = 1.0, "q_ref[2]" = 2.0, "q_ref[3]" = 0.5 }}

[[connection]]
from = "ramp.y"
to = "auv.current[1]"
""")
    return p


def test_a_system_file_mixing_fmi2_with_an_fmi3_auv_gives_the_fmi2_bytes(tmp_path, fmus, auvs):
    results = {}
    for v, auv in auvs.items():
        out = tmp_path / v
        d = tmp_path / f"sys{v}"
        d.mkdir()
        shoal("simulate", str(station(d, auv, fmus / "counter.fmu")), "--out", str(out), "--quiet",
              "--no-plots")
        results[v] = (out / "results.csv").read_bytes()
    with zipfile.ZipFile(auvs["3"]) as z:
        assert b'fmiVersion="3.0"' in z.read("modelDescription.xml")
    rows = results["2"].decode().splitlines()
    assert len(rows) == 202 and rows[-1] != rows[1]  # it ran, and the vehicle moved
    assert results["3"] == results["2"]


@pytest.mark.parametrize("scenario, stop", [
    ("source-seeking-3d", 60), ("helix", 20), ("planar-two-sources", 20), ("time-varying", 20)])
def test_the_shipped_scenarios_on_fmi3_fmus_give_the_fmi2_bytes(tmp_path, scenario, stop):
    """examples/scenarios/*.toml shortened (the 3D one: 20 agents, field, flock, Hippocampus
    vehicles, 60 s; the helix: one vehicle on master-driven reference inputs): `--fmi 3`
    exports FMI 3.0 FMUs and runs them."""
    scenario = ROOT / "examples" / "scenarios" / f"{scenario}.toml"
    outs = {}
    for v in ("2", "3"):
        out = tmp_path / v
        shoal("simulate", str(scenario), "--stop", str(stop), "--fmi", v, "--out", str(out),
              "--quiet", "--no-plots")
        outs[v] = out
    for fmu in (outs["3"] / "fmu").glob("*.fmu"):
        with zipfile.ZipFile(fmu) as z:
            assert b'fmiVersion="3.0"' in z.read("modelDescription.xml"), fmu
            assert f"binaries/x86_64-linux/{fmu.stem}.so" in z.namelist()
    a = (outs["2"] / "results.csv").read_bytes()
    assert len(a.splitlines()) == 10 * stop + 2
    assert (outs["3"] / "results.csv").read_bytes() == a
    s2, s3 = (json.loads((outs[v] / "summary.json").read_text()) for v in ("2", "3"))
    assert s2["status"] == s3["status"] == "completed"


def test_fmi_option_and_key_errors_name_file_field_and_value(tmp_path, fmus):
    scenario = ROOT / "examples" / "scenarios" / "source-seeking-3d.toml"
    r = shoal("simulate", str(scenario), "--fmi", "4", "--out", str(tmp_path / "o"), check=False)
    assert r.returncode == 2 and '"4": must be 2 or 3' in r.stderr, r.stderr
    bad = tmp_path / "bad.toml"
    bad.write_text(scenario.read_text() + "\n[export]\nfmi = 4\n")
    r = shoal("simulate", str(bad), "--out", str(tmp_path / "o"), check=False)
    assert r.returncode == 2, r.stderr
    assert str(bad) in r.stderr and "fmi" in r.stderr and '"4": must be 2 or 3' in r.stderr, r.stderr
    # A system file's FMUs run as they are: --fmi has nothing to choose there.
    r = shoal("simulate", str(mixed_system(tmp_path, fmus)), "--fmi", "3", "--out",
              str(tmp_path / "o"), check=False)
    assert r.returncode == 2 and "a system file names its FMU files" in r.stderr, r.stderr


def test_ssp_of_an_fmi3_scenario_packs_fmi2_fmus(tmp_path):
    """SSP 1.0 connectors name FMI 2.0 scalars: `shoal ssp` exports FMI 2.0 whatever the
    scenario's `[export] fmi` says."""
    scenario = tmp_path / "s.toml"
    scenario.write_text((ROOT / "examples" / "scenarios" / "source-seeking-3d.toml").read_text()
                        + "\n[export]\nfmi = 3\n")
    ssp = tmp_path / "s.ssp"
    shoal("ssp", str(scenario), "-o", str(ssp))
    with zipfile.ZipFile(ssp) as z:
        fmus = [n for n in z.namelist() if n.endswith(".fmu")]
        assert fmus
        for n in fmus:
            inner = tmp_path / pathlib.Path(n).name
            inner.write_bytes(z.read(n))
            with zipfile.ZipFile(inner) as f:
                assert b'fmiVersion="2.0"' in f.read("modelDescription.xml"), n
