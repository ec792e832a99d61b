"""How the ``mediapipe`` detector fails, measured on real photographs of people (:mod:`.study_photos`; photos
without a person for false detections): detection rate per part as the person shrinks
(scaling), as a part is hidden (masking) or cut off (cropping); landmark pixel noise; left/right swaps; time per
frame. :func:`fit` turns the tables into :class:`cease_model.detector_model.DetectorModelParams`."""

from __future__ import annotations

import time
from dataclasses import asdict
from itertools import pairwise
from typing import Any

import numpy as np

from cease_model.detector_model import DetectorModelParams

from .detector import PART_LANDMARKS, LiftSettings, person_size_px
from .mediapipe_pose import MediapipeDetector, MediapipeSettings
from .study_photos import EMPTY, PEOPLE, load, person_photo

SIZE = 512  # square canvas: the ``camera`` photo is not detected at all in 4:3 frames (see the README)
SCALES = (1.0, 0.75, 0.55, 0.4, 0.3, 0.22, 0.16, 0.12)
SHIFTS = (-0.25, 0.0, 0.25)
MASKS = (0.25, 0.5, 0.75, 1.0)
CROPS = (0.2, 0.4, 0.6)
PAIRS = ((11, 12), (13, 14), (15, 16), (23, 24))


def found_parts(uv: np.ndarray, vis: np.ndarray, w: int, h: int, lift: LiftSettings) -> set[str]:
    """Parts with enough landmarks inside the image above the visibility gate (the lifting's 2-D criterion)."""
    ok = (vis >= lift.visibility_gate) & (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
    return {p for p, idx in PART_LANDMARKS.items() if ok[list(idx)].sum() >= lift.min_points.get(p, 1)}


def canvas(img: np.ndarray, scale: float, shift: float) -> tuple[np.ndarray, np.ndarray]:
    """The photo scaled into a ``SIZE`` square (border repeated), shifted sideways; returns it and the offset."""
    import cv2

    n = max(8, round(SIZE * scale))
    small = cv2.resize(img, (n, n), interpolation=cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR)
    x0 = round((SIZE - n) / 2 + shift * (SIZE - n))
    y0 = (SIZE - n) // 2
    out = cv2.copyMakeBorder(small, y0, SIZE - n - y0, x0, SIZE - n - x0, cv2.BORDER_REPLICATE)
    return out, np.array([x0, y0], float)


def swapped(uv: np.ndarray, vis: np.ndarray, ref_uv: np.ndarray, ref_vis: np.ndarray, gate: float) -> bool:
    """Whether the left/right landmark pairs match the reference better exchanged than as they are."""
    same = cross = 0.0
    for a, b in PAIRS:
        if min(vis[a], vis[b], ref_vis[a], ref_vis[b]) < gate:
            continue
        same += np.linalg.norm(uv[a] - ref_uv[a]) + np.linalg.norm(uv[b] - ref_uv[b])
        cross += np.linalg.norm(uv[a] - ref_uv[b]) + np.linalg.norm(uv[b] - ref_uv[a])
    return cross < same


def run_study() -> dict[str, Any]:
    """Every measurement; about 250 detector calls (≈ 13 s)."""
    det = MediapipeDetector(MediapipeSettings(static_image_mode=True))
    lift = det.s.lift
    gate = lift.visibility_gate
    times: list[float] = []

    def detect(img: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        t0 = time.perf_counter()
        out = det.landmarks(img)
        times.append(time.perf_counter() - t0)
        return out

    scaling, masking, cropping, noise, swaps, unfound = [], [], [], [], [], []
    for person in PEOPLE:
        name, picture = person.name, person_photo(person)
        img = canvas(picture, 1.0, 0.0)[0]
        ref = detect(img)
        if ref is None:  # not even found at full size: nothing to compare with (counted, not fitted)
            unfound.append(name)
            continue
        ref_uv, ref_vis = ref
        ref_parts = found_parts(ref_uv, ref_vis, SIZE, SIZE, lift)
        size = person_size_px(ref_uv, ref_vis >= gate)
        scaling.append({"photo": name, "person_px": size, "found": dict.fromkeys(ref_parts, True)})  # full size
        for s in (s for s in SCALES if s < 1.0):  # the reference is not compared with itself (no noise, no swap)
            for shift in SHIFTS:
                frame, offset = canvas(picture, s, shift)
                got = detect(frame)
                parts = set() if got is None else found_parts(got[0], got[1], SIZE, SIZE, lift)
                scaling.append({"photo": name, "person_px": size * s, "found": {p: p in parts for p in ref_parts}})
                if got is not None:
                    back = (got[0] - offset) / s  # landmarks in the reference's pixels
                    seen = (got[1] >= gate) & (ref_vis >= gate)
                    seen[:11] = False
                    if seen.any():
                        noise.append(float(np.sqrt(np.mean(np.sum((back - ref_uv)[seen] ** 2, axis=1) / 2))) / size)
                    swaps.append(swapped(back, got[1], ref_uv, ref_vis, gate))
        for part in sorted(ref_parts):
            pts = ref_uv[list(PART_LANDMARKS[part])]
            pad = 0.05 * size
            (x0, y0), (x1, y1) = pts.min(axis=0) - pad, pts.max(axis=0) + pad
            for frac in MASKS:
                frame = img.copy()
                xa, xb = max(0, int(x0)), int(np.clip(x0 + frac * (x1 - x0), 0, SIZE))
                frame[max(0, int(y0)) : int(np.clip(y1, 0, SIZE)), xa:xb] = 128
                got = detect(frame)
                hit = got is not None and part in found_parts(got[0], got[1], SIZE, SIZE, lift)
                masking.append({"photo": name, "part": part, "visible": 1.0 - frac, "found": hit})
        for side in ("bottom", "right"):
            for c in CROPS:
                keep = round(SIZE * (1 - c))
                frame = img.copy()
                if side == "bottom":
                    frame[keep:] = frame[keep - 1 : keep]
                else:
                    frame[:, keep:] = frame[:, keep - 1 : keep]
                got = detect(frame)
                parts = set() if got is None else found_parts(got[0], got[1], SIZE, SIZE, lift)
                axis = 1 if side == "bottom" else 0
                for part in sorted(ref_parts):
                    inside = float(np.mean(ref_uv[list(PART_LANDMARKS[part]), axis] < keep))
                    cropping.append({"photo": name, "side": side, "cut": c, "part": part, "visible": inside,
                                     "found": part in parts})  # fmt: skip
    false = []
    for name in EMPTY:
        for s in (1.0, 0.6):
            got = detect(canvas(load(name), s, 0.0)[0])
            false.append(0 if got is None else len(found_parts(got[0], got[1], SIZE, SIZE, lift)))
    det.close()
    ms = np.array(times[1:]) * 1e3  # the first call builds the graph
    return {
        "people_not_found": unfound,
        "scaling": scaling,
        "masking": masking,
        "cropping": cropping,
        "false_parts_per_frame": false,
        "pixel_noise_frac": noise,
        "swaps": [bool(x) for x in swaps],
        "detector_ms": {"p50": float(np.percentile(ms, 50)), "p99": float(np.percentile(ms, 99)), "n": len(ms)},
    }


def _logistic_nll(x: np.ndarray, y: np.ndarray, centre: np.ndarray, width: float, p_max: float = 1.0) -> np.ndarray:
    p = np.clip(p_max / (1 + np.exp(-(x[None, :] - centre[:, None]) / width)), 1e-4, 1 - 1e-4)
    return -(y * np.log(p) + (1 - y) * np.log(1 - p)).sum(axis=1)


def fit(study: dict[str, Any]) -> DetectorModelParams:
    """Maximum-likelihood logistic fits: per-part ``size50`` with one shared width (scaling), one ``visible50`` and
    width over all parts (masking + cropping); swaps (3/n when none was seen: the 95 % bound), false parts per
    frame, pixel noise (median) and latency (median detector time + 1 ms lifting)."""
    base = DetectorModelParams()
    rows = study["scaling"]
    logs = np.log(np.geomspace(8, 600, 300))
    best: tuple[float, float, list[float]] | None = None
    for width in np.linspace(0.04, 1.0, 49):
        total, centres = 0.0, []
        for part in base.parts:
            data = [(np.log(r["person_px"]), r["found"][part]) for r in rows if part in r["found"]]
            if not data:
                centres.append(float("nan"))
                continue
            x, y = (np.array(v, float) for v in zip(*data, strict=True))
            nll = _logistic_nll(x, y, logs, width)
            centres.append(float(np.exp(logs[np.argmin(nll)])))
            total += float(nll.min())
        if best is None or total < best[0]:
            best = (total, float(width), centres)
    assert best is not None
    fallback = float(np.nanmedian(best[2]))
    size50 = tuple(round(c if np.isfinite(c) else fallback, 1) for c in best[2])
    vis = study["masking"] + study["cropping"]
    x, y = np.array([r["visible"] for r in vis]), np.array([r["found"] for r in vis], float)
    centres = np.linspace(0.0, 1.0, 201)
    v_best = min(
        ((float(_logistic_nll(x, y, centres, w).min()), float(centres[np.argmin(_logistic_nll(x, y, centres, w))]), w)
         for w in np.linspace(0.02, 0.5, 25)),
    )  # fmt: skip
    n_swaps, n = sum(study["swaps"]), len(study["swaps"])
    return DetectorModelParams(
        p_max=base.p_max,
        size50_px=size50,
        size_width=round(best[1], 3),
        visible50=round(v_best[1], 3),
        visible_width=round(float(v_best[2]), 3),
        pixel_sigma_frac=round(float(np.median(study["pixel_noise_frac"])), 4),
        swap_prob=round(n_swaps / n if n_swaps else 3.0 / max(n, 1), 3),
        false_rate=round(float(np.mean(study["false_parts_per_frame"])), 3),
        latency_s=round((study["detector_ms"]["p50"] + 1.0) * 1e-3, 3),
    )


def summary(study: dict[str, Any]) -> dict[str, Any]:
    """Detection rate per part by person size (pixels, binned), by visible fraction, and the fitted parameters."""
    parts = DetectorModelParams().parts
    bins = (0, 40, 60, 80, 120, 180, 260, 600)
    by_size = {}
    for lo, hi in pairwise(bins):
        rows = [r for r in study["scaling"] if lo <= r["person_px"] < hi]
        cell = {p: [r["found"][p] for r in rows if p in r["found"]] for p in parts}
        by_size[f"{lo}-{hi}px"] = {p: round(float(np.mean(v)), 2) if v else None for p, v in cell.items()}
    by_visible = {}
    for v in sorted({r["visible"] for r in study["masking"]}):
        cell = {p: [r["found"] for r in study["masking"] if r["visible"] == v and r["part"] == p] for p in parts}
        by_visible[f"{v:.2f}"] = {p: round(float(np.mean(c)), 2) if c else None for p, c in cell.items()}
    by_crop = {}
    for r in study["cropping"]:
        by_crop.setdefault(f"{r['side']} {r['cut']:.1f}", {})[f"{r['photo']}:{r['part']}"] = r["found"]
    return {
        "rate_by_person_px": by_size,
        "rate_by_visible_fraction": by_visible,
        "cropping": by_crop,
        "false_parts_per_frame": float(np.mean(study["false_parts_per_frame"])),
        "people_not_found": study["people_not_found"],
        "swaps": f"{sum(study['swaps'])} of {len(study['swaps'])}",
        "detector_ms": study["detector_ms"],
        "fitted": asdict(fit(study)),
    }
