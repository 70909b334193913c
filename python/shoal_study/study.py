"""The study file: a base scenario, its axes, and what counts as success.

```toml
scenario = "../scenarios/source-seeking-3d.toml"   # relative to the study file
name = "k2-sweep"                                   # default: the file's stem
stop = 600.0          # [s] overrides experiment.stop of every run (optional)
timeout = 900.0       # [s] of wall time per run; a run past it is recorded as failed
threads = 1           # shoal simulate --threads per run
keep_csv = false      # keep each run's results.csv (default: deleted once the outcomes are in)

[seeds]               # a seed axis: from..to inclusive, or values = [...]
key = "initial.seed"  # default
from = 1
to = 20

[[axis]]              # any number; values = [...] or linspace = [start, stop, count]
key = "flock.k2"
values = [0.02, 0.05]

[sample]              # optional: count points drawn uniformly from a box (numpy, seeded)
count = 10
seed = 1
box = { "flock.c" = [0.1, 0.5] }

[success]             # default: the base scenario's own criteria (outcomes.default_success)
below = { centroid_distance_m = 0.5 }          # strictly below; at_most: below or equal
above = { closest_pair_m = 1.0, lambda2_final = 0.0 }   # strictly above; at_least: or equal
connected = false
```

Runs are the product seeds x axes x sample points, in that nesting order (the last axis
varies fastest); a *cell* is one combination of the `[[axis]]` values, over which seeds and
sample points are the replicates.

Every number is finite and bounded before anything is allocated from it (a count, a range of
seeds) or handed on (the limits below); an error names the file, the line and the key.
"""

import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import outcomes, scenario_keys
from .errors import StudyError, line_of, where

TOP_KEYS = {"scenario", "name", "description", "stop", "timeout", "threads", "keep_csv",
            "seeds", "axis", "sample", "success"}
SEED_KEYS = {"key", "from", "to", "values"}
AXIS_KEYS = {"key", "values", "linspace"}
SAMPLE_KEYS = {"count", "seed", "box"}
SUCCESS_KEYS = {"below", "above", "at_most", "at_least", "connected"}

# Runs one study may derive (seeds x axis values x sample points): each is a `shoal simulate` of
# seconds at least, so more is a typo (a range `to = 1000000000`), refused before any is derived.
MAX_RUNS = 100_000
# [s] of wall time per run: below what the wait for a run can take (poll(2) counts int milliseconds,
# 2^31 - 1 of them, 24.8 days; beyond it subprocess raises OverflowError).
MAX_TIMEOUT_S = 1e6
# shoal simulate --threads per run.
MAX_THREADS = 1024
# [s]: shoal bounds an experiment's times by this too (src/scenario.rs check_experiment).
MAX_TIME_S = 1e15
# Seeds are TOML integers in the derived scenario, which are signed 64-bit.
MAX_SEED = 2**63 - 1


@dataclass
class Axis:
    key: str
    values: list


@dataclass
class Run:
    index: int
    run_id: str
    params: dict          # key -> value of every axis, seed and sample key
    cell: tuple           # the [[axis]] values
    scenario: dict        # the full derived scenario


@dataclass
class Study:
    path: Path
    name: str
    description: str
    base_path: Path
    base: dict
    stop: float | None
    timeout: float
    threads: int
    keep_csv: bool
    seeds: Axis | None
    axes: list[Axis]
    sample: list[dict]    # one dict key -> value per sample point (empty: no sample)
    success: dict
    runs: list[Run] = field(default_factory=list)

    @property
    def param_keys(self) -> list[str]:
        keys = [self.seeds.key] if self.seeds else []
        keys += [a.key for a in self.axes]
        keys += list(self.sample[0]) if self.sample else []
        return keys


def _unknown(path, text, table, got: dict, allowed: set):
    for k in got:
        if k not in allowed:
            raise StudyError(f"{where(path, text, table, k)}: unknown key (expected one of {', '.join(sorted(allowed))})")


