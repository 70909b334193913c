"""`shoal check` is right on the FMI 2.0 and 3.0 rules (issue 21 item 2): it called the Modelica
Reference-FMUs broken, which fmpy, the FMI Compliance Checker and fmusim accept. Their
features are rebuilt in tests/fixtures/c-ref (hand-written C, compiled here): states with
derivatives in a Model Exchange and Co-Simulation FMU, initial="exact" outputs other outputs
depend on, parameters among dependencies (FMI 2.0 and 3.0), every FMI 3.0 variable type with
Float32, Binary and an array sized by a structural parameter. Each passes `shoal check` (exit
0, no problem; the FMI 2.0 parameter dependencies are warnings) and fmpy's validate_fmu; and
each finding of a broken one cites the section of the standard it is read from."""

import pathlib
import re

import pytest

from conftest import fixture_module, shoal

cref = fixture_module("cref_build", "c-ref")

# A finding ends with the section it cites, e.g. "(FMI 3.0 §2.4.8)".
SECTION = re.compile(r"\((?:.*; )?FMI [23]\.0 §\d+(?:\.\d+)*\)$")


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[str, pathlib.Path]:
    out = tmp_path_factory.mktemp("c-ref")
    return {name: cref.build(out, name) for name in cref.FMUS}


def check(fmu: pathlib.Path):
    r = shoal("check", str(fmu), check=False, timeout=60)
    findings = [line for line in r.stderr.splitlines() if not line.startswith("shoal: ")]
    return r, findings


def test_fmpy_accepts_the_fixtures(fmus):
    """fmpy's validate_fmu (the schema and its own rules) passes them: they are valid FMUs."""
    from fmpy.validation import validate_fmu
    for name, fmu in fmus.items():
        assert validate_fmu(str(fmu)) == [], name


@pytest.mark.parametrize("name", ["fall3", "feedthrough3"])
def test_fmi3_fixtures_pass_without_a_finding(fmus, name):
    """Before: fall3 drew 9 problems (der(h), der(v) "listed as InitialUnknown but is not one";
    h, v, g "not a known"; g's default variability taken as continuous), feedthrough3 was
    refused unread (Float32Type)."""
    r, findings = check(fmus[name])
    assert r.returncode == 0, (r.stdout, r.stderr)
    assert findings == [], findings
    assert f"{fmus[name]}: no problems found" in r.stdout.splitlines(), r.stdout
    assert "ran InstantiateCoSimulation" in r.stdout, r.stdout


def test_the_short_run_reads_every_output_type(fmus):
    """The FMI 3.0 run reads the outputs of every type rust-fmi reads, the array sized by its
    structural parameter (3 values) included."""
    r, _ = check(fmus["feedthrough3"])
    note = next(line for line in r.stdout.splitlines() if "ran InstantiateCoSimulation" in line)
    assert "2 Float64 outputs (4 values) finite" in note, note
    for read in ["2 Float32 (2 values)", "1 Int8 (1 values)", "1 UInt8 (1 values)",
                 "1 Int16 (1 values)", "1 UInt16 (1 values)", "1 Int32 (1 values)",
                 "1 UInt32 (1 values)", "2 Int64 and Enumeration (2 values)",
                 "1 UInt64 (1 values)", "1 Boolean (1 values)", "1 String (1 values)",
                 "1 Binary (1 values)"]:
        assert read in note, (read, note)


def test_fmi2_parameter_dependencies_are_warnings_only(fmus):
    """FMI 2.0 §2.2.8 lists inputs, states and time as the knowns of Outputs and Derivatives;
    FMI 3.0 adds parameters, and no other tool refuses them. Before: 2 problems, exit 1."""
    r, findings = check(fmus["fall2"])
    assert r.returncode == 0, (r.stdout, r.stderr)
    assert len(findings) == 2, findings
    for variable, line in zip(["e", "der(v)"], findings):
        assert "warning: [Dependencies]" in line and f'variable "{variable}"' in line, line
        assert 'dependency "g"' in line and line.endswith("(FMI 2.0 §2.2.8)"), line
    assert f"{fmus['fall2']}: no problems found (2 warning(s))" in r.stdout.splitlines(), r.stdout


