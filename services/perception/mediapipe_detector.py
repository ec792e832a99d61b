"""The ``mediapipe`` detector backend of perception: BlazePose keypoints on the color image of an RGB-D frame
(:mod:`cease_camera.mediapipe_pose`), lifted with the aligned depth, in the world frame with the limbs' directions."""

from __future__ import annotations

from typing import Any

import numpy as np

from cease_camera.backend import Intrinsics
from cease_camera.mediapipe_pose import MediapipeDetector, MediapipeSettings
from cease_model.depth_processing import PartMeasurements
from cease_model.lifting import BODY_FROM_OPTICAL
from cease_model.parts import part_label

from .detectors import DetectorContext


def frame_intrinsics(body: dict[str, Any]) -> Intrinsics:
    """The color stream's intrinsics an RGB-D frame message carries."""
    h, w = body["depth"].shape
    dist = tuple(float(c) for c in body["distortion"])
    return Intrinsics(w, h, body["fx"], body["fy"], body["cx"], body["cy"], body["distortion_model"], dist)


class MediapipePerception:
    """One person's parts (MediaPipe is single-person: person 0) from each frame; a part whose keypoint has no
    usable depth is dropped (a keypoint on the arm is kept: a hand resting on a link is a hand)."""

    def __init__(self, settings: MediapipeSettings, ctx: DetectorContext) -> None:
        self.detector = MediapipeDetector(settings)
        self.names = ctx.part_names
        self.ids = {name: part_label(0, k, len(self.names)) for k, name in enumerate(self.names)}

    def measure(
        self, body: dict[str, Any], depth: np.ndarray, usable: np.ndarray, rotation: np.ndarray, centre: np.ndarray
    ) -> PartMeasurements:
        color = body["color"]
        if color.shape[:2] != depth.shape:
            raise ValueError(f"color: shape {color.shape[:2]}, depth {depth.shape}: depth must be aligned to color")
        found = self.detector.detect(color, depth, frame_intrinsics(body))
        rot = rotation @ BODY_FROM_OPTICAL  # optical frame (x right, y down, z forward) → world
        rows = []
        for name, m in found.items():
            u, v = (round(c) for c in m.pixel)
            if name not in self.ids or not usable[np.clip(v, 0, depth.shape[0] - 1), np.clip(u, 0, depth.shape[1] - 1)]:
                continue
            d = np.zeros(3) if m.direction is None else rot @ m.direction
            var = 0.0 if m.direction_cov is None else float(np.trace(m.direction_cov))
            rows.append((self.ids[name], centre + rot @ m.position, rot @ m.cov @ rot.T, m.points, d, var))
        n = len(rows)
        return PartMeasurements(
            ids=np.array([r[0] for r in rows], np.int32),
            positions=np.array([r[1] for r in rows], float).reshape(n, 3),
            covariances=np.array([r[2] for r in rows], float).reshape(n, 3, 3),
            pixels=np.array([r[3] for r in rows], np.int32),
            directions=np.array([r[4] for r in rows], float).reshape(n, 3),
            direction_var=np.array([r[5] for r in rows], float),
        )

    def close(self) -> None:
        self.detector.close()


def mediapipe(settings: MediapipeSettings, ctx: DetectorContext) -> MediapipePerception:
    return MediapipePerception(settings, ctx)