def _number(path, text, table, key, v, kind=float, minimum=None, maximum=None):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or (kind is int and not isinstance(v, int)):
        raise StudyError(f"{where(path, text, table, key)}: expected {'an integer' if kind is int else 'a number'}, got {v!r}")
    if not math.isfinite(v):
        raise StudyError(f"{where(path, text, table, key)}: {v!r} is not a finite number")
    if minimum is not None and v < minimum:
        raise StudyError(f"{where(path, text, table, key)}: {v!r} is below {minimum}")
    if maximum is not None and v > maximum:
        raise StudyError(f"{where(path, text, table, key)}: {v!r} is above {maximum}")
    return kind(v)


def _first_non_finite(node, at=()):
    """The key path of the first NaN or infinite float in a parsed TOML document, or None."""
    if isinstance(node, float) and not math.isfinite(node):
        return at
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for k, v in items:
        found = _first_non_finite(v, (*at, k))
        if found is not None:
            return found
    return None


def _check_finite(path, text, doc):
    """Refuses nan and inf anywhere in the study file (TOML allows them; no key means them),
    naming the line and the key: `[[axis]] values = [1.0, nan]` is `axis.values[2]`."""
    at = _first_non_finite(doc)
    if at is None:
        return
    # The longest prefix that is a header table ([a], or [[a]] with its index) holds the key; the
    # rest is, within the key's value, inline tables' keys and 1-based list positions.
    table = next((at[:n] for n in range(len(at) - 1, 0, -1) if line_of(text, at[:n], None)), ())
    key, rest = at[len(table)], at[len(table) + 1:]
    node = doc
    for k in at:
        node = node[k]
    suffix = "".join(f"[{k + 1}]" if isinstance(k, int) else f".{k}" for k in rest)
    raise StudyError(f"{where(path, text, table, key)}{suffix}: {node!r} is not a finite number")


def _count(path, text, table, key, n):
    """Refuses a count of runs above MAX_RUNS before anything is made of it."""
    if n > MAX_RUNS:
        raise StudyError(f"{where(path, text, table, key)}: {n} runs, more than the {MAX_RUNS} a study may have")


def _check_key(path, text, table, base_path, base, key):
    if not isinstance(key, str):
        raise StudyError(f"{where(path, text, table, 'key')}: expected a scenario key as a string, got {key!r}")
    try:
        scenario_keys.check(base, key)
    except ValueError as e:
        raise StudyError(f"{where(path, text, table, 'key')}: {e} ({base_path})") from None


