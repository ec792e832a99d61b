"""Per-part tracking: a constant-velocity Kalman filter consistent with the OUE law, and the CPE of tracked SCEs.

The prediction adds ``t² a² I`` to the velocity covariance and propagates the position by ``x + v t`` — the OUE
growth of eq. (covariance_update) with DESIGN.md §8.3 — keeping the position–velocity cross-covariance the paper
drops, so a position measurement also corrects the velocity.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .checks import check_spd
from .cpe import collision_steps, combine_cpe, poe, worst_case_steps
from .sce import SCEs, certainty


@dataclass
class TrackState:
    """State ``[x, v]`` (6,) and covariance (6, 6) of one tracked part, when it was last measured and until when it
    is taken to manoeuvre."""

    mean: np.ndarray
    cov: np.ndarray
    stamp: float
    last_seen: float
    manoeuvring_until: float = -np.inf  # predictions until then use the manoeuvre's acceleration (track_update)


_EYE3, _EYE6 = np.eye(3), np.eye(6)
_H = _EYE6[:3].copy()  # a position measurement of the state [x, v]


def kf_predict(mean: np.ndarray, cov: np.ndarray, t: float, a_max: float) -> tuple[np.ndarray, np.ndarray]:
    """``x' = x + t v``; ``P' = F P Fᵀ + diag(0, t² a_max² I)`` (eq. covariance_update with the cross terms)."""
    f = _EYE6.copy()
    f[:3, 3:] = t * _EYE3
    q = np.zeros((6, 6))
    q[3:, 3:] = (t * a_max) ** 2 * _EYE3
    return f @ mean, f @ cov @ f.T + q


def kf_update(mean: np.ndarray, cov: np.ndarray, z: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Kalman update with a position measurement ``z`` of covariance ``r`` (Joseph form, stays symmetric PD)."""
    h = _H
    s = h @ cov @ h.T + r
    k = np.linalg.solve(s, h @ cov).T
    i_kh = _EYE6 - k @ h
    new_cov = i_kh @ cov @ i_kh.T + k @ r @ k.T
    return mean + k @ (z - h @ mean), 0.5 * (new_cov + new_cov.T)


def track_update(
    state: TrackState,
    z: np.ndarray,
    r: np.ndarray,
    t: float,
    a_max: float,
    gate: float,
    manoeuvre: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> TrackState | None:
    """``state`` predicted to ``t`` (:func:`kf_predict`) and updated with the measurement ``z`` (covariance ``r``),
    or ``None`` when ``z`` lies beyond ``gate`` (Mahalanobis²) of the prediction; a frame older than the track's last
    update is fused at that update's time. Not in the paper: ``manoeuvre = (d², a, hold)`` — a measurement beyond
    ``d²`` of the prediction (a hand setting off) makes the predictions of the next ``hold`` s grow at acceleration
    ``a`` instead of ``a_max``, so the velocity follows the hand sooner, while a still hand's track stays smooth
    (maneuver detection with noise-level switching); ``d²`` 0: off."""
    on, a_high, hold = manoeuvre
    a = max(a_high, a_max) if t < state.manoeuvring_until else a_max
    mean, cov = kf_predict(state.mean, state.cov, max(t - state.stamp, 0.0), a)
    innovation = z - mean[:3]
    d2 = innovation @ np.linalg.solve(cov[:3, :3] + r, innovation)
    if d2 > gate:
        return None
    until = t + hold if 0.0 < on < d2 else state.manoeuvring_until
    t = max(t, state.stamp)
    return TrackState(*kf_update(mean, cov, z, r), t, t, until)


def mirror_swapped(
    priors: tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]],
    measured: tuple[tuple[np.ndarray, np.ndarray] | None, tuple[np.ndarray, np.ndarray] | None],
) -> bool:
    """Not in the paper: whether the measurements ``(z, r)`` labelled with a left/right pair of parts fit the pair's
    predicted tracks ``(mean, cov)`` better exchanged — a pose detector's left/right confusion. Compares the Gaussian
    negative log-likelihoods ``d² + ln|S|`` (``S = P + r``) summed over the pair's measurements (either may be
    ``None``), so a track that has grown uncertain does not take its counterpart's measurements."""

    def nll(prior: tuple[np.ndarray, np.ndarray], z: np.ndarray, r: np.ndarray) -> float:
        s = prior[1][:3, :3] + r
        d = z - prior[0][:3]
        return float(d @ np.linalg.solve(s, d) + np.linalg.slogdet(s)[1])

    pairs = [(k, m) for k, m in enumerate(measured) if m is not None]
    direct = sum(nll(priors[k], *m) for k, m in pairs)
    return sum(nll(priors[1 - k], *m) for k, m in pairs) < direct


