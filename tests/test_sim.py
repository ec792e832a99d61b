import numpy as np
import pytest

from cease_model.candidates import ServoLimits
from cease_model.depth_processing import part_measurements, self_filter_mask, visible_cells
from cease_model.geometry import ray_capsule_distance
from cease_model.parts import REST_LABEL
from cease_model.raycast import render_depth
from cease_sim.cell import Cell
from cease_sim.head import SimulatedHead
from cease_sim.human import PARTS
from cease_sim.scenario import load_scenario
from services.sim_world.service import ARM_LABEL


@pytest.fixture(scope="module")
def cell() -> Cell:
    return Cell(load_scenario("exp1"))


def _scene(cell, t, q=None):
    people, labels = cell.scenario.shapes(t)
    arm = cell.arm.capsule_segments(cell.scenario.arm(t)[0] if q is None else q)[0]
    return np.concatenate([people, arm]), np.concatenate([labels, np.full(len(arm), ARM_LABEL)]), arm


@pytest.mark.parametrize("state", [(0.0, 0.2), (-1.2, 0.3), (0.6, -0.3)])
def test_renderer_matches_brute_force_ray_casting(cell, state):
    rig = cell.scenario.rigs[0].geometry
    cam = cell.scenario.camera
    rot, centre = rig.camera_pose(np.array(state))
    caps, labels, _ = _scene(cell, 1.3)
    depth, _ = render_depth(cam, rot, centre, caps, labels, far=3.0)
    rays = cam.unit_rays.reshape(-1, 3) @ rot.T
    t = ray_capsule_distance(np.broadcast_to(centre, rays.shape), rays, np.broadcast_to(caps, (len(rays), *caps.shape)))
    ref = (t * cam.axial.ravel()).reshape(depth.shape)
    np.testing.assert_allclose(depth, np.where(ref > 3.0, 0.0, ref), atol=1e-5)


def test_self_filter_removes_the_arms_pixels_only(cell):
    rig = cell.scenario.rigs[1].geometry  # the right rig looking across at the arm
    cam = cell.scenario.camera
    q = np.array([0.8, 0.9, -1.5, 0.6, -1.57, 0.0])
    caps, labels, arm = _scene(cell, 0.0, q)
    rot, centre = rig.camera_pose(rig.aim(cell.arm.tcp_positions(q)[0]))
    depth, lab = render_depth(cam, rot, centre, caps, labels, cell.scenario.boxes, [100], far=3.0)
    robot = self_filter_mask(cam, depth, rot, centre, arm)
    is_arm = lab == ARM_LABEL
    assert is_arm.sum() > 500
    assert (robot & is_arm).sum() >= 0.98 * is_arm.sum()  # the arm's own pixels go
    person = (lab >= 1) & (lab <= 5) | (lab == REST_LABEL)
    assert (robot & person).sum() <= 0.02 * max(person.sum(), 1)  # the person stays


def test_the_arm_occludes_a_part_behind_it(cell):
    rig = cell.scenario.rigs[0].geometry
    cam = cell.scenario.camera
    q = np.array([0.0, 0.9, -1.5, 0.6, -1.57, 0.0])
    arm = cell.arm.capsule_segments(q)[0]
    link = 0.5 * (arm[3, 0:3] + arm[3, 3:6])  # the forearm's middle
    hand = rig.position + 1.6 * (link - rig.position)  # straight behind it, seen from the rig
    caps = np.concatenate([np.concatenate([hand, hand, [0.03]])[None], arm])
    labels = np.concatenate([[3], np.full(len(arm), ARM_LABEL)])
    rot, centre = rig.camera_pose(rig.aim(hand))
    _, lab = render_depth(cam, rot, centre, caps, labels, far=3.0)
    _, lab_alone = render_depth(cam, rot, centre, caps[:1], labels[:1], far=3.0)
    assert (lab_alone == 3).sum() > 20
    assert (lab == 3).sum() == 0


def test_part_measurement_recovers_the_centre(cell):
    rig = cell.scenario.rigs[0].geometry
    cam = cell.scenario.camera
    centre_true = np.array([1.0, 0.3, 0.4])
    caps = np.concatenate([centre_true, centre_true, [0.05]])[None]
    rot, centre = rig.camera_pose(rig.aim(centre_true))
    depth, lab = render_depth(cam, rot, centre, caps, [3], far=3.0)
    rng = np.random.default_rng(0)
    noisy = (depth + rng.standard_normal(depth.shape) * cam.depth_noise_sigma(depth)).astype(np.float32)
    noisy[depth == 0] = 0
    meas = part_measurements(cam, noisy, lab, noisy > 0, rot, centre, 20, cell.description.part_table("surface_offset"))
    assert meas.ids.tolist() == [3]
    assert np.linalg.norm(meas.positions[0] - centre_true) < 0.03
    assert np.all(np.linalg.eigvalsh(meas.covariances[0]) > 0)


def test_visible_cells_see_free_space_up_to_a_wall(cell):
    rig = cell.scenario.rigs[0].geometry
    cam = cell.scenario.camera
    grid = cell.grids["left"]
    rot, centre = rig.camera_pose(np.zeros(2))
    wall = np.array([[1.5, -5.0, -5.0, 1.6, 5.0, 5.0]])
    depth, _ = render_depth(cam, rot, centre, np.zeros((0, 7)), [], wall, [100], far=3.0)
    cells, free = visible_cells(grid, cam, depth, np.zeros_like(depth, bool), rot, 3.0)
    ahead = grid.cell_of(np.array([0.0, 0.0]))
    assert ahead in cells
    assert free[list(cells).index(ahead)] == pytest.approx(1.5 - 0.02, abs=0.03)
    empty, _ = render_depth(cam, rot, centre, np.zeros((0, 7)), [], far=3.0)
    _, free = visible_cells(grid, cam, empty, np.zeros_like(empty, bool), rot, 3.0)
    assert (free == 3.0).all()


def test_simulated_head_limits_backlash_and_encoder():
    lo, hi = np.array([-2.0, -1.0]), np.array([2.0, 1.0])
    head = SimulatedHead(np.zeros(2), lo, hi, ServoLimits(speed=np.pi, accel=30.0))
    head.command(np.array([1.0, 5.0]))  # tilt beyond the limit is clamped
    angles = []
    for _ in range(100):
        head.step(0.01)
        angles.append(head.read())
    angles = np.array(angles)
    assert np.abs(np.diff(angles, axis=0)).max() <= np.pi * 0.01 + 2 * np.pi / 4096
    assert np.isclose(angles[-1, 0], 1.0, atol=np.pi / 4096) and np.isclose(angles[-1, 1], 1.0, atol=np.pi / 4096)
    steps = angles[:, 0] / (2 * np.pi / 4096)
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)  # whole encoder steps
    assert angles[:, 1].max() <= 1.0  # never beyond the tilt limit
    # moving forward the camera trails the motor by half the backlash ...
    assert head.truth()[0] == pytest.approx(head.motor[0] - np.deg2rad(0.5))
    before = head.truth()[0]
    # ... and reversing by less than the backlash leaves it where it was (the dead band)
    head.command(np.array([head.motor[0] - np.deg2rad(0.8), 1.0]))
    for _ in range(50):
        head.step(0.01)
    assert head.motor[0] == pytest.approx(1.0 - np.deg2rad(0.8))
    assert head.truth()[0] == pytest.approx(before)


def test_parts_are_the_paper_five():
    assert PARTS == ("Body", "RA", "RH", "LA", "LH")
