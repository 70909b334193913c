"""Fixtures for the Python-driven tests: the shoal binary, and FMUs exported by it."""

import importlib.util
import os
import pathlib
import resource
import subprocess
import zipfile

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
# The paper authors' published controllers (docs/design.md §5): they do not stabilise the 6-DOF plant,
# but they are a controller file of the right layout for the runtime's tests.
REFERENCE_CONTROLLERS = ROOT / "controllers" / "reference" / "hippocampus-lpvtools-controllers.json"


def fixture_module(name: str, folder: str):
    """tests/fixtures/FOLDER/build.py as a module named `name` (the fixtures' build.py files
    share a file name: each is loaded under its own)."""
    spec = importlib.util.spec_from_file_location(name, ROOT / "tests" / "fixtures" / folder / "build.py")
    m = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(m)
    return m


def shoal_binary() -> pathlib.Path:
    exe = pathlib.Path(os.environ.get("SHOAL_BIN", ROOT / "target" / "release" / "shoal"))
    if not exe.is_file():
        pytest.fail(f"{exe} not found: build with `make build` (or set SHOAL_BIN)")
    return exe


def fmu_binaries() -> pathlib.Path:
    return pathlib.Path(os.environ.get("SHOAL_FMU_BINARIES", ROOT / "target" / "fmu" / "release"))


def registry() -> list[str]:
    """The model identifiers of shoal's registry of models, in export order (`shoal docs
    --models`): the tests that cover every FMU read the list, they keep none of their own."""
    out = subprocess.run([str(shoal_binary()), "docs", "--models"], capture_output=True, text=True,
                         check=True).stdout
    return [line.split()[0] for line in out.splitlines()]


def test_hook_binaries() -> pathlib.Path:
    """The tests' own build of the FMU binaries with their test hooks (`make fmus`)."""
    return pathlib.Path(os.environ.get("SHOAL_TEST_FMU_BINARIES", ROOT / "target" / "fmu-test" / "release"))


def shoal(*args: str, check: bool = True, timeout: float | None = None,
          mem: int = 0) -> subprocess.CompletedProcess:
    """Runs the shoal CLI; returns the completed process (stdout/stderr as text). A `timeout`
    (s) turns a hang into a failure; `mem` (bytes) limits its address space, so that a runaway
    allocation fails instead of filling the machine."""
    def limit():
        if mem:
            resource.setrlimit(resource.RLIMIT_AS, (mem, mem))
    return subprocess.run(
        [str(shoal_binary()), *args],
        capture_output=True,
        text=True,
        check=check,
        timeout=timeout,
        env={**os.environ, "SHOAL_FMU_BINARIES": str(fmu_binaries())},
        preexec_fn=limit if mem else None,
    )


def export(out: pathlib.Path, *args: str) -> pathlib.Path:
    shoal("export", "--out", str(out), *args)
    return out


@pytest.fixture(scope="session")
def fmus20(tmp_path_factory) -> pathlib.Path:
    """The default export: 20 agents."""
    return export(tmp_path_factory.mktemp("fmu20"), "--agents", "20",
                  "--controller", str(REFERENCE_CONTROLLERS))


@pytest.fixture(scope="session")
def fmus1(tmp_path_factory) -> pathlib.Path:
    """A one-agent export with the default configuration (instantiable without resources)."""
    return export(tmp_path_factory.mktemp("fmu1"), "--agents", "1")


@pytest.fixture(scope="session")
def field_with_test_hooks(fmus20, tmp_path_factory) -> pathlib.Path:
    """fmus20's field.fmu with the binary of the tests' own build (fmu-field feature `test-hooks`):
    the same interface and GUID, plus a panic on request (`fmi2_raw.panic_on_step`) for the
    fmi2Fatal path. The product's binary has no such hook."""
    lib = test_hook_binaries() / "libfmu_field.so"
    if not lib.is_file():
        pytest.fail(f"{lib} not found: build with `make fmus` (or set SHOAL_TEST_FMU_BINARIES)")
    out = tmp_path_factory.mktemp("field-hooks") / "field.fmu"
    with zipfile.ZipFile(fmus20 / "field.fmu") as src, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            data = lib.read_bytes() if item.filename == "binaries/linux64/field.so" else src.read(item)
            dst.writestr(item, data)
    return out
