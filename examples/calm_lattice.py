"""The calm lattice in one figure: the median over the agents of |p_ref| and of the vehicle speed
over time, for several `shoal simulate` runs of one scenario side by side (e.g. the paper's
measured-state coupling, shoal's reference-state coupling, and perfect tracking).

usage: python examples/calm_lattice.py OUT.png LABEL=RUN_DIR [LABEL=RUN_DIR ...]

Each RUN_DIR is the --out folder of a `shoal simulate` run (its results.csv is read). Runs
without vehicles (`vehicles.model = "perfect"`) have no vehicle columns: their vehicles are
where their references are, so the vehicle speed is |p_ref|.
"""

import csv
import pathlib
import re
import sys

import numpy as np


def read_results(path: pathlib.Path):
    """(time [s], |p_ref| [m/s] per agent, vehicle speed [m/s] per agent or None)."""
    with open(path, newline="") as f:
        head = next(csv.reader(f))  # RFC 4180: a name with a comma is quoted
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    col = {name: i for i, name in enumerate(head)}
    agents = sorted({int(m.group(1)) for name in head
                     if (m := re.fullmatch(r"flock\.agent\[(\d+)\]\.p_ref\[1\]", name))})
    if not agents:
        raise SystemExit(f"{path}: no flock.agent[i].p_ref columns")

    def norms(names):
        return np.stack([np.linalg.norm(data[:, [col[n] for n in ns]], axis=1) for ns in names], 1)

    p = norms([[f"flock.agent[{i}].p_ref[{k}]" for k in (1, 2, 3)] for i in agents])
    vehicles = sorted({m.group(1) for name in head if (m := re.fullmatch(r"(\w+)\.v\[1\]", name))})
    v = norms([[f"{a}.v[{k}]" for k in (1, 2, 3)] for a in vehicles]) if vehicles else None
    return data[:, col["time"]], p, v


def main(out: str, runs: list[str]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_p, ax_v) = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    for run in runs:
        label, _, folder = run.partition("=")
        if not folder:
            raise SystemExit(f"{run!r}: expected LABEL=RUN_DIR")
        t, p, v = read_results(pathlib.Path(folder) / "results.csv")
        line, = ax_p.semilogy(t, np.maximum(np.median(p, axis=1), 1e-6), label=label)
        speed = p if v is None else v
        ax_v.semilogy(t, np.maximum(np.median(speed, axis=1), 1e-6), color=line.get_color(), label=label)
    ax_p.set_ylabel("median |p_ref| [m/s]")
    ax_v.set_ylabel("median vehicle speed [m/s]")
    ax_v.set_xlabel("time [s]")
    for ax in (ax_p, ax_v):
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(loc="best")
    fig.suptitle("Median over the agents of the reference speed and the vehicle speed")
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    print(f"wrote {out}")


if __name__ == "__main__":
    if len(sys.argv) < 3:
        raise SystemExit(__doc__)
    main(sys.argv[1], sys.argv[2:])
