"""Input validation shared by the model's constructors and public functions.

Every check raises ``ValueError`` naming the field and the offending value, so a caller (a service, a scenario
loader) can report exactly what was wrong and drop only that input.
"""

from __future__ import annotations

import numpy as np

_SPD_TOL = 1e-9


def _show(value: np.ndarray) -> str:
    return np.array2string(np.asarray(value), precision=4, threshold=12)


def as_finite(name: str, value: object, shape: tuple[int | None, ...] | None = None) -> np.ndarray:
    """Return ``value`` as a float array; reject NaN/inf and (optionally) a wrong shape (``None`` = any size)."""
    arr = np.asarray(value, dtype=float)
    if shape is not None and (
        arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape, strict=True))
    ):
        raise ValueError(f"{name}: expected shape {shape}, got {arr.shape}")
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValueError(f"{name}: non-finite value {arr[idx]} at index {idx}")
    return arr


def check_spd(name: str, cov: np.ndarray) -> np.ndarray:
    """Reject covariances (``(..., n, n)``) that are not symmetric positive definite."""
    cov = as_finite(name, cov)
    if cov.ndim < 2 or cov.shape[-1] != cov.shape[-2]:
        raise ValueError(f"{name}: expected square matrices, got shape {cov.shape}")
    asym = np.abs(cov - np.swapaxes(cov, -1, -2)).max(axis=(-1, -2))
    scale = np.maximum(np.abs(cov).max(axis=(-1, -2)), 1.0)
    if (asym > 1e-8 * scale).any():
        idx = np.unravel_index(int(np.argmax(asym)), asym.shape)
        raise ValueError(f"{name}: not symmetric at {idx}: {_show(cov[idx])}")
    eig_min = np.linalg.eigvalsh(cov)[..., 0]
    if (eig_min <= _SPD_TOL * scale).any():
        idx = np.unravel_index(int(np.argmin(eig_min)), eig_min.shape)
        raise ValueError(f"{name}: not positive definite at {idx} (min eigenvalue {eig_min[idx]:.3g})")
    return cov


def check_range(name: str, value: np.ndarray, lo: np.ndarray | float, hi: np.ndarray | float) -> np.ndarray:
    """Reject values outside ``[lo, hi]`` (broadcast on the last axis)."""
    arr = as_finite(name, value)
    bad = (arr < lo) | (arr > hi)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValueError(f"{name}: value {arr[idx]:.6g} at index {idx} outside [{lo}, {hi}]")
    return arr


def check_positive(name: str, value: float) -> float:
    """Reject a scalar parameter that is not finite and > 0."""
    v = float(value)
    if not np.isfinite(v) or v <= 0.0:
        raise ValueError(f"{name}: must be finite and > 0, got {value!r}")
    return v
