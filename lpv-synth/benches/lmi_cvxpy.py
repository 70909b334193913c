"""The stage-1 LMI problem of lpv-synth (gamma minimisation over a common Lyapunov pair on the
grid) posed in cvxpy and solved with Clarabel, side by side with the Rust timing.

    cargo run --release -p hippocampus-design --example lmi_export -- inner /tmp/inner_sdp.json
    python lpv-synth/benches/lmi_cvxpy.py /tmp/inner_sdp.json

The JSON holds exactly the cones the Rust side hands to clarabel (same projection bases, same
normalisation, same strictness margin and Lyapunov bound), so both tools solve one problem.
Needs numpy, cvxpy, clarabel (versions in lpv-synth/BENCH_NOTES.md).
"""

import json
import sys
import time

import cvxpy as cp
import numpy as np


def main(path: str) -> None:
    d = json.load(open(path))
    n = d["n"]
    margin, bound = d["margin"], d["lyap_bound"]
    t0 = time.perf_counter()
    R = cp.Variable((n, n), symmetric=True)
    S = cp.Variable((n, n), symmetric=True)
    g = cp.Variable()
    cons = []
    for c in d["cones"]:
        a, b, gg, g0 = (np.array(c[k]) for k in ("a", "b", "gg", "g0"))
        X = R if c["side"] == "R" else S
        G = c["scale"] * (g0 + a @ X @ b.T + b @ X @ a.T + g * gg) - margin * np.eye(g0.shape[0])
        # The expression is symmetric by construction; cvxpy wants it explicitly.
        cons.append(0.5 * (G + G.T) >> 0)
    cons.append(cp.bmat([[R, np.eye(n)], [np.eye(n), S]]) >> 0)
    cons += [bound * np.eye(n) - R >> 0, bound * np.eye(n) - S >> 0]
    prob = cp.Problem(cp.Minimize(g), cons)
    t1 = time.perf_counter()
    prob.solve(solver=cp.CLARABEL, tol_gap_rel=1e-5, tol_gap_abs=1e-5)
    t2 = time.perf_counter()
    st = prob.solver_stats
    rust = d["rust"]
    print(f"points {rust['grid_points']}, cones {len(d['cones'])}, n {n}")
    print(f"cvxpy+Clarabel: gamma {g.value:.5f} ({prob.status}, {st.num_iters} it), "
          f"clarabel {st.solve_time:.3f} s, model build {t1 - t0:.3f} s, "
          f"solve() incl. canonicalisation {t2 - t1:.3f} s, total {t2 - t0:.3f} s")
    print(f"lpv-synth:      gamma {rust['gamma']:.5f} ({rust['status']}, {rust['iterations']} it), "
          f"clarabel {rust['solve_time_s']:.3f} s, total (assembly + solve) {rust['wall_time_s']:.3f} s")


if __name__ == "__main__":
    main(sys.argv[1])
