"""Arm model: the JAKA Zu7 URDF loaded with pinocchio, and its link capsules for batches of configurations."""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources

import coal
import numpy as np
import pinocchio as pin

from .checks import as_finite
from .link_kernels import chain_capsules


def jaka_zu7_urdf() -> str:
    """The packaged JAKA Zu7 URDF text (joint origins per DESIGN.md §9, one collision capsule per link)."""
    return resources.files("cease_model").joinpath("data/jaka_zu7.urdf").read_text()


@dataclass(frozen=True)
class CapsuleSpec:
    """One link capsule in its parent joint's frame: axis end points ``a``, ``b`` and ``radius``."""

    name: str
    joint: int
    a: np.ndarray
    b: np.ndarray
    radius: float


class ArmModel:
    """Kinematics of a serial arm with one collision capsule per link (cylinders in the URDF read as capsules)."""

    def __init__(self, urdf_xml: str, tcp_frame: str = "tcp") -> None:
        self.model = pin.buildModelFromXML(urdf_xml)
        self.data = self.model.createData()
        geom = pin.buildGeomFromUrdfString(self.model, urdf_xml, pin.GeometryType.COLLISION)
        self.capsules = tuple(self._capsule(obj) for obj in geom.geometryObjects)
        self.tcp_frame_id = self.model.getFrameId(tcp_frame)
        if self.tcp_frame_id >= self.model.nframes:
            raise ValueError(f"tcp_frame: no frame named {tcp_frame!r} in the URDF")
        self.lower = np.array(self.model.lowerPositionLimit)
        self.upper = np.array(self.model.upperPositionLimit)
        self.velocity_limit = np.array(self.model.velocityLimit)
        self._cap_a = np.stack([c.a for c in self.capsules])
        self._cap_b = np.stack([c.b for c in self.capsules])
        self.radii = np.array([c.radius for c in self.capsules])
        kinds = {self.model.joints[j].shortname() for j in range(1, self.model.njoints)}
        if kinds != {"JointModelRZ"}:
            raise ValueError(f"joints: the arm model handles revolute-z chains only, got {sorted(kinds)}")
        self._rot0 = np.stack([np.array(m.rotation) for m in self.model.jointPlacements])
        self._trans0 = np.stack([np.array(m.translation) for m in self.model.jointPlacements])
        self._parents = np.array(self.model.parents, np.int64)
        self._cap_joint = np.array([c.joint for c in self.capsules], np.int64)
        # the chain as the compiled kernels take it (``link_kernels.chain_capsules`` after ``q``)
        chain = (self._rot0, self._trans0, self._parents, self._cap_joint, self._cap_a, self._cap_b, self.radii)
        self.chain = tuple(np.ascontiguousarray(x) for x in chain)

    @staticmethod
    def _capsule(obj: pin.GeometryObject) -> CapsuleSpec:
        g = obj.geometry
        if not isinstance(g, coal.Cylinder | coal.Capsule):
            raise ValueError(f"collision geometry {obj.name!r}: expected a cylinder (read as capsule), got {type(g)}")
        axis = obj.placement.rotation[:, 2] * g.halfLength
        centre = obj.placement.translation
        return CapsuleSpec(obj.name, int(obj.parentJoint), centre - axis, centre + axis, float(g.radius))

    @property
    def nq(self) -> int:
        return int(self.model.nq)

    def check_configurations(self, q: np.ndarray, name: str = "q") -> np.ndarray:
        """Return ``q`` as ``(N, nq)``; reject NaN/inf, wrong width, or joints outside their limits."""
        q = as_finite(name, np.atleast_2d(q))
        if q.shape[-1] != self.nq:
            raise ValueError(f"{name}: expected {self.nq} joint values per configuration, got {q.shape[-1]}")
        bad = (q < self.lower - 1e-9) | (q > self.upper + 1e-9)
        if bad.any():
            i, j = (int(x) for x in np.argwhere(bad)[0])
            raise ValueError(
                f"{name}[{i}]: joint {j + 1} = {q[i, j]:.4f} rad outside [{self.lower[j]}, {self.upper[j]}]"
            )
        return q

    def joint_placements(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World rotations ``(N, nj, 3, 3)`` and translations ``(N, nj, 3)`` of every joint frame."""
        q = self.check_configurations(q)
        nj = self.model.njoints
        rot = np.empty((len(q), nj, 3, 3))
        trans = np.empty((len(q), nj, 3))
        for n, qn in enumerate(q):
            pin.forwardKinematics(self.model, self.data, qn)
            for j, placement in enumerate(self.data.oMi):
                rot[n, j] = placement.rotation
                trans[n, j] = placement.translation
        return rot, trans

    def capsule_segments(self, q: np.ndarray) -> np.ndarray:
        """Link capsules in the world frame for each configuration: ``(N, C, 7)`` rows ``(a, b, radius)``."""
        rot, trans = self.joint_placements(q)
        joints = [c.joint for c in self.capsules]
        r, t = rot[:, joints], trans[:, joints]
        a = np.einsum("ncij,cj->nci", r, self._cap_a) + t
        b = np.einsum("ncij,cj->nci", r, self._cap_b) + t
        radius = np.broadcast_to(self.radii, a.shape[:2])[..., None]
        return np.concatenate([a, b, radius], axis=-1)

    def capsules_at(self, q: np.ndarray) -> np.ndarray:
        """Link capsules ``(C, 7)`` of one configuration, unchecked (the planner's hot path; see ``link_kernels``)."""
        return chain_capsules(np.asarray(q, float), *self.chain)

    def tcp_positions(self, q: np.ndarray) -> np.ndarray:
        """End-effector (``tcp`` frame) positions ``(N, 3)``."""
        q = self.check_configurations(q)
        out = np.empty((len(q), 3))
        for n, qn in enumerate(q):
            pin.forwardKinematics(self.model, self.data, qn)
            out[n] = pin.updateFramePlacement(self.model, self.data, self.tcp_frame_id).translation
        return out


def load_jaka_zu7() -> ArmModel:
    """The JAKA Zu7 arm model from the packaged URDF."""
    return ArmModel(jaka_zu7_urdf())
