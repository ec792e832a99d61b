import numpy as np
import pytest

from cease_model import planning
from cease_model.arm import load_jaka_zu7
from cease_model.collision_map import CollisionMap
from cease_model.link_kernels import broad_phase, configurations_broad_phase
from cease_model.octree import OccupancyMap
from cease_model.planning import CollisionScene, PlannerParams, plan_path
from cease_model.trajectory import densify

ARM = load_jaka_zu7()
START = np.array([-0.8, 1.3, -1.6, 0.3, -1.57, 0.0])
GOAL = np.array([0.8, 1.3, -1.6, 0.3, -1.57, 0.0])
TABLE = np.array([[-0.4, -1.0, -0.05, 0.8, 1.0, 0.0]])


def _scene_with_blob(centre, n=1500, spread=0.03, seed=0, params=None):
    rng = np.random.default_rng(seed)
    m = OccupancyMap()
    m.insert(np.array([0.0, 0.45, 0.9]), np.asarray(centre) + rng.normal(0, spread, (n, 3)), 0.0)
    scene = CollisionScene(ARM, params or PlannerParams())
    scene.set_map(CollisionMap.of(m))
    scene.set_boxes(TABLE)
    return scene


def test_fast_link_capsules_equal_pinocchios():
    rng = np.random.default_rng(0)
    q = rng.uniform(ARM.lower / 4, ARM.upper / 4, (40, 6))
    np.testing.assert_allclose(np.stack([ARM.capsules_at(x) for x in q]), ARM.capsule_segments(q), atol=1e-12)


def test_broad_phase_never_hides_a_contact_fcl_would_find():
    scene = _scene_with_blob(ARM.tcp_positions(0.5 * (START + GOAL))[0])
    tree = scene._map.octree
    rng = np.random.default_rng(1)
    q = 0.5 * (START + GOAL) + rng.normal(0, 0.25, (300, 6))
    caps = ARM.capsule_segments(q)[:, scene.links]
    for n in range(len(q)):
        brute = any(scene._fcl_hit(k, caps[n, k], [tree, *scene._box_objects]) for k in range(len(scene.links)))
        assert scene.collides_one(q[n]) == brute


def test_the_maps_index_and_octree_are_shared_and_the_octree_built_once_a_link_nears_a_cell():
    m = OccupancyMap()
    m.insert(np.array([0.0, 0.45, 0.9]), ARM.tcp_positions(GOAL)[0] + np.zeros((1, 3)), 0.0)
    cells = CollisionMap.of(m)
    pair = [CollisionScene(ARM), CollisionScene(ARM, PlannerParams(padding=0.015))]
    for scene in pair:
        scene.set_map(cells)
    assert not any(scene.collides_one(START) for scene in pair)
    assert "octree" not in cells.__dict__  # far from the cell: the broad phase alone decided
    assert all(scene.collides_one(GOAL) for scene in pair)
    assert cells.octree is not None and all(scene._map.octree is cells.octree for scene in pair)
    assert pair[0]._occupied.points is pair[1]._occupied.points  # one index, each scene its own reach
    assert pair[0]._occupied.reach > pair[1]._occupied.reach


def test_a_path_through_an_obstacle_is_flagged_and_planned_around():
    middle = ARM.tcp_positions(0.5 * (START + GOAL))[0]
    scene = _scene_with_blob(middle)
    straight = densify(np.stack([START, GOAL]), 0.02)
    assert scene.first_collision(straight) > 0
    path = plan_path(scene, START, GOAL)
    assert path is not None
    np.testing.assert_allclose(path[[0, -1]], [START, GOAL])
    assert scene.first_collision(densify(path, 0.01)) == -1


def test_no_path_when_the_goal_is_blocked():
    scene = _scene_with_blob(ARM.tcp_positions(GOAL)[0])
    assert plan_path(scene, START, GOAL) is None


def test_sce_envelopes_block_and_uncertain_ones_are_left_out():
    scene = CollisionScene(ARM, PlannerParams())
    hand = ARM.tcp_positions(GOAL)[0]
    cov = np.zeros((1, 4, 3, 3))
    cov[0, 0] = np.eye(3) * 0.01**2
    scene.set_sces(hand[None], np.array([0.05]), cov, np.array([0.9]))
    assert scene.collides_one(GOAL) and not scene.collides_one(START)
    scene.set_sces(hand[None], np.array([0.05]), cov, np.array([0.01]))
    assert not scene.collides_one(GOAL)


