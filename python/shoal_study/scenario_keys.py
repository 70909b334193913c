"""Scenario keys as a study names them (`flock.k2`, `field.sources[1].velocity`,
`vehicles.set.NAME`): parsed, checked against the base scenario, and substituted.

Indices are 1-based, like shoal's structured variable names (`field.sources[1]` is the first
`[[field.sources]]`). A key must exist in the base scenario, except a new name directly in a
`set` table (`flock.set`, `field.set`, `vehicles.set`, which need not be in the base), which
passes any FMU parameter.
"""

import copy
import functools
import re
from pathlib import Path

_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_-]*)((?:\[\d+\])*)$")


@functools.lru_cache(maxsize=1024)
def parse(key: str) -> tuple:
    """`field.sources[1].velocity` -> ("field", "sources", 0, "velocity"); ValueError on a
    malformed key or an index below 1."""
    out: list = []
    for part in key.split("."):
        m = _TOKEN.match(part)
        if not m:
            raise ValueError(f"malformed key {key!r} (expected names joined by '.', with [n] indices)")
        out.append(m.group(1))
        for idx in re.findall(r"\[(\d+)\]", m.group(2)):
            if int(idx) < 1:
                raise ValueError(f"key {key!r}: indices start at 1")
            out.append(int(idx) - 1)
    return tuple(out)


def check(base: dict, key: str) -> None:
    """Raises ValueError unless `key` names a value of `base` (or a new name in a set table)."""
    tokens = parse(key)
    node = base
    for i, t in enumerate(tokens):
        last = i == len(tokens) - 1
        if isinstance(t, int):
            if not isinstance(node, list) or t >= len(node):
                have = len(node) if isinstance(node, list) else 0
                raise ValueError(f"key {key!r}: index {t + 1} does not exist in the base scenario ({have} entries)")
            node = node[t]
            continue
        if not isinstance(node, dict):
            raise ValueError(f"key {key!r}: {t!r} is not a table in the base scenario")
        if t not in node:
            parent = tokens[i - 1] if i else None
            # A set table passes any FMU parameter, and may itself be absent (empty).
            if (last and parent == "set") or (t == "set" and i == len(tokens) - 2):
                return
            raise ValueError(f"key {key!r}: {t!r} does not exist in the base scenario")
        node = node[t]


def substitute(base: dict, values: dict) -> dict:
    """`base` with each key of `values` set (keys already checked). Only the tables and lists
    on the keys' paths are copied, the rest is shared with `base`: a study derives up to
    100,000 scenarios from one base (a deep copy each took 19 s and 270 MB for 1e5), so neither
    the base nor a derived scenario may be changed in place."""
    out = dict(base)
    for key, value in values.items():
        tokens = parse(key)
        node = out
        for t in tokens[:-1]:
            # A set table may be absent from the base (empty).
            child = node.get(t, {}) if t == "set" else node[t]
            node[t] = copy.copy(child)
            node = node[t]
        node[tokens[-1]] = value
    return out


def absolute_paths(scenario: dict, base_dir: Path) -> dict:
    """The file names a scenario holds relative to its own file (vehicles.controller, a system
    file's component fmu) made absolute: the derived scenario lives in its run folder."""
    out = copy.deepcopy(scenario)
    vehicles = out.get("vehicles")
    if isinstance(vehicles, dict) and isinstance(vehicles.get("controller"), str):
        vehicles["controller"] = str((base_dir / vehicles["controller"]).resolve())
    for c in out.get("component", []) or []:
        if isinstance(c, dict) and isinstance(c.get("fmu"), str):
            c["fmu"] = str((base_dir / c["fmu"]).resolve())
    return out
