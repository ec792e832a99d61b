"""The arm planner and driver as services on the lockstep bus, with a stand-in perception publishing clouds."""

from dataclasses import dataclass, field

import numpy as np
import pytest
from arm_helpers import sim_driver

from cease_model.arm import load_jaka_zu7
from cease_model.collision_map import CollisionMap
from cease_model.octree import OccupancyMap
from cease_model.planning import CollisionScene, PlannerParams
from cease_model.trajectory import JointLimits
from cease_runtime.bus import Message, Node, QoS
from cease_runtime.lockstep import LockstepTransport
from services.arm_planner.service import ArmPlanner, ArmPlannerParams

ARM = load_jaka_zu7()
LIMITS = JointLimits(np.full(6, 1.57), np.full(6, 4.0))
START = np.array([-0.8, 1.3, -1.6, 0.3, -1.57, 0.0])
GOAL = np.array([0.8, 1.3, -1.6, 0.3, -1.57, 0.0])
CAMERA = np.array([0.0, 0.45, 0.9])


@dataclass
class Log:
    q: list = field(default_factory=list)
    kinds: list = field(default_factory=list)
    status: list = field(default_factory=list)

    def attach(self, node: Node) -> None:
        node.subscribe("arm_driver", "main", "joint_state", "cease/joint_state/v1", self.on_q, QoS.COMMAND)
        node.subscribe("arm_planner", "main", "trajectory", "cease/arm_trajectory/v1", self.on_traj, QoS.COMMAND)
        node.subscribe("arm_driver", "main", "arm_status", "cease/arm_status/v1", self.on_status, QoS.COMMAND)

    def on_q(self, msg: Message) -> None:
        self.q.append((msg.stamp_ns * 1e-9, msg.body["q"], msg.body["qd"]))

    def on_traj(self, msg: Message) -> None:
        if not self.kinds or self.kinds[-1][0] != msg.body["id"]:
            self.kinds.append((msg.body["id"], msg.body["kind"]))

    def on_status(self, msg: Message) -> None:
        self.status.append((msg.stamp_ns * 1e-9, msg.body))


def _blob(centre, seed=0):
    return np.asarray(centre) + np.random.default_rng(seed).normal(0, 0.03, (1500, 3))


def _run(obstacle: np.ndarray | None, until: float, stop_at: float | None = None):
    bus = LockstepTransport()
    params = ArmPlannerParams(np.stack([START, START, GOAL]), np.array([0.0, 0.5, 2.5]), False, LIMITS)
    driver = sim_driver(Node(bus, "t", "arm_driver", "main"), ARM, START, LIMITS)
    planner = ArmPlanner(Node(bus, "t", "arm_planner", "main"), params, ARM)
    camera = Node(bus, "t", "perception", "left")
    safety = Node(bus, "t", "safety", "main")
    log = Log()
    log.attach(Node(bus, "t", "test", "log"))
    if obstacle is not None:

        def publish_cloud() -> None:
            body = {"rig": "left", "points": obstacle.astype(np.float32), "camera_position": CAMERA}
            camera.publish("obstacle_cloud", "cease/obstacle_cloud/v1", {**body, "frame_stamp_ns": camera.now_ns()})

        bus.every(0.1, publish_cloud)
    if stop_at is not None:
        bus.at(
            int(stop_at * 1e9),
            lambda: safety.publish(
                "protective_stop", "cease/protective_stop/v1", {"state": "stop", "reason": "test"}, QoS.COMMAND
            ),
        )
    bus.run_until(until)
    return log, planner, driver


def _check_with_cpe_high(planner: ArmPlanner, mode: str) -> bool:
    """One planner check with the driver's status saying ``mode`` on our trajectory and the tracker's CPE of the plan
    above the threshold; whether it published a new trajectory."""
    planner.driver = {"trajectory_id": planner.body["id"], "mode": mode, "refused_id": 0, "stopped_by": ""}
    planner.cpe, planner.last_cpe_replan = 1.0, -np.inf
    before = planner.body["id"]
    planner._check()
    return planner.body["id"] != before


