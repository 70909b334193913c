"""Issue 15 F13/F14: `shoal check` and `shoal simulate` read FMU archives through one reader and
judge them the same way; zip bombs are refused while streaming, with bounded memory and disk."""

import os
import pathlib
import resource
import struct
import subprocess
import zipfile
import zlib

import pytest

from conftest import export, fmu_binaries, shoal_binary

MiB = 1 << 20
GiB = 1 << 30


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> pathlib.Path:
    return export(tmp_path_factory.mktemp("fmu"), "--agents", "2", "--sources", "1")


def run(*args: str, tmp: pathlib.Path, mem: int = 0, fsize: int = 0,
        timeout: float = 120) -> subprocess.CompletedProcess:
    """shoal with its own TMPDIR, and optionally an address-space and a file-size limit (the
    process is refused memory, or killed by SIGXFSZ, instead of filling the machine)."""
    def limits():
        if mem:
            resource.setrlimit(resource.RLIMIT_AS, (mem, mem))
        if fsize:
            resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))
    tmpdir = tmp / "tmpdir"
    tmpdir.mkdir(exist_ok=True)
    # (One OpenBLAS thread, as `make test` runs: its threads' buffers take address space.)
    env = {**os.environ, "SHOAL_FMU_BINARIES": str(fmu_binaries()), "TMPDIR": str(tmpdir),
           "OPENBLAS_NUM_THREADS": "1"}
    return subprocess.run([str(shoal_binary()), *args], capture_output=True, text=True,
                          timeout=timeout, env=env, preexec_fn=limits)


def system_file(tmp: pathlib.Path, fmu: pathlib.Path) -> pathlib.Path:
    """A generic system file holding one field component: simulate opens the FMU like any."""
    p = tmp / "system.toml"
    p.write_text(f'name = "one"\n[experiment]\nstop = 0.2\nstep = 0.1\n'
                 f'[[component]]\nname = "f"\nfmu = "{fmu}"\n')
    return p


def judged(fmu: pathlib.Path, tmp: pathlib.Path, **limits):
    """(check's result, simulate's result) for one FMU."""
    c = run("check", str(fmu), tmp=tmp, **limits)
    s = run("simulate", str(system_file(tmp, fmu)), "--out", str(tmp / "run"), "--quiet",
            tmp=tmp, **limits)
    return c, s


