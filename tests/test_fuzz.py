"""Thousands of malformed payloads on every key every service of the cell (with the planner) subscribes to, on the
lockstep bus: nobody dies, every rejection is counted by every subscriber, out-of-range commands never move a
servo or the arm."""

import numpy as np
import pytest
from fuzz_payloads import example, malformed

from cease_cell.description import CAMPAIGN_SSM
from cease_runtime.bus import Node, QoS, key_matches
from cease_runtime.codec import Envelope, encode
from cease_runtime.lockstep import LockstepTransport
from cease_runtime.schemas import default_registry
from cease_sim.cell import Cell
from cease_sim.head import SimulatedHead
from cease_sim.scenario import load_scenario


@pytest.fixture(scope="module")
def fuzzed():
    registry = default_registry()
    cell = Cell(load_scenario("avoidance"), planner=True, ssm=CAMPAIGN_SSM)  # SSM with the clouds: the campaign's
    bus = LockstepTransport()
    subscriptions: list[tuple[str, str, str]] = []  # (node, pattern, schema)
    original = Node.subscribe

    def recording(self, service, instance, topic, schema, handler, qos=QoS.SENSOR):
        subscriptions.append((self.src, f"cease/sim/{service}/{instance}/{topic}", schema))
        original(self, service, instance, topic, schema, handler, qos)

    Node.subscribe = recording
    commanded = []
    command = SimulatedHead.command

    def record_command(self, goal):
        commanded.append((np.asarray(goal, float).copy(), self.lower, self.upper))
        command(self, goal)

    SimulatedHead.command = record_command
    try:
        nodes = {f"{n}/{i}": Node(bus, "sim", n, i) for n, i in cell.services()}
        services = {name: cell.build(*name.split("/"), node) for name, node in nodes.items()}
        bus.run_until(2.0)
        before = {name: node.status.as_dict()["rejected_total"] for name, node in nodes.items()}
        rng = np.random.default_rng(7)
        patterns = sorted({(p, s) for _, p, s in subscriptions})
        expected = dict.fromkeys(nodes, 0)
        sent = 0
        for pattern, schema in patterns:
            key = pattern.replace("*", "fuzz")
            subscribers = [n for n, p, _ in subscriptions if key_matches(p, key)]
            for _ in range(3):
                for _, payload in malformed(schema, registry, rng):
                    bus.put(key, payload, QoS.COMMAND)
                    sent += 1
                    for n in subscribers:
                        expected[n] += 1
        # well-formed but out of range: a head command past its limits, an arm trajectory past the joint limits
        head_cmd = example(registry.validators["cease/vision_trajectory/v1"].schema)
        head_cmd.update(rig="left", t0_ns=bus.now_ns(), dt=0.1, states=np.tile([3.0, 1.5], (11, 1)))
        bus.put("cease/sim/scheduler/main/vision_trajectory/left", encode(Envelope(
            "cease/vision_trajectory/v1", 1, bus.now_ns(), "fuzz/main", head_cmd)), QoS.COMMAND)  # fmt: skip
        expected["servo_driver/left"] += 1
        arm_cmd = {"id": 10**9, "kind": "replan", "segment": 0, "t0_ns": bus.now_ns(), "dt": 0.01,
                   "q": np.tile([0.0, 5.5, 0.0, 0.0, 0.0, 0.0], (50, 1))}  # fmt: skip
        bus.put("cease/sim/arm_planner/main/trajectory", encode(Envelope(
            "cease/arm_trajectory/v1", 1, bus.now_ns(), "fuzz/main", arm_cmd)), QoS.COMMAND)  # fmt: skip
        expected["arm_driver/main"] += 1
        bus.run_until(4.0)
        after = {name: node.status.as_dict() for name, node in nodes.items()}
    finally:
        Node.subscribe = original
        SimulatedHead.command = command
    return {
        "sent": sent,
        "expected": expected,
        "before": before,
        "after": after,
        "commanded": commanded,
        "driver": services["arm_driver/main"],
        "arm": cell.arm,
    }


def test_thousands_of_payloads_on_every_subscribed_key(fuzzed):
    assert fuzzed["sent"] >= 2000
    assert sum(v > 0 for v in fuzzed["expected"].values()) == len(fuzzed["expected"])  # every service was hit


def test_every_rejection_is_counted_by_every_subscriber(fuzzed):
    for name, count in fuzzed["expected"].items():
        got = fuzzed["after"][name]["rejected_total"] - fuzzed["before"][name]
        assert got == count, (name, got, count, fuzzed["after"][name]["rejected"])


def test_the_loop_keeps_running_after_the_fuzz(fuzzed):
    for name, status in fuzzed["after"].items():
        assert status["published"] > 0, name


def test_out_of_range_commands_never_reach_a_servo_or_the_arm(fuzzed):
    for goal, lo, hi in fuzzed["commanded"]:
        assert np.all(goal >= lo - 1e-9) and np.all(goal <= hi + 1e-9)
    assert fuzzed["driver"].trajectory_id != 10**9
    fuzzed["arm"].check_configurations(fuzzed["driver"].q)
