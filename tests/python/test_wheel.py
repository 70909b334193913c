"""The wheel of `make wheel` (pyproject.toml, maturin with bindings = "bin"): `pip install` of the
file into a fresh venv, with no Rust toolchain on PATH, no CARGO_HOME, no package index and no
build step, gives a `shoal` command that finds the FMU binaries the wheel installed beside it
(<prefix>/share/shoal/fmu, no environment variable) and exports every FMU of the registry, which fmpy
validates and runs. Every ELF file in the wheel links only the C runtime, with glibc symbol
versions no newer than its manylinux tag says.

`make test` passes the wheel it built in SHOAL_WHEEL; without it, this module runs `make wheel`."""

import glob
import os
import re
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from conftest import ROOT, shoal, registry
from field_formulas import PAPER_3D, quadratic

FMUS = tuple(registry())
FMU_LIBS = {f"libfmu_{m}.so" for m in FMUS}
# What a binary in the wheel may link: the C runtime, nothing a user would have to install.
C_RUNTIME = {"libc.so.6", "libm.so.6", "libgcc_s.so.1", "libpthread.so.0", "libdl.so.2",
             "ld-linux-x86-64.so.2"}
TOOLCHAIN = ("cargo", "rustc", "rustup", "maturin")


@pytest.fixture(scope="module")
def wheel() -> Path:
    given = os.environ.get("SHOAL_WHEEL")
    if given:
        path = Path(given)
        if not path.is_file():
            pytest.fail(f"SHOAL_WHEEL={given}: no such file (run `make wheel`)")
        return path
    built = subprocess.run(["make", "-C", str(ROOT), "wheel"], capture_output=True, text=True)
    if built.returncode != 0:
        pytest.fail(f"`make wheel` failed:\n{built.stdout}{built.stderr}")
    found = glob.glob(str(ROOT / "target" / "wheel" / "dist" / "*.whl"))
    assert len(found) == 1, f"`make wheel` left {found} in target/wheel/dist"
    return Path(found[0])


def bare_env(venv: Path, home: Path) -> dict:
    """The environment of a user without Rust: the venv's bin alone on PATH, an empty HOME, no
    CARGO_HOME/RUSTUP_HOME/SHOAL_* variables and no pip configuration."""
    return {"PATH": str(venv / "bin"), "HOME": str(home), "LC_ALL": "C.UTF-8",
            "PIP_CONFIG_FILE": os.devnull}


@pytest.fixture(scope="module")
def installed(wheel, tmp_path_factory):
    """A fresh venv (no system site packages) with the wheel pip-installed from the file alone."""
    root = tmp_path_factory.mktemp("wheel-venv")
    venv, home = root / "venv", root / "home"
    home.mkdir()
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    env = bare_env(venv, home)
    pip = subprocess.run(
        [str(venv / "bin" / "python"), "-m", "pip", "install", "--no-index", "--only-binary=:all:",
         "--no-cache-dir", "--disable-pip-version-check", str(wheel)],
        capture_output=True, text=True, env=env, cwd=root)
    assert pip.returncode == 0, pip.stdout + pip.stderr
    return venv, env, pip.stdout + pip.stderr


def run(installed, *args, check=True):
    venv, env, _ = installed
    # cwd outside the repository: nothing may be found relative to it.
    return subprocess.run([str(venv / "bin" / "shoal"), *args], capture_output=True, text=True,
                          env=env, cwd=venv.parent, check=check)


def wheel_tag(wheel: Path) -> str:
    with zipfile.ZipFile(wheel) as z:
        meta = next(n for n in z.namelist() if n.endswith(".dist-info/WHEEL"))
        tags = re.findall(r"^Tag: (\S+)$", z.read(meta).decode(), re.M)
    assert len(tags) == 1, tags
    return tags[0]


