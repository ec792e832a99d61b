"""Perception's ``mediapipe`` backend on a real photograph (scikit-image's astronaut, CC0) with a flat depth: the
parts it reports, where it lifts them, and what it drops."""

import numpy as np
import pytest

from cease_camera.mediapipe_pose import MediapipeSettings
from cease_model.camera import PinholeCamera
from cease_model.parts import PARTS, part_label
from services.perception.detectors import DetectorContext
from services.perception.mediapipe_detector import MediapipePerception

pytest.importorskip("mediapipe")  # the camera extra (in dev)
data = pytest.importorskip("skimage.data")

IMG = data.astronaut()
H, W = IMG.shape[:2]
DEPTH = np.full((H, W), 1.5, np.float32)  # a wall 1.5 m ahead with the photograph on it
FRAME = {"color": IMG, "depth": DEPTH, "fx": 500.0, "fy": 500.0, "cx": W / 2, "cy": H / 2}
FRAME |= {"distortion_model": "none", "distortion": [0.0] * 5}


@pytest.fixture(scope="module")
def backend():
    b = MediapipePerception(MediapipeSettings(static_image_mode=True), DetectorContext(PinholeCamera(), {}, PARTS))
    yield b
    b.close()


def test_the_backend_lifts_a_persons_keypoints_to_the_depth_behind_them(backend):
    m = backend.measure(FRAME, DEPTH, DEPTH > 0, np.eye(3), np.zeros(3))
    ids = m.ids.tolist()
    assert part_label(0, 0) in ids and part_label(0, 1) in ids  # the Body and the right arm of person 0
    body = m.positions[ids.index(part_label(0, 0))]
    assert body[0] == pytest.approx(1.5 + 0.12, abs=0.02)  # x forward in the camera's body frame: depth + offset
    assert np.all(np.linalg.eigvalsh(m.covariances) > 0)
    assert m.directions.shape == (len(ids), 3) and len(m.direction_var) == len(ids)


def test_a_keypoint_without_a_usable_depth_is_dropped_and_a_misaligned_frame_refused(backend):
    full = backend.measure(FRAME, DEPTH, DEPTH > 0, np.eye(3), np.zeros(3))
    arm = full.ids.tolist().index(part_label(0, 1))
    # the right arm's keypoint: its lifted position projected back through the pinhole (x forward, y left, z up)
    x, y, z = full.positions[arm]
    u, v = round(W / 2 - 500.0 * y / x), round(H / 2 - 500.0 * z / x)
    usable = DEPTH > 0
    usable[max(v - 40, 0) : v + 40, max(u - 40, 0) : u + 40] = False
    ids = backend.measure(FRAME, DEPTH, usable, np.eye(3), np.zeros(3)).ids.tolist()
    assert part_label(0, 1) not in ids and part_label(0, 0) in ids
    with pytest.raises(ValueError, match="color"):
        backend.measure(FRAME, DEPTH[:, :-1], usable[:, :-1], np.eye(3), np.zeros(3))
