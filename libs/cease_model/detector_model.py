"""An honest keypoint detector for simulation: ground-truth part measurements through a detector error model —
misses that grow as the person shrinks in the image and as a part is hidden or cut off, landmark pixel noise,
left/right swaps, false detections and latency. Defaults measured on the ``mediapipe`` backend
(``cease_camera.detector_study``, README "The detector"). Numpy (people's sizes in the label image compiled);
points in the camera's optical frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from .parts import MIRROR, PARTS, REST_LABEL


@dataclass(frozen=True)
class DetectorModelParams:
    """Detection probability of a part: ``p_max · σ((ln s − ln size50) / size_width) · σ((f − visible50) /
    visible_width)`` with ``s`` the person's size in pixels (the larger side of the box around the body) and ``f`` the
    part's visible fraction (hidden or outside the image: 0); parts with fewer than ``min_pixels`` visible pixels
    are never found. ``σ`` is the logistic function. Per-part tuples follow ``parts``. The defaults are
    ``cease camera study``'s fit on this machine (7 photos of people + 8 without a person, 246 detector calls;
    README "The detector")."""

    parts: tuple[str, ...] = PARTS
    p_max: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0, 1.0)
    size50_px: tuple[float, ...] = (70.8, 76.1, 90.5, 93.1, 93.1)
    size_width: float = 0.46
    visible50: float = 0.105
    visible_width: float = 0.5
    min_pixels: int = 20
    pixel_sigma_frac: float = 0.0468  # landmark pixel noise as a fraction of the person's size (median)
    min_pixel_sigma: float = 1.0
    swap_prob: float = 0.061  # a person's left and right arms and hands exchanged in a frame (0 of 49: 3/49)
    false_rate: float = 0.312  # false part detections per frame (anywhere in the image, 0.5 … 4 m)
    latency_s: float = 0.042  # capture → measurements (detector p50 + lifting)


@dataclass(frozen=True)
class TruthParts:
    """Ground truth of the parts in one frame: ``part`` names, ``person`` ids, ``position`` ``(N, 3)`` and
    ``cov`` ``(N, 3, 3)`` (the lifting's error), visible ``pixels``, ``visible_fraction`` and the person's size in
    pixels ``person_px``; the camera's focal length and image size (for noise and false detections)."""

    part: tuple[str, ...]
    person: np.ndarray
    position: np.ndarray
    cov: np.ndarray
    pixels: np.ndarray
    visible_fraction: np.ndarray
    person_px: np.ndarray
    f_px: float
    width: int
    height: int


@dataclass(frozen=True)
class Detections:
    """What the modelled detector reports: ``person`` is −1 for a false detection; stamps are ``latency_s`` late."""

    part: tuple[str, ...]
    person: np.ndarray
    position: np.ndarray
    cov: np.ndarray
    latency_s: float


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-x))


def detection_probability(
    p: DetectorModelParams, part: tuple[str, ...], person_px: np.ndarray, visible: np.ndarray, pixels: np.ndarray
) -> np.ndarray:
    """The chance each part is found (the formula of :class:`DetectorModelParams`)."""
    k = np.array([p.parts.index(name) for name in part], dtype=int)
    size = np.log(np.maximum(np.asarray(person_px, float), 1.0))
    p_size = np.asarray(p.p_max)[k] * _sigmoid((size - np.log(np.asarray(p.size50_px)[k])) / p.size_width)
    p_vis = _sigmoid((np.asarray(visible, float) - p.visible50) / p.visible_width)
    return np.where(np.asarray(pixels) >= p.min_pixels, p_size * p_vis, 0.0)


def apply_detector_model(truth: TruthParts, p: DetectorModelParams, rng: np.random.Generator) -> Detections:
    """One frame of the modelled detector: misses, per-person left/right swaps, pixel noise (lateral, ``σ_px · z /
    f``, added to the covariance too) and Poisson false detections."""
    n = len(truth.part)
    found = rng.random(n) < detection_probability(p, truth.part, truth.person_px, truth.visible_fraction, truth.pixels)
    people = np.unique(truth.person)
    swapped = set(people[rng.random(len(people)) < p.swap_prob].tolist())
    pos = np.asarray(truth.position, float).copy()
    cov = np.asarray(truth.cov, float).copy()
    names = list(truth.part)
    index = {(int(who), name): i for i, (who, name) in enumerate(zip(truth.person, truth.part, strict=True))}
    for i, name in enumerate(truth.part):
        if int(truth.person[i]) in swapped and name in MIRROR:
            j = index.get((int(truth.person[i]), MIRROR[name]))
            if j is None:  # the mirror part is not in view: this one is reported under its name
                names[i] = MIRROR[name]
            else:  # the label is reported where the mirror part is
                pos[i], cov[i] = truth.position[j], truth.cov[j]
    sigma_px = np.maximum(p.min_pixel_sigma, p.pixel_sigma_frac * np.asarray(truth.person_px, float))
    sigma = sigma_px * pos[:, 2] / truth.f_px
    pos[:, :2] += sigma[:, None] * rng.standard_normal((n, 2))
    cov[:, 0, 0] += sigma**2
    cov[:, 1, 1] += sigma**2
    n_false = rng.poisson(p.false_rate)
    z = rng.uniform(0.5, 4.0, n_false)
    u, v = rng.uniform(0, truth.width, n_false), rng.uniform(0, truth.height, n_false)
    c = np.array([truth.width / 2, truth.height / 2])
    false_pos = np.column_stack([(u - c[0]) * z / truth.f_px, (v - c[1]) * z / truth.f_px, z])
    false_cov = ((0.05 * z) ** 2)[:, None, None] * np.eye(3)
    false_parts = tuple(p.parts[i] for i in rng.integers(0, len(p.parts), n_false))
    keep = np.flatnonzero(found)
    return Detections(
        tuple(names[i] for i in keep) + false_parts,
        np.concatenate([np.asarray(truth.person)[keep], np.full(n_false, -1)]).astype(int),
        np.concatenate([pos[keep], false_pos]),
        np.concatenate([cov[keep], false_cov]),
        p.latency_s,
    )


@numba.njit(cache=True)
def person_sizes(labels, usable, n_parts, people):  # pragma: no cover - compiled
    """Per person ``p < people``: the larger side (pixels) of the box around the ``usable`` pixels labelled with
    its parts (``p · n_parts < label ≤ (p + 1) · n_parts``) or its rest (``REST_LABEL + p``), 0 where none."""
    lo = np.full((people, 2), labels.size, np.int64)
    hi = np.full((people, 2), -1, np.int64)
    last = people * n_parts  # the last label of a person's part
    for i in range(labels.shape[0]):
        for j in range(labels.shape[1]):
            label = np.int64(labels[i, j])
            p = (label - 1) // n_parts if 0 < label <= last else label - REST_LABEL
            if 0 <= p < people and usable[i, j]:
                lo[p, 0], lo[p, 1] = min(lo[p, 0], i), min(lo[p, 1], j)
                hi[p, 0], hi[p, 1] = max(hi[p, 0], i), max(hi[p, 1], j)
    out = np.zeros(people, np.int64)
    for p in range(people):
        if hi[p, 0] >= 0:
            out[p] = max(hi[p, 0] - lo[p, 0], hi[p, 1] - lo[p, 1]) + 1
    return out
