import numpy as np
import pytest
from scipy.spatial.transform import Rotation

# DESIGN.md §9: parent → joint origin (xyz, rpy), every joint revolute about its z
JOINT_ORIGINS = [
    ((0, 0, 0.12015), (0, 0, 0)),
    ((0, 0, 0), (np.pi / 2, 0, 0)),
    ((0.360, 0, 0), (0, 0, 0)),
    ((0.30353, 0, -0.11501), (0, 0, 0)),
    ((0, -0.1135, 0), (np.pi / 2, 0, 0)),
    ((0, 0.107, 0), (-np.pi / 2, 0, 0)),
]
LIMITS = [(-6.28, 6.28), (-1.48, 4.62), (-3.05, 3.05), (-1.48, 4.62), (-6.28, 6.28), (-6.28, 6.28)]


def _chain(q):
    """Joint frames by hand from the published table: T_i = T_{i−1} · Trans(xyz) · RPY(rpy) · Rz(q_i)."""
    t = np.eye(4)
    frames = []
    for (xyz, rpy), qi in zip(JOINT_ORIGINS, q, strict=True):
        step = np.eye(4)
        step[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix() @ Rotation.from_euler("z", qi).as_matrix()
        step[:3, 3] = xyz
        t = t @ step
        frames.append(t.copy())
    return frames


def test_forward_kinematics_matches_the_joint_origin_table(arm, rng):
    lo, hi = np.array(LIMITS).T
    q = rng.uniform(lo, hi, size=(20, 6))
    rot, trans = arm.joint_placements(q)
    for n in range(len(q)):
        for j, frame in enumerate(_chain(q[n])):
            np.testing.assert_allclose(trans[n, j + 1], frame[:3, 3], atol=1e-9)
            np.testing.assert_allclose(rot[n, j + 1], frame[:3, :3], atol=1e-9)


def test_limits_and_speeds_from_the_table(arm):
    np.testing.assert_allclose(arm.lower, np.array(LIMITS)[:, 0])
    np.testing.assert_allclose(arm.upper, np.array(LIMITS)[:, 1])
    np.testing.assert_allclose(arm.velocity_limit, 3.14)


def test_tcp_is_80mm_along_the_flange(arm, rng):
    q = rng.uniform(-1, 1, size=(5, 6))
    tcp = arm.tcp_positions(q)
    for n in range(len(q)):
        flange = _chain(q[n])[-1]
        np.testing.assert_allclose(tcp[n], flange[:3, 3] + 0.08 * flange[:3, 2], atol=1e-9)


def test_one_capsule_per_link_spanning_the_joints(arm, rng):
    q = rng.uniform(-1, 1, size=(3, 6))
    caps = arm.capsule_segments(q)
    assert caps.shape == (3, 7, 7)
    assert (caps[..., 6] > 0.03).all()
    for n in range(len(q)):
        origins = [f[:3, 3] for f in _chain(q[n])]
        # upper arm J2 → J3, forearm J3 → J4, wrists J4 → J5 → J6
        for link, (a, b) in {2: (1, 2), 3: (2, 3), 4: (3, 4), 5: (4, 5)}.items():
            np.testing.assert_allclose(caps[n, link, 0:3], origins[a], atol=1e-6)
            np.testing.assert_allclose(caps[n, link, 3:6], origins[b], atol=1e-6)


def test_bad_configurations_name_the_joint(arm):
    with pytest.raises(ValueError, match=r"q\[0\]: joint 2 = 5.0000 rad outside"):
        arm.check_configurations(np.array([0, 5.0, 0, 0, 0, 0]))
    with pytest.raises(ValueError, match="q: non-finite"):
        arm.check_configurations(np.array([0, np.nan, 0, 0, 0, 0]))
    with pytest.raises(ValueError, match="expected 6 joint values"):
        arm.check_configurations(np.zeros(5))
