"""Compile CasADi Functions to C with the system compiler, cached on disk.

CasADi's virtual machine runs about 50-100 million instructions per second; the
planner's per-point Hessian (about 39,000 instructions at every collocation point
and iteration) runs 6-15 times faster compiled. ``compiled(fns)`` generates C
for the Functions, compiles it once (``gcc -O0`` by default: about 2 s; set
PMPLAN_CFLAGS, e.g. "-O1", for faster code that takes longer to compile) into
``$PMPLAN_CACHE`` (default ``~/.cache/pmplan``), keyed by the hash of the source,
and loads it back. Without a working compiler the Functions are returned as they
are, with a warning: results are the same, only slower.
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

__all__ = ["compiled", "cache_dir"]

_LOADED: dict[str, list[ca.Function]] = {}


def cache_dir() -> Path:
    """Where compiled libraries are kept ($PMPLAN_CACHE or ~/.cache/pmplan)."""
    return Path(os.environ.get("PMPLAN_CACHE", Path.home() / ".cache" / "pmplan"))


def _compiler() -> str | None:
    return os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc")


def compiled(fns: list[ca.Function], tag: str = "pmplan") -> list[ca.Function]:
    """The same Functions, compiled (or the originals if compiling is not possible)."""
    if os.environ.get("PMPLAN_NO_COMPILE"):
        return list(fns)
    cc = _compiler()
    if cc is None:
        warnings.warn("no C compiler found: using CasADi's virtual machine (slower)", stacklevel=2)
        return list(fns)
    flags = os.environ.get("PMPLAN_CFLAGS", "-O0").split()
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator(f"{tag}.c")
        for fn in fns:
            cg.add(fn)
            # "jac_<name>" gives the loaded Function first derivatives too.
            if fn.n_in() == 1 and fn.n_out() == 1:
                cg.add(fn.jacobian())
        cg.generate(tmp + os.sep)
        source = Path(tmp, f"{tag}.c").read_bytes()
    key = hashlib.sha256(source + " ".join(flags).encode()).hexdigest()[:16]
    if key in _LOADED:
        return _LOADED[key]
    lib = cache_dir() / f"{tag}_{key}.so"
    try:
        lib.parent.mkdir(parents=True, exist_ok=True)
    except OSError:  # an unwritable home: a cache beside the other temporary files
        lib = Path(tempfile.gettempdir()) / "pmplan-cache" / lib.name
        lib.parent.mkdir(parents=True, exist_ok=True)
    if not lib.exists():
        with tempfile.TemporaryDirectory(dir=lib.parent) as tmp:
            src = Path(tmp, f"{tag}.c")
            src.write_bytes(source)
            out = Path(tmp, lib.name)
            try:
                subprocess.run(
                    [cc, *flags, "-shared", "-fPIC", str(src), "-o", str(out), "-lm"],
                    check=True,
                    capture_output=True,
                    text=True,
                )
            except (OSError, subprocess.CalledProcessError) as exc:
                detail = getattr(exc, "stderr", "") or str(exc)
                warnings.warn(
                    f"compiling {tag} failed ({detail.strip()[:200]}): using CasADi's "
                    "virtual machine (slower)",
                    stacklevel=2,
                )
                return list(fns)
            os.replace(out, lib)  # atomic: concurrent builds of the same key agree
    loaded = [ca.external(fn.name(), str(lib)) for fn in fns]
    _LOADED[key] = loaded
    return loaded
