"""`shoal check` on FMUs whose binary cannot be loaded reports the loader's own message (issue
13: it said only "dlopen failed"), and its messages come in the same order in every run.

The FMUs are tests/fixtures/c-fmu's counter, compiled here with one more object: a data
symbol defined in a library that is not shipped (the loader cannot find the library), or
defined nowhere (an undefined symbol, as pythonfmu's binaries leave `_Py_NoneStruct`). Data
references are bound when the library is loaded, so both fail at dlopen, not at a call."""

import importlib.util
import pathlib
import re
import shutil
import subprocess
import sys
import zipfile

import pytest

from conftest import shoal

FIXTURE = pathlib.Path(__file__).resolve().parents[1] / "fixtures" / "c-fmu"


def cc() -> str:
    c = shutil.which("cc") or shutil.which("gcc")
    if c is None:
        pytest.fail("cc (Debian gcc: `make deps`) is needed")
    return c


def counter_needing(out: pathlib.Path, link: list[str]) -> pathlib.Path:
    """counter.fmu whose binary reads `ghost_value` when it steps; `link` are extra linker
    arguments (a library that defines it, or none)."""
    sys.path.insert(0, str(FIXTURE))
    import build as cfmu
    ghost = out / "ghost_user.c"
    ghost.write_text("extern int ghost_value;\nint ghost_read(void) { return ghost_value; }\n")
    so = out / "counter.so"
    subprocess.run([cc(), "-O2", "-shared", "-fPIC", "-I", str(cfmu.fmi_headers()), "-o", str(so),
                    str(FIXTURE / "counter.c"), str(ghost), *link], check=True)
    fmu = out / "counter.fmu"
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
        z.write(FIXTURE / "modelDescription.xml", "modelDescription.xml")
        z.write(so, "binaries/linux64/counter.so")
    return fmu


def test_a_missing_library_is_named_with_the_loaders_message(tmp_path):
    lib = tmp_path / "libghost.so"
    src = tmp_path / "ghost.c"
    src.write_text("int ghost_value = 7;\n")
    subprocess.run([cc(), "-shared", "-fPIC", "-o", str(lib), str(src)], check=True)
    # Linked against libghost.so, which the FMU does not carry.
    fmu = counter_needing(tmp_path, [f"-L{tmp_path}", "-lghost"])
    lib.unlink()
    r = shoal("check", str(fmu), check=False)
    assert r.returncode == 1, (r.stdout, r.stderr)
    assert "cannot load binaries/linux64/counter.so" in r.stderr, r.stderr
    assert "libghost.so: cannot open shared object file: No such file or directory" in r.stderr, r.stderr


def test_an_undefined_symbol_is_named_with_the_loaders_message(tmp_path):
    fmu = counter_needing(tmp_path, [])
    r = shoal("check", str(fmu), check=False)
    assert r.returncode == 1, (r.stdout, r.stderr)
    assert "cannot load binaries/linux64/counter.so" in r.stderr, r.stderr
    assert "undefined symbol: ghost_value" in r.stderr, r.stderr


def test_two_checks_print_the_same_lines_in_the_same_order(fmus20, tmp_path):
    """field.fmu with its first five outputs left out of ModelStructure/Outputs: five problems
    from one rule, which a hash set used to list in a new order every run."""
    with zipfile.ZipFile(fmus20 / "field.fmu") as z:
        xml = z.read("modelDescription.xml").decode()
    outputs = re.search(r"<Outputs>(.*?)</Outputs>", xml, re.S)
    unknowns = re.findall(r"<Unknown [^>]*/>", outputs.group(1))
    assert len(unknowns) > 5
    kept = "".join(unknowns[5:])
    xml = xml[:outputs.start(1)] + kept + xml[outputs.end(1):]
    bad = tmp_path / "outputs.fmu"
    with zipfile.ZipFile(fmus20 / "field.fmu") as zin, zipfile.ZipFile(bad, "w") as zout:
        for item in zin.infolist():
            data = xml.encode() if item.filename == "modelDescription.xml" else zin.read(item)
            zout.writestr(item, data)
    runs = [shoal("check", str(bad), check=False) for _ in range(4)]
    for r in runs:
        assert r.returncode == 1
    lines = [r.stderr.splitlines() for r in runs]
    listed = [l for l in lines[0] if "not listed in ModelStructure/Outputs" in l]
    assert len(listed) == 5, lines[0]
    assert all(l == lines[0] for l in lines[1:]), lines
    assert [r.stdout for r in runs[1:]] == [runs[0].stdout] * 3


def counter_built(out: pathlib.Path, defines: tuple[str, ...]) -> pathlib.Path:
    sys.path.insert(0, str(FIXTURE))
    import build as cfmu
    return cfmu.build(out, defines=defines)


def grid_built(out: pathlib.Path, defines: tuple[str, ...]) -> pathlib.Path:
    spec = importlib.util.spec_from_file_location("cfmu3_build", FIXTURE.parent / "c-fmu3" / "build.py")
    cfmu3 = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(cfmu3)
    return cfmu3.build(out, defines=defines)


@pytest.mark.parametrize("build, define, said", [
    (counter_built, "VERSION_STRING=NULL",
     'fmi2GetVersion returned NULL, expected "2.0" (a C string) (FMI 2.0 §2.1.4)'),
    (counter_built, "TYPES_PLATFORM_STRING=NULL",
     'fmi2GetTypesPlatform returned NULL, expected "default" (a C string) (FMI 2.0 §2.1.2)'),
    (counter_built, 'VERSION_STRING="1.0"',
     'fmi2GetVersion returned "1.0", expected "2.0" (FMI 2.0 §2.1.4)'),
    (grid_built, "VERSION_STRING=NULL",
     'fmi3GetVersion returned NULL, expected "3.0" (a C string) (FMI 3.0 §2.2.5)'),
])
def test_a_null_version_string_is_a_problem_named_by_its_function(tmp_path, build, define, said):
    """Issue 21 F19: fmi2GetVersion, fmi2GetTypesPlatform or fmi3GetVersion returning NULL
    crashed check (rust-fmi reads the result as a C string): now a problem, and the run goes on."""
    fmu = build(tmp_path, (define,))
    r = shoal("check", str(fmu), check=False, timeout=60)
    assert r.returncode == 1, (r.returncode, r.stdout, r.stderr)
    problems = [line for line in r.stderr.splitlines() if line.startswith(f"{fmu}: ")]
    assert problems == [f"{fmu}: {said}"], r.stderr
    assert "10 DoSteps" in r.stdout, r.stdout