def run_id(scenario: dict) -> str:
    """A hash of the run's full derived scenario: the same scenario is the same run."""
    text = json.dumps(scenario, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def load(path: str | Path) -> Study:
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise StudyError(f"{path}: cannot read: {e}") from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise StudyError(f"{path}: {e}") from None
    _check_finite(path, text, doc)
    _unknown(path, text, (), doc, TOP_KEYS)
    if not isinstance(doc.get("scenario"), str):
        raise StudyError(f"{where(path, text, (), 'scenario')}: the base scenario file is required (a path relative to the study file)")
    base_path = (path.parent / doc["scenario"]).resolve()
    try:
        base = tomllib.loads(base_path.read_text())
    except OSError as e:
        raise StudyError(f"{where(path, text, (), 'scenario')}: cannot read {base_path}: {e}") from None
    except tomllib.TOMLDecodeError as e:
        raise StudyError(f"{base_path}: {e}") from None
    base = scenario_keys.absolute_paths(base, base_path.parent)

    stop = doc.get("stop")
    if stop is not None:
        stop = _number(path, text, (), "stop", stop, minimum=0.0, maximum=MAX_TIME_S)
        if "experiment" not in base:
            raise StudyError(f"{where(path, text, (), 'stop')}: the base scenario {base_path} has no [experiment]")
    timeout = _number(path, text, (), "timeout", doc.get("timeout", 3600.0), minimum=0.0, maximum=MAX_TIMEOUT_S)
    threads = _number(path, text, (), "threads", doc.get("threads", 1), kind=int, minimum=1, maximum=MAX_THREADS)
    keep_csv = doc.get("keep_csv", False)
    if not isinstance(keep_csv, bool):
        raise StudyError(f"{where(path, text, (), 'keep_csv')}: expected true or false, got {keep_csv!r}")

    seeds = None
    if "seeds" in doc:
        s = doc["seeds"]
        table = ("seeds",)
        if not isinstance(s, dict):
            raise StudyError(f"{where(path, text, (), 'seeds')}: expected a table")
        _unknown(path, text, table, s, SEED_KEYS)
        key = s.get("key", "initial.seed")
        _check_key(path, text, table, base_path, base, key)
        if "values" in s:
            vals = s["values"]
            if (not isinstance(vals, list) or not vals
                    or not all(isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= MAX_SEED for v in vals)):
                raise StudyError(f"{where(path, text, table, 'values')}: expected a list of seeds 0..={MAX_SEED}, got {vals!r}")
            _count(path, text, table, "values", len(vals))
        elif "from" in s and "to" in s:
            lo = _number(path, text, table, "from", s["from"], kind=int, minimum=0, maximum=MAX_SEED)
            hi = _number(path, text, table, "to", s["to"], kind=int, minimum=lo, maximum=MAX_SEED)
            # Counted before the range is listed.
            _count(path, text, table, "to", hi - lo + 1)
            vals = list(range(lo, hi + 1))
        else:
            raise StudyError(f"{where(path, text, (), 'seeds')}: give from and to (inclusive), or values")
        seeds = Axis(key, vals)

    axes = []
    raw_axes = doc.get("axis", [])
    if not isinstance(raw_axes, list):
        raise StudyError(f"{where(path, text, (), 'axis')}: expected [[axis]] tables")
    for i, a in enumerate(raw_axes):
        table = ("axis", i)
        if not isinstance(a, dict):
            raise StudyError(f"{where(path, text, (), 'axis')}: expected [[axis]] tables")
        _unknown(path, text, table, a, AXIS_KEYS)
        if "key" not in a:
            raise StudyError(f"{where(path, text, table, None)}: [[axis]] number {i + 1} has no key")
        _check_key(path, text, table, base_path, base, a["key"])
        if ("values" in a) == ("linspace" in a):
            raise StudyError(f"{where(path, text, table, 'key')}: give either values or linspace = [start, stop, count]")
        if "values" in a:
            vals = a["values"]
            if not isinstance(vals, list) or not vals:
                raise StudyError(f"{where(path, text, table, 'values')}: expected a non-empty list, got {vals!r}")
        else:
            ls = a["linspace"]
            if (not isinstance(ls, list) or len(ls) != 3 or not all(isinstance(v, (int, float)) for v in ls)
                    or not isinstance(ls[2], int) or ls[2] < 1):
                raise StudyError(f"{where(path, text, table, 'linspace')}: expected [start, stop, count >= 1], got {ls!r}")
            _count(path, text, table, "linspace", ls[2])
            vals = [float(v) for v in np.linspace(ls[0], ls[1], ls[2])]
        axes.append(Axis(a["key"], vals))
    taken = ([seeds.key] if seeds else []) + [a.key for a in axes]
    if len(set(taken)) != len(taken):
        raise StudyError(f"{path}: a key appears on two axes: {taken}")

    sample = []
    if "sample" in doc:
        s = doc["sample"]
        table = ("sample",)
        if not isinstance(s, dict):
            raise StudyError(f"{where(path, text, (), 'sample')}: expected a table")
        _unknown(path, text, table, s, SAMPLE_KEYS)
        count = _number(path, text, table, "count", s.get("count"), kind=int, minimum=1)
        _count(path, text, table, "count", count)
        seed = _number(path, text, table, "seed", s.get("seed", 0), kind=int, minimum=0, maximum=MAX_SEED)
        box = s.get("box")
        if not isinstance(box, dict) or not box:
            raise StudyError(f"{where(path, text, table, 'box')}: expected a table key = [low, high]")
        for key, lh in box.items():
            try:
                scenario_keys.check(base, key)
            except ValueError as e:
                raise StudyError(f"{where(path, text, ('sample', 'box'), key)}: {e} ({base_path})") from None
            if key in taken:
                raise StudyError(f"{where(path, text, ('sample', 'box'), key)}: already an axis")
            if (not isinstance(lh, list) or len(lh) != 2 or not all(isinstance(v, (int, float)) for v in lh)
                    or not lh[0] <= lh[1]):
                raise StudyError(f"{where(path, text, ('sample', 'box'), key)}: expected [low, high] with low <= high, got {lh!r}")
            if not math.isfinite(float(lh[1]) - float(lh[0])):
                # The draws are low + u (high - low): the width must be a finite number too.
                raise StudyError(f"{where(path, text, ('sample', 'box'), key)}: high - low of {lh!r} is not a finite number")
        # The points are part of each run's derived scenario, hence of its id: should another
        # numpy draw other numbers from the same seed, those are new runs, never mislabelled old ones.
        rng = np.random.default_rng(seed)
        keys = list(box)
        draws = rng.uniform(0.0, 1.0, size=(count, len(keys)))
        sample = [{k: float(box[k][0] + u * (box[k][1] - box[k][0])) for k, u in zip(keys, row)} for row in draws]

    success = outcomes.default_success(base)
    if "success" in doc:
        s = doc["success"]
        table = ("success",)
        if not isinstance(s, dict):
            raise StudyError(f"{where(path, text, (), 'success')}: expected a table")
        _unknown(path, text, table, s, SUCCESS_KEYS)
        success = {side: {} for side in outcomes.SIDES} | {"connected": False}
        for side in outcomes.SIDES:
            if not isinstance(s.get(side, {}), dict):
                raise StudyError(f"{where(path, text, table, side)}: expected a table OUTCOME = BOUND, got {s[side]!r}")
            for name, bound in s.get(side, {}).items():
                if name not in outcomes.CRITERIA:
                    raise StudyError(f"{where(path, text, table, side)}: unknown outcome {name!r} (one of {', '.join(outcomes.CRITERIA)})")
                success[side][name] = _number(path, text, table, side, bound)
        connected = s.get("connected", False)
        if not isinstance(connected, bool):
            raise StudyError(f"{where(path, text, table, 'connected')}: expected true or false, got {connected!r}")
        success["connected"] = connected

    runs = math.prod([len(seeds.values) if seeds else 1, *(len(a.values) for a in axes), len(sample) or 1])
    if runs > MAX_RUNS:
        raise StudyError(f"{path}: {runs} runs (seeds x [[axis]] values x sample points), more than the "
                         f"{MAX_RUNS} a study may have: split it into studies of fewer runs")

    description = doc.get("description", "")
    if not isinstance(description, str):
        raise StudyError(f"{where(path, text, (), 'description')}: expected a string, got {description!r}")
    study = Study(path, doc.get("name", path.stem), description, base_path, base, stop, timeout, threads,
                  keep_csv, seeds, axes, sample, success)
    study.runs = derive(study)
    return study


def derive(study: Study) -> list[Run]:
    """Every run of the study, in a fixed order."""
    seed_vals = study.seeds.values if study.seeds else [None]
    samples = study.sample or [{}]
    runs = []
    seen = {}
    grid = itertools.product(seed_vals, itertools.product(*[a.values for a in study.axes]), samples)
    for seed, cell, point in grid:
        params = {}
        if study.seeds:
            params[study.seeds.key] = seed
        params.update({a.key: v for a, v in zip(study.axes, cell)})
        params.update(point)
        # The stop time is one more substitution: the derived scenarios share the base's
        # unchanged tables (scenario_keys.substitute), which are never changed in place.
        stop = {} if study.stop is None else {"experiment.stop": study.stop}
        scenario = scenario_keys.substitute(study.base, {**params, **stop})
        rid = run_id(scenario)
        if rid in seen:
            raise StudyError(f"{study.path}: runs {seen[rid] + 1} and {len(runs) + 1} derive the same scenario ({params})")
        seen[rid] = len(runs)
        runs.append(Run(len(runs), rid, params, tuple(cell), scenario))
    return runs
