"""The ROS 2 bridge: what it sends decodes with an independent CDR implementation (pycdr2) to what the cell had,
on rmw_zenoh's keys, with its tokens and attachments — in lockstep, and over a real Zenoh router on 127.0.0.1."""

import json
import re
import threading
import time

import numpy as np
import pytest
import zenoh
from ros2_idl import BY_TYPE, JointState

from cease_model.rig import RigGeometry
from cease_ros2 import wire
from cease_runtime.bus import Node, QoS
from cease_runtime.lockstep import LockstepTransport
from cease_runtime.loopback import free_port
from cease_runtime.zenoh_transport import ZenohTransport
from services.ros2_bridge.service import Ros2Bridge, Ros2BridgeParams

JOINTS = [f"joint_{i}" for i in range(1, 7)]
RIGS = {
    "left": RigGeometry(position=np.array([0.6, 0.7, 0.5]), yaw=-2.0, camera_offset=np.array([0.02, 0.0, 0.03])),
    "right": RigGeometry(position=np.array([0.6, -0.7, 0.5]), yaw=2.0, camera_offset=np.array([0.02, 0.0, 0.03])),
}
KEY = re.compile(r"0/(?P<topic>[A-Za-z0-9_/]+)/(?P<type>[a-z0-9_]+::msg::dds_::[A-Za-z0-9]+_)/RIHS01_[0-9a-f]{64}")
TOKEN = re.compile(
    r"@ros2_lv/0/(?P<zid>[0-9a-f]+)/(?P<nid>\d+)/(?P<id>\d+)/(?P<kind>NN|MP|MS)/%/%/cease_bridge"
    r"(/(?P<topic>%[^/]+)/(?P<type>[^/]+)/(?P<hash>RIHS01_[0-9a-f]{64})/(?P<qos>[^/]+))?"
)
TOPICS = {
    "joint_states": "sensor_msgs::msg::dds_::JointState_",
    "tf": "tf2_msgs::msg::dds_::TFMessage_",
    "cease/sces": "visualization_msgs::msg::dds_::MarkerArray_",
    "cease/obstacles": "sensor_msgs::msg::dds_::PointCloud2_",
    "cease/cpe": "std_msgs::msg::dds_::Float64_",
    "cease/protective_stop": "std_msgs::msg::dds_::Bool_",
    "cease/protective_stop_reason": "std_msgs::msg::dds_::String_",
    "cease/speed_scale": "std_msgs::msg::dds_::Float64_",
    "cease/ssm_limit": "std_msgs::msg::dds_::String_",
}
Q = np.array([0.3, 1.2, -0.8, 0.4, 1.1, -0.5])


def sces_body() -> dict:
    cov = np.tile(np.eye(3) * 0.0025, (2, 4, 1, 1))
    x = np.array([[1.0, 0.2, 0.9], [0.8, -0.4, 1.3]])
    return {
        "ids": np.array([4, 9], np.int32), "x": x, "o": np.zeros((2, 3)), "v": np.zeros((2, 3)),
        "w": np.zeros((2, 3)), "cov": cov, "u": np.array([0.25, 1.0]), "radius": np.array([0.1, 0.15]),
        "cpe": np.array([0.01, 0.02]), "cpe_total": 0.03, "frame_stamp_ns": 5,
    }  # fmt: skip


def feed(t: LockstepTransport, region_size: int) -> dict[str, np.ndarray]:
    """Publish one of each of the cell's messages the bridge reads; return the clouds sent."""
    arm, tracker = Node(t, "c1", "arm_driver", "main"), Node(t, "c1", "tracker", "main")
    arm.publish("joint_state", "cease/joint_state/v1", {"q": Q, "qd": Q / 10}, QoS.COMMAND)
    arm.publish("arm_plan", "cease/arm_plan/v1", {"t0_ns": 0, "dt": 0.1, "q": np.tile(Q, (11, 1))}, QoS.COMMAND)
    clouds = {}
    for n, rig in enumerate(RIGS):
        servo, perception = Node(t, "c1", "servo_driver", rig), Node(t, "c1", "perception", rig)
        body = {"rig": rig, "angles": np.array([0.2, 0.3]), "read_ns": 0, "servo_errors": 0, "bus_faults": 0}
        servo.publish("head_angles", "cease/head_angles/v1", body)
        clouds[rig] = np.random.default_rng(n).uniform(-1, 1, (50 + n, 3))
        cloud = {"rig": rig, "points": clouds[rig], "camera_position": RIGS[rig].position, "frame_stamp_ns": 7}
        perception.publish("obstacle_cloud", "cease/obstacle_cloud/v1", cloud)
        n = region_size
        region = {"rig": rig, "depth": np.full(n, 1.2), "reason": np.ones(n, np.uint8), "source": np.arange(n)}
        tracker.publish(f"safe_region/{rig}", "cease/safe_region/v1", region)
    tracker.publish("sces", "cease/sces/v1", sces_body())
    status = {"mode": "follow", "trajectory_id": 1, "stopped_by": "", "reason": "", "speed_scale": 0.4}
    for scale in (0.4, 0.3):  # the same limit twice: sent once
        body = status | {"speed_scale": scale, "ssm_limit": "person 1 RH", "ssm_gap_m": 0.342}
        arm.publish("arm_status", "cease/arm_status/v1", body, QoS.COMMAND)
    Node(t, "c1", "arm_driver", "watchdog").publish(
        "protective_stop", "cease/protective_stop/v1", {"state": "stop", "reason": "tracker silent"}, QoS.COMMAND
    )
    return clouds


