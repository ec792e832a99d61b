"""``cease bench planner``: octree updates from rendered frames of the avoidance scenes, and replanning around the
hand from points along the arm's original path (the same calls the planner service makes)."""

from __future__ import annotations

import time

import numpy as np

from cease_model.collision_map import CollisionMap
from cease_model.depth_processing import back_project, self_filter_mask, voxel_downsample
from cease_model.octree import OccupancyMap
from cease_model.planning import CollisionScene, drop_known_points, path_motion
from cease_model.raycast import render_depth
from cease_model.trajectory import densify, load_toppra
from services.arm_planner.service import ArmPlannerParams

from .avoidance import POSITIONS, avoidance_scenario
from .cell import Cell
from .scenario import load_scenario


def planner_bench(trials: int, frames: int, seed: int) -> dict:
    """Per avoidance scene (positions × ``trials`` jittered hands): ``frames`` frames per rig with the cameras on
    the hand integrated into a fresh map (timed per frame), then a replan from each of four points of the original
    path before the hand (timed: RRTConnect, simplification, TOPP-RA and the check of the result)."""
    base = load_scenario("avoidance")
    cell = Cell(base)
    arm, limits = cell.arm, cell.description.arm.limits  # the planner service's joint limits
    defaults = ArmPlannerParams(base.arm.waypoints, base.arm.times, False, limits, base.boxes)
    w0, goal = base.arm.waypoints[0], base.arm.waypoints[-1]
    cloud_ms, insert_ms, export_ms, plan_ms, points = [], [], [], [], []
    failures = blocked = 0
    load_toppra()  # as the planner service does when it starts
    for position, fraction in POSITIONS.items():
        for trial in range(trials):
            scenario, hand = avoidance_scenario(
                base, arm, position, np.random.default_rng([seed, ord(position), trial]), 0.03
            )
            people, _ = scenario.shapes(0.0)
            arm_caps = arm.capsule_segments(w0)[0]
            caps = np.concatenate([people, arm_caps])
            omap = OccupancyMap(defaults.octree)
            for k in range(frames):
                for rig in scenario.rigs:
                    g = rig.geometry
                    rot, centre = g.camera_pose(g.aim(hand))
                    depth, _ = render_depth(scenario.camera, rot, centre, caps, np.ones(len(caps)), base.boxes)
                    noisy = depth + (depth > 0) * np.random.default_rng([seed, k]).normal(0, 0.003, depth.shape)
                    t0 = time.perf_counter()  # perception's share: self-filter, back-projection, downsampling
                    valid = (noisy > 0) & ~self_filter_mask(scenario.camera, noisy, rot, centre, arm_caps)
                    cloud = voxel_downsample(back_project(scenario.camera, noisy, rot, centre, valid), 0.02)
                    t1 = time.perf_counter()  # the planner's: known points dropped, rays cast into the map
                    cloud = drop_known_points(cloud, base.boxes, defaults.box_padding, arm_caps, defaults.self_padding)
                    omap.insert(centre, cloud, 0.1 * k)
                    insert_ms.append((time.perf_counter() - t1) * 1e3)
                    cloud_ms.append((t1 - t0) * 1e3)
                    points.append(len(cloud))
            t0 = time.perf_counter()
            scene = CollisionScene(arm, defaults.planner)
            scene.set_map(CollisionMap.of(omap))
            scene.set_boxes(base.boxes)
            export_ms.append((time.perf_counter() - t0) * 1e3)
            blocked += scene.first_collision(densify(np.stack([w0, goal]), 0.02)) >= 0
            for f in np.linspace(0.0, max(fraction - 0.15, 0.0), 4):
                start = w0 + f * (goal - w0)
                if scene.collides_one(start):
                    continue
                t0 = time.perf_counter()
                motion = path_motion(scene, start, goal, limits, 0.0)
                plan_ms.append((time.perf_counter() - t0) * 1e3)
                failures += motion is None

    def stats(values: list[float]) -> dict:
        a = np.array(values)
        p50, p95, top = (round(float(x), 2) for x in (np.median(a), np.percentile(a, 95), a.max()))
        return {"p50": p50, "p95": p95, "max": top, "n": len(a)}

    return {
        "replan_ms": stats(plan_ms),
        "replan_failures": failures,
        "straight_path_blocked": f"{blocked}/{len(POSITIONS) * trials}",
        "octree_update_ms": stats(insert_ms),
        "cloud_ms": stats(cloud_ms),
        "cloud_points": int(np.median(points)),
        "map_export_ms": stats(export_ms),
    }
