"""Runs field.fmu in fmpy with a scripted input and prints F at a few points.

usage: python examples/field_demo.py out/demo/fmu/field.fmu
The query points of agents 1..3 move along straight lines through the source (1, 8, 5) of the
paper's 3D field F = (x-1)^2 + 2(y-8)^2 + 0.5(z-5)^2; F falls to 0 where they pass it.
"""

import sys

import numpy as np
from fmpy import read_model_description, simulate_fmu


def main(path: str) -> None:
    md = read_model_description(path)
    n = sum(1 for v in md.modelVariables if v.name.startswith("agent[") and v.name.endswith(".F"))
    t = np.linspace(0.0, 10.0, 11)
    names = [f"agent[{i}].x[{k}]" for i in range(1, n + 1) for k in range(1, 4)]
    signal = np.zeros(len(t), dtype=[("time", float)] + [(name, float) for name in names])
    signal["time"] = t
    source = np.array([1.0, 8.0, 5.0])
    directions = [np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])]
    for i in range(1, n + 1):
        path_i = source + np.outer(t - 5.0, directions[(i - 1) % 3] * (1 + (i - 1) // 3))
        for k in range(3):
            signal[f"agent[{i}].x[{k + 1}]"] = path_i[:, k]
    shown = [f"agent[{i}].F" for i in (1, 2, 3)]
    result = simulate_fmu(path, stop_time=10.0, output_interval=1.0, input=signal,
                          output=names[:9] + shown)
    print(f"{md.modelName}: {n} query points, F of the paper's 3D field (source at (1, 8, 5))")
    print("   t/s | " + " | ".join(f"{'x of agent ' + s[6]:>24} {'F':>7}" for s in shown))
    for row in result:
        cells = []
        for j, name in enumerate(shown):
            x = [row[names[3 * j + k]] for k in range(3)]
            cells.append(f"({x[0]:6.2f},{x[1]:6.2f},{x[2]:6.2f}) {row[name]:7.2f}")
        print(f"{row['time']:6.1f} | " + " | ".join(cells))


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "out/demo/fmu/field.fmu")
