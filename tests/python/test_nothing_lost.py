"""Issue 15, the run path of `shoal simulate`: nothing lost.

A C FMU compiled here (tests/fixtures/c-fmu) that logs warnings, segfaults or hangs in
fmi2DoStep from a given time; stderr full or closed (F3); Ctrl-C from the first moment, during
an export, and twice against a hung call (F7); results flushed before a crash and the unpacked
FMUs removed (F9); a full disk (F11, a small tmpfs, root only); memory that does not grow with
the number of rows (F6).
"""

import csv
import json
import os
import pathlib
import signal
import subprocess
import sys
import time
import zipfile

import pytest

from conftest import ROOT, fmu_binaries, shoal_binary

sys.path.insert(0, str(ROOT / "tests" / "fixtures" / "c-fmu"))
import build as cfmu  # noqa: E402

SCENARIOS = ROOT / "examples" / "scenarios"


@pytest.fixture(scope="module")
def counter(tmp_path_factory) -> pathlib.Path:
    return cfmu.build(tmp_path_factory.mktemp("cfmu"))


def system(dir: pathlib.Path, fmu: pathlib.Path, stop: float, step: float, b_params: str = "",
           a_params: str = "") -> pathlib.Path:
    """a: y = 1 + 2 t (Euler is exact); b: y' = a.y, b.steps counts b's steps."""
    return cfmu.two_counters(dir / "system.toml", fmu, stop, step, a_params=a_params, b_params=b_params)


def env_with_tmp(tmp: pathlib.Path) -> dict:
    tmp.mkdir(exist_ok=True)
    return {**os.environ, "SHOAL_FMU_BINARIES": str(fmu_binaries()), "TMPDIR": str(tmp)}


def read_rows(path: pathlib.Path):
    """The rows of results.csv; the file must end at the end of a row and every row be whole."""
    text = path.read_text()
    assert text.endswith("\n"), f"{path} ends mid-row: {text[-80:]!r}"
    rows = list(csv.reader(text.splitlines()))
    head, body = rows[0], rows[1:]
    assert all(len(r) == len(head) for r in body), "a row is cut"
    return head, [[float(x) for x in r] for r in body]


def check_counter_rows(head, rows, step):
    """a.y = 1 + 2 t and b.steps = t / step on every row: the rows are the completed steps."""
    ia, isteps = head.index("a.y"), head.index("b.steps")
    for k, r in enumerate(rows):
        assert r[0] == pytest.approx(k * step)
        assert r[ia] == pytest.approx(1.0 + 2.0 * r[0])
        assert r[isteps] == k


def sigint_is_caught(pid: int) -> bool:
    """Whether shoal has its SIGINT handler installed (Linux: SigCgt in /proc/PID/status). The
    process must run shoal already: before the exec it is a copy of Python, which catches
    SIGINT too."""
    try:
        if pathlib.Path(os.readlink(f"/proc/{pid}/exe")) != shoal_binary().resolve():
            return False
        status = pathlib.Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    caught = int(next(l for l in status.splitlines() if l.startswith("SigCgt:")).split()[1], 16)
    return bool(caught & (1 << (signal.SIGINT - 1)))


def wait_for(cond, seconds: float) -> bool:
    deadline = time.time() + seconds
    while time.time() < deadline:
        if cond():
            return True
        time.sleep(0.005)
    return cond()


@pytest.mark.parametrize("stderr", ["dev-full", "closed-pipe"])
def test_fmu_warnings_into_a_full_or_closed_stderr_lose_nothing(tmp_path, counter, stderr):
    """F3: the logger callback echoes FMU warnings on stderr; a stderr that is /dev/full or a
    pipe whose reader is gone (`2>&1 | head -1`) used to panic inside the callback and abort."""
    sys_file = system(tmp_path, counter, 3.0, 0.1, a_params=", warn_time = 0.25")
    out = tmp_path / "out"
    args = [str(shoal_binary()), "simulate", str(sys_file), "--out", str(out), "--quiet"]
    env = env_with_tmp(tmp_path / "tmp")
    if stderr == "dev-full":
        with open("/dev/full", "w") as full:
            rc = subprocess.run(args, stdout=subprocess.DEVNULL, stderr=full, env=env).returncode
    else:
        r, w = os.pipe()
        os.close(r)
        try:
            rc = subprocess.run(args, stdout=subprocess.DEVNULL, stderr=w, env=env).returncode
        finally:
            os.close(w)
    assert rc == 0
    head, rows = read_rows(out / "results.csv")
    assert len(rows) == 31
    check_counter_rows(head, rows, 0.1)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["steps"] == 30
    assert list((tmp_path / "tmp").iterdir()) == []