def test_the_table_is_a_box_the_links_must_not_enter():
    scene = CollisionScene(ARM)
    scene.set_boxes(TABLE)
    low = START.copy()
    low[1] = 0.2  # the upper arm lowered to the table
    assert scene.collides_one(low) and not scene.collides_one(START)


@pytest.mark.parametrize("field", ["x", "cov"])
def test_sce_shapes_must_agree(field):
    scene = CollisionScene(ARM)
    x, cov = np.zeros((2, 3)), np.zeros((2, 4, 3, 3))
    args = {"x": x, "radius": np.ones(2), "cov": cov, "u": np.ones(2)}
    args[field] = args[field][:1]
    with pytest.raises(ValueError, match=f"^{field}:"):
        scene.set_sces(**args)


def _scene_with_blob_and_hand():
    scene = _scene_with_blob(ARM.tcp_positions(0.5 * (START + GOAL))[0])
    cov = np.zeros((1, 4, 3, 3))
    cov[0, 0] = np.eye(3) * 0.01**2
    scene.set_sces(ARM.tcp_positions(0.3 * START + 0.7 * GOAL), np.array([0.05]), cov, np.array([0.9]))
    return scene


def test_batched_checks_agree_with_one_configuration_at_a_time():
    scene = _scene_with_blob_and_hand()
    rng = np.random.default_rng(2)
    q = 0.5 * (START + GOAL) + rng.normal(0, 0.3, (200, 6))
    one = np.array([scene.collides_one(x) for x in q])
    assert 0 < one.sum() < len(q)
    np.testing.assert_array_equal(scene.collides(q), one)
    for n in range(0, len(q), 7):  # every first hit of a sequence, whichever comes first: a sphere or FCL's
        expected = int(np.argmax(one[n:])) if one[n:].any() else -1
        assert scene.first_collision(q[n:]) == expected
    assert scene.first_collision(q[~one]) == -1 and scene.first_collision(np.zeros((0, 6))) == -1


def test_compiled_flags_equal_the_broad_phase_of_each_configuration():
    scene = _scene_with_blob_and_hand()
    q = np.ascontiguousarray(densify(np.stack([START, GOAL]), 0.05))
    m = scene._occupied
    grid = (scene.spheres, m.points, m.reach, m.lo, m.block, m.dims, m.starts, scene._boxes, scene.p.padding)
    caps, flags = configurations_broad_phase(q, scene.links, *ARM.chain, *grid, False)
    for n, x in enumerate(q):
        one = ARM.capsules_at(x)[scene.links]
        np.testing.assert_array_equal(caps[n], one)
        np.testing.assert_array_equal(flags[n], broad_phase(one, *grid))
    first = int(np.flatnonzero(flags.any(axis=1))[0])
    _, stopped = configurations_broad_phase(q, scene.links, *ARM.chain, *grid, True)
    assert len(stopped) == first + 1  # with stop: up to the first flagged configuration


def test_batched_motion_checks_give_ompls_own_paths(monkeypatch):
    """The batched motion validator answers as OMPL's discrete one from the same states: the same paths and the
    same number of checked configurations under the deterministic budgets."""
    params = PlannerParams(plan_checks=120, simplify_checks=40)
    results = []
    for ompls in (False, True):
        if ompls:  # OMPL's default (DiscreteMotionValidator), which checks state by state through the callback
            monkeypatch.setattr(planning, "_MotionValidator", lambda info, scene: info.getMotionValidator())
        scene = _scene_with_blob(ARM.tcp_positions(0.5 * (START + GOAL))[0], params=params)
        planning.reseed(1)
        results.append((plan_path(scene, START, GOAL), scene.checks))
    (batched, n_batched), (ompl, n_ompl) = results
    assert batched is not None and len(batched) > 2
    np.testing.assert_array_equal(batched, ompl)
    assert n_batched == n_ompl
