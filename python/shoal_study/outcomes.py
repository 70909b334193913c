"""A run's outcomes, from its summary.json (src/results.rs says what it holds; shoal computes
every figure a success criterion reads) and, for the speed-limit fraction only, results.csv;
and the success criteria they are judged by.
"""

import csv
import math
import re
from pathlib import Path

import numpy as np

# A reference counts as at its speed limit when within this relative margin of it (the limit
# is a projection, so |p_ref| equals v_max there up to rounding).
AT_LIMIT_REL = 1e-9

# Outcomes a success criterion may bound (list-valued ones bound every group).
CRITERIA = (
    "centroid_distance_m", "centroid_distance_max_second_half_m", "group_size_min",
    "source_hull_margin_min_m", "nearest_agent_distance_max_m", "time_to_0_5m_s",
    "closest_pair_m", "closest_pair_after_5s_m", "closest_pair_after_20s_m", "lambda2_min",
    "lambda2_final", "speed_limit_fraction", "median_rms_p_ref_second_half_m_s",
    "median_rms_speed_second_half_m_s", "time_below_d_safe_s", "max_reference_lag_after_20s_m",
    "components_final",
)

# The sides of a [success] table: the outcome must be below / above the bound (strictly), or at
# most / at least it.
SIDES = {"below": lambda v, b: v < b, "above": lambda v, b: v > b,
         "at_most": lambda v, b: v <= b, "at_least": lambda v, b: v >= b}


def default_success(scenario: dict) -> dict:
    """The base scenario's own criteria (the flock issue's, as tests/python/test_simulate.py
    checks them): 3D quadratic field, centroid within 0.5 m, no pair ever closer than 1 m,
    connected at the end (lambda2 > 0); planar Gaussian sources, groups of at least 8 with the
    source inside their hull and an agent within 0.6 d, no pair closer than 0.75 d after 20 s,
    every group connected; a drifting source, the centroid within 2 m over the second half."""
    kind = (scenario.get("field") or {}).get("kind")
    d = (scenario.get("flock") or {}).get("d", 7.0)
    if kind == "quadratic":
        return {"below": {"centroid_distance_m": 0.5},
                "above": {"closest_pair_m": 1.0, "lambda2_final": 0.0}, "connected": False}
    if kind == "gaussian":
        return {"below": {"nearest_agent_distance_max_m": 0.6 * d},
                "above": {"group_size_min": 7.5, "source_hull_margin_min_m": 0.0,
                          "closest_pair_after_20s_m": 0.75 * d - 1e-12, "lambda2_final": 0.0},
                "connected": True}
    if kind == "time_varying":
        return {"below": {"centroid_distance_max_second_half_m": 2.0},
                "above": {"closest_pair_m": 1.0, "lambda2_final": 0.0}, "connected": False}
    return {"below": {}, "above": {}, "connected": False}


def failed_criteria(row: dict, criteria: dict) -> list[str]:
    """The criteria a run failed, each as `outcome = value, side bound` (a failed run fails
    "status"; an outcome it does not have fails as missing)."""
    if row.get("status") != "completed":
        return [f"status = {row.get('status')}"]

    def values(name):
        vals = [(k, v) for k, v in row.items() if k == name or re.fullmatch(re.escape(name) + r"_\d+", k)]
        return [(k, float(v)) for k, v in vals]

    failed = []
    for side, holds in SIDES.items():
        for name, bound in criteria.get(side, {}).items():
            vals = values(name)
            if not vals:
                failed.append(f"{name} missing")
            failed += [f"{k} = {v:.4g}, not {side.replace('_', ' ')} {bound:g}" for k, v in vals if not holds(v, bound)]
    if criteria.get("connected") and row.get("groups_connected") != 1:
        failed.append("a group not connected")
    return failed


def success(row: dict, criteria: dict) -> bool:
    """Whether a run met every criterion (a failed run never does)."""
    return not failed_criteria(row, criteria)


def _columns(header: list[str], pattern: str) -> list[list[int]]:
    """Per component or agent (in CSV order), the column indices of x[1..3]-like triples."""
    found: dict[str, dict[int, int]] = {}
    for i, name in enumerate(header):
        m = re.fullmatch(pattern, name)
        if m:
            found.setdefault(m.group(1), {})[int(m.group(2))] = i
    return [[d[k] for k in (1, 2, 3)] for d in found.values() if all(k in d for k in (1, 2, 3))]