def test_rows_are_on_disk_every_simulated_second_when_a_component_segfaults(tmp_path, counter):
    """F9: b writes through a null pointer in the step from t = 2.6 s. Nothing of shoal runs
    after that; the rows up to t = 2 s were on disk already (flushed once a simulated second),
    and the file ends at the end of a row."""
    sys_file = system(tmp_path, counter, 5.0, 0.1, b_params=", crash_time = 2.55")
    out = tmp_path / "out"
    r = subprocess.run([str(shoal_binary()), "simulate", str(sys_file), "--out", str(out), "--quiet"],
                       capture_output=True, text=True, env=env_with_tmp(tmp_path / "tmp"), timeout=60)
    assert r.returncode == -signal.SIGSEGV, r.stderr
    head, rows = read_rows(out / "results.csv")
    assert 21 <= len(rows) <= 27, len(rows)  # t = 0 .. 2.0 at least; the step from 2.6 never ended
    check_counter_rows(head, rows, 0.1)


def test_a_hung_component_is_given_up_on_at_the_second_ctrl_c(tmp_path, counter):
    """F7, F9: b never returns from the step from t = 2.1 s. The rows up to 2 s are on disk
    while it hangs; the first Ctrl-C cannot stop it; the second gives up: a clear message
    naming the call, exit 1, every completed row flushed, an "interrupted" summary, and the
    unpacked FMUs removed."""
    sys_file = system(tmp_path, counter, 5.0, 0.1, b_params=", hang_time = 2.05")
    out = tmp_path / "out"
    tmp = tmp_path / "tmp"
    err_path = tmp_path / "stderr"
    with open(err_path, "w") as err:
        p = subprocess.Popen([str(shoal_binary()), "simulate", str(sys_file), "--out", str(out), "--quiet"],
                             stdout=subprocess.DEVNULL, stderr=err, env=env_with_tmp(tmp))
    try:
        csv_path = out / "results.csv"

        def flushed_to_2s():
            try:
                return "\n2.0," in csv_path.read_text()
            except OSError:
                return False
        assert wait_for(flushed_to_2s, 30), "the rows up to t = 2 s never reached results.csv"
        p.send_signal(signal.SIGINT)
        wait_for(lambda: "Ctrl-C again" in err_path.read_text(), 10)
        assert p.poll() is None  # hung: the first Ctrl-C cannot stop it
        p.send_signal(signal.SIGINT)
        rc = p.wait(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    err = err_path.read_text()
    assert rc == 1, err
    assert "gave up after a second Ctrl-C: no return from b in fmi2DoStep (from t = 2.1 s)" in err, err
    head, rows = read_rows(out / "results.csv")
    assert len(rows) == 22  # t = 0 .. 2.1: every completed step
    check_counter_rows(head, rows, 0.1)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["steps"] == 21
    assert "b in fmi2DoStep" in summary["failure"]
    assert list(tmp.iterdir()) == []  # the unpacked FMUs are gone


def start_and_interrupt(args, env, out_dir: pathlib.Path, partial_glob: str):
    """Starts shoal, sends SIGINT as soon as its handler is installed (or, where it never is,
    when a partial FMU appears or after 120 s), and returns (rc, stderr)."""
    p = subprocess.Popen([str(shoal_binary()), *args], stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE, text=True, env=env)
    try:
        wait_for(lambda: sigint_is_caught(p.pid) or p.poll() is not None
                 or any(out_dir.glob(partial_glob)), 120)
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    return p.returncode, err


def test_ctrl_c_from_the_first_moment_stops_the_run(tmp_path, counter):
    """F7: a SIGINT while the FMUs are still being opened used to be forgotten (the stop flag
    was cleared after opening them) and the run went on to "completed". Here b's FMU carries
    64 MiB of resources, so unpacking it takes a while, and each step sleeps 20 ms (2 s for the
    whole run): a SIGINT sent as soon as shoal catches it must end the run early."""
    slow = tmp_path / "slow.fmu"
    with zipfile.ZipFile(counter) as zin, zipfile.ZipFile(slow, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            zout.writestr(item, zin.read(item.filename))
        zout.writestr("resources/padding.bin", bytes(64 << 20))
    sys_file = system(tmp_path, counter, 10.0, 0.1, b_params=", step_sleep = 0.02")
    sys_file.write_text(sys_file.read_text().replace(f'fmu = "{counter}"\nparams = {{ rate = 0.0',
                                                     f'fmu = "{slow}"\nparams = {{ rate = 0.0'))
    assert str(slow) in sys_file.read_text()
    out = tmp_path / "out"
    tmp = tmp_path / "tmp"
    rc, err = start_and_interrupt(["simulate", str(sys_file), "--out", str(out), "--quiet"],
                                  env_with_tmp(tmp), out, "nothing")
    assert rc == 1, err
    assert "interrupted at t =" in err, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["steps"] < 100
    head, rows = read_rows(out / "results.csv")
    assert len(rows) == summary["steps"] + 1
    assert list(tmp.iterdir()) == []


def test_ctrl_c_during_export_leaves_no_partial_fmu(tmp_path):
    """F7: `shoal export` honours SIGINT from its start: it stops before its next file and
    leaves no OUT/.field.fmu.XXXX behind (it used to die, leaving the partial file)."""
    out = tmp_path / "fmu"
    out.mkdir()
    rc, err = start_and_interrupt(["export", "--out", str(out), "--agents", "6000"],
                                  env_with_tmp(tmp_path / "tmp"), out, ".*.fmu.*")
    assert rc == 1, err
    assert "interrupted (Ctrl-C) during the export" in err, err
    assert [f.name for f in out.iterdir() if f.name.startswith(".")] == []


def test_ctrl_c_during_the_export_of_simulate_leaves_an_interrupted_summary(tmp_path):
    """F7: `shoal simulate` exporting its FMUs into OUT/fmu: Ctrl-C from the start leaves no
    partial FMU and a summary saying "interrupted"."""
    sc = tmp_path / "tv.toml"
    sc.write_text((SCENARIOS / "time-varying.toml").read_text()
                  .replace('model = "hippocampus"', 'model = "perfect"'))
    out = tmp_path / "out"
    out.mkdir()
    rc, err = start_and_interrupt(["simulate", str(sc), "--out", str(out), "--quiet"],
                                  env_with_tmp(tmp_path / "tmp"), out, "fmu/.*.fmu.*")
    assert rc == 1, err
    assert "interrupted" in err, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    fmu = out / "fmu"
    assert not fmu.exists() or [f.name for f in fmu.iterdir() if f.name.startswith(".")] == []


@pytest.fixture
def small_disk(tmp_path):
    """A 320 KiB tmpfs (root only: CI runs as root)."""
    if os.geteuid() != 0:
        pytest.skip("mounting a small tmpfs needs root")
    mnt = tmp_path / "disk"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=320k", "tmpfs", str(mnt)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", str(mnt)], check=True)


