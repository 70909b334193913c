"""What a study writes: `study.csv` (one row per completed run), `summary.json` (per cell,
the success rate with its 95 % Wilson interval and the median and 10/90 % quantiles of each
outcome) and the plots. Every file is written atomically."""

import csv
import io
import json
import math
from pathlib import Path

import numpy as np

from . import outcomes
from .runner import json_text, write_atomic

Z95 = 1.959963984540054  # the standard normal's 97.5 % quantile
FIRST = ["index", "run_id"]
STATUS = ["status", "reason", "wall_time_s"]
VERDICT = ["success", "failed_criteria"]


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a success rate k/n (NaN, NaN for n = 0)."""
    if n == 0:
        return math.nan, math.nan
    p = k / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z / den * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def _cell(value) -> str:
    if isinstance(value, float):
        return repr(value)  # shortest round trip: the exact double
    if isinstance(value, (list, dict)):
        return json.dumps(value)
    return str(value)


def rows(study, done: dict) -> list[dict]:
    """Rows of the completed runs, in the study's order, with success judged."""
    out = []
    for run in study.runs:
        o = done.get(run.run_id)
        if o is None:
            continue
        row = {"index": run.index, "run_id": run.run_id, **run.params}
        row.update({k: v for k, v in o.items() if k != "run_id"})
        failed = outcomes.failed_criteria(o, study.success)
        row["success"] = int(not failed)
        row["failed_criteria"] = "; ".join(failed)
        out.append(row)
    return out


def write_csv(path: Path, study, table: list[dict]) -> None:
    outcome_cols = []
    for r in table:
        for k in r:
            if k not in outcome_cols and k not in FIRST + STATUS + study.param_keys + VERDICT:
                outcome_cols.append(k)
    cols = FIRST + study.param_keys + VERDICT + STATUS + outcome_cols
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in table:
        w.writerow([_cell(r.get(c, "")) for c in cols])
    write_atomic(path, buf.getvalue())


def _numeric_outcomes(table: list[dict]) -> list[str]:
    names = []
    skip = set(FIRST + ["success", "status", "reason"])
    for r in table:
        for k, v in r.items():
            if k not in skip and k not in names and isinstance(v, (int, float)) and not isinstance(v, bool):
                names.append(k)
    return names


def cells(study, table: list[dict]) -> list[dict]:
    """Per cell of the grid (one combination of the [[axis]] values; a study without axes is
    one cell): runs, successes, Wilson interval, and quantiles of every numeric outcome over
    its completed runs."""
    names = [n for n in _numeric_outcomes(table) if n not in study.param_keys]
    out = []
    by_cell: dict[tuple, list[dict]] = {}
    for r in table:
        by_cell.setdefault(tuple(json.dumps(r[a.key]) for a in study.axes), []).append(r)
    for key in dict.fromkeys(tuple(json.dumps(v) for v in run.cell) for run in study.runs):
        rs = by_cell.get(key, [])
        k = sum(r["success"] for r in rs)
        lo, hi = wilson(k, len(rs))
        stats = {}
        for n in names:
            vals = np.array([float(r[n]) for r in rs if r["status"] == "completed" and n in r], dtype=float)
            vals = vals[np.isfinite(vals)]
            stats[n] = ({"median": float(np.median(vals)), "q10": float(np.quantile(vals, 0.1)),
                         "q90": float(np.quantile(vals, 0.9)), "n": int(len(vals))}
                        if len(vals) else {"median": None, "q10": None, "q90": None, "n": 0})
        out.append({"cell": {a.key: json.loads(v) for a, v in zip(study.axes, key)},
                    "runs": len(rs), "failed": sum(r["status"] != "completed" for r in rs),
                    "successes": k, "success_rate": k / len(rs) if rs else None,
                    "wilson95": [lo, hi] if rs else None, "outcomes": stats,
                    # Each unsuccessful run: its parameters (the seed) and the criteria it failed.
                    "unsuccessful": [{"params": {k: r[k] for k in study.param_keys if k in r},
                                      "failed": r["failed_criteria"]} for r in rs if not r["success"]]})
    return out


def shown(path: Path) -> str:
    """`path` relative to the working folder when it lies inside it (a summary kept in a
    repository names no folder of the machine it ran on), else as it is."""
    try:
        return str(Path(path).resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def write_all(out: Path, study, done: dict, planned: int, plots: bool = True) -> dict:
    """study.csv, summary.json and (with `plots`) the PNGs from the runs done so far."""
    table = rows(study, done)
    write_csv(out / "study.csv", study, table)
    summary = {
        "study": study.name, "description": study.description, "file": str(study.path),
        "scenario": shown(study.base_path),
        "runs_planned": planned, "runs_done": len(table),
        "runs_failed": sum(r["status"] != "completed" for r in table),
        "success_criteria": study.success, "axes": [a.key for a in study.axes],
        "replicates": ([study.seeds.key] if study.seeds else []) + (list(study.sample[0]) if study.sample else []),
        "cells": cells(study, table),
    }
    write_atomic(out / "summary.json", json_text(summary))
    if plots and table:
        from . import plots as plotting
        plotting.write(out, study, summary, table)
    return summary
