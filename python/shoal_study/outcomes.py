"""A run's outcomes, read from its summary.json (src/results.rs says what it holds: shoal
computes every figure a success criterion reads, the study only reads them), and the success
criteria they are judged by.
"""

import math
import re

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
    out["speed_limit_fraction"] = num(summary.get("speed_limit_fraction"))
    out["components_final"] = num(summary.get("components_final"))
    out["lambda2_min"] = num(summary.get("lambda2_min"))
    out["lambda2_final"] = num(summary.get("lambda2_final"))
    out["simulated_time_s"] = num(summary.get("simulated_time_s"))
    return out