def elf_links(path: Path) -> tuple[set[str], set[tuple[int, ...]]]:
    """DT_NEEDED and the glibc symbol versions an ELF file requires (readelf, binutils)."""
    dyn = subprocess.run(["readelf", "-dW", str(path)], capture_output=True, text=True, check=True)
    needed = set(re.findall(r"\(NEEDED\)\s+Shared library: \[(.+?)\]", dyn.stdout))
    syms = subprocess.run(["readelf", "--dyn-syms", "-W", str(path)], capture_output=True,
                          text=True, check=True)
    versions = {tuple(int(p) for p in v.split(".")) for v in re.findall(r"@GLIBC_([0-9.]+)", syms.stdout)}
    return needed, versions


def test_the_install_needs_no_rust_no_index_and_no_build(installed, wheel):
    venv, env, log = installed
    for tool in TOOLCHAIN:
        assert shutil.which(tool, path=env["PATH"]) is None, f"{tool} is on the install's PATH"
    assert not any(k.startswith(("CARGO", "RUSTUP", "SHOAL")) for k in env)
    assert "include-system-site-packages = false" in (venv / "pyvenv.cfg").read_text()
    # A wheel is unpacked, never built: pip prepared no metadata and built nothing.
    assert "Successfully installed shoal-" in log
    assert not re.search(r"Building|Preparing metadata|setup\.py|pyproject\.toml", log), log
    assert wheel.suffix == ".whl"


def test_the_wheel_holds_shoal_and_every_fmu_binary_linking_only_the_c_runtime(
        installed, wheel, tmp_path):
    venv, _, _ = installed
    with zipfile.ZipFile(wheel) as z:
        names = z.namelist()
        z.extractall(tmp_path)
    payload = sorted(n for n in names if ".dist-info/" not in n)
    data = re.escape(wheel.name.split("-")[0] + "-" + wheel.name.split("-")[1]) + r"\.data"
    assert len(payload) == len(FMU_LIBS) + 1, payload
    assert re.fullmatch(data + "/scripts/shoal", payload[-1]), payload
    assert {re.sub(data + "/data/share/shoal/fmu/", "", n) for n in payload[:-1]} == FMU_LIBS, payload
    # Installed where the installed shoal looks for them, byte for byte the wheel's files.
    for n in payload:
        where = venv / "bin" / "shoal" if n.endswith("/shoal") else venv / "share" / "shoal" / "fmu" / Path(n).name
        assert where.read_bytes() == (tmp_path / n).read_bytes(), where
    tag = wheel_tag(wheel)
    m = re.fullmatch(r"py3-none-(?:manylinux_(\d+)_(\d+)|linux)_x86_64", tag)
    assert m, f"unexpected tag {tag}"
    newest = (int(m[1]), int(m[2])) if m[1] else None
    for n in payload:
        needed, versions = elf_links(tmp_path / n)
        assert needed <= C_RUNTIME, f"{n} links {needed - C_RUNTIME}"
        if newest:
            assert versions and max(versions) <= newest, f"{n} needs GLIBC_{max(versions)}, tag {tag}"


def test_version_is_cargo_tomls(installed, wheel):
    version = tomllib.loads((ROOT / "Cargo.toml").read_text())["workspace"]["package"]["version"]
    assert run(installed, "--version").stdout.strip() == f"shoal {version}"
    assert wheel.name.startswith(f"shoal-{version}-")


