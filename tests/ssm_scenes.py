"""The arm driver's SSM scene for tests: the JAKA Zu 7 sweeping 2 s from ``START`` to ``GOAL`` under tracked parts
(an SCE message every 33 ms) and a depth camera's cloud (every 100 ms)."""

import numpy as np
from arm_helpers import sim_driver

from cease_model.arm import load_jaka_zu7
from cease_model.trajectory import JointLimits, SampledTrajectory, min_jerk_segment
from cease_runtime.bus import Node, QoS
from cease_runtime.lockstep import LockstepTransport
from services.arm_driver.service import ArmDriver, ArmDriverParams

ARM = load_jaka_zu7()
LIMITS = JointLimits(np.full(6, 1.57), np.full(6, 4.0))
START = np.array([-0.8, 1.3, -1.6, 0.3, -1.57, 0.0])
GOAL = np.array([0.8, 1.3, -1.6, 0.3, -1.57, 0.0])
BLOB = np.stack(np.meshgrid([-0.02, 0, 0.02], [-0.02, 0, 0.02], [0, 0.02]), axis=-1).reshape(-1, 3)  # 2 cm voxels
ABOVE = ARM.tcp_positions(0.5 * (START + GOAL))[0] + [0.0, 0.0, 0.9]  # 0.75–0.81 m above the nearest link


def sces_message(x: np.ndarray, v: np.ndarray | None = None, sigma: float = 0.01, ids: list[int] | None = None) -> dict:
    """An SCE message of parts at ``x`` ``(N, 3)`` moving at ``v`` (still), position deviation ``sigma`` (m), speed
    deviation 1 cm/s, radius 5 cm; ``ids`` (all 0)."""
    n = len(x)
    ids = [0] * n if ids is None else ids
    assert len(ids) == n, f"{len(ids)} ids for {n} parts"
    cov = np.tile(1e-4 * np.eye(3), (n, 4, 1, 1))
    cov[:, 0] = sigma**2 * np.eye(3)
    body = {"ids": np.array(ids, np.int32), **{k: np.zeros((n, 3)) for k in "ow"}, "x": np.asarray(x)}
    body |= {"v": np.zeros((n, 3)) if v is None else np.asarray(v), "cov": cov, "u": np.ones(n)}
    return body | {"radius": np.full(n, 0.05), "cpe": np.zeros(n), "cpe_total": 0.0, "frame_stamp_ns": 0}


def following(params: ArmDriverParams, traj: SampledTrajectory) -> tuple[LockstepTransport, ArmDriver, Node]:
    """A simulated arm's driver at ``START`` handed ``traj`` by the planner at 0.2 s: the bus, the driver and the
    tracker's node (to publish SCEs from)."""
    bus = LockstepTransport()
    driver = sim_driver(Node(bus, "t", "arm_driver", "main"), ARM, START, LIMITS, params)
    tracker, planner = Node(bus, "t", "tracker", "main"), Node(bus, "t", "arm_planner", "main")
    body = {"id": 1, "kind": "original", "segment": 0, "t0_ns": 200_000_000, "dt": traj.dt, "q": traj.q}
    bus.at(200_000_000, lambda: planner.publish("trajectory", "cease/arm_trajectory/v1", body, QoS.COMMAND))
    return bus, driver, tracker


def sweep(params: ArmDriverParams, sces: dict, cloud: np.ndarray | None = None) -> tuple[ArmDriver, list, list]:
    """The sweep with ``sces`` and, if given, the points ``cloud`` seen by rig ``left``: the driver, its speed
    scale every 50 ms and the ``arm_status`` bodies it published."""
    bus, driver, tracker = following(params, min_jerk_segment(START, GOAL, 2.0, LIMITS, 0.2))
    bus.every(0.033, lambda: tracker.publish("sces", "cease/sces/v1", sces))
    if cloud is not None:
        camera = Node(bus, "t", "perception", "left")
        seen = {"rig": "left", "points": cloud.astype(np.float32)}
        seen |= {"camera_position": np.array([0.0, 0.5, 0.3]), "frame_stamp_ns": 0}
        bus.every(0.1, lambda: camera.publish("obstacle_cloud", "cease/obstacle_cloud/v1", seen))
    scales: list[float] = []
    bus.every(0.05, lambda: scales.append(driver.k))
    statuses: list[dict] = []
    listener = Node(bus, "t", "operator", "main")
    listener.subscribe(
        "arm_driver", "main", "arm_status", "cease/arm_status/v1", lambda m: statuses.append(m.body), QoS.COMMAND
    )
    bus.run_until(2.2)
    return driver, scales, statuses
