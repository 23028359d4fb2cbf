"""The one rule for the value-function cache folder, shared by every command (run, batch, demo, hji build).

``--cache-dir`` (given explicitly), else the environment variable ``WEAVING_COSIM_CACHE_DIR``, else the
repository's ``hji_cache/`` (whatever the current directory).  ``run``, ``batch`` and ``demo`` set the variable while
they run (``use_cache_dir``), so batch workers (child processes) use the same folder.
"""

from __future__ import annotations

import contextlib
import functools
import os
from pathlib import Path

ENV_VAR = "WEAVING_COSIM_CACHE_DIR"
DEFAULT = Path(__file__).resolve().parents[1] / "hji_cache"
"""The repository's value-function cache folder."""


def cache_dir(explicit: str | os.PathLike | None = None) -> Path:
    """The cache folder: ``explicit``, else ``$WEAVING_COSIM_CACHE_DIR``, else ``DEFAULT``."""
    if explicit is not None and str(explicit) != "":
        return Path(explicit).expanduser()
    env = os.environ.get(ENV_VAR)
    return Path(env).expanduser() if env else DEFAULT


@contextlib.contextmanager
def use_cache_dir(explicit: str | os.PathLike | None):
    """Within the block, ``$WEAVING_COSIM_CACHE_DIR`` holds ``cache_dir(explicit)`` (for this process and the
    batch workers it starts); restored afterwards.  Yields the folder."""
    folder, before = cache_dir(explicit), os.environ.get(ENV_VAR)
    os.environ[ENV_VAR] = str(folder)
    try:
        yield folder
    finally:
        if before is None:
            os.environ.pop(ENV_VAR, None)
        else:
            os.environ[ENV_VAR] = before


def add_cache_dir_argument(parser) -> None:
    """The ``--cache-dir`` option, the same for every command."""
    parser.add_argument("--cache-dir", default=None,
                        help=f"value-function cache folder (default: ${ENV_VAR}, else the repository's hji_cache/)")


def with_cache_dir(run):
    """Wrap a command's ``run(args)`` in ``use_cache_dir(args.cache_dir)``."""
    @functools.wraps(run)
    def wrapped(args):
        with use_cache_dir(args.cache_dir):
            return run(args)
    return wrapped
