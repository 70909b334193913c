"""The study's plots: the success rate over one axis (line with the Wilson interval) or two
(heatmap), and box plots of the outcomes per cell."""

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after the backend)


BOXED = ("centroid_distance_m_1", "time_to_0_5m_s", "closest_pair_after_20s_m", "lambda2_final",
         "speed_limit_fraction", "median_rms_p_ref_second_half_m_s", "median_rms_speed_second_half_m_s",
         "wall_time_s")


def _save(fig, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)


def _label(cell: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in cell.items()) or "all runs"


def write(out: Path, study, summary: dict, table: list[dict]) -> None:
    cells = summary["cells"]
    axes = study.axes
    fig, ax = plt.subplots(figsize=(7, 4.5))
    if len(axes) == 2:
        xs, ys = axes[1].values, axes[0].values
        grid = [[float("nan")] * len(xs) for _ in ys]
        for c in cells:
            if c["success_rate"] is not None:
                i = [json.dumps(v) for v in ys].index(json.dumps(c["cell"][axes[0].key]))
                j = [json.dumps(v) for v in xs].index(json.dumps(c["cell"][axes[1].key]))
                grid[i][j] = c["success_rate"]
        im = ax.imshow(grid, vmin=0, vmax=1, cmap="viridis", origin="lower", aspect="auto")
        ax.set_xticks(range(len(xs)), [str(v) for v in xs])
        ax.set_yticks(range(len(ys)), [str(v) for v in ys])
        ax.set_xlabel(axes[1].key)
        ax.set_ylabel(axes[0].key)
        fig.colorbar(im, ax=ax, label="success rate")
    else:
        done = [c for c in cells if c["success_rate"] is not None]
        labels = [_label(c["cell"]) for c in done]
        rate = [c["success_rate"] for c in done]
        err = [[r - c["wilson95"][0] for r, c in zip(rate, done)], [c["wilson95"][1] - r for r, c in zip(rate, done)]]
        ax.errorbar(range(len(done)), rate, yerr=err, marker="o", capsize=4)
        ax.set_xticks(range(len(done)), labels, rotation=20 if len(done) > 4 else 0)
        ax.set_xlabel(axes[0].key if len(axes) == 1 else "cell")
        ax.set_ylim(-0.05, 1.05)
        ax.set_ylabel("success rate (95 % Wilson interval)")
    ax.set_title(f"{study.name}: success rate")
    fig.tight_layout()
    _save(fig, out / "success_rate.png")

    names = [n for n in BOXED if any(n in r for r in table)]
    if not names:
        return
    fig, axs = plt.subplots(len(names), 1, figsize=(7, 2.2 * len(names)), squeeze=False)
    for ax, name in zip(axs[:, 0], names):
        data, labels = [], []
        for c in cells:
            vals = [float(r[name]) for r in table if r["status"] == "completed" and name in r
                    and all(json.dumps(r[k]) == json.dumps(v) for k, v in c["cell"].items())]
            vals = [v for v in vals if v == v and abs(v) != float("inf")]
            data.append(vals)
            labels.append(_label(c["cell"]))
        ax.boxplot(data, tick_labels=labels)
        ax.set_ylabel(name, fontsize=8)
    fig.tight_layout()
    _save(fig, out / "outcomes.png")
