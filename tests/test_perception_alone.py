"""Perception alone on a lockstep bus, fed hand-made frames: its measurements, their stamps, its cloud."""

import numpy as np
import pytest
from service_bench import BODY, Bench, Q

from cease_model.parts import REST_LABEL, part_label
from cease_runtime.bus import Node
from cease_sim.cell import Cell
from cease_sim.scenario import load_scenario


@pytest.fixture(scope="module")
def cell() -> Cell:
    return Cell(load_scenario("exp1"), error_model=False)  # the perfect detector: exact positions


def test_perception_measures_a_labelled_patch_at_its_depth(cell):
    b = Bench(cell, "perception", "left")
    rig = cell.description.rig("left")
    cam = rig.camera.pinhole
    depth = np.full((cam.height, cam.width), 2.0, np.float32)
    labels = np.zeros((cam.height, cam.width), np.uint16)
    labels[55:65, 75:85] = BODY  # a 10 × 10 patch at the image centre, on a wall 2 m ahead
    labels[70:80, 75:85] = REST_LABEL  # the person's legs below it: no part's measurement
    b.pose("left")
    b.frame(0.02, "left", depth, labels)
    obs = b.published("observations", "cease/observations/v1", 0.05)
    assert len(obs) == 1 and obs[0].body["ids"].tolist() == [BODY]
    rot, centre = rig.geometry.camera_pose(np.zeros(2))
    ahead = rot.T @ (obs[0].body["positions"][0] - centre)  # in the camera frame: x forward
    assert ahead[0] == pytest.approx(2.0 + 0.12, abs=0.02)  # the wall's depth + Body's surface offset
    assert abs(ahead[1]) < 0.03 and abs(ahead[2]) < 0.03
    assert obs[0].body["pixels"][0] == 100


def test_perception_stamps_a_delayed_detectors_output_with_the_frame_it_measured():
    """The error model's detector answers a frame later (its 42 ms latency at 30 Hz): the observations name the
    earlier frame's capture time, so the tracker fuses them when they were true."""
    b = Bench(Cell(load_scenario("exp1")), "perception", "left")
    cam = b.cell.description.rig("left").camera.pinhole
    b.pose("left")
    depth, labels = np.full((cam.height, cam.width), 2.0, np.float32), np.zeros((cam.height, cam.width), np.uint16)
    for at in (0.02, 0.053, 0.086):
        b.frame(at, "left", depth, labels)
    obs = b.published("observations", "cease/observations/v1", 0.1)
    assert [m.body["frame_stamp_ns"] for m in obs] == [20_000_000, 20_000_000, 53_000_000]
    assert [m.stamp_ns for m in obs] == [20_000_000, 53_000_000, 86_000_000]


def test_the_detector_error_model_misses_small_people_and_delays_a_frame():
    noisy = Cell(load_scenario("exp1"))
    b = Bench(noisy, "perception", "left")
    cam = noisy.description.rig("left").camera.pinhole
    depth = np.full((cam.height, cam.width), 2.0, np.float32)
    small, big = np.zeros((cam.height, cam.width), np.uint16), np.zeros((cam.height, cam.width), np.uint16)
    small[58:62, 78:83] = BODY  # 4 × 5 px: a person 20 px tall at 640 columns: rarely found
    big[20:100, 60:100] = BODY  # 80 px of person at 160 columns: 320 px at 640, Body nearly always found
    b.pose("left")
    for k in range(60):
        b.frame(0.02 + k / 30, "left", depth, small if k < 30 else big)
    obs = b.published("observations", "cease/observations/v1", 2.2)
    found = [BODY in m.body["ids"].tolist() for m in obs]
    assert len(obs) == 60
    assert sum(found[1:31]) <= 8 and sum(found[32:]) >= 14  # p ≈ 0.07 vs 0.73 (README); frame 31 is one frame late


