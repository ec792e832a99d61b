"""The simulator's compiled shortcuts compute what the numpy forms they replaced computed, to the last bit: the ray
caster's row spans, the sim world's noisy frame, perception's people sizes and visible cells, the voxel filter,
the tracker's CPE, and the shared arm capsules and decoded envelopes."""

import numpy as np
import pytest

from cease_model import raycast
from cease_model.camera import PinholeCamera
from cease_model.cpe import collision_criterion, combine_cpe, poe, worst_case_criterion
from cease_model.depth_processing import arm_capsules, back_project, part_measurements, visible_cells
from cease_model.detector_model import person_sizes
from cease_model.geometry import first_per_voxel
from cease_model.parts import REST_LABEL
from cease_model.raycast import noisy_frame
from cease_model.rig import RigGeometry
from cease_model.safe_region import SafeRegionGrid
from cease_model.sce import SCEs, isotropic_cov
from cease_model.tracking import sce_cpe

RIG = RigGeometry(position=np.array([0.0, 0.45, 0.3]), yaw=-np.pi / 2)
CAM = PinholeCamera(width=64, height=48)


def _every_pixel(cam, rot, origin, caps):
    """The capsules tested on every pixel of their rectangles (the renderer before its row spans)."""
    b = cam.unit_rays
    d = [rot[k, 0] * b[..., 0] + rot[k, 1] * b[..., 1] + rot[k, 2] * b[..., 2] for k in range(3)]
    best, labels = np.full(b.shape[:2], np.inf), np.zeros(b.shape[:2], np.uint16)
    for n, (ax, ay, az, bx, by, bz, r) in enumerate(caps):
        o = origin
        j0, j1, i0, i1 = raycast._pixel_box(ax - o[0], ay - o[1], az - o[2], bx - o[0], by - o[1], bz - o[2], r, rot,
                                            cam.fx, cam.fy, cam.cx, cam.cy, cam.width, cam.height)  # fmt: skip
        k = raycast._capsule_consts(*o, ax, ay, az, bx, by, bz, r)
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                t = raycast._capsule_t(d[0][i, j], d[1][i, j], d[2][i, j], k)
                if t < best[i, j]:
                    best[i, j], labels[i, j] = t, n + 1
    z = best * cam.axial
    return np.where(z > 10.0, 0.0, z).astype(np.float32), np.where(z > 10.0, 0, labels)


@pytest.mark.parametrize("seed", range(8))
def test_capsules_render_as_on_every_pixel_of_their_rectangle(seed):
    """Capsules and spheres in front of the camera, crossing its plane, around it and seen along their axis."""
    rng = np.random.default_rng(seed)
    rot, origin = RIG.camera_pose(rng.uniform([-1.0, -0.4], [1.0, 0.6]))
    ends = origin + rot[:, 0] * rng.uniform(-0.3, 2.0, (10, 2, 1)) + rng.normal(0, 0.5, (10, 2, 3))
    ends[:3, 1] = ends[:3, 0]  # spheres
    ends[3, 1] = ends[3, 0] + rot[:, 0] * 0.5  # along the optical axis
    ends[4] = origin + np.array([[-0.3, 0.01, 0.0], [0.4, 0.0, 0.02]])  # around the camera
    caps = np.concatenate([ends.reshape(10, 6), rng.uniform(0.02, 0.3, (10, 1))], axis=1)
    depth, labels = raycast.render_depth(CAM, rot, origin, caps, np.arange(1, 11))
    expected_depth, expected_labels = _every_pixel(CAM, rot, origin, caps)
    assert np.array_equal(depth.view(np.uint32), expected_depth.view(np.uint32))
    assert np.array_equal(labels, expected_labels)


@pytest.mark.parametrize("cam", [PinholeCamera(), PinholeCamera.from_intrinsics(160, 120, 110.5, 109.0, 80.0, 60.0)])
def test_the_noisy_frame_is_the_numpy_form(cam):
    near = 0.11
    rng = np.random.default_rng(4)
    depth = rng.uniform(0.0, 3.0, (cam.height, cam.width)).astype(np.float32)
    depth[rng.random(depth.shape) < 0.2] = 0.0
    depth[0, :3] = [np.float32(near), np.nextafter(np.float32(near), np.float32(0)), np.float32(0.1101)]
    labels = rng.integers(0, 12, depth.shape).astype(np.uint16)
    rest = rng.random(depth.shape) < 0.1
    labels[rest] = REST_LABEL + rng.integers(0, 3, rest.sum())  # people 0 and 1's rest, and a third's (not counted)
    for noise in (True, False):
        counts = np.zeros(10, np.int32)
        sigma = cam.depth_noise_sigma(depth)
        normal = np.random.default_rng(1).standard_normal(depth.shape, dtype=np.float32)
        got = noisy_frame(
            depth, labels, normal if noise else normal[:0, :0], *cam.depth_noise_factors(), near, counts, 5
        )
        valid = depth >= near
        noisy = depth.astype(float) + normal.astype(float) * sigma.astype(float) if noise else depth
        want = np.where(valid & (noisy >= near), noisy, 0.0).astype(np.float32)
        assert got.dtype == np.float32 and np.array_equal(got.view(np.uint32), want.view(np.uint32))
        want_counts = np.bincount(labels[valid & (labels < REST_LABEL)].astype(np.int64), minlength=11)[1:11]
        want_counts[[0, 5]] += np.bincount(labels[valid & rest].astype(np.int64) - REST_LABEL, minlength=3)[:2]
        assert np.array_equal(counts, want_counts)  # a person's rest counts to its Body


