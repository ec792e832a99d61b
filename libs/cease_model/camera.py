"""Pinhole depth camera: intrinsics from the field of view, pixel rays, projection (body frame x fwd, y left, z up)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .checks import check_positive


@dataclass(frozen=True)
class PinholeCamera:
    """``width × height`` pixels over ``fov_h × fov_v`` (radians); row 0 is the top, column 0 the left.

    ``intrinsics`` ``(fx, fy, cx, cy)`` in pixels (a calibrated camera) replace those derived from the field of view
    (principal point at the centre); build such a camera with :meth:`from_intrinsics`."""

    width: int = 160
    height: int = 120
    fov_h: float = np.deg2rad(72.0)
    fov_v: float = np.deg2rad(58.0)
    intrinsics: tuple[float, float, float, float] | None = None
    rays: np.ndarray = field(init=False, repr=False)
    unit_rays: np.ndarray = field(init=False, repr=False)
    axial: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.width < 8 or self.height < 8:
            raise ValueError(f"camera: at least 8×8 pixels, got {self.width}×{self.height}")
        check_positive("camera.fov_h", self.fov_h)
        check_positive("camera.fov_v", self.fov_v)
        if self.intrinsics is not None:
            for name, v in zip(("fx", "fy", "cx", "cy"), self.intrinsics, strict=True):
                check_positive(f"camera.{name}", v)
        u = np.arange(self.width) + 0.5
        v = np.arange(self.height) + 0.5
        uu, vv = np.meshgrid(u, v)
        # body frame: x forward, y left (column grows right → −y), z up (row grows down → −z)
        rays = np.stack([np.ones_like(uu), -(uu - self.cx) / self.fx, -(vv - self.cy) / self.fy], axis=-1)
        norm = np.linalg.norm(rays, axis=-1)
        object.__setattr__(self, "rays", rays)  # unit x: depth along the optical axis scales them to points
        object.__setattr__(self, "unit_rays", rays / norm[..., None])
        object.__setattr__(self, "axial", 1.0 / norm)  # depth per unit distance along each ray

    @classmethod
    def from_intrinsics(cls, width: int, height: int, fx: float, fy: float, cx: float, cy: float) -> PinholeCamera:
        """A calibrated camera; its field of view is the span the image covers about the optical axis."""
        for name, v in (("fx", fx), ("fy", fy)):
            check_positive(f"camera.{name}", v)
        fov_h = float(np.arctan(cx / fx) + np.arctan((width - cx) / fx))
        fov_v = float(np.arctan(cy / fy) + np.arctan((height - cy) / fy))
        return cls(width, height, fov_h, fov_v, (float(fx), float(fy), float(cx), float(cy)))

    @property
    def fx(self) -> float:
        return self.intrinsics[0] if self.intrinsics else 0.5 * self.width / np.tan(self.fov_h / 2)

    @property
    def fy(self) -> float:
        return self.intrinsics[1] if self.intrinsics else 0.5 * self.height / np.tan(self.fov_v / 2)

    @property
    def cx(self) -> float:
        return self.intrinsics[2] if self.intrinsics else 0.5 * self.width

    @property
    def cy(self) -> float:
        return self.intrinsics[3] if self.intrinsics else 0.5 * self.height

    def project(self, p_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pixel column, row (floats) and depth ``x`` of body-frame points ``(..., 3)``."""
        x = p_cam[..., 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = self.cx - self.fx * p_cam[..., 1] / x
            v = self.cy - self.fy * p_cam[..., 2] / x
        return u, v, x

    def depth_noise_sigma(self, z: np.ndarray, baseline: float = 0.050, subpixel: float = 0.08) -> np.ndarray:
        """D435-like depth noise ``σ_z = z² · subpixel / (f_px · baseline)`` (DESIGN.md §9)."""
        return np.asarray(z) ** 2 * subpixel / (self.fx * baseline)

    def depth_noise_factors(self, baseline: float = 0.050, subpixel: float = 0.08) -> tuple[np.float32, float, bool]:
        """``(a, b, single)``: :meth:`depth_noise_sigma` of a float32 image is ``float32(z² · a) / b``, rounded to
        float32 where ``single`` (a Python ``f_x`` takes the array's type; numpy's float64 makes it float64)."""
        b = self.fx * baseline
        single = np.result_type(np.float32, b) == np.float32
        return np.float32(subpixel), float(np.float32(b) if single else b), bool(single)
