"""`python -m shoal_study.markdown DIR`: a study's summary.json as the Markdown table the README
shows (per cell: success rate with its 95 % Wilson interval, median and 10-90 % range of the
main outcomes)."""

import json
import sys
from pathlib import Path

COLUMNS = [("centroid_distance_m_1", "final centroid distance [m]"),
           ("time_to_0_5m_s", "time to 0.5 m [s]"),
           ("closest_pair_after_20s_m", "closest pair after 20 s [m]"),
           ("lambda2_final", "lambda2 final"),
           ("speed_limit_fraction", "at the speed limit"),
           ("wall_time_s", "wall time [s]")]


def fmt(stats: dict | None) -> str:
    if not stats or stats["median"] is None:
        return "-"
    return f"{stats['median']:.3g} ({stats['q10']:.3g}-{stats['q90']:.3g})"


def table(summary: dict) -> str:
    head = ["cell", "runs", "success [95 % Wilson]"] + [c[1] for c in COLUMNS]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for c in summary["cells"]:
        cell = ", ".join(f"{k} = {v}" for k, v in c["cell"].items()) or "all"
        rate = "-" if c["success_rate"] is None else (
            f"{c['successes']}/{c['runs']} [{c['wilson95'][0]:.2f}, {c['wilson95'][1]:.2f}]")
        o = c["outcomes"]
        lines.append("| " + " | ".join([cell, str(c["runs"]), rate] + [fmt(o.get(k)) for k, _ in COLUMNS]) + " |")
    return "\n".join(lines)


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: python -m shoal_study.markdown STUDY_OUT_DIR")
    print(table(json.loads((Path(sys.argv[1]) / "summary.json").read_text())))