def copy_with(src: pathlib.Path, dst: pathlib.Path, extra=(), xml_edit=None) -> pathlib.Path:
    """Copies an FMU, editing modelDescription.xml and adding entries (ZipInfo, bytes)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml" and xml_edit:
                data = xml_edit(data.decode()).encode()
            zout.writestr(item, data)
        for info, data in extra:
            zout.writestr(info, data)
    return dst


def test_annotation_inside_model_variables_is_judged_alike(fmus, tmp_path):
    fmu = copy_with(fmus / "field.fmu", tmp_path / "field.fmu", xml_edit=lambda x: x.replace(
        "<ModelVariables>", "<ModelVariables>\n<Annotation>stray</Annotation>", 1))
    c, s = judged(fmu, tmp_path)
    assert c.returncode == 1 and "Annotation" in c.stderr, c.stdout + c.stderr
    assert s.returncode != 0 and "Annotation" in s.stderr, s.stderr


def test_absolute_path_entry_is_refused_by_both(fmus, tmp_path):
    target = tmp_path / "escaped.txt"
    info = zipfile.ZipInfo(str(target))
    fmu = copy_with(fmus / "field.fmu", tmp_path / "field.fmu", extra=[(info, b"x")])
    c, s = judged(fmu, tmp_path)
    for r in (c, s):
        assert r.returncode != 0 and "absolute path" in r.stderr, r.stdout + r.stderr
    assert not target.exists()


def test_absolute_symlink_is_refused_by_both(fmus, tmp_path):
    info = zipfile.ZipInfo("resources/passwd")
    info.create_system = 3
    info.external_attr = 0o120777 << 16
    fmu = copy_with(fmus / "field.fmu", tmp_path / "field.fmu", extra=[(info, b"/etc/passwd")])
    c, s = judged(fmu, tmp_path)
    for r in (c, s):
        assert r.returncode != 0 and "symbolic link" in r.stderr, r.stdout + r.stderr


def deflated_zeros(size: int) -> bytes:
    """A raw deflate stream of `size` zero bytes, built from one repeated fully flushed block
    (it refers to nothing before it), so that a multi-GiB bomb costs milliseconds to build."""
    chunk = 16 * MiB
    assert size % chunk == 0
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    first = c.compress(bytes(chunk)) + c.flush(zlib.Z_FULL_FLUSH)
    block = c.compress(bytes(chunk)) + c.flush(zlib.Z_FULL_FLUSH)
    end = c.flush()
    assert zlib.decompress(first + block + end, -15) == bytes(2 * chunk)
    return first + block * (size // chunk - 1) + end


def bomb(src: pathlib.Path, dst: pathlib.Path, name: str, size: int, declared: int) -> pathlib.Path:
    """Copies `src`, replacing or adding entry `name` with `size` deflated zeros whose headers
    declare `declared` bytes (zip64 when that is 4 GiB or more)."""
    return bombs(src, dst, [name], size, declared)


def bombs(src: pathlib.Path, dst: pathlib.Path, names: list[str], size: int,
          declared: int) -> pathlib.Path:
    """`bomb` of every entry in `names`, first in the archive, in that order."""
    data = deflated_zeros(size)
    crc = 0  # never reached: the reader must stop long before the end of the entry
    entries = []
    with zipfile.ZipFile(src) as z:
        for i in z.infolist():
            if i.filename not in names:
                body = zlib.compressobj(6, zlib.DEFLATED, -15)
                raw = body.compress(z.read(i.filename)) + body.flush()
                entries.append((i.filename, raw, zlib.crc32(z.read(i.filename)), i.file_size))
    entries[:0] = [(name, data, crc, declared) for name in names]
    out = bytearray()
    central = bytearray()
    for fname, raw, crc, usize in entries:
        fn = fname.encode()
        z64 = usize >= 0xFFFFFFFF or len(raw) >= 0xFFFFFFFF
        extra = struct.pack("<HHQQ", 1, 16, usize, len(raw)) if z64 else b""
        csize32, usize32 = (0xFFFFFFFF, 0xFFFFFFFF) if z64 else (len(raw), usize)
        offset = len(out)
        out += struct.pack("<IHHHHHIIIHH", 0x04034B50, 45, 0, 8, 0, 0x21, crc, csize32, usize32,
                           len(fn), len(extra)) + fn + extra + raw
        cextra = (struct.pack("<HHQQQ", 1, 24, usize, len(raw), offset) if z64 else b"")
        central += struct.pack("<IHHHHHHIIIHHHHHII", 0x02014B50, 0x031E, 45, 0, 8, 0, 0x21, crc,
                               csize32, usize32, len(fn), len(cextra), 0, 0, 0, 0o100644 << 16,
                               0xFFFFFFFF if z64 else offset) + fn + cextra
    cd_offset = len(out)
    out += central
    out += struct.pack("<IHHHHIIH", 0x06054B50, 0, 0, len(entries), len(entries), len(central),
                       cd_offset, 0)
    dst.write_bytes(out)
    return dst


def assert_refused_small(results, tmp, what):
    for r in results:
        assert r.returncode != 0, r.stdout + r.stderr
        assert r.returncode > 0, f"killed by signal {-r.returncode}: {r.stderr[-500:]}"
        assert what in r.stderr, r.stderr
    left = sum(f.stat().st_size for f in (tmp / "tmpdir").rglob("*") if f.is_file())
    assert left == 0, f"{left} bytes left in TMPDIR"


@pytest.mark.parametrize("declared", [1000, 2 * GiB])
def test_a_2_gib_model_description_is_refused_with_bounded_memory(fmus, tmp_path, declared):
    fmu = bomb(fmus / "field.fmu", tmp_path / "field.fmu", "modelDescription.xml", 2 * GiB,
               declared)
    assert fmu.stat().st_size < 10 * MiB
    # 1 GiB of address space: enough for shoal, not for the XML held in memory; 64 MiB of file.
    results = judged(fmu, tmp_path, mem=GiB, fsize=64 * MiB)
    assert_refused_small(results, tmp_path, "modelDescription.xml")


@pytest.mark.parametrize("declared", [1000, 4 * GiB])
def test_a_4_gib_resource_is_refused_while_streaming(fmus, tmp_path, declared):
    fmu = bomb(fmus / "field.fmu", tmp_path / "field.fmu", "resources/zeros.bin", 4 * GiB,
               declared)
    assert fmu.stat().st_size < 20 * MiB
    results = judged(fmu, tmp_path, mem=GiB, fsize=64 * MiB)
    assert_refused_small(results, tmp_path, "resources/zeros.bin")



# --- Issue 21 F23: an FMU (or system file) path that is no regular file is refused at once. ---

def not_a_file(tmp: pathlib.Path, kind: str) -> pathlib.Path:
    if kind == "device":
        return pathlib.Path("/dev/zero")
    p = tmp / f"{kind}.fmu"
    if kind == "fifo":
        os.mkfifo(p)  # opening it for reading waits for a writer that never comes
    else:
        p.mkdir()
    return p


@pytest.mark.parametrize("kind, what", [("fifo", "is a FIFO (named pipe), not a regular file"),
                                        ("directory", "is a directory, not a regular file"),
                                        ("device", "is a character device, not a regular file")])
def test_an_fmu_path_that_is_no_regular_file_is_refused_at_once(tmp_path, kind, what):
    fmu = not_a_file(tmp_path, kind)
    system = system_file(tmp_path, fmu)
    # (The timeout turns the old behaviour, a read that blocks forever, into a failure.)
    for args in (["check", str(fmu)],
                 ["simulate", str(system), "--out", str(tmp_path / "run"), "--quiet"],
                 ["ssp", str(system), "-o", str(tmp_path / "system.ssp")]):
        r = run(*args, tmp=tmp_path, timeout=30)
        assert r.returncode == 2, (args, r.returncode, r.stderr)
        assert f"{fmu}: {what}" in r.stderr or f"{fmu}: cannot open: {what}" in r.stderr, (args, r.stderr)
    assert not (tmp_path / "system.ssp").exists()


def test_a_system_file_that_is_a_fifo_is_refused_at_once(tmp_path):
    system = tmp_path / "system.toml"
    os.mkfifo(system)
    for args in (["simulate", str(system), "--out", str(tmp_path / "run"), "--quiet"],
                 ["ssp", str(system), "-o", str(tmp_path / "system.ssp")]):
        r = run(*args, tmp=tmp_path, timeout=30)
        assert r.returncode == 2, (args, r.returncode, r.stderr)
        assert f"{system}: cannot read: is a FIFO (named pipe), not a regular file" in r.stderr, r.stderr



# --- Issue 21 F25: the libpython pre-scan reads the one binary an FMU loads, within a budget. ---

def test_the_prescan_reads_only_the_binary_the_fmu_loads(fmus, tmp_path):
    """field.fmu with 64 more binaries of 256 MiB of zeros each (16 GiB) beside field.so: the
    pre-scan of check and simulate (does a binary need libpython?) used to inflate every one
    into memory; it reads field.so alone. 256 MiB of address space cannot hold one of them."""
    decoys = [f"binaries/linux64/decoy{k}.so" for k in range(64)]
    fmu = bombs(fmus / "field.fmu", tmp_path / "field.fmu", decoys, 256 * MiB, 256 * MiB)
    assert fmu.stat().st_size < 20 * MiB
    for r in judged(fmu, tmp_path, mem=256 * MiB, timeout=60):
        assert r.returncode > 0, f"killed by signal {-r.returncode}: {r.stderr[-500:]}"
        # The unpack still judges the archive: the decoys' checksums are wrong.
        assert 'entry "binaries/linux64/decoy0.so"' in r.stderr, r.stderr


def test_the_prescan_stops_at_its_budget(fmus, tmp_path):
    """Two FMUs whose binaries hold 192 MiB each: the second does not fit in what is left of
    the pre-scan's 256 MiB, is not read, and shoal says so."""
    copies = []
    for k in (1, 2):
        copies.append(bomb(fmus / "field.fmu", tmp_path / f"field{k}.fmu", "binaries/linux64/field.so",
                           192 * MiB, 192 * MiB))
    system = tmp_path / "two.toml"
    system.write_text('name = "two"\n[experiment]\nstop = 0.2\nstep = 0.1\n'
                      + "".join(f'[[component]]\nname = "f{k}"\nfmu = "{c}"\n' for k, c in enumerate(copies)))
    r = run("simulate", str(system), "--out", str(tmp_path / "run"), "--quiet", tmp=tmp_path, timeout=60)
    assert r.returncode > 0, r.stderr
    said = [line for line in r.stderr.splitlines() if "was not read for its libpython need" in line]
    assert said == [f"shoal: {copies[1]}: binaries/linux64/field.so was not read for its libpython "
                    "need: it does not fit in what is left of the pre-scan's 256 MiB"], r.stderr


