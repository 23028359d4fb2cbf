"""The planner's scoring kernels on several threads (``PlannerSettings.threads``): the candidates split into
contiguous chunks, each scored by the same compiled kernel (``nogil``) on its own Python thread.

The kernels share work between consecutive candidates only where it is exact (bit-equal robot states, or
plies shared by construction) and start each chunk from scratch, so the scores do not depend on the split.
Plain threads rather than numba's ``parallel``: its GNU OpenMP layer kills a process forked after its parent
ran a parallel region (the batch fork server runs a case before it forks), and spins between regions.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

_pool: ThreadPoolExecutor | None = None
_pool_key: tuple[int, int] | None = None
"""(process id, workers) of ``_pool``: a forked child, which has none of its parent's threads, makes its own."""


def check_threads(threads) -> int:
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
        raise ValueError(f"threads must be an int >= 1, got {threads!r}")
    return int(threads)


def chunk_bounds(n: int, chunks: int, align: int = 1) -> list[int]:
    """Bounds 0 = b_0 < ... < b_m = n of m <= ``chunks`` near-equal chunks whose inner bounds are multiples of
    ``align``."""
    units = -(-n // align)
    m = max(1, min(chunks, units))
    return [min(align * (units * i // m), n) for i in range(m + 1)]


def run_chunks(kernel, n: int, threads: int, align: int, args: tuple) -> None:
    """``kernel(c0, c1, *args)`` over the chunks of ``chunk_bounds(n, threads, align)``: the first on the calling
    thread, the others on a pool's threads (``kernel`` must release the GIL: ``njit(nogil=True)``)."""
    global _pool, _pool_key
    bounds = chunk_bounds(n, check_threads(threads), align)
    if len(bounds) == 2:
        kernel(0, n, *args)
        return
    key = (os.getpid(), len(bounds) - 2)
    if _pool_key != key:
        if _pool is not None and _pool_key[0] == key[0]:
            _pool.shutdown(wait=False)  # another thread count in this process (a forked child has no threads to stop)
        _pool, _pool_key = ThreadPoolExecutor(max_workers=key[1], thread_name_prefix="planner-chunk"), key
    rest = [_pool.submit(kernel, c0, c1, *args) for c0, c1 in zip(bounds[1:-1], bounds[2:])]
    try:
        kernel(bounds[0], bounds[1], *args)
    finally:
        for f in rest:
            f.result()
