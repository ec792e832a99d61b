"""What makes the simulator fast must not change what it computes: the grid cache, the compiled checkers of every
message schema, the ray caster's box rectangles and the early exits of ``T_se``."""

import argparse
import json

import numpy as np
import pytest

from cease_model.camera import PinholeCamera
from cease_model.raycast import render_depth
from cease_model.rig import RigGeometry
from cease_model.safe_region import SafeRegionGrid, _t_se_kernel, neighbourhoods
from cease_runtime import grid_cache
from cease_runtime.schemas import SchemaError, default_registry

RIG = RigGeometry(position=np.array([0.0, 0.45, 0.3]), yaw=-np.pi / 2)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    from cease_model import safe_region

    monkeypatch.setenv("CEASE_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(grid_cache, "_memory", {})
    monkeypatch.setattr(safe_region, "_builder", [safe_region.neighbourhoods])  # grids built here: not cached
    return tmp_path


def test_a_cache_hit_gives_the_same_arrays_and_a_changed_input_misses(cache):
    dirs = SafeRegionGrid(RIG, resolution=np.deg2rad(10.0)).directions
    direct = neighbourhoods(dirs, np.deg2rad(20.0))
    first = grid_cache.neighbourhoods(dirs, np.deg2rad(20.0))
    assert len(list(cache.glob("*.npz"))) == 1
    grid_cache._memory.clear()  # a new process: from the file
    again = grid_cache.neighbourhoods(dirs, np.deg2rad(20.0))
    for a, b, c in zip(direct, first, again, strict=True):
        assert a.dtype == c.dtype and np.array_equal(a, b) and np.array_equal(a, c)
    grid_cache.neighbourhoods(dirs, np.deg2rad(15.0))  # another angle
    grid_cache.neighbourhoods(dirs[::-1].copy(), np.deg2rad(20.0))  # other directions
    assert len(list(cache.glob("*.npz"))) == 3


def test_a_damaged_cache_file_is_computed_again(cache):
    dirs = SafeRegionGrid(RIG, resolution=np.deg2rad(15.0)).directions
    grid_cache.neighbourhoods(dirs, 0.3)
    (path,) = cache.glob("*.npz")
    path.write_bytes(b"not a zip")
    grid_cache._memory.clear()
    got = grid_cache.neighbourhoods(dirs, 0.3)
    for a, b in zip(neighbourhoods(dirs, 0.3), got, strict=True):
        assert np.array_equal(a, b)


def test_grids_built_through_the_installed_cache_are_the_same(cache):
    plain = SafeRegionGrid(RIG)
    grid_cache.install()
    grid_cache._memory.clear()
    cached = SafeRegionGrid(RIG)
    for name in ("neighbours", "neighbour_angle", "neighbour_start"):
        assert np.array_equal(getattr(plain, name), getattr(cached, name))
    assert len(list(cache.glob("*.npz"))) == 1


def test_every_message_schema_has_a_compiled_checker():
    reg = default_registry()
    assert set(reg.schemas) - set(reg.compiled) == {"cease/deploy/v1", "cease/scenario/v1"}


def _arr(a):
    a = np.ascontiguousarray(a)
    return {"dtype": a.dtype.str, "shape": list(a.shape), "data": a.tobytes()}


def _observations(**change):
    body = {
        "rig": "left",
        "ids": _arr(np.array([1, 2], np.int32)),
        "positions": _arr(np.zeros((2, 3))),
        "covariances": _arr(np.tile(np.eye(3), (2, 1, 1))),
        "pixels": _arr(np.array([30, 40], np.int32)),
        "camera_position": _arr(np.zeros(3)),
        "camera_quaternion": _arr(np.array([0, 0, 0, 1.0])),
        "frame_stamp_ns": 5,
        "directions": _arr(np.zeros((2, 3))),
        "direction_var": _arr(np.zeros(2)),
    }
    return body | change


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"direction_var": _arr(np.array([np.nan, 0.0]))}, "direction_var"),
        ({"directions": _arr(np.zeros((2, 4)))}, "directions"),
        ({"rig": "Left"}, "rig"),
        ({"positions": _arr(np.zeros((2, 3), np.int64))}, "positions"),
    ],
)
def test_observations_are_checked_alike_by_both_checkers(change, field):
    reg = default_registry()
    good = _observations()
    fast, generic = reg.check("cease/observations/v1", good), reg.check_generic("cease/observations/v1", good)
    assert fast.keys() == generic.keys() and all(np.array_equal(fast[k], generic[k]) for k in fast)
    for check in (reg.check, reg.check_generic):
        with pytest.raises(SchemaError) as err:
            check("cease/observations/v1", _observations(**change))
        assert err.value.field == field