def test_a_full_disk_keeps_whole_rows_and_a_summary_naming_the_csv(tmp_path, counter, small_disk):
    """F11: results.csv outgrows the disk at about 4 s of 100 s. The file ends at a whole row;
    summary.json is valid JSON saying "failed", its failure (and the command's error, first)
    the CSV's, not "cannot write summary.json"."""
    sys_file = system(tmp_path, counter, 100.0, 0.001)
    out = small_disk / "out"
    r = subprocess.run([str(shoal_binary()), "simulate", str(sys_file), "--out", str(out), "--quiet"],
                       capture_output=True, text=True, env=env_with_tmp(tmp_path / "tmp"), timeout=120)
    assert r.returncode == 1, r.stderr
    first = r.stderr.strip().splitlines()[0]
    assert "results.csv: cannot write: No space left on device" in first, r.stderr
    head, rows = read_rows(out / "results.csv")
    assert 0 < len(rows) < 100_001
    check_counter_rows(head, rows, 0.001)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed"
    assert "results.csv: cannot write: No space left on device" in summary["failure"]
    assert f"holds the rows up to t = {rows[-1][0]:g} s" in summary["failure"]
    assert sorted(f.name for f in out.iterdir()) == ["results.csv", "summary.json"]


def test_a_full_disk_with_plots_still_writes_the_summary(tmp_path, small_disk):
    """F11: a scenario with plots on a disk that fills up: the plots fail too, but the CSV's
    error comes first and the summary is written."""
    sc = tmp_path / "tv.toml"
    sc.write_text((SCENARIOS / "time-varying.toml").read_text()
                  .replace('model = "hippocampus"', 'model = "perfect"'))
    fmus = tmp_path / "fmu"
    env = env_with_tmp(tmp_path / "tmp")
    # FMUs that fit the scenario (simulate --fmus refuses others): 20 agents, one drifting source.
    subprocess.run([str(shoal_binary()), "export", "--out", str(fmus), "--agents", "20",
                    "--field", "time_varying", "--sources", "1"], check=True, env=env, capture_output=True)
    out = small_disk / "out"
    r = subprocess.run([str(shoal_binary()), "simulate", str(sc), "--out", str(out), "--fmus", str(fmus),
                        "--quiet"], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 1, r.stderr
    assert "results.csv: cannot write: No space left on device" in r.stderr.splitlines()[0], r.stderr
    read_rows(out / "results.csv")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and "results.csv" in summary["failure"]
    assert len(summary["final_positions"]) == 20


def peak_rss_kib(args, env) -> int:
    """Peak resident memory (KiB) of one shoal run, measured in a fresh Python process so that
    no earlier child counts."""
    code = ("import resource, subprocess, sys; subprocess.run(sys.argv[1:], check=True, "
            "stdout=subprocess.DEVNULL); print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")
    r = subprocess.run([sys.executable, "-c", code, str(shoal_binary()), *args], capture_output=True,
                       text=True, env=env, check=True)
    return int(r.stdout.strip())


def test_memory_does_not_grow_with_the_number_of_rows(tmp_path, counter):
    """F6: the master keeps no rows; 1000 rows and 400,000 rows peak at the same memory (it
    used to keep every row: about 60 MB more for the long run)."""
    env = env_with_tmp(tmp_path / "tmp")
    peaks = []
    for stop in (1.0, 400.0):
        d = tmp_path / f"s{int(stop)}"
        d.mkdir()
        sys_file = system(d, counter, stop, 0.001)
        peaks.append(peak_rss_kib(["simulate", str(sys_file), "--out", str(d / "out"), "--quiet"], env))
        assert len((d / "out" / "results.csv").read_text().splitlines()) == int(stop * 1000) + 2
    assert peaks[1] - peaks[0] < 8 * 1024, peaks