# --- Issue 15 F6 and F15: the loaders' one experiment validation and their number checks. ---

SCENARIO = """name = "t"
agents = 2
[experiment]
stop = 1.0
step = 0.1
[field]
kind = "quadratic"
c_f = 4.0
[flock]
k2 = 0.1
[vehicles]
model = "perfect"
[initial]
positions = [[0.0, 0.0, 0.0], [7.0, 0.0, 0.0]]
"""


def refused(text: str, tmp: pathlib.Path, fmus: pathlib.Path, *args: str, system=False) -> str:
    """Runs `simulate` on a scenario (or system) text; returns stderr of the refusal, after
    checking that nothing was left behind (no summary, no results)."""
    path = tmp / ("system.toml" if system else "scenario.toml")
    path.write_text(text)
    out = tmp / "out"
    r = run("simulate", str(path), "--out", str(out), "--fmus", str(fmus), "--quiet", *args,
            tmp=tmp)
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert str(path) in r.stderr, r.stderr
    assert not (out / "summary.json").exists() and not (out / "results.csv").exists()
    return r.stderr


@pytest.mark.parametrize("edit, where", [
    (("stop = 1.0", "stop = inf"), "line 4: experiment.stop = inf"),
    (("stop = 1.0", "stop = 1e300"), "line 5: experiment.step"),
    (("step = 0.1", "step = 1e-300"), "line 5: experiment.step"),
    (("step = 0.1", "step = 0.0"), "line 5: experiment.step"),
    (("stop = 1.0", "stop = 1.0\nstart = -1e300"), "line 5: experiment.start"),
    (("stop = 1.0", "stop = 1.0\nstart = 2.0"), "line 4: experiment.stop"),
])
def test_scenario_and_system_share_the_experiment_validation(fmus, tmp_path, edit, where):
    err = refused(SCENARIO.replace(*edit), tmp_path, fmus)
    assert where in err, err
    system = (SCENARIO.split("[field]")[0].replace("agents = 2\n", "")
              + f'[[component]]\nname = "f"\nfmu = "{fmus / "field.fmu"}"\n')
    err = refused(system.replace(*edit), tmp_path, fmus, system=True)
    assert where.replace("line 4", "line 3").replace("line 5", "line 4") in err, err


