"""One run of a study, where a worker executes it: `shoal simulate` of the derived scenario
into a private partial folder, the outcomes, then one rename into `runs/<id>/`.

The rename makes a run complete at once: a worker killed mid-run (its `shoal` child may run
on as an orphan) leaves only a partial folder, and a retry elsewhere writes its own. A run
folder holds `scenario.toml`, `summary.json`, `outcome.json` (and `results.csv` when kept).

`outcome.json` is strict JSON: an outcome that has no value (NaN: `time_to_0_5m_s` of a flock
that never got within 0.5 m; infinite) is written as null, which JSON parsers take, and read
back as NaN (bare `NaN` is no JSON; Python wrote it, other parsers refuse the file).
"""

import json
import math
import os
import shutil
import socket
import subprocess
import time
import uuid
from pathlib import Path

import tomli_w

from . import outcomes

OUTCOME = "outcome.json"
# Lines of shoal's stderr kept as a failed run's reason.
REASON_LINES = 6


class RunInterrupted(Exception):
    """shoal was interrupted (Ctrl-C reached it): the run is no result and stays to do."""


def write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def json_safe(v):
    """`v` with every NaN or infinite float as None (null), in dicts and lists."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: json_safe(x) for k, x in v.items()}
    if isinstance(v, list):
        return [json_safe(x) for x in v]
    return v


def json_text(v) -> str:
    """`v` as strict JSON, NaN and infinities as null."""
    return json.dumps(json_safe(v), indent=1, allow_nan=False) + "\n"


def read_outcome(run_dir: Path) -> dict | None:
    """A run's outcome row, its nulls (outcomes without a value) as NaN again."""
    try:
        row = json.loads((run_dir / OUTCOME).read_text())
    except (OSError, ValueError):
        return None
    return {k: math.nan if v is None else v for k, v in row.items()} if isinstance(row, dict) else None


def execute(task: dict) -> dict:
    """Runs one task (a plain dict, so it pickles to any worker); returns its outcome row.
    A run that was completed meanwhile (by an earlier attempt) is returned as it is."""
    runs = Path(task["runs_dir"])
    final = runs / task["run_id"]
    done = read_outcome(final)
    if done is not None:
        return done
    partial = runs / ".partial" / f"{task['run_id']}-{uuid.uuid4().hex[:8]}"
    partial.mkdir(parents=True)
    try:
        return _attempt(task, partial, final)
    except BaseException:
        # Whatever stops the attempt here (an interrupt, a bad task) leaves no partial folder.
        shutil.rmtree(partial, ignore_errors=True)
        raise


def _attempt(task: dict, partial: Path, final: Path) -> dict:
    """One attempt of the task in its partial folder, renamed to `final` when done."""
    with open(task["attempts_log"], "a") as log:
        log.write(f"{time.time():.6f} {task['run_id']} {socket.gethostname()} {os.getpid()}\n")
    scenario_path = partial / "scenario.toml"
    scenario_path.write_text(tomli_w.dumps(task["scenario"]))
    cmd = [task["shoal"], "simulate", str(scenario_path), "--out", str(partial), "--threads",
           str(task["threads"]), "--quiet", "--no-plots"]
    if task.get("fmus"):
        cmd += ["--fmus", task["fmus"]]
    row = {"run_id": task["run_id"], "status": "failed", "reason": ""}
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=task["timeout"])
        stderr, code = proc.stderr, proc.returncode
    except subprocess.TimeoutExpired as e:
        # The captured output of a timed-out child is bytes whatever `text` says.
        raw = e.stderr or b""
        stderr, code = raw.decode(errors="replace") if isinstance(raw, bytes) else raw, None
        row["reason"] = f"timed out after {task['timeout']} s of wall time"
    except OSError as e:
        stderr, code = "", None
        row["reason"] = f"cannot run {task['shoal']}: {e}"
    row["wall_time_s"] = time.perf_counter() - t0
    if stderr.strip():
        (partial / "stderr.txt").write_text(stderr)
    summary = None
    try:
        summary = json.loads((partial / "summary.json").read_text())
    except (OSError, ValueError):
        pass
    if summary is not None and summary.get("status") == "interrupted":
        # Ctrl-C reached shoal too: not a result, the run is left for the resume.
        shutil.rmtree(partial, ignore_errors=True)
        raise RunInterrupted(f"run {task['run_id']} interrupted")
    if summary is not None:
        row["status"] = summary.get("status", "failed")
        row.update(outcomes.from_summary(summary))
        csv = partial / "results.csv"
        if csv.is_file() and not task["keep_csv"]:
            csv.unlink()
        if summary.get("failure"):
            row["reason"] = summary["failure"].replace("\n", " | ")
    if row["status"] != "completed" and not row["reason"]:
        tail = " | ".join(stderr.strip().splitlines()[-REASON_LINES:])
        row["reason"] = f"shoal simulate exited with {code}: {tail}" if code is not None else tail
    # The reason names the run folder as it ends up, not the attempt's (the same in every attempt).
    row["reason"] = row["reason"].replace(str(partial), str(final))
    write_atomic(partial / OUTCOME, json_text(row))
    try:
        os.rename(partial, final)
    except OSError:
        # Another attempt completed first: its folder stands.
        shutil.rmtree(partial, ignore_errors=True)
        return read_outcome(final) or row
    return row