def test_bridge_in_lockstep_decodes_independently():
    t = LockstepTransport()
    params = Ros2BridgeParams(rigs=RIGS, grid_resolution=float(np.deg2rad(20.0)))  # coarse: quick to build
    bridge = Ros2Bridge(Node(t, "c1", "ros2_bridge", "main"), params)
    got: dict[str, list] = {}
    t.listen_raw("0/**", lambda k, p, a: got.setdefault(k, []).append((p, a)))
    t.run_until(0.01)
    clouds = feed(t, bridge.grids["left"].size)
    t.run_until(0.3)
    bridge.close()

    decoded = {}
    for key, samples in got.items():
        m = KEY.fullmatch(key)
        assert m, key
        assert TOPICS[m["topic"]] == m["type"]
        seqs = [wire.parse_attachment(a)[0] for _, a in samples]
        assert seqs == list(range(1, len(samples) + 1))
        decoded[m["topic"]] = [BY_TYPE[m["type"]].deserialize(p) for p, _ in samples]
    assert set(decoded) == set(TOPICS)

    js = decoded["joint_states"][0]
    assert js.name == JOINTS
    np.testing.assert_array_equal(js.position, Q)
    np.testing.assert_array_equal(js.velocity, Q / 10)

    frames = {tr.child_frame_id: tr for msg in decoded["tf"] for tr in msg.transforms}
    for rig, geom in RIGS.items():
        pan = frames[f"{rig}_pan_link"].transform.translation
        assert frames[f"{rig}_pan_link"].header.frame_id == "base_link"
        np.testing.assert_allclose([pan.x, pan.y, pan.z], geom.position)
        assert frames[f"{rig}_camera_optical_frame"].header.frame_id == f"{rig}_tilt_link"
        # the optical axis (z) of the camera frame is the rig's optical axis
        rot = frames[f"{rig}_pan_link"].transform.rotation, frames[f"{rig}_tilt_link"].transform.rotation
        r = _rot(rot[0]) @ _rot(rot[1]) @ _rot(frames[f"{rig}_camera_optical_frame"].transform.rotation)
        np.testing.assert_allclose(r[:, 2], geom.direction(np.array([0.2, 0.3])), atol=1e-9)
    assert {"Link_1", "Link_6", "tcp"} <= set(frames)

    markers = decoded["cease/sces"][-1].markers
    assert markers[0].action == 3  # DELETEALL first
    sces = [mk for mk in markers if mk.ns == "sces"]
    assert [mk.id for mk in sces] == [4, 9]
    body = sces_body()
    for mk, x, u in zip(sces, body["x"], body["u"], strict=True):
        np.testing.assert_allclose([mk.pose.position.x, mk.pose.position.y, mk.pose.position.z], x)
        assert mk.type == 2 and mk.color.g == pytest.approx(u) and mk.color.r == pytest.approx(1 - u)
    np.testing.assert_allclose(sces[0].scale.x, 2 * (0.1 + 2 * 0.05))
    potentials = [mk for mk in markers if mk.ns == "potential"]
    assert 0 < len(potentials) <= 64

    cloud = decoded["cease/obstacles"][-1]
    assert (cloud.point_step, cloud.width, [f.name for f in cloud.fields]) == (12, 101, ["x", "y", "z"])
    points = np.frombuffer(bytes(cloud.data), "<f4").reshape(-1, 3)
    np.testing.assert_allclose(points, np.concatenate(list(clouds.values())), atol=1e-6)

    assert decoded["cease/cpe"][-1].data == pytest.approx(0.03)
    assert decoded["cease/protective_stop"][-1].data is True
    assert decoded["cease/protective_stop_reason"][-1].data == "arm_driver/watchdog: tracker silent"
    assert [m.data for m in decoded["cease/speed_scale"]] == pytest.approx([0.4, 0.3])
    assert [m.data for m in decoded["cease/ssm_limit"]] == ["person 1 RH at 0.342 m"]

    tokens = [TOKEN.fullmatch(k) for k in bridge.ros.tokens]
    assert all(tokens), bridge.ros.tokens
    assert [m["kind"] for m in tokens].count("NN") == 1
    published = {m["topic"].replace("%", "/", 1).replace("%", "/")[1:]: m["type"] for m in tokens if m["kind"] == "MP"}
    assert published == TOPICS
    assert t.tokens == set()  # all withdrawn on close


def _rot(q) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()


