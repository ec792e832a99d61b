"""The Node's contract (rejections vs bugs, seq per key) and the arm driver's explicit refusals, on the lockstep bus;
the coverage metric on hand-made ground truth."""

import threading

import numpy as np
import pytest
from arm_helpers import sim_driver

from cease_model.arm import load_jaka_zu7
from cease_model.trajectory import JointLimits, hold
from cease_runtime.bus import Node, QoS
from cease_runtime.lockstep import LockstepTransport
from cease_sim.coverage import CoverageMetric

ARM = load_jaka_zu7()
LIMITS = JointLimits(np.full(6, 1.57), np.full(6, 4.0))
START = np.array([-0.8, 1.3, -1.6, 0.3, -1.57, 0.0])
STATUS = {"mode": "holding", "trajectory_id": 0, "stopped_by": "", "reason": "", "speed_scale": 1.0}


class StoppableLockstep(LockstepTransport):
    """A lockstep bus with the Zenoh transport's ``stopping`` event (what a service process spins on)."""

    def __init__(self) -> None:
        super().__init__()
        self.stopping = threading.Event()


def test_bad_content_is_a_rejection_and_a_bug_stops_the_service():
    bus = StoppableLockstep()
    sender, receiver = Node(bus, "t", "feeder", "main"), Node(bus, "t", "svc", "main")

    def handler(msg):
        if msg.body["mode"] == "braking":
            raise ValueError("mode: not now")
        if msg.body["mode"] == "follow":
            raise KeyError("a bug")

    receiver.subscribe("feeder", "main", "s", "cease/arm_status/v1", handler, QoS.COMMAND)
    sender.publish("s", "cease/arm_status/v1", {**STATUS, "mode": "braking"}, QoS.COMMAND)
    bus.run_until(0.01)
    assert receiver.status.rejected == {"handler": 1} and receiver.failed is None
    assert not bus.stopping.is_set()
    sender.publish("s", "cease/arm_status/v1", {**STATUS, "mode": "follow"}, QoS.COMMAND)
    bus.run_until(0.02)
    assert isinstance(receiver.failed, KeyError) and bus.stopping.is_set()
    assert receiver.status.rejected == {"handler": 1}  # a bug is no rejection


