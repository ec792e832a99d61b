from dataclasses import replace

import fcl
import numpy as np
import octomap
import pytest

from cease_model.octomap_format import octomap_file
from cease_model.octree import OccupancyMap, OctreeParams, logit

RES = 0.02


def _blob(rng, centre, n=600, spread=0.03):
    return np.asarray(centre) + rng.normal(0.0, spread, (n, 3))


def _scanned_map(seed=0):
    rng = np.random.default_rng(seed)
    m = OccupancyMap()
    for k in range(4):
        origin = np.array([0.02, 0.45 if k % 2 else -0.45, 0.33])
        points = np.concatenate([_blob(rng, [0.6, 0.1, 0.3]), _blob(rng, [0.4, -0.3, 0.5], 300, 0.05)])
        m.insert(origin, points, 0.1 * k)
    return m


def _centre(m, idx):
    return m.lo + (np.asarray(idx) + 0.5) * RES


@pytest.mark.parametrize("seed", [0, 1])
def test_binary_matches_the_octomap_library_byte_for_byte(tmp_path, seed):
    m = _scanned_map(seed)
    data, size = m.octomap_binary()
    ref = octomap.OcTree(RES)
    idx, _ = m.known()
    for centre, value in zip(_centre(m, idx), m.logodds[tuple(idx.T)], strict=True):
        ref.updateNode(centre, float(value), True)
    ref.updateInnerOccupancy()
    path = tmp_path / "ref.bt"
    ref.writeBinary(str(path).encode())
    assert octomap_file(data, RES, size) == path.read_bytes()
    assert size == ref.size()


def test_octomap_reads_back_what_was_written(tmp_path):
    m = _scanned_map()
    data, size = m.octomap_binary()
    path = tmp_path / "map.bt"
    path.write_bytes(octomap_file(data, RES, size))
    back = octomap.OcTree(RES)
    back.readBinary(str(path).encode())
    idx, occ = m.known()
    rng = np.random.default_rng(3)
    for k in rng.choice(len(idx), 300, replace=False):
        node = back.search(_centre(m, idx[k]))
        assert back.isNodeOccupied(node) == occ[k]


def test_fcl_collides_with_the_occupied_cells_only():
    rng = np.random.default_rng(0)
    m = OccupancyMap()
    m.insert(np.array([0.0, 0.45, 0.6]), _blob(rng, [0.6, 0.0, 0.3], 1500, 0.02), 0.0)
    data, _ = m.octomap_binary()
    tree = fcl.CollisionObject(fcl.OcTree(RES, data=np.frombuffer(data, np.int8)))

    def hits(position):
        cap = fcl.CollisionObject(fcl.Capsule(0.02, 0.05), fcl.Transform(np.asarray(position, float)))
        return fcl.collide(cap, tree, fcl.CollisionRequest(), fcl.CollisionResult()) > 0

    assert hits([0.6, 0.0, 0.3])
    assert not hits([0.6, 0.0, 0.6])  # on the rays from the camera: seen free
    assert not hits([0.0, -0.5, 0.3])  # never seen: unknown, not occupied


def test_rays_clear_space_and_end_cells_are_hit():
    m = OccupancyMap()
    origin = np.array([0.011, 0.013, 0.31])
    m.insert(origin, np.array([[0.811, 0.013, 0.31]]), 0.0)
    idx, occ = m.known()
    assert occ.sum() == 1
    np.testing.assert_allclose(_centre(m, idx[occ][0]), [0.81, 0.01, 0.31], atol=RES / 2 + 1e-9)
    free = _centre(m, idx[~occ])
    assert len(free) == 40  # every cell from the camera's to the one before the hit
    np.testing.assert_allclose(free[:, 1:], np.broadcast_to([0.01, 0.31], (40, 2)), atol=RES / 2 + 1e-9)
    assert m.logodds[tuple(idx[occ][0])] == pytest.approx(logit(0.7))


def test_a_cell_hit_in_a_scan_is_not_cleared_by_it_and_misses_accumulate():
    m = OccupancyMap()
    origin = np.array([0.011, 0.013, 0.31])
    near, far = np.array([0.411, 0.013, 0.31]), np.array([0.811, 0.013, 0.31])
    m.insert(origin, np.stack([near, far]), 0.0)  # the far ray passes through the near hit
    i_near = tuple(np.floor((near - m.lo) / RES).astype(int))
    assert m.logodds[i_near] > 0
    for k in range(6):
        m.insert(origin, far[None], 0.1 * (k + 1))  # seen through again and again: free
    assert m.logodds[i_near] == pytest.approx(max(logit(0.7) + 6 * logit(0.4), logit(0.1192)))


def test_points_beyond_max_range_only_clear_space():
    m = OccupancyMap(OctreeParams(max_range=0.5))
    m.insert(np.array([0.011, 0.013, 0.31]), np.array([[1.011, 0.013, 0.31]]), 0.0)
    idx, occ = m.known()
    assert not occ.any()
    assert _centre(m, idx)[:, 0].max() <= 0.011 + 0.5 + RES


def test_cells_not_seen_for_decay_s_become_unknown():
    m = OccupancyMap(OctreeParams(decay_s=1.0))
    rng = np.random.default_rng(0)
    m.insert(np.array([0.0, 0.45, 0.6]), _blob(rng, [0.6, 0.0, 0.3]), 0.0)
    assert len(m.occupied_centres()) > 0
    m.insert(np.array([0.0, 0.45, 0.6]), np.array([[-0.5, 1.0, 0.6]]), 1.5)  # another direction
    assert len(m.occupied_centres()) == 1


def test_bad_scans_are_refused_with_the_field():
    m = OccupancyMap()
    with pytest.raises(ValueError, match="origin"):
        m.insert(np.array([np.nan, 0, 0]), np.zeros((1, 3)), 0.0)
    with pytest.raises(ValueError, match="points"):
        m.insert(np.zeros(3), np.array([[0.1, np.inf, 0.0]]), 0.0)
    with pytest.raises(ValueError, match="octomap_resolution"):
        OccupancyMap(OctreeParams(octomap_resolution=0.0))


@pytest.mark.parametrize(("threshold", "prob_miss"), [(0.5, 0.4), (0.35, 0.4), (0.6, 0.55)])
def test_the_occupied_cells_are_the_grids_through_hits_misses_and_forgetting(threshold, prob_miss):
    """Kept from the cells hit (octomap's defaults) or, where misses alone may reach the threshold (one miss does,
    or misses raise a cell), read off the grid: either way the cells a full pass over the grid finds, in its order."""
    params = OctreeParams(occupancy_threshold=threshold, prob_miss=prob_miss)
    m = OccupancyMap(replace(params, lower=(-0.5, -0.5, -0.2), upper=(0.5, 0.5, 0.6)))
    rng = np.random.default_rng(5)
    for k in range(12):
        blob = rng.uniform([-0.3, -0.1, 0.0], [0.3, 0.4, 0.4], (200, 3)) if k < 8 else np.zeros((0, 3))
        m.insert(np.array([0.0, -0.4, 0.5]), blob, 0.5 * k)
        idx, occ = m.known()
        centres, codes = m.occupied_cells()
        np.testing.assert_array_equal(centres, m.lo + (idx[occ] + 0.5) * 0.02)
        assert len(codes) == len(centres)
    assert (m._occupied is None) == (threshold < 0.5 or prob_miss > 0.5)
