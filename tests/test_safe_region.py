import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cease_model.rig import RigGeometry
from cease_model.safe_region import (
    LATERAL,
    RADIAL,
    SEEN,
    PotentialParams,
    SafeRegionGrid,
    initial_safe_region,
    spawn_potentials,
    t_s,
    t_sc,
    t_se,
    visible_free_depth,
)

RIG = RigGeometry(position=np.array([0.0, 0.45, 0.3]))


@pytest.fixture(scope="module")
def grid() -> SafeRegionGrid:
    return SafeRegionGrid(RIG)


def _unseen(grid):
    return np.full(grid.size, np.nan)


def test_grid_covers_the_sphere_at_5_degrees(grid):
    assert grid.size == 72 * 36
    assert np.allclose(np.linalg.norm(grid.directions, axis=1), 1.0)
    assert (grid.neighbours[grid.neighbour_start] == np.arange(grid.size)).all()  # each cell first in its list
    s = grid.states[1234]
    assert grid.cell_of(s) == 1234


def test_initial_region_is_d_max(grid):
    assert (initial_safe_region(grid, 3.0) == 3.0).all()


def test_unseen_cell_shrinks_by_v_max_t(grid):
    depth = initial_safe_region(grid, 3.0)
    up = t_s(depth, grid, v_max=2.0, t=0.1, seen_depth=_unseen(grid))
    np.testing.assert_allclose(up.depth, 2.8)
    assert (up.reason == RADIAL).all()
    np.testing.assert_allclose(t_sc(np.array([0.1]), 2.0, 0.1), [0.0])  # floored at zero


def test_seen_cell_resets_to_the_depth_seen_free(grid):
    depth = np.full(grid.size, 0.5)
    seen = _unseen(grid)
    seen[100], seen[200] = 3.0, 1.2
    up = t_s(depth, grid, 2.0, 0.1, seen)
    assert up.depth[100] == 3.0 and up.depth[200] == 1.2
    assert up.reason[100] == SEEN and up.reason[200] == SEEN
    assert up.depth[300] == pytest.approx(0.3)


def test_lateral_spread_follows_the_arc_length_rule(grid):
    depth = np.full(grid.size, 3.0)
    k = grid.cell_of(np.array([0.0, 0.0]))  # equator cell, neighbours 5° apart
    depth[k] = 0.5
    nb = grid.cell_of(np.array([np.deg2rad(5.0), 0.0]))
    far = grid.cell_of(np.array([np.deg2rad(30.0), 0.0]))
    # 5° · 0.5 m = 0.0436 m < v t = 0.2 m: the neighbour is pulled down; 30° is beyond the stencil
    up = t_s(depth, grid, 2.0, 0.1, _unseen(grid))
    assert up.depth[nb] == pytest.approx(0.5) and up.reason[nb] == LATERAL and up.source[nb] == k
    assert up.depth[far] == pytest.approx(2.8) and up.reason[far] == RADIAL
    # with a short step (v t = 0.02 m < 0.0436 m) the rule does not admit the shallow neighbour
    up = t_s(depth, grid, 2.0, 0.01, _unseen(grid))
    assert up.depth[nb] == pytest.approx(2.98)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(0.005, 0.2))
def test_t_se_never_deepens_a_cell(seed, t):
    grid = _GRID
    depth = np.random.default_rng(seed).uniform(0.0, 3.0, grid.size)
    value, _ = t_se(depth, grid, 2.0, t)
    assert (value <= depth).all()
    up = t_s(depth, grid, 2.0, t, _unseen(grid))
    assert (up.depth <= np.maximum(depth - 2.0 * t, 0.0) + 1e-12).all()
    assert (up.depth >= 0).all()


_GRID = SafeRegionGrid(RIG)


def test_visible_free_depth(grid):
    s = np.zeros(2)
    free = visible_free_depth(grid, s, np.zeros((0, 7)), 3.0)
    ahead = grid.cell_of(np.array([0.0, 0.0]))
    behind = grid.cell_of(np.array([np.pi - 0.01, 0.0]))
    assert free[ahead] == 3.0 and np.isnan(free[behind])
    in_view = np.isfinite(free).sum()
    assert 72 * 36 * 0.05 < in_view < 72 * 36 * 0.2  # 72° × 58° of the sphere
    # a capsule 1 m ahead blocks the view at 0.9 m
    wall = np.array([[1.0, 0.45, -1.0, 1.0, 0.45, 1.5, 0.1]])
    free = visible_free_depth(grid, s, wall, 3.0)
    assert 0.9 <= free[ahead] < 0.92  # the cell centre is 2.5° off the axis


def test_potentials_spawn_on_shrunk_cells_aimed_at_the_arm(grid):
    caps = np.tile(np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.6, 0.08]), (11, 1, 1))  # a still vertical link
    depth = np.full(grid.size, 3.0)
    seen = np.full(grid.size, 3.0)
    near = grid.cell_of(np.array([-np.pi / 2, 0.0]))  # looking from the rig toward the arm (−y)
    seen[near] = np.nan
    depth[near] = 0.6
    up = t_s(depth, grid, 2.0, 0.1, seen)
    pots, cells = spawn_potentials(grid, up, caps, horizon=1.0, d_max=3.0, params=PotentialParams())
    assert list(cells) == [near]
    assert pots.potential.all() and (pots.u == 0).all()
    np.testing.assert_allclose(pots.x[0], RIG.position + grid.directions[near] * 0.4)
    assert np.isclose(np.linalg.norm(pots.v[0]), 2.0)
    closest = np.array([0.0, 0.0, pots.x[0, 2]])
    assert np.dot(pots.v[0], closest - pots.x[0]) > 0.99 * 2.0 * np.linalg.norm(closest - pots.x[0])


def test_no_potentials_when_everything_is_seen(grid):
    caps = np.tile(np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.6, 0.08]), (11, 1, 1))
    up = t_s(np.full(grid.size, 3.0), grid, 2.0, 0.1, np.full(grid.size, 3.0))
    pots, _ = spawn_potentials(grid, up, caps, 1.0, 3.0, PotentialParams())
    assert len(pots) == 0


def test_potential_count_is_capped(grid):
    caps = np.tile(np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.6, 0.08]), (11, 1, 1))
    up = t_s(np.full(grid.size, 1.0), grid, 2.0, 0.1, _unseen(grid))
    pots, _ = spawn_potentials(grid, up, caps, 1.0, 3.0, PotentialParams(max_count=5, voxel=0.01))
    assert len(pots) == 5


def test_bad_grid_parameters():
    with pytest.raises(ValueError, match="safe_region.resolution"):
        SafeRegionGrid(RIG, resolution=np.deg2rad(7.0))
    with pytest.raises(ValueError, match="safe_region.resolution"):
        SafeRegionGrid(RIG, resolution=-0.1)
    with pytest.raises(ValueError, match="v_max"):
        t_s(np.ones(_GRID.size), _GRID, 0.0, 0.1, np.full(_GRID.size, np.nan))
