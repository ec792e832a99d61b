"""An on-disk cache of pure geometry that is slow to build — the safe-region grids' neighbour lists — keyed by a hash
of its inputs and of the code that computes it, under the user's cache folder (``$CEASE_CACHE_DIR``, else
``$XDG_CACHE_HOME/cease``, else ``~/.cache/cease``), and kept in memory for the process's next grids."""

from __future__ import annotations

import hashlib
import os
import zipfile
from collections.abc import Callable
from functools import cache
from pathlib import Path

import numpy as np
import scipy

from cease_model import geometry, safe_region

_memory: dict[str, tuple[np.ndarray, ...]] = {}


def cache_dir() -> Path:
    """The folder the cache lives in (not created here)."""
    if os.environ.get("CEASE_CACHE_DIR"):
        return Path(os.environ["CEASE_CACHE_DIR"])
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "cease"


@cache
def _code_hash() -> bytes:
    """The code the cached arrays come from: a change to it (or to numpy, scipy) is a miss."""
    h = hashlib.sha256(f"{np.__version__} {scipy.__version__}".encode())
    for module in (safe_region, geometry):
        h.update(Path(module.__file__).read_bytes())
    return h.digest()


def cached_arrays(
    name: str, key: tuple[bytes, ...], compute: Callable[[], tuple[np.ndarray, ...]]
) -> tuple[np.ndarray, ...]:
    """``compute()`` (a tuple of arrays) for inputs ``key``, from memory, else from the cache folder, else computed and
    written there (atomically; a folder that cannot be written only costs the computation)."""
    h = hashlib.sha256(_code_hash() + name.encode())
    for part in key:
        h.update(hashlib.sha256(part).digest())
    digest = h.hexdigest()[:40]
    if digest in _memory:
        return _memory[digest]
    path = cache_dir() / f"{name}-{digest}.npz"
    try:
        with np.load(path) as stored:
            arrays = tuple(stored[f"a{i}"] for i in range(len(stored.files)))
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        arrays = tuple(compute())
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_name(f"{path.stem}.{os.getpid()}.tmp.npz")
            np.savez(tmp, **{f"a{i}": a for i, a in enumerate(arrays)})
            os.replace(tmp, path)
        except OSError:
            pass
    _memory[digest] = arrays
    return arrays


def neighbourhoods(dirs: np.ndarray, max_angle: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`cease_model.safe_region.neighbourhoods`, cached."""
    dirs = np.ascontiguousarray(dirs, dtype=float)
    key = (str(dirs.shape).encode(), dirs.tobytes(), np.float64(max_angle).tobytes())
    return cached_arrays("neighbourhoods", key, lambda: safe_region.neighbourhoods(dirs, max_angle))


def install() -> None:
    """Grids built in this process from now on take their neighbour lists through the cache."""
    safe_region.use_neighbourhoods(neighbourhoods)