def test_perception_measures_a_hand_resting_on_a_link_and_keeps_it_out_of_the_cloud(cell):
    """A hand on a link lies inside the self filter's padding: the detector still measures it (a part is a person's
    wherever it lies), while the cloud, which the filter is for, keeps none of its points."""
    from cease_model.raycast import render_depth
    from services.sim_world.service import ARM_LABEL

    b = Bench(cell, "perception", "left")
    rig = cell.description.rig("left")
    cam = rig.camera.pinhole
    arm = cell.arm.capsule_segments(Q[None])[0]
    angles = rig.geometry.aim(0.5 * (arm[2, :3] + arm[2, 3:6]))  # the upper arm's middle at the image centre
    rot, centre = rig.geometry.camera_pose(angles)
    depth, labels = render_depth(cam, rot, centre, arm, np.full(len(arm), ARM_LABEL), far=3.0)
    hand = np.zeros(depth.shape, bool)
    hand[cam.height // 2 - 3 : cam.height // 2 + 3, cam.width // 2 - 3 : cam.width // 2 + 3] = True
    assert (labels[hand] == ARM_LABEL).all()  # the patch lies on the link
    depth[hand] -= 0.01  # 1 cm in front of the link's surface: within the 3 cm padding
    labels[hand] = part_label(0, 2)
    b.pose("left", angles)
    for k in range(3):  # a cloud every third frame
        b.frame(0.02 + 0.033 * k, "left", depth, labels)
    clouds: list = []
    Node(b.bus, "sim", "test", "clouds").subscribe("*", "*", "obstacle_cloud", "cease/obstacle_cloud/v1", clouds.append)
    obs = b.published("observations", "cease/observations/v1", 0.15)
    assert [o.body["ids"].tolist() for o in obs] == [[part_label(0, 2)]] * 3
    assert obs[0].body["pixels"][0] == hand.sum()
    assert len(clouds) == 1 and len(clouds[0].body["points"]) == 0  # the arm and the hand on it: no point


def test_partial_view_variance_grows_with_what_is_unseen_of_an_extended_part():
    from cease_model.depth_processing import partial_view_variance

    f2 = 100.0 * 100.0  # fx · fy
    full = (2 * 0.05 * 0.56 + np.pi * 0.05**2) * f2 / 2.0**2  # an arm's pixels at 2 m, broadside
    px = np.array([full, full / 2, 0.0, 2 * full, full / 2])
    var = partial_view_variance(px, np.full(5, 2.0), np.full(5, 0.05), np.array([0.66] * 4 + [0.0]), f2, 0.3)
    np.testing.assert_allclose(np.sqrt(var), [0.0, 0.3 * 0.5 * 0.33, 0.3 * 0.33, 0.0, 0.0])  # a hand: compact


def test_perception_widens_a_partly_seen_bodys_covariance_and_not_a_hands(cell):
    """The same 10 × 10 patch at 2 m labelled Body (a seventh of a torso) and right hand (all of one): the Body's
    centroid may lie ≈ 0.3 · 0.84 · 0.41 m off its centre, the hand's only by the model floor and the spread."""
    b = Bench(cell, "perception", "left")
    cam = cell.description.rig("left").camera.pinhole
    depth = np.full((cam.height, cam.width), 2.0, np.float32)
    labels = np.zeros((cam.height, cam.width), np.uint16)
    labels[20:30, 20:30] = BODY
    labels[60:70, 75:85] = part_label(0, 2)
    b.pose("left")
    b.frame(0.02, "left", depth, labels)
    (obs,) = b.published("observations", "cease/observations/v1", 0.05)
    least = np.sqrt(np.linalg.eigvalsh(obs.body["covariances"]).min(axis=1))
    sigma = dict(zip(obs.body["ids"].tolist(), least, strict=True))
    assert sigma[BODY] > 0.09 and sigma[part_label(0, 2)] < 0.03


def test_a_part_with_a_length_needs_a_radius():
    from cease_model.camera import PinholeCamera
    from services.perception.detectors import DetectorContext, LabelDetector, LabelDetectorSettings

    ctx = DetectorContext(PinholeCamera(), {1: 0.1}, ("Body",), part_length={1: 0.8})
    with pytest.raises(ValueError, match="part 1 has a length but no radius"):
        LabelDetector(LabelDetectorSettings(error_model=False), ctx)
