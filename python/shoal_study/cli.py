"""`python -m shoal_study STUDY.toml --out DIR [--scheduler tcp://HOST:PORT] [--workers N]`."""

import argparse
import fcntl
import hashlib
import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import tomli_w

from . import engine, report, runner
from .errors import StudyError
from .study import load

ROOT = Path(__file__).resolve().parents[2]
# Written last into an export folder: the export configuration, and that the export is whole.
EXPORTED = "export.json"
# The lock of a study folder, and who holds it.
LOCK = ".study.lock"


def parse_args(argv):
    p = argparse.ArgumentParser(prog="python -m shoal_study", description=__doc__)
    p.add_argument("study", type=Path, help="the study file (TOML)")
    p.add_argument("--out", type=Path, required=True, help="output folder (created; rerun to resume)")
    p.add_argument("--scheduler", help="address of a running Dask scheduler, tcp://HOST:PORT "
                   "(default: a LocalCluster on this machine)")
    p.add_argument("--workers", type=int, help="LocalCluster worker processes (default: one per core)")
    p.add_argument("--sequential", action="store_true", help="no Dask: the runs one after another here")
    p.add_argument("--fmus", type=Path, help="folder with field.fmu, flock.fmu, auv.fmu for every run "
                   "(default: exported once per distinct export configuration into OUT/fmu/)")
    p.add_argument("--shoal", type=Path, help="the shoal binary (default: $SHOAL_BIN, else target/release/shoal)")
    p.add_argument("--retry-failed", action="store_true", help="run the failed runs of an earlier attempt again")
    p.add_argument("--no-plots", action="store_true", help="no PNGs")
    a = p.parse_args(argv)
    if a.workers is not None and a.workers < 1:
        p.error(f"--workers {a.workers}: at least 1")
    if a.scheduler is not None and (a.sequential or a.workers is not None):
        p.error("--scheduler runs on that cluster's workers: --sequential and --workers do not apply")
    return a


def shoal_binary(arg: Path | None) -> Path:
    exe = arg or Path(os.environ.get("SHOAL_BIN", ROOT / "target" / "release" / "shoal"))
    exe = exe.resolve()
    if not exe.is_file():
        raise StudyError(f"shoal binary {exe} not found: build it (make build), or give --shoal / SHOAL_BIN")
    return exe


def shoal_export(shoal: Path, scenario_path: Path, out: Path, *extra: str) -> str:
    """`shoal export --for SCENARIO --out OUT [extra]`'s standard output."""
    r = subprocess.run([str(shoal), "export", "--for", str(scenario_path), "--out", str(out), *extra],
                       capture_output=True, text=True)
    if r.returncode != 0:
        raise StudyError(f"shoal export --for {scenario_path} failed ({r.returncode}): {r.stderr.strip()}")
    return r.stdout


def export(shoal: Path, fmu_root: Path, scenario: dict) -> Path | None:
    """The FMUs a run's scenario needs, as `shoal export --for` describes and writes them (the
    study keeps no copy of what an export depends on), into fmu_root/<hash of the
    description>/, each distinct export once; None for a system file, whose FMUs are its own."""
    if "component" in scenario:
        return None
    fmu_root.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(suffix=".toml", prefix=".scenario-", dir=fmu_root)
    with os.fdopen(fd, "w") as f:
        f.write(tomli_w.dumps(scenario))
    try:
        described = shoal_export(shoal, Path(name), fmu_root, "--describe").strip()
        h = hashlib.sha256(described.encode()).hexdigest()[:12]
        final = fmu_root / h
        if (final / EXPORTED).is_file():
            return final
        tmp = fmu_root / f".{h}.partial"
        shutil.rmtree(tmp, ignore_errors=True)
        shoal_export(shoal, Path(name), tmp)
        (tmp / EXPORTED).write_text(described + "\n")
        shutil.rmtree(final, ignore_errors=True)
        os.rename(tmp, final)
        return final
    finally:
        os.unlink(name)


def export_key(scenario: dict) -> str:
    """Runs whose scenarios differ only in where the agents start share one export (the
    initial placement is the master's, never an FMU's): they are described once."""
    return json.dumps({k: v for k, v in scenario.items() if k != "initial"}, sort_keys=True)