def _brute_box(cam, rot, origin, box):
    """Slab test on every pixel, in numpy (the renderer's arithmetic)."""
    d = cam.unit_rays @ rot.T
    tmin, tmax = np.zeros(d.shape[:2]), np.full(d.shape[:2], np.inf)
    miss = np.zeros(d.shape[:2], bool)
    for k in range(3):
        flat = np.abs(d[..., k]) < 1e-12
        miss |= flat & ((origin[k] < box[k]) | (origin[k] > box[3 + k]))
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = (box[k] - origin[k]) / d[..., k], (box[3 + k] - origin[k]) / d[..., k]
        lo, hi = np.minimum(t1, t2), np.maximum(t1, t2)
        tmin = np.where(flat, tmin, np.maximum(tmin, lo))
        tmax = np.where(flat, tmax, np.minimum(tmax, hi))
    t = np.where(miss | (tmin > tmax), np.inf, tmin)
    z = t * cam.axial
    return np.where(z > 10.0, 0.0, z).astype(np.float32), z <= 10.0  # depth, hit (depth 0 inside the box)


@pytest.mark.parametrize("seed", range(12))
def test_boxes_render_as_on_every_pixel(seed):
    """Only the pixels of a box's image's rows are tested: the same image as testing them all, for boxes in front of
    the camera, partly behind it, around it and a hair's breadth beside it."""
    rng = np.random.default_rng(seed)
    cam = PinholeCamera(width=64, height=48)
    rot, origin = RIG.camera_pose(rng.uniform([-1.0, -0.4], [1.0, 0.6]))
    centre = origin + rot[:, 0] * rng.uniform(0.2, 2.0) + rng.normal(0, 0.3, 3)
    half = rng.uniform(0.05, 1.5 if seed % 2 else 0.3, 3)
    if seed >= 8:  # the camera 0.5 or 2 mm beyond the box's face below it
        centre[2] = origin[2] - (0.0005 if seed % 2 else 0.002) - half[2]
        centre[:2] = origin[:2]
    box = np.concatenate([centre - half, centre + half])
    depth, labels = render_depth(cam, rot, origin, np.zeros((0, 7)), [], box[None], [7])
    expected, hit = _brute_box(cam, rot, origin, box)
    assert np.array_equal(depth, expected)
    assert np.array_equal(labels, np.where(hit, 7, 0))


def _t_se_reference(depth, grid, vt):
    value, source = depth.copy(), np.arange(grid.size)
    for k in range(grid.size):
        end = grid.neighbour_start[k + 1] if k + 1 < grid.size else len(grid.neighbours)
        for i in range(grid.neighbour_start[k] + 1, end):
            j = grid.neighbours[i]
            if grid.neighbour_angle[i] * depth[j] < vt and depth[j] < value[k]:
                value[k], source[k] = depth[j], j
    return value, source


@pytest.mark.parametrize("kind", ["uniform", "mostly_zero", "rounded", "few_shallow"])
def test_t_se_early_exits_change_nothing(kind):
    grid = SafeRegionGrid(RIG, resolution=np.deg2rad(10.0), max_neighbour_angle=np.deg2rad(40.0))
    rng = np.random.default_rng(len(kind))
    depth = rng.uniform(0.0, 3.0, grid.size)
    if kind == "mostly_zero":
        depth[rng.random(grid.size) < 0.7] = 0.0
    elif kind == "rounded":
        depth = np.round(depth, 1)  # ties: the first of equal depths in angle order wins
    elif kind == "few_shallow":
        depth = np.full(grid.size, 3.0)
        depth[rng.integers(0, grid.size, 10)] = rng.uniform(0.0, 0.3, 10)
    for vt in (2.0 / 30, 0.3):
        value, source = np.empty(grid.size), np.empty(grid.size, np.int64)
        _t_se_kernel(depth, grid.neighbours, grid.neighbour_angle, grid.neighbour_start, vt, value, source)
        ref_value, ref_source = _t_se_reference(depth, grid, vt)
        assert np.array_equal(value, ref_value) and np.array_equal(source, ref_source)


def test_bench_sim_reports_the_loop_and_every_service(capsys):
    from cease_cli import sim_bench

    parser = argparse.ArgumentParser()
    sim_bench.register(parser.add_subparsers())
    args = parser.parse_args(["sim", "--duration", "0.3", "--no-startup", "--json"])
    assert args.run(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["loop"]["realtime_factor"] > 0
    assert {"perception/left", "tracker/main", "sim_world/main"} <= set(out["loop"]["ms_per_sim_s"])


def test_the_collision_map_is_the_occupied_binary_and_centres():
    from cease_model.collision_map import CollisionMap
    from cease_model.octree import OccupancyMap, OctreeParams

    m = OccupancyMap(OctreeParams(lower=(-0.5, -0.5, -0.2), upper=(0.5, 0.5, 0.6)))
    rng = np.random.default_rng(3)
    for k in range(4):
        m.insert(np.array([0.0, -0.4, 0.5]), rng.uniform([-0.3, -0.1, 0.0], [0.3, 0.4, 0.4], (300, 3)), 0.1 * k)
    centres, codes = m.occupied_cells()
    assert CollisionMap(0.02, centres, codes).binary() == m.octomap_binary(free=False)[0] and len(codes) > 0
    assert np.array_equal(centres, m.occupied_centres())
