import numpy as np
import pytest

from cease_model.bench_scene import coos_bench_input
from cease_model.geometry import angle_between
from cease_model.policies import POLICY_NAMES, FixedPolicy, make_policy, working_volume_centre


def test_policies_by_name(coos):
    centre = np.array([0.5, 0.0, 0.3])
    for name in POLICY_NAMES:
        assert make_policy(name, coos, fixed_point=centre).name == name
    with pytest.raises(ValueError, match="policy: unknown name 'nbv'; expected one of cease, tcp, fixed"):
        make_policy("nbv", coos)
    with pytest.raises(ValueError, match="fixed_point"):
        make_policy("fixed", coos)


def test_fixed_holds_its_state(coos, arm):
    inp = coos_bench_input(coos, seed=3, arm=arm)
    policy = make_policy("fixed", coos, fixed_point=working_volume_centre(inp.arm_caps))
    plan = policy.plan(inp)
    assert plan.states.shape == (2, coos.params.steps + 1, 2)
    np.testing.assert_allclose(plan.states, np.broadcast_to(policy.states[:, None, :], plan.states.shape))
    for r, rig in enumerate(coos.rigs):  # each rig's optical axis passes through the working-volume centre
        to_centre = working_volume_centre(inp.arm_caps) - rig.position
        assert angle_between(rig.direction(policy.states[r]), to_centre) < 1e-9


def test_fixed_rejects_states_outside_limits(coos):
    with pytest.raises(ValueError, match=r"fixed.states\[0\]"):
        FixedPolicy(coos, np.array([[0.0, 2.0], [0.0, 0.0]]))


def test_tcp_policy_tracks_the_end_effector(coos, arm):
    inp = coos_bench_input(coos, seed=5, arm=arm)
    plan = make_policy("tcp", coos).plan(inp)
    np.testing.assert_allclose(plan.states[:, 0], inp.vision_states)
    for r, rig in enumerate(coos.rigs):
        err = angle_between(rig.direction(plan.states[r, -1]), inp.tcp[-1] - rig.position)
        assert err < np.deg2rad(5)  # converged onto the TCP within the horizon


def test_working_volume_centre_is_the_mean_of_capsule_end_points():
    caps = np.array([[[0, 0, 0, 1, 0, 0, 0.1], [0, 0, 1, 0, 0, 3, 0.1]]], float)
    np.testing.assert_allclose(working_volume_centre(caps), [0.25, 0, 1.0])
