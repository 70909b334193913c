"""`python -m shoal_study.markdown DIR`: a study's summary.json as the Markdown table the guide
shows (docs/studies.md, docs/swarm.md) (per cell: success rate with its 95 % Wilson interval, median and 10-90 % range of the
outcomes its success criteria bound, or of the main outcomes without criteria), followed by
every unsuccessful run and the criteria it failed."""

import json
import sys
from pathlib import Path

# The columns of a study whose criteria bound no outcome.
COLUMNS = [("centroid_distance_m_1", "final centroid distance [m]"),
           ("time_to_0_5m_s", "time to 0.5 m [s]"),
           ("closest_pair_after_20s_m", "closest pair after 20 s [m]"),
           ("lambda2_final", "lambda2 final"),
           ("speed_limit_fraction", "at the speed limit"),
           ("wall_time_s", "wall time [s]")]
SIDE_WORDS = {"below": "<", "above": ">", "at_most": "<=", "at_least": ">="}


def fmt(stats: dict | None) -> str:
    if not stats or stats["median"] is None:
        return "-"
    return f"{stats['median']:.3g} ({stats['q10']:.3g}-{stats['q90']:.3g})"


def columns(summary: dict) -> list[tuple[str, str]]:
    """(outcome, heading) per bounded outcome, the bound in the heading; COLUMNS without any."""
    crit = summary.get("success_criteria") or {}
    cols = []
    for side, word in SIDE_WORDS.items():
        for name, bound in (crit.get(side) or {}).items():
            cols.append((name, f"{name} {word} {bound:g}"))
    return cols or COLUMNS


def _stats(outcomes: dict, name: str):
    """The statistics of `name`, or of its first group (`name_1`) for per-group outcomes."""
    return outcomes.get(name) or outcomes.get(f"{name}_1")


def table(summary: dict) -> str:
    cols = columns(summary)
    head = ["cell", "runs", "success [95 % Wilson]"] + [c[1] for c in cols]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    misses = []
    for c in summary["cells"]:
        cell = ", ".join(f"{k} = {v}" for k, v in c["cell"].items()) or "all"
        rate = "-" if c["success_rate"] is None else (
            f"{c['successes']}/{c['runs']} [{c['wilson95'][0]:.2f}, {c['wilson95'][1]:.2f}]")
        o = c["outcomes"]
        lines.append("| " + " | ".join([cell, str(c["runs"]), rate] + [fmt(_stats(o, k)) for k, _ in cols]) + " |")
        for u in c.get("unsuccessful", []):
            params = ", ".join(f"{k} = {v}" for k, v in u["params"].items())
            misses.append(f"- {params}: {u['failed']}")
    return "\n".join(lines + ([""] + misses if misses else []))


BEGIN = "<!-- study table: {} -->"
END = "<!-- end of study table -->"


def replace_block(text: str, name: str, table_text: str) -> str:
    """`text` with the block between `BEGIN.format(name)` and the next `END` replaced by
    `table_text`; ValueError naming the marker when the block is missing."""
    begin = BEGIN.format(name)
    start = text.find(begin)
    end = text.find(END, start)
    if start < 0 or end < 0:
        raise ValueError(f"no block {begin!r} ... {END!r}")
    return text[: start + len(begin)] + "\n" + table_text + "\n" + text[end:]


def main(argv: list[str]) -> None:
    """`DIR`: print the table; `--readme FILE NAME DIR`: write it into FILE's block NAME."""
    if len(argv) == 1:
        print(table(json.loads((Path(argv[0]) / "summary.json").read_text())))
        return
    if len(argv) == 4 and argv[0] == "--readme":
        path, name, out = Path(argv[1]), argv[2], Path(argv[3])
        new = replace_block(path.read_text(), name, table(json.loads((out / "summary.json").read_text())))
        tmp = path.with_name(f".{path.name}.tmp")
        tmp.write_text(new)
        tmp.replace(path)
        print(f"wrote the table of {out} into {path} ({name})")
        return
    sys.exit("usage: python -m shoal_study.markdown STUDY_OUT_DIR\n"
             "       python -m shoal_study.markdown --readme docs/studies.md NAME STUDY_OUT_DIR")


if __name__ == "__main__":
    try:
        main(sys.argv[1:])
    except (OSError, ValueError) as e:
        sys.exit(f"error: {e}")
