"""The arm driver's watchdog on the lockstep bus: stale data, a vanished service, a high CPE no new plan lowers."""

import numpy as np
import pytest
from arm_helpers import sim_driver

from cease_model.arm import load_jaka_zu7
from cease_model.trajectory import JointLimits, min_jerk_segment
from cease_runtime.bus import Node, QoS
from cease_runtime.lockstep import LockstepTransport
from services.arm_driver.service import ArmDriverParams
from services.arm_driver.watchdog import Stream, Watchdog, WatchdogParams, Watched, hold_cause

ARM = load_jaka_zu7()
LIMITS = JointLimits(np.full(6, 1.57), np.full(6, 4.0))
START = np.array([-0.8, 1.3, -1.6, 0.3, -1.57, 0.0])
GOAL = np.array([0.8, 1.3, -1.6, 0.3, -1.57, 0.0])
PARAMS = WatchdogParams(cpe_grace=0.3)
WATCHED = Watched((Stream("feeder", "main", "beat", "cease/arm_status/v1", 0.15),), ("feeder/main",))
BEAT = {"mode": "holding", "trajectory_id": 0, "stopped_by": "", "reason": "", "speed_scale": 1.0}


class Rig:
    """A driver with a watchdog, a feeder beating at 20 Hz (until ``quiet_at``) and a planner stand-in."""

    def __init__(self, quiet_at: float = np.inf, cpe: float = 0.0) -> None:
        self.bus = bus = LockstepTransport()
        feeder, tracker = Node(bus, "t", "feeder", "main"), Node(bus, "t", "tracker", "main")
        self.planner = Node(bus, "t", "arm_planner", "main")
        self.events: list[tuple[float, str]] = []
        Node(bus, "t", "test", "log").subscribe(
            "arm_driver", "main", "watchdog", "cease/protective_stop/v1",
            lambda m: self.events.append((m.stamp_ns * 1e-9, m.body["state"])), QoS.COMMAND,
        )  # fmt: skip
        driver_node = Node(bus, "t", "arm_driver", "main")
        self.driver = sim_driver(driver_node, ARM, START, LIMITS, ArmDriverParams(watchdog=PARAMS), WATCHED)
        bus.every(0.05, lambda: bus.now_ns() < quiet_at * 1e9 and feeder.publish("beat", "cease/arm_status/v1", BEAT))
        sces = {"ids": np.zeros(0, np.int32), **{k: np.zeros((0, 3)) for k in "xovw"}, "cov": np.zeros((0, 4, 3, 3))}
        sces |= {"u": np.zeros(0), "radius": np.zeros(0), "cpe": np.zeros(0), "cpe_total": cpe, "frame_stamp_ns": 0}
        bus.every(0.1, lambda: tracker.publish("sces", "cease/sces/v1", sces))

    def send(self, at: float, traj_id: int, kind: str = "replan") -> None:
        def go() -> None:
            t0 = self.bus.now_ns() * 1e-9
            traj = min_jerk_segment(self.driver.q, GOAL, 2.0, LIMITS, t0)
            body = {"id": traj_id, "kind": kind, "segment": 0, "t0_ns": round(t0 * 1e9), "dt": traj.dt, "q": traj.q}
            self.planner.publish("trajectory", "cease/arm_trajectory/v1", body, QoS.COMMAND)

        self.bus.at(round(at * 1e9), go)


def test_no_motion_until_every_input_is_fresh_for_resume_after():
    rig = Rig()
    rig.bus.run_until(0.2)
    assert "watchdog" in rig.driver.stopped_by and rig.events[0][1] == "stop"
    rig.bus.run_until(1.0)
    assert rig.driver.stopped_by == {}
    resumed = next(t for t, s in rig.events if s == "resume")
    assert 0.5 <= resumed <= 0.52  # everything there from the first control tick: then 0.5 s of all well


