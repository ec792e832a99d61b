"""Speed and separation monitoring against the depth points near the arm (``SsmParams.clouds``): a part's points
move with it, the others are kept from at ``v_h``."""

from dataclasses import replace

import numpy as np
import pytest
import ssm_reference
from arm_helpers import sim_driver
from ssm_scenes import ABOVE, ARM, BLOB, LIMITS, START, sces_message, sweep

from cease_model.depth_processing import isolated_points
from cease_model.ssm import SsmParams, point_owners, with_cloud_points
from cease_runtime.bus import Node
from cease_runtime.lockstep import LockstepTransport
from services.arm_driver.clouds import CloudPoints
from services.arm_driver.service import ArmDriverParams

P = SsmParams(directed=True, clouds=True)


def test_a_point_belongs_to_the_nearest_grown_envelope_it_lies_in():
    seg = np.array([[[0.0, 0, 0], [0.2, 0, 0]], [[0.0, 0.2, 0], [0.0, 0.2, 0]]])
    points = np.array([[0.1, 0.05, 0], [0.1, 0.3, 0], [0.35, 0, 0], [0.28, 0.0, 0.0], [0.0, 0.16, 0.0]])
    np.testing.assert_array_equal(point_owners(points, seg, np.array([0.1, 0.1])), [0, -1, -1, 0, 1])
    np.testing.assert_array_equal(point_owners(points, seg[:0], np.zeros(0)), [-1] * 5)  # nothing tracked
    assert point_owners(np.zeros((0, 3)), seg, np.array([0.1, 0.1])).shape == (0,)


def test_a_parts_points_move_with_it_and_an_unmonitored_point_grows_by_v_h():
    seg, vel = np.zeros((1, 2, 3)), np.tile([1.0, 0.0, 0.0], (1, 2, 1))
    envelopes = (seg, vel, np.array([0.05]), np.array([0.01]), np.array([0.2]))
    points, age = np.array([[0.1, 0.0, 0.0], [1.0, 1.0, 1.0]]), np.array([0.1, 0.1])
    cloud = with_cloud_points(envelopes, points, -age, np.array([0, -1]), 1.6)  # captured age before 0
    (seg2, vel2, radius, s_x, s_v), (centres, radii) = cloud.at(0.0)
    np.testing.assert_allclose(seg2[1:, 0], [[0.2, 0.0, 0.0]])  # 0.1 s at 1 m/s: 0.1 m on
    np.testing.assert_allclose(vel2[1:, 0], [[1.0, 0.0, 0.0]])
    np.testing.assert_allclose(radius, [0.05, 0.0])
    np.testing.assert_allclose(s_x, [0.01, 0.0])
    np.testing.assert_allclose(s_v, [0.2, 0.2])
    np.testing.assert_allclose(centres, [[1.0, 1.0, 1.0]])
    np.testing.assert_allclose(radii, [0.16])  # may have come 0.16 m
    alone = with_cloud_points(tuple(e[:0] for e in envelopes), points, -age, np.array([-1, -1]), 1.6).at(0.0)
    assert len(alone[0][0]) == 0 and len(alone[1][0]) == 2
    later = cloud.at(0.1)  # 0.1 s on: the part's point 0.1 m further, the unmonitored sphere 0.16 m larger
    np.testing.assert_allclose(later[0][0][1:, 0], [[0.3, 0.0, 0.0]])
    np.testing.assert_allclose(later[1][1], [0.32])
    np.testing.assert_array_equal(cloud.at(0.0)[0][0], seg2)  # taking it later changes nothing decided


def test_isolated_points_are_noise():
    noise = np.array([[1.0, 1.0, 1.0], [1.06, 1.0, 1.0]])
    np.testing.assert_array_equal(isolated_points(np.concatenate([BLOB, noise]), 0.05, 3), [False] * 18 + [True] * 2)
    np.testing.assert_array_equal(isolated_points(noise, 0.05, 3), [True, True])


