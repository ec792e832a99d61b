"""Pan-tilt rig geometry: camera pose from a vision state, aiming, the frustum test and occlusion by the arm.

Frames (DESIGN.md §7): world = arm base, z up. A rig's pivot is the end of its pan link. Vision state
``s = (θ1, θ2)``: θ1 pans about the rig's z axis, θ2 tilts about the rotated y axis (positive looks down). The
camera body frame has x forward (optical axis), y left, z up; at ``s = 0`` it is the rig base frame, which is the
world frame turned by the mount's ``Rz(yaw) Ry(pitch) Rx(roll)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .checks import as_finite, check_positive
from .geometry import rot_x, rot_y, rot_z, segment_segment_distance


@dataclass(frozen=True)
class RigGeometry:
    """One active-vision head: placement, servo limits, camera intrinsics-level parameters (SI, radians)."""

    position: np.ndarray
    yaw: float = 0.0
    pan_limits: tuple[float, float] = (-np.pi, np.pi)
    tilt_limits: tuple[float, float] = (-np.pi / 2, np.pi / 2)
    fov_h: float = np.deg2rad(72.0)
    fov_v: float = np.deg2rad(58.0)
    near: float = 0.11
    far: float = 3.0
    camera_offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    roll: float = 0.0  # a mount that is not level (rad); yaw alone keeps the closed forms below
    pitch: float = 0.0

    @property
    def level(self) -> bool:
        return self.roll == 0.0 and self.pitch == 0.0

    @property
    def mount(self) -> np.ndarray:
        """World rotation of the rig base frame."""
        return rot_z(self.yaw) @ rot_y(self.pitch) @ rot_x(self.roll)

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", as_finite("rig.position", self.position, (3,)))
        object.__setattr__(self, "camera_offset", as_finite("rig.camera_offset", self.camera_offset, (3,)))
        for name in ("yaw", "roll", "pitch"):
            as_finite(f"rig.{name}", getattr(self, name))
        for name in ("fov_h", "fov_v", "near", "far"):
            check_positive(f"rig.{name}", getattr(self, name))
        if self.near >= self.far:
            raise ValueError(f"rig.near: {self.near} must be below rig.far {self.far}")
        for name in ("pan_limits", "tilt_limits"):
            lo, hi = as_finite(f"rig.{name}", getattr(self, name), (2,))
            if lo >= hi:
                raise ValueError(f"rig.{name}: lower {lo} must be below upper {hi}")
        if self.fov_h >= np.pi or self.fov_v >= np.pi:
            raise ValueError(f"rig.fov: field of view must be below 180°, got {self.fov_h}, {self.fov_v}")

    @property
    def lower(self) -> np.ndarray:
        return np.array([self.pan_limits[0], self.tilt_limits[0]])

    @property
    def upper(self) -> np.ndarray:
        return np.array([self.pan_limits[1], self.tilt_limits[1]])

    def check_states(self, states: np.ndarray, name: str = "vision_state") -> np.ndarray:
        """Return vision states ``(..., 2)``; reject NaN/inf and angles outside the servo limits."""
        s = as_finite(name, states)
        if s.shape[-1] != 2:
            raise ValueError(f"{name}: expected (..., 2) (pan, tilt), got shape {s.shape}")
        bad = (s < self.lower - 1e-9) | (s > self.upper + 1e-9)
        if bad.any():
            idx = tuple(int(i) for i in np.argwhere(bad)[0])
            axis = ("pan", "tilt")[idx[-1]]
            raise ValueError(f"{name}{list(idx[:-1])}: {axis} {s[idx]:.4f} rad outside servo limits")
        return s

    def clip(self, states: np.ndarray) -> np.ndarray:
        """Clip vision states to the servo limits."""
        return np.clip(states, self.lower, self.upper)

    def camera_rotation(self, states: np.ndarray) -> np.ndarray:
        """World rotation of the camera body frame, ``R = M Rz(θ1) Ry(θ2)`` (``M`` the mount), ``(..., 3, 3)``."""
        states = np.asarray(states, dtype=float)
        if self.level:
            return rot_z(self.yaw + states[..., 0]) @ rot_y(states[..., 1])
        return self.mount @ rot_z(states[..., 0]) @ rot_y(states[..., 1])

    def camera_pose(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Camera pose ``(R (..., 3, 3), centre (..., 3))`` in the world frame for vision states ``(..., 2)``."""
        rot = self.camera_rotation(states)
        return rot, self.position + rot @ self.camera_offset

    def direction(self, states: np.ndarray) -> np.ndarray:
        """Unit optical-axis direction in the world frame, ``(..., 3)``: the first column of :meth:`camera_rotation`,
        ``(cos θ2 cos ψ, cos θ2 sin ψ, −sin θ2)`` with ``ψ = yaw + θ1``."""
        states = np.asarray(states, dtype=float)
        if not self.level:
            return self.camera_rotation(states)[..., :, 0]
        psi, tilt = self.yaw + states[..., 0], states[..., 1]
        return np.stack([np.cos(tilt) * np.cos(psi), np.cos(tilt) * np.sin(psi), -np.sin(tilt)], axis=-1)

    def aim(self, points: np.ndarray) -> np.ndarray:
        """Vision states ``(..., 2)`` aiming the optical axis from the pivot at world ``points``, clipped to limits."""
        d = as_finite("aim.points", points) - self.position
        if not self.level:
            d = d @ self.mount  # into the rig base frame
            pan = np.arctan2(d[..., 1], d[..., 0])
        else:
            pan = np.arctan2(d[..., 1], d[..., 0]) - self.yaw
        pan = (pan + np.pi) % (2 * np.pi) - np.pi
        tilt = np.arctan2(-d[..., 2], np.hypot(d[..., 0], d[..., 1]))
        return self.clip(np.stack([pan, tilt], axis=-1))

    def to_camera(self, states: np.ndarray, points: np.ndarray) -> np.ndarray:
        """World points in the camera body frame: ``states (..., 2)`` with point sets ``(..., K, 3)`` → ``(..., K, 3)``.

        ``p_cam = Rᵀ (p − pivot) − offset`` as one batched ``(K, 3) @ (3, 3)`` product per state.
        """
        rel = np.asarray(points, dtype=float) - self.position
        return rel @ self.camera_rotation(states) - self.camera_offset

    def in_frustum(self, states: np.ndarray, points: np.ndarray) -> np.ndarray:
        """True where a point lies in the camera's viewing pyramid (H × V FOV) between ``near`` and ``far``.

        ``states (..., 2)`` with point sets ``(..., K, 3)`` → ``(..., K)``.
        """
        p = self.to_camera(states, points)
        x = p[..., 0]
        return (
            (x >= self.near)
            & (x <= self.far)
            & (np.abs(p[..., 1]) <= x * np.tan(self.fov_h / 2))
            & (np.abs(p[..., 2]) <= x * np.tan(self.fov_v / 2))
        )


def ray_occluded(origins: np.ndarray, points: np.ndarray, capsules: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """True where the sight line ``origin → point`` passes through any capsule (DESIGN.md §8.7).

    ``origins``/``points``: ``(..., 3)``; ``capsules``: ``(..., C, 7)`` rows ``(a, b, radius)``, broadcast against
    ``points[..., None, :]``. ``margin`` shrinks the capsules (positive) or inflates them (negative).
    """
    o, p = origins[..., None, :], points[..., None, :]
    d = segment_segment_distance(o, p, capsules[..., 0:3], capsules[..., 3:6])
    return np.any(d < capsules[..., 6] - margin, axis=-1)