def test_people_sizes_are_their_labelled_boxes():
    rng = np.random.default_rng(2)
    labels = rng.integers(0, 16, (40, 50)).astype(np.uint16)
    labels[labels > 10] = 100  # a box's label: nobody's
    rest = rng.random(labels.shape) < 0.02
    labels[rest] = REST_LABEL + rng.integers(0, 4, rest.sum())  # the head and legs of people 0–2 (and a fourth's)
    usable = rng.random(labels.shape) < 0.05
    masked = np.where(usable, labels, 0)
    for person in range(3):
        mine = (masked > person * 5) & (masked <= (person + 1) * 5) | (masked == REST_LABEL + person)
        rows, cols = np.nonzero(mine)
        want = max(rows.max() - rows.min(), cols.max() - cols.min()) + 1 if len(rows) else 0
        assert person_sizes(labels, usable, 5, 3)[person] == want


def test_visible_cells_are_the_numpy_form():
    grid = SafeRegionGrid(RIG, resolution=np.deg2rad(5.0))
    rng = np.random.default_rng(5)
    rot, _ = RIG.camera_pose(np.array([0.3, 0.4]))
    depth = rng.uniform(0.0, 4.0, (CAM.height, CAM.width)).astype(np.float32)
    depth[rng.random(depth.shape) < 0.3] = 0.0
    blocked = rng.random(depth.shape) < 0.2
    cells, free = visible_cells(grid, CAM, depth, blocked, rot, 3.0)
    u, v, x = CAM.project(grid.directions @ rot)
    want = np.flatnonzero((x > 0) & (u >= 1) & (u < CAM.width - 1) & (v >= 1) & (v < CAM.height - 1))
    d = np.where(blocked & (depth <= 0), 0.0, np.where(depth > 0, depth, np.inf))
    ui, vi = u[want].astype(int), v[want].astype(int)
    patch = np.min([d[vi + di, ui + dj] for di in (-1, 0, 1) for dj in (-1, 0, 1)], axis=0)
    assert np.array_equal(cells, want) and cells.dtype == np.int32
    assert np.array_equal(free, np.minimum(patch, 3.0).astype(np.float32))


def test_the_first_point_per_voxel_is_the_sorted_unique_one():
    points = np.random.default_rng(6).uniform(-2, 2, (5000, 3))
    points = np.concatenate([points, points[:2000] + 1e-4])
    keys = np.floor(points / 0.02).astype(np.int64) + (1 << 20)
    _, first = np.unique((keys[:, 0] << 42) | (keys[:, 1] << 21) | keys[:, 2], return_index=True)
    assert np.array_equal(first_per_voxel(points, 0.02), np.sort(first))
    assert len(first_per_voxel(np.zeros((0, 3)), 0.02)) == 0


def test_the_tracker_cpe_is_the_criteria_on_numpy(arm):
    rng = np.random.default_rng(7)
    q = np.linspace(arm.lower * 0.3, arm.upper * 0.3, 11)
    caps = arm.capsule_segments(q)
    x, v = rng.uniform([0.2, -0.6, 0.0], [0.9, 0.6, 1.0], (6, 3)), rng.normal(0, 0.5, (6, 3))
    v[0] = 0.0  # one at rest
    sigmas = np.tile([0.05, 0.2, 0.2, 0.5], (6, 1))
    sces = SCEs(x, 0 * x, v, 0 * x, isotropic_cov(sigmas), rng.uniform(0, 1, 6), np.full(6, 0.1), np.zeros(6, bool))
    observed = np.arange(6) % 2 == 0
    per_sce, total = sce_cpe(sces, observed, caps, 0.1, 2.0, 0.05)
    t = 0.1 * np.arange(11)
    path = x[None] + t[:, None, None] * v[None]
    l_nom = collision_criterion(path[1:], sces.radius, caps[1:, None], 0.05, x_prev=path[:-1])
    l_worst = worst_case_criterion(x[None], v[None], t[1:, None], 2.0, sces.radius, caps[1:, None], 0.05, t[:-1, None])
    want = combine_cpe(poe(l_nom, l_worst, observed[None], sces.u[None]), axis=0)
    assert np.array_equal(per_sce, want) and total == float(combine_cpe(want))


def test_arm_capsules_are_shared_and_read_only(arm):
    q = arm.lower * 0.5
    caps = arm_capsules(arm, q)
    assert np.array_equal(caps, arm.capsule_segments(q)[0]) and not caps.flags.writeable
    assert arm_capsules(arm, q.copy()) is caps
    with pytest.raises(ValueError, match="outside"):
        arm_capsules(arm, arm.upper + 1.0)


