"""Where the shipped data live.

The data folder is ``$MFDOPT_DATA`` when set, otherwise the ``data/`` folder
of the source checkout (the package is installed editable from it).
"""

from __future__ import annotations

import os
from pathlib import Path

from mfdopt.errors import InputError


def data_dir() -> Path:
    """The data directory: ``$MFDOPT_DATA`` or the repository's ``data/``.

    Raises
    ------
    InputError
        ``$MFDOPT_DATA`` names a missing directory, or no data directory is
        found next to the package.
    """
    env = os.environ.get("MFDOPT_DATA")
    if env:
        p = Path(env).expanduser()
        if not p.is_dir():
            raise InputError(f"MFDOPT_DATA={env}: no such directory; set it to the data folder")
        return p
    # src layout: <repo>/src/mfdopt/paths.py -> <repo>/data
    p = Path(__file__).resolve().parents[2] / "data"
    if not p.is_dir():
        raise InputError(f"{p}: data directory not found; set MFDOPT_DATA to the data folder")
    return p


def repo_dir() -> Path:
    """The source checkout (parent of ``data/``)."""
    return data_dir().parent