def new_track(z: np.ndarray, r: np.ndarray, stamp: float, sigma_v: float) -> TrackState:
    """A track at a first measurement: position from it, velocity 0 with standard deviation ``sigma_v``."""
    cov = np.zeros((6, 6))
    cov[:3, :3] = check_spd("measurement covariance", r)
    cov[3:, 3:] = sigma_v**2 * np.eye(3)
    return TrackState(np.concatenate([z, np.zeros(3)]), cov, stamp, stamp)


def beyond_reach(z: np.ndarray, z_cov: np.ndarray, body: np.ndarray, body_cov: np.ndarray, reach: float) -> bool:
    """Whether a part at ``z`` (covariance ``z_cov``) lies more than ``reach`` from its person's Body centre ``body``
    (covariance ``body_cov``) by over 3 standard deviations of their distance: it cannot be that person's part (a
    false detection, or a track that coasted away). Not in the paper (README "Decisions", issue 15)."""
    d = np.asarray(z, float) - np.asarray(body, float)
    dist = float(np.linalg.norm(d))
    if dist <= reach:
        return False
    u = d / dist
    return dist - reach > 3.0 * float(np.sqrt(max(u @ (np.asarray(z_cov) + np.asarray(body_cov)) @ u, 0.0)))


def tracks_to_sces(
    tracks: list[TrackState],
    radius: np.ndarray,
    sigma_o: float,
    sigma_w: float,
    r_p: float,
    r_o: float,
    orientations: list[tuple[np.ndarray, np.ndarray, float, float] | None] | None = None,
) -> SCEs:
    """SCEs from tracks: position, velocity and their covariance blocks, certainty from the covariance (bound).
    ``orientations[n]``: part ``n``'s estimated ``(o, ω, σ_o², σ_ω²)`` (:func:`cease_model.orientation.limb_predict`);
    where none is known, o = ω = 0 with the constant covariances ``σ_o² I``, ``σ_ω² I``."""
    k = len(tracks)
    cov = np.zeros((k, 4, 3, 3))
    o, w = np.zeros((k, 3)), np.zeros((k, 3))
    iso_o, iso_w = sigma_o**2 * _EYE3, sigma_w**2 * _EYE3
    for n, tr in enumerate(tracks):
        cov[n, 0], cov[n, 2] = tr.cov[:3, :3], tr.cov[3:, 3:]
        est = orientations[n] if orientations is not None else None
        if est is None:
            cov[n, 1], cov[n, 3] = iso_o, iso_w
        else:
            o[n], w[n] = est[0], est[1]
            cov[n, 1], cov[n, 3] = est[2] * _EYE3, est[3] * _EYE3
    x = np.array([tr.mean[:3] for tr in tracks]).reshape(k, 3)
    v = np.array([tr.mean[3:] for tr in tracks]).reshape(k, 3)
    u = certainty(cov, r_p, r_o)
    return SCEs(x, o, v, w, cov, u, radius, np.zeros(k, bool))


def sce_cpe(
    sces: SCEs, observed: np.ndarray, horizon_caps: np.ndarray, dt: float, a_max: float, margin: float
) -> tuple[np.ndarray, float]:
    """CPE of each SCE against the arm's plan over the horizon (eq. PoE, combined over the intervals and over
    SCEs as independent events, §8.4), with the current certainty and observation state held (compiled: the
    kernels of :func:`cease_model.cpe.collision_steps` and :func:`cease_model.cpe.worst_case_steps`)."""
    n = len(horizon_caps) - 1
    t = dt * np.arange(n + 1)
    caps = np.ascontiguousarray(horizon_caps[1:], dtype=float)
    l_nom = collision_steps(sces.x[None] + t[:, None, None] * sces.v[None], sces.radius, caps, margin)
    l_worst = worst_case_steps(sces.x, sces.v, t, a_max, sces.radius, caps, margin)
    per_step = poe(l_nom, l_worst, observed[None], sces.u[None])
    per_sce = combine_cpe(per_step, axis=0)
    return per_sce, float(combine_cpe(per_sce))