def test_bridge_params_are_checked():
    with pytest.raises(ValueError, match="topics"):
        Ros2BridgeParams(topics=frozenset({"camera"}))
    with pytest.raises(ValueError, match="distro"):
        Ros2Bridge(Node(LockstepTransport(), "c1", "ros2_bridge", "main"), Ros2BridgeParams(distro="foxy"))


def _conf(mode: str, port: int) -> zenoh.Config:
    side = "listen" if mode == "router" else "connect"
    conf = {"mode": mode, side: {"endpoints": [f"tcp/127.0.0.1:{port}"]}, "scouting": {"multicast": {"enabled": False}}}
    return zenoh.Config.from_json5(json.dumps(conf))


def test_bridge_over_zenoh_router_on_loopback():
    """joint_state → /joint_states through a real router: the key, the attachment (seq, epoch stamp, the GID of the
    publisher's token), the tokens a ROS 2 graph cache reads, and the values as pycdr2 reads them."""
    port = free_port()
    router = zenoh.open(_conf("router", port))
    t0 = time.time_ns()
    bridge_t = ZenohTransport(_conf("client", port), "c1", t0)
    feeder_t = ZenohTransport(_conf("client", port), "c1", t0)
    ros = zenoh.open(_conf("client", port))
    samples: list[tuple[str, bytes, bytes]] = []
    sub = ros.declare_subscriber(
        "0/joint_states/**", lambda s: samples.append((str(s.key_expr), s.payload.to_bytes(), s.attachment.to_bytes()))
    )
    stop = threading.Event()
    spinner, bridge, zid = None, None, bridge_t.session_id()
    try:
        params = Ros2BridgeParams(rigs=RIGS, topics=frozenset({"joint_states", "tf", "cpe", "protective_stop"}))
        bridge = Ros2Bridge(Node(bridge_t, "c1", "ros2_bridge", "main"), params)
        spinner = threading.Thread(target=bridge_t.spin, args=(stop.is_set,), daemon=True)
        spinner.start()
        arm = Node(feeder_t, "c1", "arm_driver", "main")
        end, k = time.monotonic() + 10.0, 0
        while len(samples) < 20 and time.monotonic() < end:
            k += 1
            arm.publish("joint_state", "cease/joint_state/v1", {"q": Q + k * 1e-3, "qd": np.zeros(6)}, QoS.COMMAND)
            time.sleep(0.01)
        tokens = [str(r.ok.key_expr) for r in ros.liveliness().get("@ros2_lv/0/**", timeout=2.0) if r.ok]
    finally:
        stop.set()
        if spinner is not None:
            spinner.join(5.0)
        if bridge is not None:
            bridge.close()
        sub.undeclare()
        for closing in (bridge_t, feeder_t):
            closing.close()
        ros.close()
        router.close()

    assert len(samples) >= 20
    parsed = [TOKEN.fullmatch(tk) for tk in tokens]
    assert all(parsed) and {m["zid"] for m in parsed} == {zid}
    js_token = next(tk for tk, m in zip(tokens, parsed, strict=True) if m["topic"] == "%joint_states")
    seqs = []
    for key, payload, att in samples:
        assert KEY.fullmatch(key)["topic"] == "joint_states"
        seq, stamp, gid = wire.parse_attachment(att)
        assert gid == wire.gid(js_token) and abs(stamp - time.time_ns()) < 30e9
        js = JointState.deserialize(payload)
        assert js.name == JOINTS
        step = round((js.position[0] - Q[0]) / 1e-3)
        np.testing.assert_allclose(js.position, Q + step * 1e-3, atol=1e-12)
        assert abs(js.header.stamp.sec * 1e9 + js.header.stamp.nanosec - stamp) < 1e6
        seqs.append(seq)
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)


def test_bridge_for_humble_in_a_namespace_on_another_domain():
    t = LockstepTransport()
    params = Ros2BridgeParams(distro="humble", namespace="/cell1", domain_id=5, topics=frozenset({"joint_states"}))
    bridge = Ros2Bridge(Node(t, "c1", "ros2_bridge", "main"), params)
    got = []
    t.listen_raw("5/**", lambda k, p, a: got.append((k, p)))
    Node(t, "c1", "arm_driver", "main").publish("joint_state", "cease/joint_state/v1", {"q": Q, "qd": Q}, QoS.COMMAND)
    t.run_until(0.1)
    assert [k for k, _ in got] == ["5/cell1/joint_states/sensor_msgs::msg::dds_::JointState_/TypeHashNotSupported"]
    np.testing.assert_array_equal(JointState.deserialize(got[0][1]).position, Q)
    zid = t.session_id()
    nid = bridge.ros.nid
    assert bridge.ros.tokens == [
        f"@ros2_lv/5/{zid}/{nid}/{nid}/NN/%/%cell1/cease_bridge",
        f"@ros2_lv/5/{zid}/{nid}/{nid + 1}/MP/%/%cell1/cease_bridge/%cell1%joint_states/"
        "sensor_msgs::msg::dds_::JointState_/TypeHashNotSupported/::,10:,:,:,,",
    ]
    bridge.close()