def test_the_quaternion_is_scipys():
    from scipy.spatial.transform import Rotation

    from cease_model.geometry import quaternion

    rng = np.random.default_rng(8)
    tilted = RigGeometry(position=np.zeros(3), yaw=0.3, roll=0.1, pitch=-0.2)
    rots = [g.camera_pose(rng.uniform([-3, -1.5], [3, 1.5]))[0] for g in (RIG, tilted) for _ in range(500)]
    rots += [*Rotation.random(500, random_state=8).as_matrix(), np.eye(3), np.diag([1.0, -1.0, -1.0])]
    for rot in rots:
        assert np.array_equal(quaternion(rot), Rotation.from_matrix(rot).as_quat())


def test_part_measurements_are_the_numpy_form():
    from cease_model.depth_processing import _accumulate_parts

    rng = np.random.default_rng(9)
    rot, centre = RIG.camera_pose(np.array([0.2, 0.3]))
    depth = rng.uniform(0.5, 3.0, (CAM.height, CAM.width)).astype(np.float32)
    labels = rng.integers(0, 9, depth.shape).astype(np.uint16)
    labels[:5] = 200  # not a part
    usable = rng.random(depth.shape) < 0.9
    offsets = {1: 0.05, 2: 0.02, 3: 0.0, 5: 0.1, 7: 0.03, 8: 0.0}
    labels[labels == 8] = 0  # a part nobody sees
    got = part_measurements(CAM, depth, labels, usable, rot, centre, 20, offsets)
    ids = np.array(sorted(offsets))
    lookup = np.full(201, -1)
    lookup[ids] = np.arange(len(ids))
    count, s1, s2, sz = np.zeros(6), np.zeros((6, 3)), np.zeros((6, 3, 3)), np.zeros(6)
    _accumulate_parts(depth, labels, usable, CAM.rays, rot, centre, lookup, count, s1, s2, sz)
    n = np.maximum(count, 1.0)  # the numpy form of the estimates
    mean = s1 / n[:, None]
    spread = (s2 / n[:, None, None] - mean[:, :, None] * mean[:, None, :]) / n[:, None, None]
    ray = mean - centre
    ray /= np.maximum(np.linalg.norm(ray, axis=1, keepdims=True), 1e-9)
    sigma_z = CAM.depth_noise_sigma(sz / n)
    cov = spread + (sigma_z**2)[:, None, None] * ray[:, :, None] * ray[:, None, :] + 0.02**2 * np.eye(3)
    found = count >= 20
    assert np.array_equal(got.ids, ids[found]) and np.array_equal(got.pixels, count[found])
    offset = np.array([offsets[i] for i in ids])
    assert np.array_equal(got.positions, (mean + offset[:, None] * ray)[found])
    assert np.array_equal(got.covariances, (0.5 * (cov + np.swapaxes(cov, 1, 2)))[found])


def test_back_projection_is_the_numpy_form():
    rng = np.random.default_rng(10)
    rot, centre = RIG.camera_pose(np.array([-0.4, 0.2]))
    depth = rng.uniform(0.0, 3.0, (CAM.height, CAM.width)).astype(np.float32)
    mask = depth > 1.0
    want = centre + (CAM.rays[mask] * depth[mask][:, None]) @ rot.T
    assert np.array_equal(back_project(CAM, depth, rot, centre, mask), want)


def test_the_compiled_segment_clearance_is_the_numpy_segment_distance_minimised():
    from cease_model.geometry import segment_segment_distance
    from cease_model.scene_kernels import segment_clearance

    rng = np.random.default_rng(7)
    seg = rng.uniform(-1, 1, (3, 9, 2, 3))
    seg[:, :4, 1] = seg[:, :4, 0]  # points (a part's centre) as well as limbs
    caps = np.concatenate([rng.uniform(-1, 1, (3, 6, 6)), rng.uniform(0.02, 0.1, (3, 6, 1))], axis=-1)
    caps[:, 0, 3:6] = caps[:, 0, 0:3]  # a sphere among the capsules
    a, b = seg[:, :, None, 0], seg[:, :, None, 1]
    want = np.min(
        segment_segment_distance(a, b, caps[:, None, :, 0:3], caps[:, None, :, 3:6]) - caps[:, None, :, 6], -1
    )
    np.testing.assert_allclose(segment_clearance(seg, caps), want, rtol=0, atol=1e-12)


def test_the_compiled_point_clearance_is_capsule_clearance():
    """The cloud filters' (planner's octree, SSM's clouds) compiled clearance, to the last bit."""
    from cease_model.geometry import capsule_clearance
    from cease_model.scene_kernels import point_clearance

    rng = np.random.default_rng(11)
    caps = np.concatenate([rng.uniform(-1, 1, (8, 6)), rng.uniform(0.02, 0.1, (8, 1))], axis=-1)
    caps[0, 3:6] = caps[0, 0:3]  # a sphere among the capsules
    points = rng.uniform(-1.5, 1.5, (500, 3)).astype(np.float32)  # as a cloud arrives
    want = capsule_clearance(np.asarray(points, float), caps)
    np.testing.assert_array_equal(point_clearance(points, caps), want)
    assert point_clearance(points[:0], caps).shape == (0,)
