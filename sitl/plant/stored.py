"""Numbers a vehicle's data gives through scipy, stored on disk by the content they come from.

Resampling the fin tables (PCHIP, `params.resampled_fin_tables`) and the floating waterline
(`equilibrium.floating_depth_m`, Brent's method) are computed by scipy, whose import costs
≈ 0.35 s of CPU: more than the rest of a simulator's start-up. Both are pure functions of a
few numbers, so ``stored(name, inputs, compute, code=...)`` keeps ``compute()``'s array in a
``.npy`` file whose name is the SHA-256 of everything it depends on — the inputs' bytes, the
source files of the code that computes it, numpy's and scipy's versions — and later runs read
it back: the same bits (``.npy`` keeps float64 exactly), with no scipy import. A change to any
input, to that code or to either library is a new name, so a stored result is never stale.

The files go where numba keeps the kernels (``sitl/plant/__pycache__``), else in the user's
cache directory (``$XDG_CACHE_HOME/auv-sitl``, ``~/.cache/auv-sitl``); each is written to a
temporary name and renamed, so concurrent runs never read half a file. A file that cannot be
written or read is computed again (a read-only install costs the scipy import, nothing else).
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import scipy   # the package alone (its version; the submodules are imported on use): ≈ 1 ms

PLANT_CACHE = Path(__file__).parent / "__pycache__"   # beside numba's kernels (files "stored.NAME-KEY.npy")


def user_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/auv-sitl`` (``~/.cache/auv-sitl`` without it)."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "auv-sitl"


def content_key(name: str, inputs: Sequence[np.ndarray | float | str], code: Sequence[str | Path]) -> str:
    """The hex SHA-256 of ``name``, each input (an array's dtype, shape and bytes; a number's or
    string's ``repr``), each code file's bytes and the numpy and scipy versions."""
    h = hashlib.sha256(name.encode())
    for x in inputs:
        if isinstance(x, np.ndarray):
            a = np.ascontiguousarray(x)
            h.update(f"array {a.dtype.str} {a.shape}".encode())
            h.update(a.tobytes())
        else:
            h.update(f"{type(x).__name__} {x!r}".encode())
    for f in code:
        h.update(Path(f).read_bytes())
    h.update(f"numpy {np.__version__} scipy {scipy.__version__}".encode())
    return h.hexdigest()


def _read(path: Path) -> np.ndarray | None:
    try:
        return np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError):   # missing, unreadable, or not a complete .npy
        return None


def _write(directory: Path, path: Path, value: np.ndarray) -> bool:
    try:
        directory.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=directory, prefix=path.stem, suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as f:
                np.save(f, value, allow_pickle=False)
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
    except OSError:
        return False
    return True


def stored(name: str, inputs: Sequence[np.ndarray | float | str], compute: Callable[[], np.ndarray],
           code: Sequence[str | Path], directories: Sequence[Path] | None = None) -> np.ndarray:
    """``compute()`` (a float64 array), read from the first directory that holds it under its
    `content_key`, else computed and stored in the first one that can be written."""
    places = list(directories) if directories is not None else [PLANT_CACHE, user_cache_dir()]
    file_name = f"stored.{name}-{content_key(name, inputs, code)}.npy"
    for d in places:
        value = _read(d / file_name)
        if value is not None:
            return value
    value = np.asarray(compute(), dtype=np.float64)
    for d in places:
        if _write(d, d / file_name, value):
            break
    return value
