#!/usr/bin/env python3
"""O(N^2) numpy reference of one flock.fmu doStep (fmu-flock `Network::step_measured`), for the
side-by-side ratio with the criterion bench `cargo bench -p fmu-flock --bench step`.

Same formulas (Olfati-Saber 2006 sigma-norm convention, paper defaults d=7, r=1.2d, eps=0.1,
a=b=5, h=0.2, c=2, k1=0, k2=0.1) and the same step: inputs x, v, grad, hess held over a
communication step of 0.1 s, one force evaluation, exact double-integrator update.
Same swarm: uniform random in a cube whose side is calibrated so that the measured mean
neighbour count within r is 9 (as `swarm` in fmu-flock/benches/step.rs; boundary agents have
fewer neighbours, so the cube is a little smaller than the bulk density 9 / (4/3 pi r^3) gives).

Usage: python3 benches/flock_numpy.py [N ...]   (default 1000)
"""
import sys
import time

import numpy as np

D, R, EPS, A, B, H, C, K1, K2 = 7.0, 8.4, 0.1, 5.0, 5.0, 0.2, 2.0, 0.0, 0.1


def sigma_norm(z2):
    return z2 / (1.0 + np.sqrt(1.0 + EPS * z2))


D_A, R_A = sigma_norm(D * D), sigma_norm(R * R)
C_PHI = abs(A - B) / np.sqrt(4 * A * B)


def rho_h(z):
    out = np.where(z < H, 1.0, 0.5 * (1.0 + np.cos(np.pi * (z - H) / (1.0 - H))))
    return np.where(z <= 1.0, out, 0.0)


def phi(z):
    s = z + C_PHI
    return 0.5 * ((A + B) * s / np.sqrt(1.0 + s * s) + (A - B))


def accelerations(x, v, grad, hess):
    z = x[None, :, :] - x[:, None, :]  # z[i, j] = x_j - x_i
    z2 = np.einsum("ijk,ijk->ij", z, z)
    np.fill_diagonal(z2, 4.0 * R * R)  # no self-interaction (beyond the range)
    root = np.sqrt(1.0 + EPS * z2)
    s = z2 / (1.0 + root)
    aij = np.where(z2 < R * R, rho_h(s / R_A), 0.0)
    g = aij * phi(s - D_A) / root
    dv = v[None, :, :] - v[:, None, :]
    f = np.einsum("ij,ijk->ik", g, z) + np.einsum("ij,ijk->ik", aij, dv)
    hxx, hxy, hxz, hyy, hyz, hzz = hess.T
    hv = np.stack(
        [
            hxx * v[:, 0] + hxy * v[:, 1] + hxz * v[:, 2],
            hxy * v[:, 0] + hyy * v[:, 1] + hyz * v[:, 2],
            hxz * v[:, 0] + hyz * v[:, 1] + hzz * v[:, 2],
        ],
        axis=1,
    )
    return f - C * v - K1 * hv - K2 * grad


def do_step(q, p, h, x, v, grad, hess):
    a = accelerations(x, v, grad, hess)
    return q + h * p + 0.5 * h * h * a, p + h * a


def mean_neighbours(x):
    z = x[None, :, :] - x[:, None, :]
    z2 = np.einsum("ijk,ijk->ij", z, z)
    return ((z2 < R * R).sum() - len(x)) / len(x)


def swarm(n, rng, neighbours=9.0):
    unit = rng.uniform(0.0, 1.0, (n, 3))
    side = (n * 4.0 / 3.0 * np.pi * R**3 / neighbours) ** (1.0 / 3.0)
    if n > 10:
        for _ in range(30):
            mean = mean_neighbours(unit * side)
            if abs(mean - neighbours) < 0.02:
                break
            side *= (mean / neighbours) ** (1.0 / 3.0)
    return unit * side


def main():
    sizes = [int(a) for a in sys.argv[1:]] or [1000]
    rng = np.random.default_rng(1)
    for n in sizes:
        x = swarm(n, rng)
        v = rng.uniform(-1.0, 1.0, (n, 3))
        grad = np.stack([2 * (x[:, 0] - 1), 4 * (x[:, 1] - 8), x[:, 2] - 5], axis=1)
        hess = np.tile([2.0, 0.0, 0.0, 4.0, 0.0, 1.0], (n, 1))
        q, p = x.copy(), v.copy()
        do_step(q, p, 0.1, x, v, grad, hess)  # warm-up
        reps, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < 3.0 or reps < 3:
            q, p = do_step(q, p, 0.1, x, v, grad, hess)
            reps += 1
        dt = (time.perf_counter() - t0) / reps
        print(f"N = {n} (mean neighbours {mean_neighbours(x):.2f}): {dt * 1e3:.2f} ms per doStep, {reps / (time.perf_counter() - t0):.1f} steps/s, "
              f"{dt / n * 1e9:.0f} ns per agent (numpy {np.__version__})")


if __name__ == "__main__":
    main()