@pytest.mark.parametrize("name", ["fall2", "fall3"])
def test_the_falling_ball_falls_in_both_interfaces(fmus, name):
    """The fixture is a real model in both interfaces (fmpy runs them): h(t) = 10 - 9.81/2 t^2 m,
    and e = v^2/2 - g h keeps its start, 98.1 J/kg. Co-Simulation steps are exact (to rounding);
    Model Exchange is fmpy's variable-step integrator (measured within 2e-5 m and 2e-4 J/kg)."""
    import fmpy
    for interface, h_tol, e_tol in [("CoSimulation", 1e-9, 1e-9), ("ModelExchange", 1e-3, 1e-2)]:
        r = fmpy.simulate_fmu(str(fmus[name]), fmi_type=interface, stop_time=1.0,
                              output_interval=0.1, output=["h", "v", "e"])
        t = r["time"]
        assert t[-1] == pytest.approx(1.0)
        assert max(abs(r["h"] - (10 - 0.5 * 9.81 * t**2))) < h_tol, (interface, r["h"])
        assert max(abs(r["e"] - 98.1)) < e_tol, (interface, r["e"])


def broken(xml: str, edits: list[tuple[str, str]]) -> str:
    for old, new in edits:
        assert old in xml, old
        xml = xml.replace(old, new, 1)
    return xml


def test_each_finding_names_its_section_fmi3(tmp_path):
    """A fall3 description with six rules broken: each finding cites its FMI 3.0 section, the
    problems fail the check (exit 1), the warnings (the default experiment) do not count."""
    xml = broken(cref.model_description("fall3"), [
        # der(v) missing from InitialUnknown; the exact state h listed instead (§2.4.8).
        ('<InitialUnknown valueReference="4" dependencies="5"/>',
         '<InitialUnknown valueReference="1" dependencies=""/>'),
        # e depends at initialisation on der(h), which is calculated (§2.4.8).
        ('<InitialUnknown valueReference="6" dependencies="1 3 5"/>',
         '<InitialUnknown valueReference="6" dependencies="2"/>'),
        # a start on a calculated output (§2.4.7.5), a type's unit nowhere defined (§2.4.4).
        ('name="e" valueReference="6" causality="output"',
         'name="e" valueReference="6" causality="output" start="0"'),
        ('quantity="SpecificEnergy" unit="J/kg"', 'quantity="SpecificEnergy" unit="kJ"'),
        # a stop time before the start: no rule, a warning (§2.4.6).
        ('stopTime="1"', 'stopTime="-1"'),
    ])
    fmu = cref.build(tmp_path, "fall3", xml=xml)
    r, findings = check(fmu)
    assert r.returncode == 1, (r.stdout, r.stderr)
    expected = [
        ("warning: [DefaultExperiment]", "(FMI 3.0 §2.4.6)"),
        ('[UnitDefined] Float64Type "SpecificEnergy": unit "kJ"', "(FMI 3.0 §2.4.4)"),
        ('[StartForbidden] variable "e"', "(FMI 3.0 §2.4.7.5)"),
        ('[InitialUnknowns] variable "h": listed as InitialUnknown', "(FMI 3.0 §2.4.8)"),
        ('[Dependencies] variable "e": InitialUnknown: depends on "der(h)"', "(FMI 3.0 §2.4.8)"),
        ('[InitialUnknowns] variable "der(v)": missing', "(FMI 3.0 §2.4.8)"),
    ]
    assert len(findings) == len(expected), findings
    for line, (what, section) in zip(findings, expected):
        assert what in line and line.endswith(section), (line, what, section)
    assert r.stderr.splitlines()[-1].endswith("5 problem(s)"), r.stderr


def test_each_finding_names_its_section_fmi2(tmp_path):
    """The same for FMI 2.0 (fall2), and for check's own findings on the binary."""
    xml = broken(cref.model_description("fall2"), [
        # der(v) missing from InitialUnknowns (§2.2.8).
        ('<Unknown index="5" dependencies="6"/>\n      <Unknown index="7"', '<Unknown index="7"'),
        # an undefined unit (§2.2.3), a start on a calculated output (§2.2.7).
        ('<Real declaredType="SpecificEnergy"/>', '<Real declaredType="SpecificEnergy" unit="kJ" start="0"/>'),
        # a CoSimulation identifier that names no binary: a warning, the FMU has another (§2.3).
        ('<CoSimulation modelIdentifier="fall"', '<CoSimulation modelIdentifier="falling"'),
    ])
    fmu = cref.build(tmp_path, "fall2", xml=xml)
    r, findings = check(fmu)
    assert r.returncode == 1, (r.stdout, r.stderr)
    assert findings, r.stderr
    for line in findings:
        assert SECTION.search(line), line
    text = "\n".join(findings)
    for what in ['[StartForbidden] variable "e"', '[UnitDefined] variable "e"',
                 '[InitialUnknowns] variable "der(v)"', "(FMI 2.0 §2.2.8)", "(FMI 2.0 §2.2.7)",
                 "(FMI 2.0 §2.2.3)",
                 "warning: binaries/linux64/falling.so is missing"]:
        assert what in text, (what, text)


