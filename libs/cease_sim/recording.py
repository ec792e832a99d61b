"""A rerun recording of a simulated run: scene, camera frusta, depth images, SCEs coloured by CPE, safe regions."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rerun as rr

from cease_cell.assembly import Assembly
from cease_model.geometry import unit
from cease_model.safe_region import SEEN
from cease_runtime.bus import Message, Node, QoS


def _capsules(rec: rr.RecordingStream, path: str, caps: np.ndarray, color: tuple[int, int, int]) -> None:
    """Log capsules ``(N, 7)`` (rerun's capsules run along +z from their translation)."""
    a, b, r = caps[:, 0:3], caps[:, 3:6], caps[:, 6]
    axis = b - a
    length = np.linalg.norm(axis, axis=1)
    z = np.array([0.0, 0.0, 1.0])
    d = np.where(length[:, None] > 1e-9, unit(axis), z)
    cross = np.cross(z, d)
    w = 1.0 + d @ z
    quat = np.concatenate([cross, w[:, None]], axis=1)
    flip = w < 1e-9  # pointing down: half a turn about x
    quat[flip] = [1.0, 0.0, 0.0, 0.0]
    quat = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    rec.log(path, rr.Capsules3D(lengths=length, radii=r, translations=a, quaternions=quat, colors=[color]))


class Recorder:
    """Subscribes to the cell's topics and logs them to an ``.rrd`` file (simulated time on timeline ``sim``)."""

    def __init__(
        self, node: Node, cell: Assembly, path: Path | None, image_every: int = 6, region_every: int = 5
    ) -> None:
        """``path``: the ``.rrd`` to write; ``None`` spawns a viewer instead."""
        self.node, self.cell, self.image_every, self.region_every = node, cell, image_every, region_every
        sc = cell.world
        policy = cell.cell.params.get("scheduler", {}).get("policy", "cease")
        self.rec = rr.RecordingStream("cease", recording_id=f"{sc.name}-{policy}-{cell.seed}")
        if path is None:
            self.rec.spawn()
        else:
            self.rec.save(str(path))
        desc = cell.cell
        for rig in desc.rigs:
            cam = rig.camera.pinhole
            self.rec.log(
                f"world/rigs/{rig.name}/camera",
                rr.Pinhole(
                    focal_length=[cam.fx, cam.fy],
                    resolution=[cam.width, cam.height],
                    camera_xyz=rr.ViewCoordinates.FLU,
                    image_plane_distance=0.3,
                ),
                static=True,
            )
        if len(desc.boxes):
            lo, hi = desc.boxes[:, :3], desc.boxes[:, 3:]
            self.rec.log("world/boxes", rr.Boxes3D(mins=lo, sizes=hi - lo, labels=list(desc.box_names)), static=True)
        self.counts: dict[str, int] = {}
        node.subscribe("sim_world", "main", "frame/*", "cease/frame/v1", self.on_frame)
        node.subscribe("servo_driver", "*", "head_angles", "cease/head_angles/v1", self.on_angles)
        node.subscribe("tracker", "main", "sces", "cease/sces/v1", self.on_sces)
        node.subscribe("tracker", "main", "safe_region/*", "cease/safe_region/v1", self.on_region)
        node.subscribe("arm_driver", "main", "joint_state", "cease/joint_state/v1", self.on_joint_state)
        node.subscribe("arm_driver", "main", "arm_status", "cease/arm_status/v1", self.on_arm_status, QoS.COMMAND)
        self.ssm_limit: str | None = None  # the first status logs what limits the arm, if anything
        node.timer(0.1, self.log_people)

    def _time(self, msg: Message | None = None) -> None:
        t = (msg.stamp_ns if msg is not None else self.node.now_ns()) * 1e-9
        self.rec.set_time("sim", duration=t)

    def _every(self, key: str, n: int) -> bool:
        self.counts[key] = self.counts.get(key, -1) + 1
        return self.counts[key] % n == 0

    def on_frame(self, msg: Message) -> None:
        rig = msg.body["rig"]
        if self._every(f"frame/{rig}", self.image_every):
            self._time(msg)
            self.rec.log(f"world/rigs/{rig}/camera/depth", rr.DepthImage(msg.body["depth"], meter=1.0))

    def on_angles(self, msg: Message) -> None:
        rig = msg.body["rig"]
        if not self._every(f"angles/{rig}", 5):
            return
        geom = self.cell.coos.rigs[self.cell.cell.rig_names.index(rig)]
        rot, centre = geom.camera_pose(msg.body["angles"])
        self._time(msg)
        self.rec.log(f"world/rigs/{rig}/camera", rr.Transform3D(translation=centre, mat3x3=rot))

    def on_sces(self, msg: Message) -> None:
        b = msg.body
        self._time(msg)
        red = (np.clip(b["cpe"], 0, 1) * 255).astype(np.uint8)
        colors = np.stack([red, 255 - red, np.full_like(red, 60)], axis=1)
        labels = [f"{i} u={u:.2f} cpe={c:.2f}" for i, u, c in zip(b["ids"], b["u"], b["cpe"], strict=True)]
        self.rec.log("world/sces", rr.Points3D(b["x"], radii=b["radius"], colors=colors, labels=labels))
        self.rec.log("cpe", rr.Scalars(b["cpe_total"]))

    def on_region(self, msg: Message) -> None:
        rig = msg.body["rig"]
        if not self._every(f"region/{rig}", self.region_every):
            return
        grid = self.cell.grids[rig]
        depth, reason = msg.body["depth"], msg.body["reason"]
        shrunk = (reason != SEEN) & (depth < self.cell.cell.coos.d_max)
        points = grid.rig.position + grid.directions[shrunk] * depth[shrunk, None]
        self._time(msg)
        self.rec.log(f"world/rigs/{rig}/safe_region", rr.Points3D(points, radii=0.01, colors=[[255, 170, 0]]))

    def on_joint_state(self, msg: Message) -> None:
        if self._every("arm", 5):
            self._time(msg)
            _capsules(self.rec, "world/arm", self.cell.arm.capsule_segments(msg.body["q"])[0], (120, 120, 200))

    def on_arm_status(self, msg: Message) -> None:
        """The speed scale, and what limits SSM's whenever that changes (a text log: "why is the arm slow")."""
        self._time(msg)
        self.rec.log("arm/speed_scale", rr.Scalars(msg.body["speed_scale"]))
        limit = msg.body.get("ssm_limit")  # absent with SSM off: nothing to report
        if limit is not None and limit != self.ssm_limit:
            gap = msg.body.get("ssm_gap_m")
            text = f"SSM limited by {limit}, {gap:.3f} m away" if limit else "SSM: nothing limits the arm"
            self.rec.log("arm/ssm_limit", rr.TextLog(text))
            self.ssm_limit = limit

    def log_people(self) -> None:
        caps, _ = self.cell.world.shapes(self.node.now())
        if len(caps):
            self._time()
            _capsules(self.rec, "world/people", caps, (230, 190, 150))

    def close(self) -> None:
        self.rec.flush()
        self.rec.disconnect()
