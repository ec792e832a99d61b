"""More of the simulator's shortcuts against the forms they replaced, to the last bit (signs of zero included): the
simulated head's compiled step, and the lockstep bus handing receivers the publisher's checked body."""

import numpy as np
import pytest

from cease_model.candidates import ServoLimits, servo_step
from cease_runtime.bus import Node
from cease_runtime.lockstep import LockstepTransport
from cease_sim import head


def _numpy_step(motor, velocity, goal, camera, dt, limits, lower, upper, half):
    pos, vel = servo_step(motor, velocity, goal, dt, limits, lower, upper)
    return pos, vel, np.clip(camera, pos - half, pos + half)


@pytest.mark.parametrize("seed", range(4))
def test_the_head_step_is_servo_step_and_the_backlash_clip(seed):
    rng = np.random.default_rng(seed)
    limits = ServoLimits(speed=float(rng.uniform(1, 4)), accel=float(rng.uniform(5, 40)))
    edges = np.array([0.0, -0.0, 1.0, -1.0, 0.5])
    for _ in range(400):
        lower, upper = np.array([-1.0, -0.0]), np.array([1.0, 0.5])
        pick = lambda: np.where(rng.random(2) < 0.3, rng.choice(edges, 2), rng.uniform(-1.2, 1.2, 2))  # noqa: E731
        motor, goal = np.clip(pick(), lower, upper), pick()
        velocity = np.where(rng.random(2) < 0.3, rng.choice([0.0, -0.0], 2), rng.uniform(-3, 3, 2))
        camera, dt, half = motor + rng.uniform(-0.01, 0.01, 2), float(rng.choice([0.02, 0.01, 0.033])), 0.0087
        if rng.random() < 0.2:
            motor = goal = camera = rng.choice(edges, 2)
        want = _numpy_step(motor, velocity, goal, camera, dt, limits, lower, upper, half)
        got = head._step(motor, velocity, goal, camera, dt, limits.speed, limits.accel, lower, upper, half)
        for a, b in zip(got, want, strict=True):
            assert a.tobytes() == b.tobytes()


def test_receivers_get_the_checked_body_of_the_bytes_published():
    transport = LockstepTransport()
    pub = Node(transport, "sim", "servo_driver", "left")
    got = []
    for name in ("a", "b"):
        Node(transport, "sim", name, "main").subscribe(
            "servo_driver", "left", "head_angles", "cease/head_angles/v1", got.append
        )
    body = {"rig": "left", "angles": np.array([0.1, -0.0]), "read_ns": 5, "servo_errors": 0, "bus_faults": 0}
    pub.publish("head_angles", "cease/head_angles/v1", body)
    transport.run_until(0.1)
    assert len(got) == 2 and got[0].body is not got[1].body  # a dict each, the same read-only arrays
    for msg in got:
        assert msg.body.keys() == body.keys() and msg.seq == 1 and msg.src == "servo_driver/left"
        assert msg.body["angles"].tobytes() == body["angles"].tobytes() and not msg.body["angles"].flags.writeable
    assert not transport._checked  # nothing kept once delivered