def with_entries(fmu: pathlib.Path, out: pathlib.Path, drop: str, add: dict[str, bytes]) -> pathlib.Path:
    """A copy of `fmu` without the entries under `drop`, with `add`."""
    import zipfile
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            if not item.filename.startswith(drop):
                zout.writestr(item, zin.read(item))
        for name, data in add.items():
            zout.writestr(name, data)
    return out


# What the standard does not forbid, each a warning (exit 0) that names its section; before,
# each was a problem (exit 1).
ALLOWED = {
    # No rule requires finite values; g = NaN makes h, v and e NaN.
    "nan-outputs-fmi3": ("fall3", ("FALL_G=NAN",), None,
                         "floating-point outputs with value references [1, 3, 6] are not finite",
                         "FMI 3.0 §2.2.3"),
    "nan-outputs-fmi2": ("fall2", ("FALL_G=NAN",), None,
                         "outputs with value references [1, 3, 6] are not finite", "FMI 2.0 §2.1.2"),
    # "default" is the recommended types platform, not the only one.
    "types-platform": ("fall2", ('FALL_TYPES_PLATFORM="custom"',), None,
                       'fmi2GetTypesPlatform returned "custom"', "FMI 2.0 §2.1.2"),
    # An FMU may ask to end the simulation at any step.
    "terminate": ("fall3", ("FALL_TERMINATE_AFTER=0.45",), None,
                  "fmi3DoStep (step 5 of 10, t = 0.4", "FMI 3.0 §4.2.1"),
    # A Model Exchange FMU need not be Co-Simulation too.
    "model-exchange-only": ("fall3", (), ('<CoSimulation modelIdentifier="fall" canHandleVariableCommunicationStepSize="true" hasEventMode="false"/>', ""),
                            "declares no CoSimulation interface", "FMI 3.0 §2.4.1"),
    # A unit on the variable itself is as valid as on its type; rust-fmi's reader refuses it.
    "rust-fmi-refuses": ("fall3", (), ('name="e" valueReference="6" causality="output"',
                                       'name="e" valueReference="6" causality="output" unit="J/kg"'),
                         "the short run was skipped: rust-fmi, shoal's importer, cannot read",
                         "FMI 3.0 §2.4"),
}


@pytest.mark.parametrize("case", sorted(ALLOWED))
def test_what_the_standard_does_not_forbid_is_a_warning(tmp_path, case):
    name, defines, xml_edit, warning, section = ALLOWED[case]
    xml = cref.model_description(name)
    if xml_edit:
        xml = broken(xml, [xml_edit])
    fmu = cref.build(tmp_path, name, xml=xml, defines=defines)
    r, findings = check(fmu)
    assert r.returncode == 0, (r.stdout, r.stderr)
    hits = [line for line in findings if warning in line]
    assert len(hits) >= 1 and all("warning: " in h and h.endswith(f"({section})") for h in hits), findings
    assert all("warning: " in line for line in findings), findings
    assert re.search(r"no problems found \(\d+ warning\(s\)\)", r.stdout), r.stdout


def test_a_missing_linux_binary_is_a_warning_if_another_implementation_ships(fmus, tmp_path):
    """FMI 3.0 §2.5.1.4 asks for at least one implementation, not this platform's: with sources
    (or another platform's binary) instead, the check warns and checks no binary; with nothing,
    it is a problem."""
    sources = with_entries(fmus["fall3"], tmp_path / "sources.fmu", "binaries/",
                           {"sources/fall3.c": (cref.HERE / "fall3.c").read_bytes()})
    r, findings = check(sources)
    assert r.returncode == 0, (r.stdout, r.stderr)
    assert len(findings) == 1 and "warning: binaries/x86_64-linux/fall.so is missing" in findings[0], findings
    assert findings[0].endswith("(FMI 3.0 §2.5.1.4)"), findings
    bare = with_entries(fmus["fall3"], tmp_path / "bare.fmu", "binaries/", {})
    r, findings = check(bare)
    assert r.returncode == 1, (r.stdout, r.stderr)
    assert len(findings) == 1 and "no other binary or sources" in findings[0], findings
