"""The safe swarm's figures in summary.json (issue 20 items 2 and 4), recomputed independently
from the same run's results.csv with numpy: the closest pair after 5 s, the time below d_safe,
the largest reference lag after 20 s, the time to 0.5 m, the median RMS reference and vehicle
speeds over the second half, the components of the final graph, and the share of reference
samples at a speed limit."""

import json
import re

import numpy as np

from conftest import shoal
from test_simulate import scenario_copy

STOP = 150.0


def triples(header, pattern):
    found = {}
    for i, name in enumerate(header):
        m = re.fullmatch(pattern, name)
        if m:
            found.setdefault(m.group(1), {})[int(m.group(2))] = i
    return np.array([[d[k] for k in (1, 2, 3)] for d in found.values()])


def test_the_summary_figures_are_what_the_rows_say(tmp_path):
    sc = scenario_copy(tmp_path, "source-seeking-3d.toml",
                       {"stop = 600.0": f"stop = {STOP}", "seed = 1": "seed = 6"})
    out = tmp_path / "out"
    shoal("simulate", str(sc), "--out", str(out), timeout=900)
    s = json.loads((out / "summary.json").read_text())
    header = (out / "results.csv").read_text().split("\n", 1)[0].split(",")
    data = np.loadtxt(out / "results.csv", delimiter=",", skiprows=1)
    t = data[:, 0]
    x = data[:, triples(header, r"(auv\d+)\.x\[(\d)\]")]
    v = data[:, triples(header, r"(auv\d+)\.v\[(\d)\]")]
    q = data[:, triples(header, r"flock\.agent\[(\d+)\]\.q_ref\[(\d)\]")]
    p = data[:, triples(header, r"flock\.agent\[(\d+)\]\.p_ref\[(\d)\]")]
    n = x.shape[1]
    pair = np.linalg.norm(x[:, :, None] - x[:, None, :], axis=-1)
    pair[:, np.eye(n, dtype=bool)] = np.inf
    closest = pair.min(axis=(1, 2))
    assert s["min_pairwise_distance_after_5s"] == closest[t >= 5.0].min()
    assert s["min_pairwise_distance_after_20s"] == closest[t >= 20.0].min()
    below = closest[1:] < s["d_safe"]
    assert s["d_safe"] == 1.0
    assert np.isclose(s["time_below_d_safe_s"], np.diff(t)[below].sum(), atol=1e-9)
    lag = np.linalg.norm(x - q, axis=-1)
    assert np.isclose(s["max_reference_lag_after_20s"], lag[t >= 20.0].max(), rtol=1e-12)
    # The centroid (one source, every agent in its group) within 0.5 m from some time to the end.
    centroid = np.linalg.norm(x.mean(axis=1) - np.array([1.0, 8.0, 5.0]), axis=-1)
    outside = np.nonzero(centroid > 0.5)[0]
    assert outside[-1] < len(t) - 1, "the flock should be there within 150 s"
    assert np.isclose(s["time_to_0_5m_s"], t[outside[-1] + 1])
    late = t >= STOP / 2
    for key, series in [("median_rms_p_ref_second_half", p), ("median_rms_speed_second_half", v)]:
        rms = np.sqrt((np.linalg.norm(series[late], axis=-1) ** 2).mean(axis=0))
        assert np.isclose(s[key], np.median(rms), rtol=1e-9), (key, s[key], np.median(rms))
    # One component: every agent linked through pairs closer than r = 8.4 m at the end.
    last = x[-1]
    linked = np.linalg.norm(last[:, None] - last[None, :], axis=-1) < 8.4
    reach = linked.copy()
    for _ in range(n):
        reach = reach | (reach.astype(int) @ linked.astype(int) > 0)
    assert s["components_final"] == len({tuple(row) for row in reach})


def test_the_speed_limit_fraction_is_what_the_rows_say(tmp_path):
    """The time-varying scenario's references are limited to v_max = 0.3 m/s and vz_max =
    0.1 m/s: the share of (agent, row) samples with |p_ref| or |p_ref[3]| at its limit, from
    results.csv, is summary.json's."""
    sc = scenario_copy(tmp_path, "time-varying.toml", {"stop = 300.0": "stop = 60.0"})
    out = tmp_path / "out"
    shoal("simulate", str(sc), "--out", str(out), "--no-plots", timeout=900)
    s = json.loads((out / "summary.json").read_text())
    header = (out / "results.csv").read_text().split("\n", 1)[0].split(",")
    data = np.loadtxt(out / "results.csv", delimiter=",", skiprows=1)
    p = data[:, triples(header, r"flock\.agent\[(\d+)\]\.p_ref\[(\d)\]")]
    at = (np.linalg.norm(p, axis=-1) >= 0.3 * (1 - 1e-9)) | (np.abs(p[:, :, 2]) >= 0.1 * (1 - 1e-9))
    assert 0.0 < at.mean() < 1.0, "some references should be at the limit, some not"
    assert s["speed_limit_fraction"] == at.mean(), (s["speed_limit_fraction"], at.mean())