def test_stale_data_stops_the_moving_arm_within_its_age():
    rig = Rig(quiet_at=1.5)
    rig.send(1.0, 1)
    rig.bus.run_until(3.0)
    stop = next(t for t, s in rig.events if s == "stop" and t > 1.0)
    assert 1.45 + 0.15 <= stop <= 1.45 + 0.15 + 0.02  # last beat at 1.45 s, 150 ms, one control period
    assert rig.driver.mode == "holding" and np.abs(rig.driver.backend.reading().qd).max() < 1e-9
    assert "feeder/main/beat" in rig.driver.stopped_by["watchdog"]


def test_a_vanished_liveliness_token_stops_the_arm_at_once():
    rig = Rig()
    rig.send(1.0, 1)
    rig.bus.at(round(1.5e9), lambda: rig.bus.drop_alive("feeder", "main"))
    rig.bus.run_until(2.0)
    stop = next(t for t, s in rig.events if s == "stop" and t > 1.0)
    assert stop <= 1.5 + 0.011
    assert "feeder/main not alive" in rig.driver.stopped_by["watchdog"]


def test_high_cpe_stops_the_arm_unless_a_new_plan_brings_it_down_within_the_grace():
    dog = Watchdog(PARAMS, Watched((), ()))
    dog.cpe_update(0.95, 1.0)
    dog.plan("replan", 1.1)  # a new plan: its own 0.3 s to lower the CPE
    assert dog.faults(1.39) == [] and dog.faults(1.41) == ["CPE 0.95 > 0.8 for 0.3 s after the last plan"]
    dog.plan("brake", 1.45)  # a brake is no plan
    assert dog.faults(1.5) != []
    dog.plan("replan", 1.5)
    dog.cpe_update(0.5, 1.6)  # this plan is safe
    assert dog.faults(2.5) == []


@pytest.mark.parametrize("safe_plan", [False, True])
def test_a_cpe_that_stays_high_stops_the_arm_replanned_or_not(safe_plan):
    rig = Rig(cpe=0.95)
    rig.send(0.1, 1, "replan" if safe_plan else "stop")
    rig.bus.run_until(1.2)
    assert "watchdog" in rig.driver.stopped_by and [s for _, s in rig.events] == ["stop"]  # never released


def test_faults_name_what_is_wrong():
    dog = Watchdog(PARAMS, WATCHED)
    assert dog.faults(0.0) == ["feeder/main/beat never received", "feeder/main not alive"]
    dog.seen("feeder/main/beat", 0.0)
    dog.liveliness("feeder/main", True)
    assert dog.faults(0.1) == [] and dog.faults(0.2) == ["feeder/main/beat 200 ms old"]


def test_the_driver_counts_what_held_the_arm_by_cause():
    start = Rig()
    start.bus.run_until(1.0)  # all fresh from the first tick: the resume wait alone
    assert start.driver.held == pytest.approx({"arm": 0, "inputs": 0, "cpe": 0, "resume": 0.5, "request": 0}, abs=0.015)
    stale = Rig(quiet_at=1.5)
    stale.send(1.0, 1)
    stale.bus.run_until(3.0)  # stopped at ≈ 1.6 s, never resumed
    assert stale.driver.held["inputs"] == pytest.approx(1.4, abs=0.03) and stale.driver.held["cpe"] == 0.0
    high = Rig(cpe=0.95)
    high.send(0.1, 1)
    high.bus.run_until(1.2)
    assert high.driver.held["cpe"] > 0.5 and high.driver.held["inputs"] <= 0.01  # the first tick
    assert sum(high.driver.held.values()) == pytest.approx(1.2, abs=0.015)  # held from the start to the end


def test_hold_cause_names_one_cause_first_first():
    cpe, stale = "CPE 0.95 > 0.8 for 0.15 s after the last plan", "feeder/main/beat 200 ms old"
    assert hold_cause({"arm", "watchdog"}, [stale]) == "arm"
    assert hold_cause({"watchdog"}, [cpe, stale]) == "inputs" and hold_cause({"watchdog"}, [cpe]) == "cpe"
    assert hold_cause({"watchdog"}, []) == "resume" and hold_cause({"scheduler"}, []) == "request"
