"""The planner's scoring kernels on several numba threads (``PlannerSettings.threads``): the candidates split
into contiguous chunks, one thread each (``prange`` over the chunks).

The kernels share work between consecutive candidates only where it is exact (bit-equal robot states, or
plies shared by construction) and start each chunk from scratch, so the scores do not depend on the split.
"""

from __future__ import annotations

from contextlib import contextmanager

import numba
import numpy as np


def check_threads(threads) -> int:
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
        raise ValueError(f"threads must be an int >= 1, got {threads!r}")
    return int(threads)


def chunk_bounds(n: int, chunks: int, align: int = 1) -> np.ndarray:
    """Bounds 0 = b_0 < ... < b_m = n (int64) of m <= ``chunks`` near-equal chunks whose inner bounds are
    multiples of ``align``."""
    units = -(-n // align)
    edges = np.unique(np.minimum(align * np.round(np.linspace(0, units, min(chunks, units) + 1)).astype(np.int64), n))
    return edges if edges.size > 1 else np.array([0, n], dtype=np.int64)


@contextmanager
def numba_threads(n: int):
    """numba's thread count for the calling thread set to ``n`` (at most ``NUMBA_NUM_THREADS``), restored after."""
    prev = numba.get_num_threads()
    numba.set_num_threads(max(1, min(int(n), numba.config.NUMBA_NUM_THREADS)))
    try:
        yield
    finally:
        numba.set_num_threads(prev)
