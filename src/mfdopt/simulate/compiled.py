"""Compile CasADi Functions to native code once, and cache the result on disk.

CasADi's own JIT writes its C sources and objects into the working directory
and recompiles in every process. Here the Functions are turned into C with
``CodeGenerator``, compiled with the system C compiler into a shared library
named by the hash of the code, and loaded back with ``casadi.external``. The
cache folder is ``$MFDOPT_CACHE`` or ``~/.cache/mfdopt``; a second run of the
same model skips the compiler. Without a working compiler the Functions stay
on CasADi's virtual machine (slower, same results) and a warning says so.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path

import casadi as ca


def cache_dir() -> Path:
    """Folder of compiled libraries."""
    root = os.environ.get("MFDOPT_CACHE")
    return Path(root) if root else Path.home() / ".cache" / "mfdopt"


def compile_functions(functions: list[ca.Function], *, flags: tuple[str, ...] = ("-O2",)
                      ) -> tuple[list[ca.Function], bool]:
    """Native versions of ``functions`` (same names and signatures).

    Returns
    -------
    functions : list of casadi.Function
    compiled : bool
        False when no compiler worked and the originals are returned.
    """
    cg = ca.CodeGenerator("mfdopt_gen.c", {"with_header": False})
    for f in functions:
        cg.add(f)
    code = cg.dump()
    cc = os.environ.get("CC", "cc")
    key = hashlib.sha256((code + cc + " ".join(flags) + ca.__version__).encode()).hexdigest()[:20]
    folder = cache_dir()
    lib = folder / f"mfdopt_{key}.so"
    if not lib.exists():
        if shutil.which(cc) is None:
            warnings.warn(f"no C compiler ({cc!r}) found: the device model runs on CasADi's "
                          "virtual machine (slower)", RuntimeWarning, stacklevel=2)
            return functions, False
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=folder) as tmp:
            src = Path(tmp) / "gen.c"
            src.write_text(code, encoding="utf-8")
            out = Path(tmp) / "gen.so"
            proc = subprocess.run([cc, *flags, "-shared", "-fPIC", "-o", str(out), str(src),
                                   "-lm"], capture_output=True, text=True)
            if proc.returncode != 0:
                warnings.warn("compiling the device model failed "
                              f"({proc.stderr.strip().splitlines()[-1:]}); using CasADi's "
                              "virtual machine (slower)", RuntimeWarning, stacklevel=2)
                return functions, False
            os.replace(out, lib)  # atomic: concurrent runs never load half a library
    return [ca.external(f.name(), str(lib)) for f in functions], True