def test_a_bug_raises_on_the_plain_lockstep_bus():
    bus = LockstepTransport()
    node = Node(bus, "t", "svc", "main")
    node.timer(0.01, lambda: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        bus.run_until(0.05)


def test_seq_counts_per_key():
    bus = LockstepTransport()
    node, seen = Node(bus, "t", "feeder", "main"), []
    Node(bus, "t", "log", "main").subscribe(
        "feeder", "main", "*", "cease/arm_status/v1", lambda m: seen.append((m.key.rsplit("/", 1)[1], m.seq))
    )
    for topic in ("a", "b", "a", "a", "b"):
        node.publish(topic, "cease/arm_status/v1", STATUS)
    bus.run_until(0.01)
    assert seen == [("a", 1), ("b", 1), ("a", 2), ("a", 3), ("b", 2)]


def _trajectory(traj_id: int, q0: np.ndarray, t0: float) -> dict:
    traj = hold(q0, t0)
    return {"id": traj_id, "kind": "replan", "segment": 0, "t0_ns": round(t0 * 1e9), "dt": traj.dt, "q": traj.q}


def test_a_refused_trajectory_is_answered_with_its_id_and_reason():
    bus = LockstepTransport()
    driver = sim_driver(Node(bus, "t", "arm_driver", "main"), ARM, START, LIMITS)
    planner, status = Node(bus, "t", "arm_planner", "main"), []
    Node(bus, "t", "log", "main").subscribe(
        "arm_driver", "main", "arm_status", "cease/arm_status/v1", lambda m: status.append(m.body), QoS.COMMAND
    )
    far = START + np.array([0.3, 0, 0, 0, 0, 0])
    bus.at(100_000_000, lambda: planner.publish("trajectory", "cease/arm_trajectory/v1", _trajectory(5, far, 0.1)))
    bus.at(200_000_000, lambda: planner.publish("trajectory", "cease/arm_trajectory/v1", _trajectory(6, START, 0.2)))
    bus.run_until(0.15)
    refusal = status[-1]
    assert refusal["refused_id"] == 5 and "0.300 rad from the arm" in refusal["refused_reason"]
    assert refusal["trajectory_id"] == 0 and driver.node.status.rejected == {"handler": 1}
    bus.run_until(0.25)
    assert status[-1]["trajectory_id"] == 6 and status[-1]["mode"] == "follow"

    driver.stop("test", "held for the test")
    bus.at(300_000_000, lambda: planner.publish("trajectory", "cease/arm_trajectory/v1", _trajectory(7, START, 0.3)))
    bus.run_until(0.35)
    assert status[-1]["refused_id"] == 7 and "held by a protective stop (test)" in status[-1]["refused_reason"]


def test_coverage_metric_counts_frames_any_camera_saw_each_part():
    bus = LockstepTransport()
    metric = CoverageMetric(Node(bus, "t", "experiment", "metric"), 5, min_pixels=20)
    world = Node(bus, "t", "sim_world", "main")
    frames = [
        [[25, 0, 19, 0, 0], [0, 0, 1, 0, 0]],  # Body seen by the left rig; RH 19 + 1 px: not one camera with 20
        [[0, 30, 0, 0, 0], [40, 0, 0, 0, 20]],  # Body by the right rig, RA, LH exactly 20
    ]
    for k, counts in enumerate(frames):
        body = {"counts": np.array(counts, np.int32)}
        bus.at(k * 10_000_000, lambda b=body: world.publish("ground_truth", "cease/ground_truth/v1", b))
    bus.run_until(0.05)
    cov = metric.coverage()
    assert metric.frames == 2
    assert cov == {"Body": 1.0, "RA": 0.5, "RH": 0.0, "LA": 0.0, "LH": 0.5, "Avg": 0.4}


def test_services_on_zenoh_beat_and_the_watchdog_watches_every_beat():
    from dataclasses import replace

    from cease_cell.builders import arm_driver_params, watched
    from cease_sim.cell import Cell
    from cease_sim.scenario import load_scenario
    from services.arm_driver.watchdog import Watchdog

    assembly = replace(Cell(load_scenario("handover"), planner=True).assembly, heartbeat_hz=50.0)
    params = arm_driver_params(assembly, "main")
    w = watched(assembly, params)
    beats = {f"{s.service}/{s.instance}" for s in w.streams if s.topic == "heartbeat"}
    assert beats == set(w.required) and "tracker/main" in beats  # every service the arm depends on
    ages = params.watchdog.ages
    planner = {s.max_age for s in w.streams if s.topic == "heartbeat" and s.service == "arm_planner"}
    assert planner == {ages.heartbeat_planner}  # its map handlers and planning thread share one interpreter
    others = {s.max_age for s in w.streams if s.topic == "heartbeat" and s.service != "arm_planner"}
    assert others == {ages.heartbeat}  # the sim's labels detector
    cell = assembly.cell  # a learned detector on the left rig: its perception gets the longer age
    names = {"left": "mediapipe"}
    rigs = tuple(replace(r, detector=replace(r.detector, name=names.get(r.name, r.detector.name))) for r in cell.rigs)
    learned = watched(replace(assembly, cell=replace(cell, rigs=rigs)), params)
    slow = {s.name for s in learned.streams if s.topic == "heartbeat" and s.max_age == ages.heartbeat_detector}
    assert slow - {"arm_planner/main/heartbeat"} == {"perception/left/heartbeat"}
    bus, seen = LockstepTransport(), []
    Node(bus, "t", "arm_driver", "main").subscribe("tracker", "main", "heartbeat", "cease/heartbeat/v1", seen.append)
    Node(bus, "t", "tracker", "main").heartbeat(50.0)
    bus.run_until(1.0)
    assert len(seen) == 50
    dog, age = Watchdog(params.watchdog, w), params.watchdog.ages.heartbeat
    last = seen[-1].stamp_ns * 1e-9  # the last beat (0.98 s); then the service's thread hangs
    dog.seen("tracker/main/heartbeat", last)
    assert not any("tracker/main/heartbeat" in f for f in dog.faults(last + age - 1e-3))
    assert any("tracker/main/heartbeat" in f for f in dog.faults(last + age + 1e-3))