def _touches(obstacle, qs):
    m = OccupancyMap()
    m.insert(CAMERA, obstacle, 0.0)
    scene = CollisionScene(ARM, PlannerParams(padding=0.0))
    scene.set_map(CollisionMap.of(m))
    return scene.first_collision(np.array(qs)) >= 0


def test_the_arm_follows_its_original_without_obstacles():
    log, planner, _ = _run(None, 3.5)
    assert [k for _, k in log.kinds] == ["original", "original"]  # the dwell, then the sweep
    np.testing.assert_allclose(log.q[-1][1], GOAL, atol=1e-6)
    times = np.array([t for t, _, _ in log.q])
    assert np.median(np.diff(times)) == pytest.approx(0.01)  # 100 Hz
    assert planner.done


def test_a_trajectory_through_an_obstacle_is_replanned_around_it():
    obstacle = _blob(ARM.tcp_positions(0.5 * (START + GOAL))[0])
    log, planner, _ = _run(obstacle, 6.0)
    assert "replan" in [k for _, k in log.kinds]
    qs = [q for _, q, _ in log.q]
    assert not _touches(obstacle, qs)
    np.testing.assert_allclose(qs[-1], GOAL, atol=0.02)
    qd = np.array([v for _, _, v in log.q])
    assert np.abs(qd).max() <= LIMITS.velocity[0] * 1.01  # no jump between trajectories
    assert planner.plan_ms and planner.counts["replans"] >= 1


def test_no_path_stops_the_arm_before_the_obstacle():
    obstacle = _blob(ARM.tcp_positions(GOAL)[0])  # the goal itself is blocked
    log, planner, _ = _run(obstacle, 5.0)
    assert "stop" in [k for _, k in log.kinds]
    assert planner.counts["no_path"] >= 1
    assert not _touches(obstacle, [q for _, q, _ in log.q])
    assert np.abs(log.q[-1][2]).max() < 1e-6  # at rest
    assert np.abs(log.q[-1][1] - GOAL).max() > 0.1


def test_a_protective_stop_brakes_within_the_limits_and_holds():
    log, _, driver = _run(None, 3.0, stop_at=1.2)
    assert driver.mode == "holding" and driver.stopped_by == {"safety/main": "test"}
    moving = [(t, q, v) for t, q, v in log.q if t >= 1.2]
    qd = np.array([v for _, _, v in moving])
    acc = np.abs(np.diff(qd, axis=0)).max() / 0.01
    assert acc <= LIMITS.acceleration[0] * 1.05
    still = [v for t, _, v in moving if t > 1.2 + 1.5 / (0.25 * LIMITS.acceleration[0])]  # the longest brake
    assert np.abs(still).max() < 1e-9
    modes = [s["mode"] for _, s in log.status]
    assert "braking" in modes and modes[-1] == "holding"


def test_the_driver_refuses_a_trajectory_that_starts_elsewhere():
    bus = LockstepTransport()
    driver = sim_driver(Node(bus, "t", "arm_driver", "main"), ARM, START, LIMITS)
    planner = Node(bus, "t", "arm_planner", "main")
    body = {"id": 1, "kind": "replan", "segment": 0, "t0_ns": 0, "dt": 0.01, "q": np.tile(GOAL, (10, 1))}
    bus.at(int(0.1e9), lambda: planner.publish("trajectory", "cease/arm_trajectory/v1", body, QoS.COMMAND))
    bus.run_until(0.5)
    assert driver.trajectory_id == 0 and driver.node.status.rejected["handler"] == 1
    np.testing.assert_allclose(driver.q, START)


