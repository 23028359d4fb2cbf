"""The one rule for the value-function cache folder, shared by every command (run, batch, demo, hji build).

``--cache-dir`` (given explicitly), else the environment variable ``WEAVING_COSIM_CACHE_DIR``, else the
repository's ``hji_cache/`` (whatever the current directory).  The commands that take ``--cache-dir`` set
the variable, so batch workers (child processes) use the same folder.
"""

from __future__ import annotations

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


def use_cache_dir(explicit: str | os.PathLike | None) -> Path:
    """Resolve the folder and export it in ``$WEAVING_COSIM_CACHE_DIR`` for this process and its children."""
    folder = cache_dir(explicit)
    os.environ[ENV_VAR] = str(folder)
    return folder