def lock_out(out: Path, study_path: Path):
    """Locks the study folder `out` for this process (flock, so a driver that dies releases it):
    two studies into one folder shared, and deleted, each other's partial export folders, and
    one of them died. A second study fails at once, naming the holder. Returns the open lock
    file, held as long as it stays open."""
    f = open(out / LOCK, "a+")
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        f.seek(0)
        holder = f.read().strip() or "its holder is not written yet"
        f.close()
        raise StudyError(f"--out {out}: another study is writing into it ({holder}); wait for it "
                         f"to end, or give another --out") from None
    f.seek(0)
    f.truncate()
    f.write(f"pid {os.getpid()} on {socket.gethostname()} since {time.strftime('%Y-%m-%d %H:%M:%S')}, "
            f"study {study_path.resolve()}\n")
    f.flush()
    return f


def clean_partials(runs: Path, older_than_s: float) -> None:
    """Partial folders of attempts long dead (a killed worker's orphaned shoal)."""
    now = time.time()
    for p in (runs / ".partial").glob("*"):
        try:
            if now - p.stat().st_mtime > older_than_s:
                shutil.rmtree(p, ignore_errors=True)
        except OSError:
            pass


def on_disk(study, runs: Path) -> dict:
    """The outcomes of the study's runs completed so far (their run folders)."""
    found = {}
    for run in study.runs:
        o = runner.read_outcome(runs / run.run_id)
        if o is not None:
            found[run.run_id] = o
    return found


def main(argv=None) -> int:
    a = parse_args(argv)
    try:
        study = load(a.study)
        shoal = shoal_binary(a.shoal)
        if a.fmus is not None and not (a.fmus / "flock.fmu").is_file():
            raise StudyError(f"--fmus {a.fmus}: no flock.fmu in that folder")
        out = a.out.resolve()
        runs = out / "runs"
        runs.mkdir(parents=True, exist_ok=True)
        # Before anything in the folder is touched (partial folders cleaned, failed runs removed).
        _lock = lock_out(out, a.study)  # held while main runs
    except StudyError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    clean_partials(runs, study.timeout + 60.0)

    if a.retry_failed:
        for run_id, o in on_disk(study, runs).items():
            if o.get("status") != "completed":
                shutil.rmtree(runs / run_id)
    done = on_disk(study, runs)
    pending = [r for r in study.runs if r.run_id not in done]
    print(f"{study.name}: {len(study.runs)} runs, {len(done)} already done, {len(pending)} to run",
          file=sys.stderr, flush=True)

    tasks = []
    try:
        fmus_by_config = {}
        for run in pending:
            fmus = a.fmus.resolve() if a.fmus else None
            if fmus is None:
                key = export_key(run.scenario)
                if key not in fmus_by_config:
                    try:
                        fmus_by_config[key] = export(shoal, out / "fmu", run.scenario)
                    except StudyError:
                        # A scenario shoal refuses (a run of a sweep into a bad value): its
                        # runs fail with shoal's own message when they load it, and the
                        # study goes on.
                        fmus_by_config[key] = None
                fmus = fmus_by_config[key]
            tasks.append({
                "run_id": run.run_id, "runs_dir": str(runs), "scenario": run.scenario,
                "shoal": str(shoal), "fmus": str(fmus) if fmus else None, "threads": study.threads,
                "timeout": study.timeout, "keep_csv": study.keep_csv,
                "attempts_log": str(out / "attempts.log"),
            })
    except StudyError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2

    progress = engine.Progress(len(study.runs), len(done),
                               sum(o.get("status") != "completed" for o in done.values()))

    def on_done(task, row):
        done[task["run_id"]] = row
        progress.add(row)

    interrupted = False
    try:
        if a.sequential:
            engine.run_sequential(tasks, on_done)
        elif tasks:
            with tempfile.TemporaryDirectory() as tmp:
                engine.run_dask(tasks, on_done, a.scheduler, a.workers, Path(tmp))
    except (KeyboardInterrupt, runner.RunInterrupted):
        interrupted = True
    except StudyError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    # Runs that completed on a worker but whose result had not reached us yet count too.
    done.update(on_disk(study, runs))
    summary = report.write_all(out, study, done, len(study.runs), plots=not a.no_plots)
    if interrupted:
        print(f"\ninterrupted: {summary['runs_done']} of {len(study.runs)} runs done, written to "
              f"{out / 'study.csv'}; run the same command again to resume", file=sys.stderr)
        return 130
    print(f"{summary['runs_done']} runs ({summary['runs_failed']} failed): {out / 'study.csv'}, "
          f"{out / 'summary.json'}", file=sys.stderr)
    return 0