def test_in_line_planning_repeats_exactly_whatever_planned_before():
    """The lockstep planner plans with budgets in termination checks from OMPL's sequence restarted at its seed: a
    run is the same alone or after others (as a scene is alone or in a campaign)."""
    obstacle = _blob(ARM.tcp_positions(0.5 * (START + GOAL))[0])
    alone, planner, _ = _run(obstacle, 3.0)
    assert planner.counts["replans"] >= 1
    _run(_blob(ARM.tcp_positions(0.3 * START + 0.7 * GOAL)[0], seed=1), 3.0)  # other plans draw from OMPL meanwhile
    again, _, _ = _run(obstacle, 3.0)
    np.testing.assert_array_equal(np.array([q for _, q, _ in again.q]), np.array([q for _, q, _ in alone.q]))


def test_the_driver_joins_a_trajectory_that_starts_a_little_off_the_arm_without_a_jump():
    """Within ``start_tolerance`` the arm eases onto the trajectory (half the limits) instead of stepping there in
    one control period — the teleport that counted as 10 ms of moving contact in campaign scenes."""
    bus = LockstepTransport()
    driver = sim_driver(Node(bus, "t", "arm_driver", "main"), ARM, START, LIMITS)
    planner = Node(bus, "t", "arm_planner", "main")
    off = START + np.array([0.03, 0.0, -0.02, 0.0, 0.0, 0.0])
    body = {"id": 1, "kind": "replan", "segment": 0, "t0_ns": int(0.1e9), "dt": 0.01, "q": np.tile(off, (10, 1))}
    bus.at(int(0.1e9), lambda: planner.publish("trajectory", "cease/arm_trajectory/v1", body, QoS.COMMAND))
    qs = []
    driver.node.subscribe("arm_driver", "main", "joint_state", "cease/joint_state/v1", lambda m: qs.append(m.body))
    bus.run_until(1.0)
    assert driver.trajectory_id == 1
    qd = np.array([m["qd"] for m in qs])
    assert np.abs(qd).max() <= 0.5 * LIMITS.velocity[0] * 1.01
    np.testing.assert_allclose(driver.q, off, atol=1e-9)


def test_clouds_before_the_first_joint_state_are_not_mapped_and_the_arm_is_filtered_after():
    """A (restarted) planner that does not know where the arm is yet cannot tell the arm's own points from an
    obstacle: it skips the cloud; once it knows, the arm's points are dropped and an obstacle's kept."""
    from cease_model.octree import OctreeParams
    from services.arm_planner.obstacles import Obstacles

    caps = ARM.capsule_segments(START[None])[0]
    on_arm = 0.5 * (caps[:, :3] + caps[:, 3:6])  # the middle of every link's axis
    obstacles = Obstacles(ARM, PlannerParams(), OctreeParams(), np.zeros((0, 6)), (0.02, 0.03))
    cloud = {"points": on_arm.astype(np.float32), "camera_position": CAMERA}
    obstacles.insert_cloud(cloud, None, 0.0)
    assert obstacles.skipped == 1 and len(obstacles.map.occupied_centres()) == 0
    obstacles.insert_cloud(cloud, START, 0.1)
    assert len(obstacles.map.occupied_centres()) == 0
    obstacles.insert_cloud({**cloud, "points": np.array([[0.6, -0.6, 0.5]], np.float32)}, START, 0.2)
    assert len(obstacles.map.occupied_centres()) == 1


def test_a_planner_whose_ids_fall_behind_what_the_driver_follows_takes_up_from_there():
    """A restarted planner starts its ids afresh: one newer than those it sent went to the driver before (here a
    hold with id 10⁹ from the planner's key). The driver answers the older ones as refused, and the planner's next
    ids go past what the driver follows: the arm still reaches its goal."""
    bus = LockstepTransport()
    params = ArmPlannerParams(np.stack([START, START, GOAL]), np.array([0.0, 0.5, 2.5]), False, LIMITS)
    driver = sim_driver(Node(bus, "t", "arm_driver", "main"), ARM, START, LIMITS)
    ArmPlanner(Node(bus, "t", "arm_planner", "main"), params, ARM)
    before = Node(bus, "t", "arm_planner", "main")
    body = {"id": 10**9, "kind": "replan", "segment": 0, "t0_ns": int(0.2e9), "dt": 0.01, "q": START[None]}
    bus.at(int(0.2e9), lambda: before.publish("trajectory", "cease/arm_trajectory/v1", body, QoS.COMMAND))
    bus.run_until(4.0)
    assert driver.trajectory_id > 10**9
    np.testing.assert_allclose(driver.q, GOAL, atol=0.02)