@pytest.fixture(scope="module")
def exported(installed, tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel-export") / "fmu"
    run(installed, "export", "--out", str(out))
    return out


def test_export_finds_the_installed_binaries(installed, exported):
    venv, _, _ = installed
    for m in FMUS:
        with zipfile.ZipFile(exported / f"{m}.fmu") as z:
            binary = z.read(f"binaries/linux64/{m}.so")
        assert binary == (venv / "share" / "shoal" / "fmu" / f"libfmu_{m}.so").read_bytes(), m


def test_export_without_the_installed_binaries_names_where_it_looked(installed, tmp_path):
    """The same shoal copied into a prefix without share/shoal/fmu: the error says which file
    is missing and every folder searched, among them that prefix's share/shoal/fmu."""
    venv, env, _ = installed
    bare = tmp_path / "prefix" / "bin"
    bare.mkdir(parents=True)
    shutil.copy2(venv / "bin" / "shoal", bare / "shoal")
    p = subprocess.run([str(bare / "shoal"), "export", "--out", str(tmp_path / "fmu")],
                       capture_output=True, text=True, env=env, cwd=tmp_path)
    assert p.returncode != 0
    assert "libfmu_field.so not found" in p.stderr, p.stderr
    assert str(tmp_path / "prefix" / "share" / "shoal" / "fmu") in p.stderr, p.stderr


def test_the_exported_fmus_equal_the_full_builds(exported, tmp_path):
    """The wheel's light shoal writes the same archives, member for member, as the full build of
    `make build` from the same FMU binaries."""
    shoal("export", "--out", str(tmp_path))
    for m in FMUS:
        with zipfile.ZipFile(exported / f"{m}.fmu") as a, zipfile.ZipFile(tmp_path / f"{m}.fmu") as b:
            assert sorted(a.namelist()) == sorted(b.namelist()), m
            for n in a.namelist():
                assert a.read(n) == b.read(n), f"{m}.fmu: {n}"


@pytest.mark.parametrize("model", FMUS)
def test_fmpy_validates_the_exported_fmu(exported, model):
    assert validate_fmu(str(exported / f"{model}.fmu")) == []


@pytest.mark.parametrize("model", FMUS)
def test_the_installed_shoal_exports_fmi3_too(installed, tmp_path, model):
    """`--fmi 3` from the wheel: the same installed binary under binaries/x86_64-linux, an FMI 3.0
    description fmpy validates."""
    venv, _, _ = installed
    out = tmp_path / "fmu3"
    run(installed, "export", "--out", str(out), "--fmi", "3")
    with zipfile.ZipFile(out / f"{model}.fmu") as z:
        assert z.read(f"binaries/x86_64-linux/{model}.so") == (
            venv / "share" / "shoal" / "fmu" / f"libfmu_{model}.so"
        ).read_bytes()
    assert validate_fmu(str(out / f"{model}.fmu")) == []


def test_fmpy_runs_field_fmu_and_it_computes_the_quadratic_field(exported):
    x = np.array([3.0, -1.0, 2.0])
    start = {f"agent[1].x[{i + 1}]": x[i] for i in range(3)}
    r = simulate_fmu(str(exported / "field.fmu"), stop_time=0.5, output_interval=0.1, start_values=start)
    assert len(r) == 6
    f, g, h = quadratic(x, **PAPER_3D)
    assert r["agent[1].F"][-1] == pytest.approx(f, rel=1e-14)
    assert [r[f"agent[1].grad[{i}]"][-1] for i in (1, 2, 3)] == pytest.approx(g, rel=1e-14)
    assert [r[f"agent[1].hess[{i}]"][-1] for i in range(1, 7)] == pytest.approx(h, rel=1e-14)


def test_fmpy_runs_flock_fmu_for_a_few_steps(exported):
    r = simulate_fmu(str(exported / "flock.fmu"), stop_time=0.5, output_interval=0.1)
    assert len(r) == 6
    md = read_model_description(str(exported / "flock.fmu"))
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    assert outputs and all(np.isfinite(r[n]).all() for n in outputs)


def test_fmpy_runs_auv_fmu_and_the_vehicle_moves_towards_its_reference(exported):
    r = simulate_fmu(str(exported / "auv.fmu"), stop_time=1.0, output_interval=0.01,
                     start_values={"q_ref[1]": 1.0})
    assert len(r) == 101
    assert 0.0 < r["x[1]"][-1] < 1.0 and r["v[1]"][-1] > 0.0
    assert np.all(np.diff(r["x[1]"]) >= 0.0)


@pytest.mark.parametrize("model", FMUS)
def test_check_passes_and_names_the_feature_its_short_run_needs(installed, exported, model):
    out = run(installed, "check", str(exported / f"{model}.fmu")).stdout
    assert f"{model}.fmu: no problems found" in out, out
    assert "the short run (instantiate, 10 steps) was skipped" in out, out
    assert "`importer` feature" in out, out
