"""The OpenBLAS kernels the synthesis tests run `shoal synthesize` and the Rust examples under.

clarabel's dense linear algebra runs in OpenBLAS, which picks its kernel by CPU at run time;
each kernel rounds differently, so the same synthesis takes different interior-point paths on
different machines. OPENBLAS_CORETYPE forces one: these three cover the x86-64 generations (FMA
and AVX2, AVX, SSE only), whatever this machine would pick.
"""

import os

KERNELS = ("Haswell", "Sandybridge", "Nehalem")


def env(kernel: str) -> dict:
    """The environment of a child process that runs under OpenBLAS kernel `kernel` (one thread,
    as `make` runs everything) and says which kernel it got (OPENBLAS_VERBOSE=2: "Core: ...")."""
    return {**os.environ, "OPENBLAS_CORETYPE": kernel, "OPENBLAS_VERBOSE": "2",
            "OPENBLAS_NUM_THREADS": "1"}


def check(kernel: str, stderr: str) -> None:
    """Fails unless the child's OpenBLAS reported `kernel` (a build without runtime kernel
    selection would ignore OPENBLAS_CORETYPE, and the three runs would test one kernel)."""
    assert f"Core: {kernel}" in stderr, f"OPENBLAS_CORETYPE={kernel} not in effect:\n{stderr[-2000:]}"
