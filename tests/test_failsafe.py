"""Killing or hanging a service of the loop stops the arm within the measured bound (with margin), and the loop
resumes after the restart: the cell with the planner on Zenoh, every service its own process (`cease bench
failsafe` measures all eight services; this covers one of each kind of input the watchdog watches)."""

from __future__ import annotations

from cease_cli.failsafe import measure_failsafe

# measured here: kill ≤ 66 ms, hang ≤ 72 ms (README, 100 Hz heartbeats); the margin is for a loaded test machine
BOUND_MS = 400.0


def test_killing_or_hanging_a_service_stops_the_arm(tmp_path):
    services = ["perception/left", "servo_driver/left", "tracker/main", "arm_planner/main"]
    result = measure_failsafe(services, tmp_path)  # waits for the arm to move again before each signal
    assert set(result) == set(services)
    for service, times in result.items():
        assert 0 < times["kill_ms"] <= BOUND_MS, (service, times)
        assert 0 < times["hang_ms"] <= BOUND_MS, (service, times)