def test_the_number_of_steps_is_bounded_with_an_override(fmus, tmp_path):
    err = refused(SCENARIO.replace("stop = 1.0", "stop = 2e6"), tmp_path, fmus)
    assert "line 5: experiment.step" in err and "--max-steps" in err, err
    err = refused(SCENARIO, tmp_path, fmus, "--max-steps", "5")
    assert "10 steps, more than --max-steps 5" in err, err
    err = refused(SCENARIO, tmp_path, fmus, "--stop", "nan")
    assert "experiment.stop (--stop)" in err, err
    path = tmp_path / "ok.toml"
    path.write_text(SCENARIO)
    r = run("simulate", str(path), "--out", str(tmp_path / "ok"), "--fmus", str(fmus), "--quiet",
            "--no-plots", "--max-steps", "10", tmp=tmp_path)
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("edit, where", [
    (("[7.0, 0.0, 0.0]", "[7.0, nan, 0.0]"), "line 14: initial.positions[2][2] = nan"),
    (("[0.0, 0.0, 0.0]", "[-inf, 0.0, 0.0]"), "line 14: initial.positions[1][1] = -inf"),
    (("k2 = 0.1", "k2 = 0.1\n[flock.set]\nd = nan"), "line 12: flock.set.d = nan"),
    (("k2 = 0.1", "k2 = 0.1\nd = -1.0"), "line 11: flock.d: -1 must be > 0"),
    (("k2 = 0.1", "k2 = 0.1\n[flock.set]\nh = 1.5"), "line 12: flock.set.h: 1.5 must lie in (0, 1)"),
    (("k2 = 0.1", "k2 = 0.1\nd = 9.0"), "flock.r: 8.4 (flock.fmu's default) must exceed d"),
    (("c_f = 4.0", "c_f = -4.0"), "line 8: field.c_f: -4 must be >= 0"),
])
def test_bad_numbers_are_caught_by_the_loader(fmus, tmp_path, edit, where):
    err = refused(SCENARIO.replace(*edit), tmp_path, fmus)
    assert where in err, err