def test_the_outlier_filter_finds_what_a_kd_tree_finds():
    """The cube-sorted count (compiled) against scipy's cKDTree ball query on random clouds: scattered points, and
    2 cm voxel grids (ties at the radius) with millimetre noise and without."""
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(3)
    for _ in range(60):
        n = int(rng.integers(0, 2000))
        grid = np.round(rng.normal(0, 0.2, (n // 2, 3)) / 0.02) * 0.02
        points = np.concatenate([rng.uniform(-1.5, 1.5, (n - n // 2, 3)), grid + rng.normal(0, 0.002, grid.shape)])
        for cloud in (points, grid):
            for radius, k in ((0.05, 3), (0.04, 1), (0.1, 6)):
                if len(cloud) > k:
                    expected = cKDTree(cloud).query_ball_point(cloud, radius, return_length=True) <= k
                    np.testing.assert_array_equal(isolated_points(cloud, radius, k), expected)


def _scales(
    point: np.ndarray,
    params: SsmParams,
    tracked: bool,
    boxes: np.ndarray | None = None,
    off: float = 0.0,
    sigma: float = 0.01,
) -> list[float]:
    """The driver's speed scale while the arm sweeps past ``point``, seen in every cloud (and tracked as a still
    part when ``tracked``, ``off`` m above it with position deviation ``sigma``)."""
    extra = {} if boxes is None else {"boxes": boxes}
    track = (point + np.array([0.0, 0.0, off]))[None][: int(tracked)]
    return sweep(ArmDriverParams(ssm=params, **extra), sces_message(track, sigma=sigma), point + BLOB)[1]


POINT = ABOVE


def test_a_still_tracked_part_hardly_slows_the_arm_but_the_same_object_untracked_does():
    assert min(_scales(POINT, P, tracked=True)) > 0.8  # its points are the part's, at rest
    assert min(_scales(POINT, P, tracked=False)) < 0.5  # unmonitored: it could come at v_h
    assert min(_scales(POINT, replace(P, clouds=False), tracked=False)) == 1.0  # without clouds: not seen at all


def test_a_point_only_the_uncertainty_of_a_track_reaches_is_its_own_only_with_own_sigma():
    """20 cm from a track with σ 10 cm: beyond its radius (5 cm) + explained (10 cm), within its 2 σ growth."""
    owned = _scales(POINT, P, tracked=True, off=0.2, sigma=0.1)
    unowned = _scales(POINT, replace(P, own_sigma=0.0), tracked=True, off=0.2, sigma=0.1)
    assert min(unowned) < 0.5 < min(owned)


def test_the_standard_form_keeps_its_distance_from_unexplained_points_too():
    standard = replace(P, directed=False)
    assert min(_scales(POINT, standard, tracked=False)) < min(_scales(POINT, replace(standard, clouds=False), False))


@pytest.mark.parametrize("below", [-0.01, 0.1])
def test_points_on_a_known_box_are_the_box(below):
    """A box whose top is ``below`` the object's lowest point: within the 3 cm padding the points are the box's."""
    box = np.concatenate([POINT - 0.3, POINT - [0.0, 0.0, below]])[None] + [[0, 0, 0, 0.3, 0.3, 0]]
    expected_free = below > 0.03
    assert (min(_scales(POINT, P, tracked=False, boxes=box)) < 0.5) == expected_free


def test_clouds_are_forgotten_when_old_and_their_age_is_bounded():
    clouds = CloudPoints(ARM, np.zeros((0, 6)), (0.03, 0.05), max_age=0.5)
    clouds.insert("left", POINT + BLOB, captured=-100.0, q=START, now=1.0)  # a camera clock far behind
    clouds.insert("fuzz", POINT + BLOB, captured=5.0, q=START, now=1.2)  # and one ahead
    points, captured = clouds.points(clouds.fresh(1.3))
    age = 1.3 - captured
    assert len(points) == 2 * len(BLOB) and set(np.round(age, 6)) == {0.8, 0.1}
    assert clouds.fresh(1.6) == ("fuzz",)
    clouds.insert("right", POINT + BLOB, captured=2.0, q=START, now=2.0)
    assert set(clouds.latest) == {"right"}  # the others, received over 0.5 s ago, are gone


def test_the_directed_step_is_the_step_with_every_point_an_envelope():
    """``with_cloud_points(…).at`` + the driver's directed scale (the unmonitored points apart, their own motion not
    computed) and the compiled ``point_owners`` give, to the last bit, the scale and owners of the step before them
    (``ssm_reference``: every point one more envelope) — random scenes: the arm anywhere, its joints at up to
    3 rad/s; parts and cloud points within 2 m, at up to 2 m/s."""
    from cease_model.ssm_directed import directed_inputs, directed_limit

    rng, dt, seen = np.random.default_rng(7), 0.01, set()
    for _ in range(400):
        q, qd = START + rng.uniform(-1, 1, 6), rng.uniform(-3, 3, 6)
        caps, ahead = ARM.capsules_at(q), ARM.capsules_at(q + qd * dt)
        k, n = int(rng.integers(0, 5)), int(rng.integers(0, 8))
        seg = rng.uniform(-2, 2, (k, 1, 3)) + rng.uniform(-0.2, 0.2, (k, 2, 3)) * (rng.random((k, 1, 1)) < 0.5)
        vel = rng.uniform(-1, 1, (k, 2, 3)) * rng.uniform(0, 2, (k, 1, 1)) / np.sqrt(3)
        envelopes = (seg, vel, rng.uniform(0, 0.15, k), rng.uniform(0, 0.05, k), rng.uniform(0, 0.2, k))
        points = np.concatenate([rng.uniform(-2, 2, (n, 3)), seg[:, 0] + rng.uniform(-0.2, 0.2, (k, 3))])
        age, t_s = rng.uniform(0, 0.5, len(points)), float(rng.uniform(0.05, 0.5))
        owner = point_owners(points, seg, envelopes[2] + 0.1)
        np.testing.assert_array_equal(owner, ssm_reference.point_owners(points, seg, envelopes[2] + 0.1))
        cloud = with_cloud_points(envelopes, points, -age, owner, P.v_unknown).at(0.0)  # captured age before 0
        scale = directed_limit(*directed_inputs(*cloud, caps, ahead, dt, t_s, P), t_s, P).scale
        assert scale == ssm_reference.step(envelopes, points, age, owner, caps, ahead, dt, t_s, P)
        seen.add("stop" if scale == 0 else "slow" if scale < 1 else "free")
    assert seen == {"stop", "slow", "free"}


def test_the_closing_speeds_of_envelopes_out_of_reach_are_not_computed():
    """``directed_closing``: a part 3 m off at 2 m/s is out of this step's reach (closing speeds 0, its scale 1
    either way), one 0.6 m off or one at 9 m/s is not, nor anything when the arm moves at 20 m/s; what it computes
    is ``directed_speeds``' to the last bit."""
    from cease_model.scene_kernels import directed_closing
    from cease_model.ssm_directed import directed_scale, directed_speeds

    caps = np.array([[0.0, 0, 0, 1, 0, 0, 0.1]])
    seg = np.array([[[0.5, y, 0.0]] * 2 for y in (3.0, 0.6, 3.0)])
    vel = np.zeros((3, 2, 3))
    vel[:, :, 1] = [[-2.0], [-2.0], [-9.0]]
    radius = sigma = np.zeros(3)
    reach = (P.k_sigma, P.t_r + 0.3, P.a_h, P.v_max, P.c + P.z, P.t_r + 0.15)
    for arm_step, out in ((0.01, [True, False, False]), (0.2, [False] * 3)):
        moved = caps + np.array([0, arm_step, 0, 0, arm_step, 0, 0])
        d, v_h, v_r = directed_closing(seg, vel, radius, sigma, sigma, caps, moved, 0.01, reach)
        full = directed_speeds(seg, vel, caps, moved, 0.01)
        assert ((v_h == 0) & (v_r == 0)).tolist() == out
        np.testing.assert_array_equal(d, full[0])
        for mine, theirs in zip((v_h, v_r), full[1:], strict=True):
            np.testing.assert_array_equal(mine[~np.array(out)], theirs[~np.array(out)])
        true_scale = directed_scale(d[:1], full[1][:1], full[2][:1], sigma[:1], sigma[:1], 0.3, P)
        assert (true_scale == 1.0) == out[0]  # out of reach: its own speeds would have scaled by 1


def test_a_point_beside_a_sliding_link_stops_it_only_with_the_intrusion_distance():
    """A still part's point 6 cm from a link that slides along its own axis (no approach): beyond the self filter's
    5 cm padding the directed form lets the link slide on; with ``C`` = the padding for the points, the hand that
    may reach unseen into the padding stops it. An unmonitored point's sphere starts at the padding too."""
    from cease_model.ssm_directed import directed_inputs, directed_limit

    campaign = replace(P, c=0.0, z=0.02, a_h=2.0, k_sigma=1.0)
    link = np.array([[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.05]])
    sliding = link.copy()
    sliding[0, [0, 3]] += 0.01
    still = (np.tile([0.5, 0.3, 0.0], (1, 2, 1)), np.zeros((1, 2, 3)), np.array([0.05]), np.zeros(1), np.zeros(1))
    point = np.array([[0.5, 0.11, 0.0]])  # 6 cm off the link's surface, inside the track's grown envelope
    for intrusion, expected in ((0.0, 1.0), (0.05, 0.0)):
        cloud = with_cloud_points(still, point, np.zeros(1), np.array([0]), 1.6, intrusion)
        inputs = directed_inputs(*cloud.at(0.0), link, sliding, 0.01, 0.05, campaign)
        assert directed_limit(*inputs, 0.05, campaign).scale == expected
    loose = with_cloud_points(still, point, np.zeros(1), np.array([-1]), 1.6, 0.05).at(0.1)
    np.testing.assert_allclose(loose[1][1], [0.05 + 0.16])


def test_the_driver_takes_the_intrusion_distance_from_its_self_filter():
    node = Node(LockstepTransport(), "t", "arm_driver", "main")
    on = ArmDriverParams(ssm=replace(P, cloud_intrusion=True), paddings=(0.03, 0.07))
    assert sim_driver(node, ARM, START, LIMITS, on).ssm.intrusion == 0.07
    assert sim_driver(node, ARM, START, LIMITS, replace(on, ssm=P)).ssm.intrusion == 0.0