def test_an_arm_at_rest_off_the_trajectory_on_the_drivers_brake_is_planned_from_where_it_is():
    """Scene 1674 (training): a protective stop's brake frozen part way by SSM's zero scale, the stop released — the
    driver's status says braking, its trajectory still ours, the arm at rest 0.08 rad off it. A replan then braked
    along our trajectory from where the arm is not, and the driver refused it; now it plans from the arm."""
    _, planner, _ = _run(None, 1.5)  # on the sweep, its trajectory ours
    now = planner.now()
    off = planner.trajectory(now)[0] + np.array([0.08, 0, 0, 0, 0, 0])
    planner.q, planner.qd = off, np.zeros(6)
    planner.published_at = now - 1.0
    for mode, holding in (("follow", False), ("braking", True), ("holding", True)):
        planner.driver = {"trajectory_id": planner.body["id"], "mode": mode, "refused_id": 0}
        assert planner.driver_holding(now) == holding, mode


def test_an_arm_at_rest_on_a_trajectory_the_driver_no_longer_follows_is_planned_from_rest():
    """Evaluation scene 14549 (the static install): the driver's brake for a protective stop ended on our trajectory
    where ours moves at 1.1 rad/s, the stop released, the driver holding. The planner, taking the arm for one on its
    trajectory, found it blocked and braked along it — from its speed there, 0.29 rad/s (× the speed scale) off the
    arm at rest — and the driver refused that. Now it plans from the arm, at rest."""
    _, planner, _ = _run(None, 1.5)  # on the sweep
    now = planner.now()
    assert np.abs(planner.trajectory.velocity(now)).max() > 0.5  # ours moves here
    planner.q, planner.qd, planner.published_at = planner.trajectory(now)[0], np.zeros(6), now - 1.0
    planner.retry_at = -np.inf
    assert _check_with_cpe_high(planner, "holding")
    np.testing.assert_allclose(planner.trajectory(now)[0], planner.q, atol=1e-9)
    assert np.abs(planner.trajectory.velocity(now)).max() < 0.05  # from rest: its first 10 ms step (was ours' > 0.5)


def test_a_path_that_cannot_be_timed_is_no_path_the_arm_stops_before_the_obstacle(monkeypatch):
    """Before, TOPP-RA's failure escaped the planner's check (counted as a rejected timer message): nothing was
    published and the arm went on along its blocked trajectory. Now it is no path: the brake, retried."""
    import cease_model.planning as planning

    def untimable(*args, **kwargs):
        raise ValueError("path: TOPP-RA found no time parameterisation within the limits")

    monkeypatch.setattr(planning, "time_parameterize", untimable)
    obstacle = _blob(ARM.tcp_positions(0.5 * (START + GOAL))[0])
    log, planner, _ = _run(obstacle, 5.0)
    assert planner.counts["no_path"] >= 1 and "stop" in [k for _, k in log.kinds]
    assert planner.node.status.rejected.get("handler", 0) == 0
    assert not _touches(obstacle, [q for _, q, _ in log.q])
    assert np.abs(log.q[-1][2]).max() < 1e-6  # at rest


def test_while_the_drivers_own_brake_moves_the_arm_the_planner_waits_for_it():
    """Evaluation scene 14488 (fixed cameras): the driver braking for a released protective stop, the arm still
    moving on its brake, the CPE high — the planner braked along its own trajectory, 0.08 rad from the arm, and the
    driver refused it. It waits for the arm to rest now (then plans from there), and replans as before when the
    driver follows it."""
    for mode, replans in (("braking", False), ("follow", True)):
        _, planner, _ = _run(None, 1.5)  # on the sweep, the arm moving
        assert np.abs(planner.qd).max() > 1e-3
        assert _check_with_cpe_high(planner, mode) == replans, mode
