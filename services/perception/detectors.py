"""Detector backends of perception: per-part 3-D measurements from a frame. ``labels`` reads the simulator's part
label image through the detector error model (:mod:`cease_model.detector_model`: misses by person size and
visibility, pixel noise, left/right swaps, false detections, latency — measured on the ``mediapipe`` backend), or
perfectly with ``error_model = false``; ``mediapipe`` (real RGB-D frames) is registered beside it."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np

from cease_model.camera import PinholeCamera
from cease_model.depth_processing import PartMeasurements, part_measurements, partial_view_variance
from cease_model.detector_model import DetectorModelParams, TruthParts, apply_detector_model, person_sizes
from cease_model.lifting import BODY_FROM_OPTICAL
from cease_model.parts import label_part


class Detector(Protocol):
    def measure(
        self, body: dict[str, Any], depth: np.ndarray, usable: np.ndarray, rotation: np.ndarray, centre: np.ndarray
    ) -> PartMeasurements:
        """Measurements of the parts seen in a frame (``body``: the frame message; ``usable``: the pixels with a
        depth, the self filter's included), in the world frame."""


@dataclass(frozen=True)
class LabelDetectorSettings:
    min_pixels: int = 20  # K: a part counts as seen with this many usable pixels (README, "K = 20 pixels")
    error_model: bool = True  # False: the perfect detector of the paper's simulation (every part with K pixels)
    model: DetectorModelParams = field(default_factory=DetectorModelParams)
    detector_width: int = 640  # px: the image the modelled detector sees (a D435's color stream; the simulated
    # label image is a low-resolution stand-in, so a person's size in pixels is scaled to this width)
    partial_view_gain: float = 0.3  # a partly seen torso's or arm's centroid error, σ per (1 − seen) · length / 2:
    # the Body's and arms' measurements' mean NEES / 3 pooled 0.95 on training scenes 2250–2259 (README "Decisions")


@dataclass(frozen=True)
class DetectorContext:
    """What perception gives a detector's factory: its camera model, the parts' surface offsets by id, the parts'
    names in order (their label ids are ``part_label(person, index)``)."""

    camera: PinholeCamera
    surface_offset: dict[int, float]
    part_names: tuple[str, ...] = ()
    part_radius: dict[int, float] = field(default_factory=dict)
    seed: int = 0  # the detector error model's random stream (one per rig and run)
    rate_hz: float = 30.0  # the camera's frame rate (the error model's latency in whole frames)
    part_length: dict[int, float] = field(default_factory=dict)  # tip to tip (absent or 0: a compact part)


class LabelDetector:
    """One measurement per part label with at least ``min_pixels`` usable pixels, then (by default) the detector
    error model; its latency delays the output by whole frames (the measurements of the frame that long ago)."""

    def __init__(self, settings: LabelDetectorSettings, ctx: DetectorContext) -> None:
        if settings.min_pixels < 1:
            raise ValueError(f"min_pixels: must be ≥ 1, got {settings.min_pixels}")
        if not 0.0 <= settings.partial_view_gain <= 2.0:
            raise ValueError(f"partial_view_gain: need 0–2, got {settings.partial_view_gain}")
        bare = [i for i, ell in ctx.part_length.items() if ell > 0 and ctx.part_radius.get(i, 0.0) <= 0]
        if bare:
            raise ValueError(f"detector: part {bare[0]} has a length but no radius (its partial view needs both)")
        self.settings, self.ctx = settings, ctx
        self.rng = np.random.default_rng([ctx.seed, 7])
        self.names = ctx.part_names
        delay = 0
        if settings.error_model:
            if not self.names or not ctx.part_radius:
                raise ValueError("detector: the error model needs the parts' names and radii")
            delay = round(settings.model.latency_s * ctx.rate_hz)  # whole frames of the rig's camera
        self.pending: deque[PartMeasurements] = deque(maxlen=delay + 1)

    def measure(
        self, body: dict[str, Any], depth: np.ndarray, usable: np.ndarray, rotation: np.ndarray, centre: np.ndarray
    ) -> PartMeasurements:
        labels = body["labels"]
        if labels.shape != depth.shape:
            raise ValueError(f"labels: shape {labels.shape}, depth {depth.shape}")
        k = self.settings.min_pixels
        truth = part_measurements(self.ctx.camera, depth, labels, usable, rotation, centre, k, self.ctx.surface_offset)
        truth = self.partial_view(truth, rotation, centre)
        if not self.settings.error_model:
            return truth
        self.pending.append(self.modelled(truth, labels, usable, rotation, centre))
        return replace(self.pending[0], frames_late=len(self.pending) - 1)

    def partial_view(self, m: PartMeasurements, rotation: np.ndarray, centre: np.ndarray) -> PartMeasurements:
        """``m`` with each extended part's covariance grown by what is unseen of it (:func:`partial_view_variance`)."""
        ids, cam = m.ids.tolist(), self.ctx.camera
        length = np.array([self.ctx.part_length.get(i, 0.0) for i in ids])
        if not length.any():
            return m
        radius = np.array([self.ctx.part_radius.get(i, 0.0) for i in ids])
        depth = (m.positions - centre) @ rotation[:, 0]  # along the optical axis (the body frame's x)
        var = partial_view_variance(m.pixels, depth, radius, length, cam.fx * cam.fy, self.settings.partial_view_gain)
        return replace(m, covariances=m.covariances + var[:, None, None] * np.eye(3))

    def modelled(
        self, truth: PartMeasurements, labels: np.ndarray, usable: np.ndarray, rotation: np.ndarray, centre: np.ndarray
    ) -> PartMeasurements:
        """``truth`` (world frame) through the error model in the camera's optical frame, and back (people's sizes
        from the ``usable`` pixels of ``labels``)."""
        n_parts, cam = len(self.names), self.ctx.camera
        ids = truth.ids.astype(int)
        person, part = label_part(ids, n_parts)
        rot = rotation @ BODY_FROM_OPTICAL
        optical = (truth.positions - centre) @ rot
        scale = self.settings.detector_width / cam.width
        sizes = person_sizes(labels, usable, n_parts, int(person.max(initial=-1)) + 1)
        size = {i: scale * float(sizes[i]) for i in set(person.tolist())}
        radius = np.array([self.ctx.part_radius[i] for i in ids.tolist()])
        disc = np.pi * (radius * cam.fx / np.maximum(optical[:, 2], 0.1)) ** 2  # an unoccluded part's pixels
        t = TruthParts(
            part=tuple(self.names[k] for k in part),
            person=person,
            position=optical,
            cov=np.einsum("ji,njk,kl->nil", rot, truth.covariances, rot),
            pixels=truth.pixels,
            visible_fraction=np.minimum(truth.pixels / np.maximum(disc, 1.0), 1.0),
            person_px=np.array([size[i] for i in person.tolist()], float),
            f_px=cam.fx * scale,
            width=round(cam.width * scale),
            height=round(cam.height * scale),
        )
        d = apply_detector_model(t, self.settings.model, self.rng)
        who = np.maximum(d.person, 0)  # a false detection is reported as the (first) person's part
        new_ids = 1 + who * n_parts + np.array([self.names.index(name) for name in d.part], int)
        seen = dict(zip(ids.tolist(), truth.pixels.tolist(), strict=True))
        pixels = [seen.get(i, 0) if w >= 0 else 0 for i, w in zip(new_ids.tolist(), d.person.tolist(), strict=True)]
        return PartMeasurements(
            ids=new_ids.astype(np.int32),
            positions=centre + d.position @ rot.T,
            covariances=np.einsum("ij,njk,lk->nil", rot, d.cov, rot),
            pixels=np.array(pixels, np.int32),
        )
