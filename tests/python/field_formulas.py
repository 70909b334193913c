"""field.fmu's formulas written again in numpy, independently of the Rust code."""

import numpy as np

PAPER_3D = dict(centre=np.array([1.0, 8.0, 5.0]), P=np.diag([1.0, 2.0, 0.5]))
PAPER_PLANAR = [
    dict(A=1.0, s=np.array([-3.0, 12.0, 0.0]), c=np.array([0.01, 0.01, 0.0])),
    dict(A=1.0, s=np.array([17.0, 5.0, 0.0]), c=np.array([0.02, 0.02, 0.0])),
]
PACK = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)]


def quadratic(x, centre, P):
    d = x - centre
    return d @ P @ d, 2 * P @ d, np.array([2 * P[i, j] for i, j in PACK])


def gaussian(x, sources):
    f, g, H = 0.0, np.zeros(3), np.zeros((3, 3))
    for s in sources:
        d = x - s["s"]
        e = s["A"] * np.exp(-np.sum(s["c"] * d * d))
        u = 2 * s["c"] * d
        f -= e
        g += e * u
        H += e * (np.diag(2 * s["c"]) - np.outer(u, u))
    return f, g, np.array([H[i, j] for i, j in PACK])
