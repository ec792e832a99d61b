"""Perception (one per rig): depth image + camera pose at capture time → per-part measurements (the rig's detector
backend, on every pixel with a depth) and, after the robot self-filter by the arm model, safe-region visibility and
a voxel-downsampled obstacle cloud.
Frames come from whichever camera the rig names (``frame_source``)."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from cease_model.arm import ArmModel
from cease_model.camera import PinholeCamera
from cease_model.depth_processing import (
    arm_capsules,
    back_project,
    self_filter_mask,
    visible_cells,
    voxel_downsample,
)
from cease_model.geometry import quaternion
from cease_model.rig import RigGeometry
from cease_model.safe_region import SafeRegionGrid
from cease_runtime.bus import Message, Node

from .detectors import Detector


@dataclass(frozen=True)
class FrameInput:
    """The key perception takes frames from: ``service/instance/topic`` with its schema."""

    service: str
    instance: str
    topic: str
    schema: str


@dataclass(frozen=True)
class PerceptionParams:
    rig: str
    geometry: RigGeometry
    camera: PinholeCamera
    frames: FrameInput
    padding_offset: float = 0.03
    padding_scale: float = 1.0
    voxel: float = 0.02  # the planner's octomap_resolution
    cloud_every: int = 3
    d_max: float = 3.0


class Perception:
    def __init__(
        self, node: Node, params: PerceptionParams, arm: ArmModel, grid: SafeRegionGrid, detector: Detector
    ) -> None:
        self.node, self.p, self.arm, self.grid, self.detector = node, params, arm, grid, detector
        self.angles: np.ndarray | None = None
        self.q: np.ndarray | None = None
        self.frames = 0
        self.stamps: deque[int] = deque(maxlen=8)  # the latest frames' capture times (a detector's delayed output)
        self._camera: tuple[tuple | None, PinholeCamera] = (None, params.camera)
        self._pose: tuple[bytes, tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None
        node.subscribe("servo_driver", params.rig, "head_angles", "cease/head_angles/v1", self.on_angles)
        node.subscribe("arm_driver", "main", "joint_state", "cease/joint_state/v1", self.on_joint_state)
        f = params.frames
        node.subscribe(f.service, f.instance, f.topic, f.schema, self.on_frame)

    def on_angles(self, msg: Message) -> None:
        self.angles = self.p.geometry.check_states(msg.body["angles"], "angles")

    def on_joint_state(self, msg: Message) -> None:
        self.q = self.arm.check_configurations(msg.body["q"])[0]

    def on_frame(self, msg: Message) -> None:
        if self.angles is None or self.q is None:
            return  # no pose or arm state yet: nothing can be said about this frame
        p, cam = self.p, self.camera_for(msg.body)
        depth = msg.body["depth"]
        if depth.shape != (cam.height, cam.width):
            raise ValueError(f"depth: shape {depth.shape}, expected {(cam.height, cam.width)}")
        stamp = msg.body.get("stamp_ns", msg.stamp_ns)  # a real camera's capture time, else the frame's envelope
        rot, centre, quat = self.camera_pose()
        robot = self_filter_mask(
            cam, depth, rot, centre, arm_capsules(self.arm, self.q), p.padding_offset, p.padding_scale
        )
        seen = depth > 0
        valid = seen & ~robot
        # a part the detector finds is a person's, wherever it lies: a hand resting on a link sits inside the self
        # filter's padding, and the filter is for the arm's own points in the cloud and the map (README, Decisions)
        meas = self.detector.measure(msg.body, depth, seen, rot, centre)
        self.stamps.append(stamp)
        measured = self.stamps[-1 - min(meas.frames_late, len(self.stamps) - 1)]  # the frame they come from
        body = {
            "rig": p.rig,
            "ids": meas.ids,
            "positions": meas.positions,
            "covariances": meas.covariances,
            "pixels": meas.pixels,
            "camera_position": centre,
            "camera_quaternion": quat,
            "frame_stamp_ns": measured,
        }
        if meas.directions is not None:
            body |= {"directions": meas.directions, "direction_var": meas.direction_var}
        self.node.publish("observations", "cease/observations/v1", body)
        cells, free = visible_cells(self.grid, cam, depth, robot, rot, p.d_max)
        self.node.publish("visibility", "cease/visibility/v1", {"rig": p.rig, "cells": cells, "free_depth": free})
        self.frames += 1
        if self.frames % p.cloud_every == 0:
            cloud = voxel_downsample(back_project(cam, depth, rot, centre, valid), p.voxel).astype(np.float32)
            body = {"rig": p.rig, "points": cloud, "camera_position": centre, "frame_stamp_ns": stamp}
            self.node.publish("obstacle_cloud", "cease/obstacle_cloud/v1", body)

    def camera_pose(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The camera's rotation, centre and quaternion ``(x, y, z, w)`` at the head angles (kept while they hold)."""
        key = self.angles.dtype.str.encode() + self.angles.tobytes()
        if self._pose is None or self._pose[0] != key:
            rot, centre = self.p.geometry.camera_pose(self.angles)
            self._pose = (key, (rot, centre, quaternion(rot)))
        return self._pose[1]

    def camera_for(self, body: dict) -> PinholeCamera:
        """The description's camera, or the one an RGB-D frame's intrinsics describe (read from the device; pixel
        centres at integers there, at +0.5 in our camera model)."""
        if "fx" not in body:
            return self.p.camera
        h, w = body["depth"].shape
        key = (w, h, body["fx"], body["fy"], body["cx"], body["cy"])
        if self._camera[0] != key:
            cam = PinholeCamera.from_intrinsics(w, h, body["fx"], body["fy"], body["cx"] + 0.5, body["cy"] + 0.5)
            self._camera = (key, cam)
        return self._camera[1]
