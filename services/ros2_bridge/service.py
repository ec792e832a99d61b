"""ROS 2 bridge: republishes the cell for ROS 2 tools in rmw_zenoh's wire format (DESIGN.md §14).

From the cell: the arm's joint states, each rig's head angles, the tracked SCEs with the CPE, the safe regions and
the arm's plan (for potential SCEs), each rig's obstacle cloud, protective stops and the arm's status. To ROS 2
(topic names relative to ``namespace`` unless absolute): ``joint_states`` (JointState, the URDF's joint names),
``/tf`` (the arm's links, each rig's pan and tilt links and camera optical frame), ``cease/sces`` (MarkerArray),
``cease/obstacles`` (PointCloud2, the newest cloud of every rig in one), ``cease/cpe`` (Float64),
``cease/protective_stop`` (Bool) with ``cease/protective_stop_reason`` (String), ``cease/speed_scale`` (Float64, the
driver's speed scale at its status rate) with ``cease/ssm_limit`` (String, what limits SSM's scale, on change:
"person 1 RH at 0.342 m", "" when nothing does). Each publisher and the node carry
the liveliness tokens ``ros2 topic list`` and ``ros2 node list`` read. Stamps are the cell's time on the epoch.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from cease_model.arm import ArmModel, jaka_zu7_urdf
from cease_model.coos import CoosParams
from cease_model.rig import RigGeometry
from cease_model.safe_region import SafeRegionGrid, SafeRegionUpdate, spawn_potentials
from cease_ros2 import convert
from cease_ros2.endpoint import Publisher, Ros2Node
from cease_ros2.wire import Qos, check_distro, check_domain
from cease_runtime.bus import Message, Node, QoS

TOPICS = frozenset(("joint_states", "tf", "arm_tf", "sces", "potentials", "obstacles", "cpe", "protective_stop", "ssm"))
SENSOR_QOS, TF_QOS = Qos(reliable=False, depth=5), Qos(depth=100)


@dataclass(frozen=True)
class Ros2BridgeParams:
    rigs: Mapping[str, RigGeometry] = field(default_factory=dict)  # rig name → geometry (TF of the heads)
    urdf: str = ""  # the arm's URDF (XML; "" = the built-in JAKA Zu7): joint names and link frames
    joint_names: tuple[str, ...] = ()  # () = the URDF's joints, in order
    domain_id: int = 0
    distro: str = "jazzy"  # humble | jazzy | kilted | lyrical | rolling
    namespace: str = ""
    node_name: str = "cease_bridge"
    topics: frozenset[str] = TOPICS  # which of TOPICS to publish
    world_frame: str = "base_link"
    coos: CoosParams = field(default_factory=CoosParams)  # potential SCEs as the scheduler spawns them
    grid_resolution: float = float(np.deg2rad(5.0))  # the safe regions' grid (the tracker's)
    cloud_hz: float = 10.0  # /cease/obstacles: the newest cloud of every rig, at most this often
    stop_republish_s: float = 1.0  # the protective stop state again for late joiners

    def __post_init__(self) -> None:
        check_distro(self.distro)
        check_domain(self.domain_id)
        unknown = set(self.topics) - TOPICS
        if unknown:
            raise ValueError(f"topics: unknown {sorted(unknown)} (known: {sorted(TOPICS)})")


class Ros2Bridge:
    """The ``ros2_bridge`` service: one ROS 2 node (``node_name``) with a publisher per topic it was asked for."""

    def __init__(self, node: Node, params: Ros2BridgeParams) -> None:
        self.node, self.p = node, params
        self.arm = ArmModel(params.urdf or jaka_zu7_urdf())
        self.joint_names = params.joint_names or tuple(self.arm.model.names[1:])
        if len(self.joint_names) != self.arm.nq:
            raise ValueError(f"joint_names: {len(self.joint_names)} names for an arm of {self.arm.nq} joints")
        self.ros = Ros2Node(node.transport, params.node_name, params.domain_id, params.distro, params.namespace)
        self.msgs = self.ros.messages
        self.frames = convert.ArmFrames(self.arm)
        potentials = {"sces", "potentials"} <= params.topics
        res = params.grid_resolution
        self.grids = {name: SafeRegionGrid(geom, res) for name, geom in params.rigs.items()} if potentials else {}
        self.regions: dict[str, SafeRegionUpdate] = {}
        self.plan: np.ndarray | None = None
        self.clouds: dict[str, tuple[np.ndarray, int]] = {}
        self.cloud_fresh = False
        self.stops: dict[str, str] = {}
        self.stop_sent: tuple[bool, str] | None = None
        self.limit_sent: str | None = None
        self.pubs: dict[str, Publisher] = {}
        on = params.topics
        self._publish_to(on, "joint_states", "joint_states", "sensor_msgs/msg/JointState")
        if on & {"tf", "arm_tf"}:
            self.pubs["tf"] = self.ros.publisher("/tf", "tf2_msgs/msg/TFMessage", TF_QOS)
        if "joint_states" in on or "arm_tf" in on:
            node.subscribe("arm_driver", "main", "joint_state", "cease/joint_state/v1", self.on_joint_state)
        if "tf" in on:
            node.subscribe("servo_driver", "*", "head_angles", "cease/head_angles/v1", self.on_head_angles)
        self._publish_to(on, "sces", "cease/sces", "visualization_msgs/msg/MarkerArray")
        self._publish_to(on, "cpe", "cease/cpe", "std_msgs/msg/Float64")
        if on & {"sces", "cpe"}:
            node.subscribe("tracker", "main", "sces", "cease/sces/v1", self.on_sces)
        if potentials:
            node.subscribe("tracker", "main", "safe_region/*", "cease/safe_region/v1", self.on_region)
            node.subscribe("arm_driver", "main", "arm_plan", "cease/arm_plan/v1", self.on_plan)
        if "obstacles" in on:
            self.pubs["obstacles"] = self.ros.publisher("cease/obstacles", "sensor_msgs/msg/PointCloud2", SENSOR_QOS)
            node.subscribe("perception", "*", "obstacle_cloud", "cease/obstacle_cloud/v1", self.on_cloud)
            node.timer(1.0 / params.cloud_hz, self.publish_clouds)
        if "protective_stop" in on:
            self.pubs["stop"] = self.ros.publisher("cease/protective_stop", "std_msgs/msg/Bool", priority=QoS.COMMAND)
            self.pubs["reason"] = self.ros.publisher(
                "cease/protective_stop_reason", "std_msgs/msg/String", priority=QoS.COMMAND
            )
            node.subscribe("*", "*", "protective_stop", "cease/protective_stop/v1", self.on_stop, QoS.COMMAND)
            node.timer(params.stop_republish_s, lambda: self.publish_stop(force=True))
        self._publish_to(on, "ssm", "cease/speed_scale", "std_msgs/msg/Float64")
        if "ssm" in on:
            self.pubs["ssm_limit"] = self.ros.publisher("cease/ssm_limit", "std_msgs/msg/String")
        if on & {"protective_stop", "ssm"}:
            node.subscribe("arm_driver", "main", "arm_status", "cease/arm_status/v1", self.on_arm_status, QoS.COMMAND)

    def _publish_to(self, on: frozenset[str], name: str, topic: str, typename: str) -> None:
        if name in on:
            self.pubs[name] = self.ros.publisher(topic, typename)

    def epoch_ns(self, cell_ns: int) -> int:
        """A cell time (ns) as ns since the UNIX epoch (the transport's time origin; 0 on the lockstep one)."""
        return int(getattr(self.node.transport, "t0_ns", 0)) + int(cell_ns)

    @property
    def bytes_out(self) -> int:
        """Payload and attachment bytes sent to ROS 2 so far."""
        return sum(p.bytes for p in self.pubs.values())

    # -- the cell's messages -------------------------------------------------------------------------------------
    def on_joint_state(self, msg: Message) -> None:
        stamp = self.epoch_ns(msg.stamp_ns)
        if "joint_states" in self.pubs:
            self.pubs["joint_states"].publish(convert.joint_state(self.msgs, msg.body, self.joint_names, stamp), stamp)
        if "arm_tf" in self.p.topics:
            q = self.arm.check_configurations(msg.body["q"])[0]
            self.pubs["tf"].publish(convert.tf_message(self.msgs, self.frames.transforms(self.msgs, q, stamp)), stamp)

    def on_head_angles(self, msg: Message) -> None:
        rig = msg.body["rig"]
        geom = self.p.rigs.get(rig)
        if geom is None:
            raise ValueError(f"rig: {rig!r} is not a rig of the bridge ({sorted(self.p.rigs)})")
        angles = geom.check_states(msg.body["angles"], "angles")
        stamp = self.epoch_ns(msg.stamp_ns)
        tfs = convert.rig_transforms(self.msgs, rig, geom, angles, stamp, self.p.world_frame)
        self.pubs["tf"].publish(convert.tf_message(self.msgs, tfs), stamp)

    def on_region(self, msg: Message) -> None:
        b, grid = msg.body, self.grids.get(msg.body["rig"])
        if grid is None or len(b["depth"]) != grid.size:
            raise ValueError(f"depth: safe region of {b['rig']!r} does not fit the bridge's grids")
        self.regions[b["rig"]] = SafeRegionUpdate(b["depth"].astype(float), b["reason"].astype(int), b["source"])

    def on_plan(self, msg: Message) -> None:
        self.plan = self.arm.capsule_segments(msg.body["q"])  # the arm over the horizon, as the scheduler sees it

    def potentials(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Positions and radii of the potential SCEs of every rig's newest safe region against the arm's plan."""
        if self.plan is None or not self.regions:
            return None
        c = self.p.coos
        pots = [
            spawn_potentials(self.grids[rig], sr, self.plan, c.horizon, c.d_max, c.potentials)[0]
            for rig, sr in self.regions.items()
        ]
        return np.concatenate([s.x for s in pots]), np.concatenate([s.radius for s in pots])

    def on_sces(self, msg: Message) -> None:
        b = msg.body
        if not (len(b["ids"]) == len(b["x"]) == len(b["u"]) == len(b["radius"]) == len(b["cov"])):
            raise ValueError(f"ids: {len(b['ids'])} ids do not match the SCE arrays")
        stamp = self.epoch_ns(msg.stamp_ns)
        if "sces" in self.pubs:
            markers = convert.sce_markers(self.msgs, b, stamp, self.p.world_frame, self.potentials())
            self.pubs["sces"].publish(markers, stamp)
        if "cpe" in self.pubs:
            self.pubs["cpe"].publish(convert.float64(self.msgs, b["cpe_total"]), stamp)

    def on_cloud(self, msg: Message) -> None:
        self.clouds[msg.body["rig"]] = (msg.body["points"], self.epoch_ns(msg.body["frame_stamp_ns"]))
        self.cloud_fresh = True

    def publish_clouds(self) -> None:
        if not self.cloud_fresh:
            return
        self.cloud_fresh = False
        points = np.concatenate([p for p, _ in self.clouds.values()])
        stamp = max(s for _, s in self.clouds.values())
        self.pubs["obstacles"].publish(convert.point_cloud(self.msgs, points, stamp, self.p.world_frame), stamp)

    def on_stop(self, msg: Message) -> None:
        if msg.body["state"] == "stop":
            self.stops[msg.src] = msg.body["reason"]
        else:
            self.stops.pop(msg.src, None)
        self.publish_stop()

    def on_arm_status(self, msg: Message) -> None:
        """The driver's view wins: the sources it lists hold the arm (with its reason where no request said why);
        its speed scale, and what limits SSM's when that changed."""
        b, stamp = msg.body, self.epoch_ns(msg.stamp_ns)
        if "stop" in self.pubs:
            listed = [s for s in b["stopped_by"].split(",") if s]
            self.stops = {s: self.stops.get(s, b["reason"]) for s in listed}
            self.publish_stop()
        if "ssm" in self.pubs:
            self.pubs["ssm"].publish(convert.float64(self.msgs, b["speed_scale"]), stamp)
            limit = f"{b['ssm_limit']} at {b['ssm_gap_m']:.3f} m" if b.get("ssm_limit") else ""
            if limit != self.limit_sent:
                self.pubs["ssm_limit"].publish(convert.string(self.msgs, limit), stamp)
                self.limit_sent = limit

    def publish_stop(self, force: bool = False) -> None:
        state = (bool(self.stops), "; ".join(f"{src}: {why}" for src, why in sorted(self.stops.items())))
        if state == self.stop_sent and not force:
            return
        self.stop_sent = state
        stamp = self.epoch_ns(self.node.now_ns())
        self.pubs["stop"].publish(convert.boolean(self.msgs, state[0]), stamp)
        self.pubs["reason"].publish(convert.string(self.msgs, state[1]), stamp)

    def close(self) -> None:
        self.ros.close()
