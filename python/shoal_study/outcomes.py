"""A run's outcomes, from its summary.json and results.csv (src/results.rs, src/simulate.rs
say what they hold), and the success criteria they are judged by.

Groups are the agents nearest each source (at the end for the summary's figures; at each
sample for the time series, as shoal's own `centroid_distance_max_second_half`).
"""

import csv
import math
import re
from pathlib import Path

import numpy as np

# Distance [m] a group's centroid must stay within for `time_to_0_5m_s`.
NEAR_M = 0.5
# A reference counts as at its speed limit when within this relative margin of it (the limit
# is a projection, so |p_ref| equals v_max there up to rounding).
AT_LIMIT_REL = 1e-9

# Outcomes a success criterion may bound (list-valued ones bound every group).
CRITERIA = (
    "centroid_distance_m", "centroid_distance_max_second_half_m", "group_size_min",
    "source_hull_margin_min_m", "nearest_agent_distance_max_m", "time_to_0_5m_s",
    "closest_pair_m", "closest_pair_after_20s_m", "lambda2_min", "lambda2_final",
    "speed_limit_fraction", "rms_p_ref_second_half_m_s", "rms_speed_second_half_m_s",
)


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


def success(row: dict, criteria: dict) -> bool:
    """Whether a run met every criterion (a failed run never does)."""
    if row.get("status") != "completed":
        return False

    def values(name):
        vals = [v for k, v in row.items() if k == name or re.fullmatch(re.escape(name) + r"_\d+", k)]
        return [float(v) for v in vals]

    for name, bound in criteria["below"].items():
        vals = values(name)
        if not vals or not all(v < bound for v in vals):
            return False
    for name, bound in criteria["above"].items():
        vals = values(name)
        if not vals or not all(v > bound for v in vals):
            return False
    if criteria.get("connected") and row.get("groups_connected") != 1:
        return False
    return True


def _sources(scenario: dict, times: np.ndarray) -> np.ndarray:
    """Sources over time, shape (T, K, 3) (src/simulate.rs `sources_at`)."""
    f = scenario.get("field") or {}
    kind = f.get("kind")
    if kind == "quadratic":
        c = np.array([f.get("centre", [1.0, 8.0, 5.0])], dtype=float)
        return np.broadcast_to(c, (len(times), 1, 3))
    srcs = f.get("sources", [])
    c = np.array([s["centre"] for s in srcs], dtype=float).reshape(-1, 3)
    if kind == "gaussian":
        return np.broadcast_to(c, (len(times), len(c), 3))
    v = np.array([s.get("velocity", [0.0, 0.0, 0.0]) for s in srcs], dtype=float).reshape(-1, 3)
    return c[None, :, :] + times[:, None, None] * v[None, :, :]


def _columns(header: list[str], pattern: str) -> list[list[int]]:
    """Per component or agent (in CSV order), the column indices of x[1..3]-like triples."""
    found: dict[str, dict[int, int]] = {}
    for i, name in enumerate(header):
        m = re.fullmatch(pattern, name)
        if m:
            found.setdefault(m.group(1), {})[int(m.group(2))] = i
    return [[d[k] for k in (1, 2, 3)] for d in found.values() if all(k in d for k in (1, 2, 3))]


def from_series(scenario: dict, header: list[str], data: np.ndarray) -> dict:
    """The outcomes that need the time series: time to 0.5 m, speed-limit fraction, RMS
    reference and vehicle speeds over the second half."""
    dim = scenario.get("dim", 3)
    times = data[:, 0]
    refs_p = _columns(header, r"flock\.agent\[(\d+)\]\.p_ref\[(\d)\]")
    perfect = (scenario.get("vehicles") or {}).get("model") == "perfect"
    if perfect:
        pos_cols = _columns(header, r"flock\.agent\[(\d+)\]\.q_ref\[(\d)\]")
        vel_cols = refs_p
    else:
        pos_cols = _columns(header, r"((?!flock\.|field\.)[^.]+)\.x\[(\d)\]")
        vel_cols = _columns(header, r"((?!flock\.|field\.)[^.]+)\.v\[(\d)\]")
    out = {"time_to_0_5m_s": math.nan, "speed_limit_fraction": math.nan,
           "rms_p_ref_second_half_m_s": math.nan, "rms_speed_second_half_m_s": math.nan}
    if len(times) == 0:
        return out
    second = times >= (times[0] + times[-1]) / 2.0

    if pos_cols and scenario.get("field"):
        pos = data[:, np.array(pos_cols)]                         # (T, N, 3)
        src = _sources(scenario, times)                            # (T, K, 3)
        diff = pos[:, :, None, :dim] - src[:, None, :, :dim]
        nearest = np.argmin(np.sqrt((diff ** 2).sum(-1)), axis=2)  # (T, N)
        within = np.ones(len(times), dtype=bool)
        for k in range(src.shape[1]):
            mask = nearest == k
            n = mask.sum(1)
            with np.errstate(invalid="ignore", divide="ignore"):
                cen = (pos * mask[:, :, None]).sum(1) / n[:, None]
            dist = np.sqrt(((cen[:, :dim] - src[:, k, :dim]) ** 2).sum(-1))
            within &= (n > 0) & (dist <= NEAR_M)
        if within[-1]:
            outside = np.nonzero(~within)[0]
            out["time_to_0_5m_s"] = float(times[outside[-1] + 1] if len(outside) else times[0])

    if refs_p:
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
        out["rms_p_ref_second_half_m_s"] = float(np.sqrt((speed[second] ** 2).mean()))
    if vel_cols:
        v = data[:, np.array(vel_cols)][:, :, :dim]
        out["rms_speed_second_half_m_s"] = float(np.sqrt((v[second] ** 2).sum(-1).mean()))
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
    out["closest_pair_after_20s_m"] = num(summary.get("min_pairwise_distance_after_20s"))
    out["lambda2_min"] = num(summary.get("lambda2_min"))
    out["lambda2_final"] = num(summary.get("lambda2_final"))
    out["simulated_time_s"] = num(summary.get("simulated_time_s"))
    return out