def from_series(scenario: dict, header: list[str], data: np.ndarray) -> dict:
    """The one outcome that needs the time series: the share of samples at which a reference
    was at its speed limit."""
    dim = scenario.get("dim", 3)
    refs_p = _columns(header, r"flock\.agent\[(\d+)\]\.p_ref\[(\d)\]")
    out = {"speed_limit_fraction": math.nan}
    if len(data) == 0 or not refs_p:
        return out
    p = data[:, np.array(refs_p)][:, :, :dim]                  # (T, N, dim)
    speed = np.sqrt((p ** 2).sum(-1))
    flock = scenario.get("flock") or {}
    v_max, vz_max = flock.get("v_max", 0.0) or 0.0, flock.get("vz_max", 0.0) or 0.0
    if v_max > 0 or (vz_max > 0 and dim == 3):
        at = np.zeros(speed.shape, dtype=bool)
        if v_max > 0:
            at |= speed >= v_max * (1 - AT_LIMIT_REL)
        if vz_max > 0 and dim == 3:
            at |= np.abs(p[:, :, 2]) >= vz_max * (1 - AT_LIMIT_REL)
        out["speed_limit_fraction"] = float(at.mean())
    return out


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    """results.csv's column names and rows. The header is RFC 4180 (a name with a comma, as
    FMI 3.0's `g.agent.y[1,2]`, is quoted); the rows are plain numbers."""
    with open(path, newline="") as f:
        header = next(csv.reader(f), [])
    # A quoted name may hold a line break: the header then takes more than one line.
    data = np.loadtxt(path, delimiter=",", skiprows=1 + sum(n.count("\n") for n in header), ndmin=2)
    if data.size and data.shape[1] != len(header):
        raise ValueError(f"{len(header)} column names but {data.shape[1]} values a row")
    return header, data


def from_summary(summary: dict) -> dict:
    """The outcomes shoal's summary.json already holds, under the study's names."""
    def num(v):
        return math.nan if v is None else float(v)

    groups = summary.get("groups", [])
    out = {}
    for k, v in enumerate(summary.get("centroid_distance_to_source", []), start=1):
        out[f"centroid_distance_m_{k}"] = num(v)
    for k, v in enumerate(summary.get("centroid_distance_max_second_half", []), start=1):
        out[f"centroid_distance_max_second_half_m_{k}"] = num(v)
    for k, v in enumerate(summary.get("group_sizes", []), start=1):
        out[f"group_size_{k}"] = int(v)
    out["group_size_min"] = min(summary.get("group_sizes") or [0])
    out["source_hull_margin_min_m"] = min((num(g["source_hull_margin"]) for g in groups), default=math.nan)
    out["nearest_agent_distance_max_m"] = max((num(g["nearest_agent_distance"]) for g in groups), default=math.nan)
    out["groups_connected"] = int(bool(groups) and all(g["connected"] for g in groups))
    out["closest_pair_m"] = num(summary.get("min_pairwise_distance"))
    out["closest_pair_after_5s_m"] = num(summary.get("min_pairwise_distance_after_5s"))
    out["closest_pair_after_20s_m"] = num(summary.get("min_pairwise_distance_after_20s"))
    out["time_below_d_safe_s"] = num(summary.get("time_below_d_safe_s"))
    out["max_reference_lag_after_20s_m"] = num(summary.get("max_reference_lag_after_20s"))
    out["time_to_0_5m_s"] = num(summary.get("time_to_0_5m_s"))
    out["median_rms_p_ref_second_half_m_s"] = num(summary.get("median_rms_p_ref_second_half"))
    out["median_rms_speed_second_half_m_s"] = num(summary.get("median_rms_speed_second_half"))
    out["components_final"] = num(summary.get("components_final"))
    out["lambda2_min"] = num(summary.get("lambda2_min"))
    out["lambda2_final"] = num(summary.get("lambda2_final"))
    out["simulated_time_s"] = num(summary.get("simulated_time_s"))
    return out
