"""OUE law for known SCEs (paper §IV-C-1): state propagation, covariance growth and the certainty rules.

Functions work on raw arrays and broadcast over leading axes (candidates, SCEs), so the COOS rollout can run
them for every candidate at once; :func:`oue_step` applies one step to an :class:`~cease_model.sce.SCEs` batch.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .checks import as_finite, check_positive, check_spd
from .geometry import rodrigues_rotate
from .sce import COV_O, COV_V, COV_W, COV_X, SCEs, certainty


def propagate_state(
    x: np.ndarray, o: np.ndarray, v: np.ndarray, w: np.ndarray, t: float
) -> tuple[np.ndarray, np.ndarray]:
    """Paper eq. (state_update): ``x' = x + t v``; ``o'`` = Rodrigues rotation of ``o`` by ``θ = ‖ω‖ t`` about ω.

    Velocity and angular velocity are constant, so only ``(x', o')`` are returned.
    """
    return x + t * v, rodrigues_rotate(o, w, t)


def grow_covariance(cov: np.ndarray, t: float, observed: np.ndarray, a_max: float) -> np.ndarray:
    """Paper eq. (covariance_update) with DESIGN.md §8.3 (isotropic ``t² a_max² I₃`` instead of ``t² a aᵀ``).

    ``Σ_v' = Σ_v + (1 − O) t² a_max² I``, ``Σ_x' = Σ_x + (1 − O) t² Σ_v`` (the old Σ_v); Σ_o, Σ_ω constant.
    ``cov``: ``(..., 4, 3, 3)``; ``observed``: bool ``(...)``.
    """
    miss = (1.0 - np.asarray(observed, dtype=float))[..., None, None]
    out = cov.copy()
    out[..., COV_V, :, :] = cov[..., COV_V, :, :] + miss * (t**2 * a_max**2) * np.eye(3)
    out[..., COV_X, :, :] = cov[..., COV_X, :, :] + miss * t**2 * cov[..., COV_V, :, :]
    return out


def fuse_position(cov: np.ndarray, meas_cov: np.ndarray, observed: np.ndarray) -> np.ndarray:
    """Expected position covariance after a valid observation: ``Σ_x' = (Σ_x⁻¹ + R⁻¹)⁻¹`` where ``observed``.

    The OUE law stops growth on a valid observation; the measurement itself (covariance ``R``, ``(..., 3, 3)``)
    brings Σ_x down as the tracker's Kalman update would.
    """
    sx = cov[..., COV_X, :, :]
    fused = np.linalg.inv(np.linalg.inv(sx) + np.linalg.inv(meas_cov))
    out = cov.copy()
    out[..., COV_X, :, :] = np.where(np.asarray(observed)[..., None, None], fused, sx)
    return out


def invalid_observation_covariance(cov: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Covariances of ``x*`` and ``o*`` (paper eqs. for the natural evolution): ``Σ_x + t² Σ_v``, ``Σ_o + t² Σ_ω``."""
    return (
        cov[..., COV_X, :, :] + t**2 * cov[..., COV_V, :, :],
        cov[..., COV_O, :, :] + t**2 * cov[..., COV_W, :, :],
    )


def certainty_update(
    prev_cov: np.ndarray, new_cov: np.ndarray, t: float, observed: np.ndarray, r_p: float, r_o: float
) -> np.ndarray:
    """Certainty after one step (paper eqs. for ``u``).

    Valid observation: ``u = p(x̄)p(ō)`` from the updated estimate's covariance ``new_cov``. Invalid: the natural
    evolution ``u = p(x̄*)p(ō*)``, ``x* ~ N(x + v t, Σ_x + t²Σ_v)``, ``o* ~ N(o, Σ_o + t²Σ_ω)`` from ``prev_cov``.
    Uses the conservative certainty bound (the vectorised hot path).
    """
    natural = prev_cov.copy()
    natural[..., COV_X, :, :], natural[..., COV_O, :, :] = invalid_observation_covariance(prev_cov, t)
    return np.where(np.asarray(observed, dtype=bool), certainty(new_cov, r_p, r_o), certainty(natural, r_p, r_o))


def oue_step(
    sces: SCEs,
    t: float,
    observed: np.ndarray,
    meas_cov: np.ndarray,
    a_max: float,
    r_p: float,
    r_o: float,
) -> SCEs:
    """One step of ``f(E, O)``: propagate states, grow or fuse covariances, update certainty (paper §IV-C-1)."""
    check_positive("t", t)
    check_positive("a_max", a_max)
    observed = np.asarray(observed, dtype=bool).reshape(len(sces))
    meas_cov = check_spd("meas_cov", as_finite("meas_cov", np.broadcast_to(meas_cov, (len(sces), 3, 3))))
    x, o = propagate_state(sces.x, sces.o, sces.v, sces.w, t)
    grown = grow_covariance(sces.cov, t, observed, a_max)
    cov = fuse_position(grown, meas_cov, observed)
    u = certainty_update(sces.cov, cov, t, observed, r_p, r_o)
    return replace(sces, x=x, o=o, cov=cov, u=u)


def variance_bound_step(
    lam_x: np.ndarray, lam_v: np.ndarray, t: float, observed: np.ndarray, a_max: float, meas_var: float
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`grow_covariance` then :func:`fuse_position` on upper bounds of ``λ_max(Σ_x)``, ``λ_max(Σ_v)``.

    Unobserved: ``λ_v' = λ_v + t² a_max²``, ``λ_x' = λ_x + t² λ_v`` (Weyl's inequality; equality for isotropic Σ).
    Observed: ``λ_x' = λ_x σ² / (λ_x + σ²)`` for measurement variance σ² (the largest eigenvalue of the fusion).
    The COOS rollout runs this elementwise on ``(candidates, SCEs)`` instead of 3×3 algebra; the certainty from
    ``λ_x'`` (:func:`~cease_model.sce.chi2_3_cdf` of ``r_p²/λ_x'``) is the conservative bound of DESIGN.md §8.6.
    """
    obs = np.asarray(observed, dtype=bool)
    grown_x = lam_x + t**2 * lam_v
    fused_x = lam_x * meas_var / (lam_x + meas_var)
    return np.where(obs, fused_x, grown_x), np.where(obs, lam_v, lam_v + t**2 * a_max**2)


def expected_variance_step(
    lam_x: np.ndarray, lam_v: np.ndarray, t: float, detect: np.ndarray, a_max: float, meas_var: float
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`variance_bound_step` in expectation over the detector: a look at a part finds it only with
    probability ``detect`` (0 where it is not in view), so the bounds are the ``detect``-weighted mean of the fused
    and the grown ones. ``detect`` 1 (a perfect detector) or 0 is :func:`variance_bound_step` exactly."""
    d = np.asarray(detect, dtype=float)
    fused_x = lam_x * meas_var / (lam_x + meas_var)
    return d * fused_x + (1.0 - d) * (lam_x + t**2 * lam_v), lam_v + (1.0 - d) * t**2 * a_max**2
