"""``cease bench perception``: the keypoint detector and the lifting on this machine — detector ms/frame, lifting
ms, frame → measurements ms (p50/p99) at 640 × 480 and at the simulator's 160 × 120, the detection rate per part
on the test photographs and how far the lifted points lie from the depth they were placed at."""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np

DEPTH = 2.0
SIZES = ((640, 480), (160, 120))
PHOTOS = ("camera", "astronaut")


def register(kinds: argparse._SubParsersAction) -> None:
    bench = kinds.add_parser("perception", help="keypoint detector and lifting: times, detection rates, depth error")
    bench.add_argument("--frames", type=int, default=40, help="frames timed per size")
    bench.add_argument("--json", action="store_true", help="print one JSON object")
    bench.set_defaults(run=run_perception)


def percentiles(samples: list[float]) -> dict[str, float]:
    ms = np.array(samples) * 1e3
    return {"p50": round(float(np.percentile(ms, 50)), 2), "p99": round(float(np.percentile(ms, 99)), 2)}


def timing(width: int, height: int, frames: int) -> dict[str, Any]:
    """A stream (tracking mode) of the astronaut photo letterboxed to ``width × height`` on a 2 m plane."""
    from cease_camera.detector import lift_pose
    from cease_camera.mediapipe_pose import MediapipeDetector
    from cease_camera.study_photos import load
    from cease_camera.synth import letterbox, synth_intrinsics

    color = letterbox(load("skimage:astronaut"), width, height)
    depth = np.full((height, width), DEPTH, np.float32)
    intr = synth_intrinsics(width, height)
    det = MediapipeDetector()
    det.detect(color, depth, intr)  # builds the graph
    t_det, t_lift, t_all, found = [], [], [], 0
    for _ in range(frames):
        t0 = time.perf_counter()
        lm = det.landmarks(color)
        t1 = time.perf_counter()
        parts = {} if lm is None else lift_pose(lm[0], lm[1], depth, intr, det.s.lift)
        t2 = time.perf_counter()
        t_det.append(t1 - t0)
        t_lift.append(t2 - t1)
        t_all.append(t2 - t0)
        found += len(parts)
    det.close()
    return {
        "detector_ms": percentiles(t_det),
        "lifting_ms": percentiles(t_lift),
        "frame_to_measurements_ms": percentiles(t_all),
        "parts_per_frame": round(found / frames, 2),
    }


def accuracy() -> dict[str, Any]:
    """Each photo at its own size on a 2 m plane, as a still: which parts are found, and their surface depth error."""
    from cease_camera.mediapipe_pose import MediapipeDetector, MediapipeSettings
    from cease_camera.study_photos import load
    from cease_camera.synth import synth_intrinsics
    from cease_model.parts import DEFAULT_PARTS, PARTS

    offset = {p.name: p.surface_offset for p in DEFAULT_PARTS}
    det = MediapipeDetector(MediapipeSettings(static_image_mode=True))
    found: dict[str, list[bool]] = {p: [] for p in PARTS}
    errors: list[float] = []
    for name in PHOTOS:
        img = load(name)
        h, w = img.shape[:2]
        parts = det.detect(img, np.full((h, w), DEPTH, np.float32), synth_intrinsics(w, h))
        for p in PARTS:
            found[p].append(p in parts)
        for p, m in parts.items():
            surface = m.position - offset[p] * m.position / np.linalg.norm(m.position)
            errors.append(abs(float(surface[2]) - DEPTH))
    det.close()
    return {
        "photos": list(PHOTOS),
        "detection_rate": {p: float(np.mean(v)) for p, v in found.items()},
        "depth_error_m": {"mean": round(float(np.mean(errors)), 4), "max": round(float(np.max(errors)), 4)},
    }


def run_perception(args: argparse.Namespace) -> int:
    result = {f"{w}x{h}": timing(w, h, args.frames) for w, h in SIZES}
    result["photographs"] = accuracy()
    if args.json:
        print(json.dumps(result))
        return 0
    for size in (f"{w}x{h}" for w, h in SIZES):
        r = result[size]
        print(
            f"{size:>8s}  detector {r['detector_ms']['p50']:.1f}/{r['detector_ms']['p99']:.1f} ms  "
            f"lifting {r['lifting_ms']['p50']:.2f}/{r['lifting_ms']['p99']:.2f} ms  frame → measurements "
            f"{r['frame_to_measurements_ms']['p50']:.1f}/{r['frame_to_measurements_ms']['p99']:.1f} ms (p50/p99)  "
            f"{r['parts_per_frame']} parts/frame"
        )
    acc = result["photographs"]
    rates = "  ".join(f"{p} {r:.2f}" for p, r in acc["detection_rate"].items())
    print(f"photographs {', '.join(acc['photos'])}: detection rate {rates}")
    err = acc["depth_error_m"]
    print(f"lifted depth error at {DEPTH} m: mean {err['mean'] * 100:.1f} cm, max {err['max'] * 100:.1f} cm")
    return 0
