"""What pinned bitwise results depend on beyond library versions: the machine's BLAS rounding."""

from __future__ import annotations

import hashlib

import numpy as np


def machine() -> str:
    """A digest of this machine's BLAS and LAPACK rounding on the shapes the
    solver uses (OpenBLAS chooses its kernels per processor, and their
    rounding reaches the solver's answers and the rollouts)."""
    rng = np.random.default_rng(0)
    h = hashlib.sha256()
    for shape in ((6, 3), (3, 6), (6, 6), (10, 3), (3, 10)):
        A, x = rng.normal(size=shape), rng.normal(size=shape[1])
        h.update((A @ x).tobytes())
        h.update((A.T @ A).tobytes())
    K = rng.normal(size=(9, 9))
    h.update(np.linalg.svd(K)[1].tobytes())
    h.update(np.linalg.solve(K, rng.normal(size=9)).tobytes())
    h.update(np.float64(np.linalg.norm(rng.normal(size=2))).tobytes())
    return h.hexdigest()[:16]
