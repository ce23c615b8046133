"""Writing figures: one atomic PNG writer for every report module."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from mfdopt.errors import InputError


def save_png(fig: Figure, path: str | os.PathLike, *, dpi: int = 130,
             make_dirs: bool = True) -> Path:
    """Save ``fig`` as PNG through a temporary file and a rename.

    A reader never sees a half-written file. The folder is created when
    ``make_dirs`` is true; otherwise a missing folder is an :class:`InputError`.
    Figures made with ``pyplot`` are closed afterwards.
    """
    out = Path(path)
    if make_dirs:
        out.parent.mkdir(parents=True, exist_ok=True)
    elif not out.parent.is_dir():
        raise InputError(f"{out}: folder {out.parent} does not exist; create it first")
    if fig.canvas is None or not hasattr(fig.canvas, "print_png"):
        FigureCanvasAgg(fig)
    fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.stem}.", suffix=".png")
    os.close(fd)
    try:
        fig.savefig(tmp, format="png", dpi=dpi, bbox_inches="tight")
        os.replace(tmp, out)
    finally:
        Path(tmp).unlink(missing_ok=True)
        import matplotlib.pyplot as plt

        if plt.fignum_exists(getattr(fig, "number", -1)):
            plt.close(fig)
    return out
