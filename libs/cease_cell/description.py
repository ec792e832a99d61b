"""The cell description (DESIGN.md §13): arm, rigs, static boxes, tracked parts and the method's parameters.

One description serves a real cell and a simulated one alike; what varies with the hardware is a backend named in
it (``arm.backend``, each rig's ``head``, ``camera`` and ``detector``) with its own settings, checked against the
backend's settings dataclass when the service is built (:mod:`cease_cell.registry`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cease_model.camera import PinholeCamera
from cease_model.cell import RIG_PAN_LIMITS, RIG_TILT_LIMITS
from cease_model.coos import CoosParams
from cease_model.parts import DEFAULT_PARTS, Part, part_table
from cease_model.rig import RigGeometry
from cease_model.ssm import SsmParams
from cease_model.trajectory import ArmTrajectory, JointLimits

# the method's parameters a cell starts from: DESIGN.md §9 with issue 15's detection probability and revisit time
# (`cease experiment sweep --campaign-seed 0 --n 5`), then a_max and r_p by the sweep on training campaign scenes
# 0–19 (`--campaign-seed 0 --n 10`, then 10 …19; README "Tuning"), the rest view's tie-break on scenes 20–99, the
# revisit time 1.5 → 10 s on scenes 550–649 (README "Parameters" item 8), the rest term's tail on 1220–1319 (item 15);
# one source for the tracker and the scheduler
DEFAULT_COOS = CoosParams(a_max=2.0, r_p=0.1, p_detect=0.6, revisit_tau=10.0, rest_bias=0.25, rest_tail=1.0)

# speed and separation monitoring in the campaign's cell (a sweep's `ssm.off=1`: none), the directed form with C 0
# and Z_r 2 cm (the tracked position's uncertainty is Z_d), chosen on training campaign scenes 0–19, the clouds on
# training scenes 100–149 and 300–399, their intrusion distance on 750–849, the position σ's floor on 950–1049 (README
# "Safety at scale", "Parameters")
CAMPAIGN_SSM = SsmParams(
    c=0.0, z=0.02, rate=2.0, directed=True, a_h=2.0, k_sigma=1.0, clouds=True, cloud_intrusion=True, sigma_floor=0.1
)

# the arm near people: half the JAKA Zu7's joint speed and a moderate acceleration (cobot speed for shared work)
DEFAULT_ARM_SPEED = 1.57
DEFAULT_ARM_ACCELERATION = 4.0

# the camera's mount on the head: the optical centre this far ahead of and above the tilt axis (m)
DEFAULT_CAMERA_OFFSET = (0.02, 0.0, 0.03)


@dataclass(frozen=True)
class Backend:
    """A backend of ``kind`` (arm, head, camera, detector) chosen by ``name``, its settings as the file gave them,
    and where in the file it was described (for errors)."""

    kind: str
    name: str
    settings: dict[str, Any]
    where: str


@dataclass(frozen=True)
class CameraDescription:
    backend: Backend
    width: int
    height: int
    rate_hz: float
    near: float
    far: float
    intrinsics: tuple[float, float, float, float] | None  # fx, fy, cx, cy (px, pixel centres at integers as OpenCV
    # and librealsense write them); None: read from the device
    distortion: tuple[float, ...] = ()
    fov_deg: tuple[float, float] = (72.0, 58.0)  # a camera without intrinsics (simulated, or until read)
    noise: bool = True  # simulated depth noise

    @property
    def pinhole(self) -> PinholeCamera:
        """The camera model perception and the simulator use (intrinsics when known, else the field of view)."""
        if self.intrinsics is not None:
            fx, fy, cx, cy = self.intrinsics
            return PinholeCamera.from_intrinsics(self.width, self.height, fx, fy, cx + 0.5, cy + 0.5)
        return PinholeCamera(self.width, self.height, *np.deg2rad(self.fov_deg))


@dataclass(frozen=True)
class RigDescription:
    name: str
    position: np.ndarray
    rpy: np.ndarray  # mount roll, pitch, yaw (rad)
    initial: np.ndarray  # vision state at start (rad; the simulated head's, and where a real one is sent first)
    head: Backend
    camera: CameraDescription
    detector: Backend
    camera_offset: np.ndarray = field(default_factory=lambda: np.array(DEFAULT_CAMERA_OFFSET))

    @property
    def geometry(self) -> RigGeometry:
        cam = self.camera.pinhole
        roll, pitch, yaw = (float(a) for a in self.rpy)
        return RigGeometry(
            position=self.position,
            yaw=yaw,
            roll=roll,
            pitch=pitch,
            pan_limits=RIG_PAN_LIMITS,
            tilt_limits=RIG_TILT_LIMITS,
            fov_h=cam.fov_h,
            fov_v=cam.fov_v,
            near=self.camera.near,
            far=self.camera.far,
            camera_offset=self.camera_offset,
        )


@dataclass(frozen=True)
class ArmDescription:
    urdf: str  # "jaka_zu7" (built in) or a path
    limits: JointLimits
    backend: Backend
    task: ArmTrajectory | None  # the waypoint schedule the arm works through (the planner's goals)


@dataclass(frozen=True)
class CellDescription:
    cell: str
    arm: ArmDescription
    rigs: tuple[RigDescription, ...]
    boxes: np.ndarray  # (N, 6) min xyz, max xyz
    box_names: tuple[str, ...]
    parts: tuple[Part, ...] = DEFAULT_PARTS
    people: int = 1  # how many people the tracker keeps parts for
    coos: CoosParams = DEFAULT_COOS
    params: dict[str, dict[str, Any]] = field(default_factory=dict)  # service → its parameter table
    simulated: bool = False  # a scenario supplies the world (people, the sim backends' truth)

    @property
    def rig_names(self) -> tuple[str, ...]:
        return tuple(r.name for r in self.rigs)

    def rig(self, name: str) -> RigDescription:
        for r in self.rigs:
            if r.name == name:
                return r
        raise ValueError(f"instance: no rig {name!r} in the cell (rigs: {list(self.rig_names)})")

    def part_table(self, attribute: str) -> dict[int, float]:
        """``{part id: radius | surface_offset}`` for every tracked person."""
        return part_table(self.parts, self.people, attribute)
