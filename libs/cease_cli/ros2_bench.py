"""``cease bench ros2``: what the ROS 2 bridge costs per second of cell traffic, and the latency it adds.

A router on 127.0.0.1 in this process, the bridge in its own process (a client of it), and here a feeder playing
the cell's streams in real time — joint_state 100 Hz, head angles 2 × 50 Hz, SCEs 10 Hz (5 SCEs), obstacle clouds
2 × 10 Hz, the arm's plan 10 Hz and safe regions 2 × 15 Hz (for potential SCEs) — and a ROS 2 side listening to
``/joint_states`` and, for the baseline, to the cell's joint_state itself. Figures: the bridge process's CPU %
(all its threads, Zenoh's included), the bytes/s it sends to ROS 2, and joint_state → ``/joint_states`` latency
against the direct cell latency (p50/p99).
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import time

import numpy as np
import zenoh

from cease_model.cell import RIG_NAMES, default_rigs
from cease_model.safe_region import SafeRegionGrid
from cease_runtime.bus import Node, QoS
from cease_runtime.codec import decode
from cease_runtime.loopback import free_port
from cease_runtime.zenoh_transport import ZenohTransport, install_signal_handlers

CELL = "bench"


def register(kinds: argparse._SubParsersAction) -> None:
    p = kinds.add_parser("ros2", help="ROS 2 bridge: CPU %%, bytes/s and added latency joint_state → /joint_states")
    p.add_argument("--duration", type=float, default=10.0, help="seconds measured (after a 2 s warm-up)")
    p.add_argument("--points", type=int, default=5000, help="points per obstacle cloud (default 5000)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=run)


def _config(mode: str, port: int) -> zenoh.Config:
    side = "listen" if mode == "router" else "connect"
    conf = {"mode": mode, side: {"endpoints": [f"tcp/127.0.0.1:{port}"]}, "scouting": {"multicast": {"enabled": False}}}
    return zenoh.Config.from_json5(json.dumps(conf))


def bridge_process(port: int, t0_ns: int) -> None:
    """The bridge as a service process: spin until SIGTERM, then print its CPU and output samples as JSON."""
    from services.ros2_bridge.service import Ros2Bridge, Ros2BridgeParams

    with ZenohTransport(_config("client", port), CELL, t0_ns) as transport:
        install_signal_handlers(transport.stopping)
        bridge = Ros2Bridge(Node(transport, CELL, "ros2_bridge", "main"), Ros2BridgeParams(rigs=_rigs()))
        samples: list[tuple[float, float, int]] = []
        transport.every(0.25, lambda: samples.append((time.monotonic(), time.process_time(), bridge.bytes_out)))
        transport.spin()
        bridge.close()
    print(json.dumps(samples), flush=True)


def _rigs() -> dict:
    return dict(zip(RIG_NAMES, default_rigs(), strict=True))


def _percentiles(ms: list[float]) -> dict[str, float]:
    a = np.array(ms) if ms else np.full(1, np.nan)
    return {"p50_ms": round(float(np.median(a)), 3), "p99_ms": round(float(np.percentile(a, 99)), 3)}


def measure(duration: float, points: int, warmup: float = 2.0) -> dict:
    from cease_ros2.messages import Messages, stamp_ns

    port, t0 = free_port(), time.time_ns()
    router = zenoh.open(_config("router", port))
    child = subprocess.Popen(
        [sys.executable, "-c", f"from cease_cli.ros2_bench import bridge_process; bridge_process({port}, {t0})"],
        stdout=subprocess.PIPE,
        text=True,
    )
    feeder = ZenohTransport(_config("client", port), CELL, t0)
    ros = zenoh.open(_config("client", port))
    msgs, lat_bridge, lat_cell = Messages("jazzy"), [], []
    measuring = [False]

    def on_ros(sample: zenoh.Sample) -> None:
        if measuring[0]:
            js = msgs.decode(sample.payload.to_bytes(), "sensor_msgs/msg/JointState")
            lat_bridge.append((time.time_ns() - stamp_ns(js.header.stamp)) * 1e-6)

    def on_cell(sample: zenoh.Sample) -> None:
        if measuring[0]:
            lat_cell.append((time.time_ns() - t0 - decode(sample.payload.to_bytes()).stamp_ns) * 1e-6)

    subs = [
        ros.declare_subscriber("0/joint_states/**", on_ros),
        ros.declare_subscriber(f"cease/{CELL}/arm_driver/main/joint_state", on_cell),
    ]
    try:
        end = time.monotonic() + 60.0
        ready = "@ros2_lv/0/*/*/*/MP/%/%/cease_bridge/%joint_states/**"  # then its subscriptions follow at once
        while not list(ros.liveliness().get(ready, timeout=0.5)) and time.monotonic() < end:
            time.sleep(0.2)
        window = _feed(feeder, duration, points, warmup, measuring)
    finally:
        child.send_signal(signal.SIGTERM)
        out, _ = child.communicate(timeout=30)
        for s in subs:
            s.undeclare()
        feeder.close()
        ros.close()
        router.close()
    samples = [s for s in json.loads(out.strip().splitlines()[-1]) if window[0] <= s[0] <= window[1]]
    (t_a, cpu_a, b_a), (t_b, cpu_b, b_b) = samples[0], samples[-1]
    return {
        "duration_s": round(t_b - t_a, 2),
        "bridge_cpu_percent": round(100 * (cpu_b - cpu_a) / (t_b - t_a), 1),
        "bytes_per_s": round((b_b - b_a) / (t_b - t_a)),
        "points_per_cloud": points,
        "joint_states": {**_percentiles(lat_bridge), "samples": len(lat_bridge)},
        "cell_joint_state": {**_percentiles(lat_cell), "samples": len(lat_cell)},
        "added_p50_ms": round(float(np.median(lat_bridge) - np.median(lat_cell)), 3),
    }


def _feed(t: ZenohTransport, duration: float, points: int, warmup: float, measuring: list[bool]) -> tuple[float, float]:
    """Play the cell's streams on their rates; measure after ``warmup``; return the measured monotonic window."""
    rng = np.random.default_rng(0)
    arm, tracker = Node(t, CELL, "arm_driver", "main"), Node(t, CELL, "tracker", "main")
    servos = {r: Node(t, CELL, "servo_driver", r) for r in RIG_NAMES}
    perception = {r: Node(t, CELL, "perception", r) for r in RIG_NAMES}
    size = SafeRegionGrid(default_rigs()[0]).size
    q = np.array([0.0, 1.57, -1.57, 1.57, 1.57, 0.0])
    k = 5
    sces = {
        "ids": np.arange(k, dtype=np.int32), "x": rng.uniform(0.3, 1.2, (k, 3)), "o": np.zeros((k, 3)),
        "v": np.zeros((k, 3)), "w": np.zeros((k, 3)), "cov": np.tile(np.eye(3) * 0.01, (k, 4, 1, 1)),
        "u": rng.uniform(0, 1, k), "radius": np.full(k, 0.1), "cpe": np.zeros(k), "cpe_total": 0.01,
        "frame_stamp_ns": 0,
    }  # fmt: skip
    region = {"depth": np.full(size, 1.5), "reason": np.ones(size, np.uint8), "source": np.arange(size, dtype=np.int32)}
    clouds = {r: rng.uniform(-1, 1, (points, 3)).astype(np.float32) for r in RIG_NAMES}
    streams = [
        (0.01, lambda: arm.publish("joint_state", "cease/joint_state/v1", {"q": q, "qd": np.zeros(6)}, QoS.COMMAND)),
        (0.1, lambda: arm.publish("arm_plan", "cease/arm_plan/v1", {"t0_ns": 0, "dt": 0.1, "q": np.tile(q, (11, 1))})),
        (0.1, lambda: tracker.publish("sces", "cease/sces/v1", sces)),
    ]
    for r in RIG_NAMES:
        head = {"rig": r, "angles": np.array([0.1, 0.2]), "read_ns": 0, "servo_errors": 0, "bus_faults": 0}
        cloud = {"rig": r, "points": clouds[r], "camera_position": np.zeros(3), "frame_stamp_ns": 0}
        streams += [
            (0.02, lambda n=servos[r], b=head: n.publish("head_angles", "cease/head_angles/v1", b)),
            (0.1, lambda n=perception[r], b=cloud: n.publish("obstacle_cloud", "cease/obstacle_cloud/v1", b)),
            (1 / 15, lambda r=r: tracker.publish(f"safe_region/{r}", "cease/safe_region/v1", {"rig": r, **region})),
        ]
    start = time.monotonic()
    due = [start] * len(streams)
    window = (start + warmup, start + warmup + duration)
    while (now := time.monotonic()) < window[1]:
        measuring[0] = now >= window[0]
        for i, (period, send) in enumerate(streams):
            if now >= due[i]:
                send()
                due[i] += period
        time.sleep(max(0.0, min(due) - time.monotonic()))
    measuring[0] = False
    return window


def run(args: argparse.Namespace) -> int:
    if args.duration <= 0 or args.points < 0:
        raise ValueError(f"--duration/--points: need > 0 and ≥ 0, got {args.duration}, {args.points}")
    r = measure(args.duration, args.points)
    if args.json:
        print(json.dumps(r))
    else:
        js, cell = r["joint_states"], r["cell_joint_state"]
        print(
            f"ROS 2 bridge over {r['duration_s']} s of cell traffic: {r['bridge_cpu_percent']} % CPU, "
            f"{r['bytes_per_s'] / 1e3:.1f} kB/s to ROS 2 ({r['points_per_cloud']} points a cloud); "
            f"joint_state → /joint_states p50 {js['p50_ms']} ms, p99 {js['p99_ms']} ms "
            f"(cell joint_state p50 {cell['p50_ms']} ms, p99 {cell['p99_ms']} ms; added p50 {r['added_p50_ms']} ms)"
        )
    return 0