# --- Issue 11 item 6: `simulate --fmus DIR` refuses FMUs exported for another scenario. ---

SCENARIOS = pathlib.Path(__file__).resolve().parents[2] / "examples" / "scenarios"


@pytest.fixture(scope="module")
def demo_fmus(tmp_path_factory) -> pathlib.Path:
    """FMUs exported as `make demo` does."""
    return export(tmp_path_factory.mktemp("demo"), "--agents", "20")


def test_fmus_that_do_not_fit_the_scenario_are_refused(demo_fmus, tmp_path):
    out = tmp_path / "tv"
    r = run("simulate", str(SCENARIOS / "time-varying.toml"), "--out", str(out), "--fmus",
            str(demo_fmus), "--stop", "0.2", "--quiet", "--no-plots", tmp=tmp_path)
    assert r.returncode == 2, r.stderr
    assert (f"{demo_fmus / 'field.fmu'}: resources/config.json: model.sources = 2, "
            "but the scenario needs 1") in r.stderr, r.stderr
    assert not (out / "summary.json").exists()
    r = run("simulate", str(SCENARIOS / "planar-two-sources.toml"), "--out", str(tmp_path / "p"),
            "--fmus", str(demo_fmus), "--stop", "0.2", "--quiet", "--no-plots", tmp=tmp_path)
    assert r.returncode == 2 and "model.agents = 20, but the scenario needs 27" in r.stderr, r.stderr
    # A start value fixed by an export and not set by the scenario is a mismatch too.
    odd = export(tmp_path / "odd", "--agents", "20", "--sources", "1", "--set",
                 "field:source[1].amplitude=3.0")
    r = run("simulate", str(SCENARIOS / "time-varying.toml"), "--out", str(tmp_path / "o"),
            "--fmus", str(odd), "--stop", "0.2", "--quiet", "--no-plots", tmp=tmp_path)
    assert r.returncode == 0, r.stderr  # the scenario sets source[1].amplitude itself
    odd2 = export(tmp_path / "odd2", "--agents", "20", "--sources", "1", "--set",
                  "flock:epsilon=0.2")
    r = run("simulate", str(SCENARIOS / "time-varying.toml"), "--out", str(tmp_path / "o2"),
            "--fmus", str(odd2), "--stop", "0.2", "--quiet", "--no-plots", tmp=tmp_path)
    assert r.returncode == 2 and ("start.epsilon = 0.2, but the scenario needs "
                                  '"(absent: the model\'s default)"') in r.stderr, r.stderr


def test_fmus_that_fit_are_accepted(demo_fmus, tmp_path):
    # The demo's FMUs run the 3D scenario (a quadratic field ignores the Gaussian sources) ...
    r = run("simulate", str(SCENARIOS / "source-seeking-3d.toml"), "--out", str(tmp_path / "a"),
            "--fmus", str(demo_fmus), "--stop", "0.2", "--quiet", "--no-plots", tmp=tmp_path)
    assert r.returncode == 0, r.stderr
    # ... and FMUs exported for the time-varying scenario run it.
    fit = export(tmp_path / "fit", "--agents", "20", "--sources", "1", "--field", "time_varying")
    r = run("simulate", str(SCENARIOS / "time-varying.toml"), "--out", str(tmp_path / "b"),
            "--fmus", str(fit), "--stop", "0.2", "--quiet", "--no-plots", tmp=tmp_path)
    assert r.returncode == 0, r.stderr
