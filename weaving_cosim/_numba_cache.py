"""Numba's on-disk cache, keyed by a hash of this package's sources.

Numba's own cache is invalidated only when the file of the cached function changes, not when a compiled
function it calls (in another module) changes, which silently runs stale code.  Pointing the cache at a
folder named after a hash of every source file of the package that uses numba rules that out (files
without compiled code cannot change a compiled function, so editing them keeps the cache).

Fastmath callers.  Numba compiles a callee for a signature once, with the flags of its first caller: a
``fastmath`` kernel that is the first to call a plain ``@njit`` function leaves fast-math code in that
function's overload, which every later caller of that signature (and, through this cache, every later
process) then runs.  Which kernel ran first decided the closed loop's rounding: after an HJI build the
worst-case human input came out of the solver's fastmath compile, 2 ulp off IEEE, and the demo's MPC+HJI rows
differed from a run whose cache the controller had filled first.  So a function that a fastmath kernel calls
and other code calls too is ``inline="always"`` (inlined into each caller, compiled with that caller's flags),
and a fastmath kernel calls nothing else that is shared (``tests/test_numba_flags.py`` checks both in a fresh
cache).

``import weaving_cosim`` does not import numba: the folder goes into ``$NUMBA_CACHE_DIR``, which numba reads
when the first compiled module imports it (or straight into ``numba.config`` if numba is already loaded).
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path


def source_hash() -> str:
    """SHA-256 (first 16 hex digits) of the package's ``.py`` files that mention numba, in path order."""
    root = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        source = path.read_bytes()
        if b"numba" in source:
            digest.update(path.relative_to(root).as_posix().encode())
            digest.update(source)
    return digest.hexdigest()[:16]


def configure_numba_cache() -> Path:
    """Numba's cache folder: ``$NUMBA_CACHE_DIR`` (or ``~/.cache/weaving_cosim/numba``) / hash, exported in
    ``$NUMBA_CACHE_DIR`` (a child process that inherits it keeps it: its last part is already the hash)."""
    digest = source_hash()
    env = os.environ.get("NUMBA_CACHE_DIR")
    if env and Path(env).name == digest:
        folder = Path(env)
    else:
        base = env or os.path.join(os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"),
                                   "weaving_cosim", "numba")
        folder = Path(base) / digest
    os.environ["NUMBA_CACHE_DIR"] = str(folder)
    if "numba" in sys.modules:
        sys.modules["numba"].config.CACHE_DIR = str(folder)
    return folder
