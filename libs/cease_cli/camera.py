"""``cease camera list|record|synth|detect|study``: RealSense cameras, recordings and the body-keypoint detector."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def register(sub: argparse._SubParsersAction) -> None:
    cam = sub.add_parser("camera", help="RealSense cameras, .db3 recordings and the keypoint detector")
    kinds = cam.add_subparsers(dest="camera", required=True)
    kinds.add_parser("list", help="connected RealSense devices: serial, firmware, USB type").set_defaults(run=run_list)
    rec = kinds.add_parser("record", help="record depth + color of a camera to a .db3 file")
    rec.add_argument("--serial", required=True)
    rec.add_argument("--seconds", type=float, required=True)
    rec.add_argument("--out", type=Path, required=True)
    rec.add_argument("--width", type=int, default=640)
    rec.add_argument("--height", type=int, default=480)
    rec.add_argument("--rate", type=int, default=30)
    rec.set_defaults(run=run_record)
    syn = kinds.add_parser("synth", help="a .db3 recording from a still image and a depth map (no hardware)")
    syn.add_argument("--image", required=True, help="an image file, or skimage:NAME (e.g. skimage:camera)")
    syn.add_argument("--depth-m", required=True, help="metres: one number (a plane) or an .npy map of the image")
    syn.add_argument("--seconds", type=float, default=1.0)
    syn.add_argument("--rate", type=int, default=30)
    syn.add_argument("--size", default="", help="WxH: letterbox the image (and map) to this size")
    syn.add_argument("--out", type=Path, required=True)
    syn.set_defaults(run=run_synth)
    det = kinds.add_parser("detect", help="play a recording through the detector: parts per frame, 3-D, covariance")
    det.add_argument("recording", type=Path)
    det.add_argument("--json", action="store_true", help="one JSON object per frame")
    det.set_defaults(run=run_detect)
    study = kinds.add_parser("study", help="measure the detector's miss rates on photographs; fit the error model")
    study.add_argument("--json", action="store_true")
    study.add_argument("--out", type=Path, help="write the raw measurements (JSON)")
    study.add_argument(
        "--fetch", action="store_true", help="only fetch OpenCV's photographs (Debian's opencv-doc, ≈ 96 MB)"
    )
    study.set_defaults(run=run_study)


def _camera_error() -> type[Exception]:
    from cease_camera.backend import CameraError

    return CameraError


def run_list(args: argparse.Namespace) -> int:
    from cease_camera.realsense import list_devices

    try:
        devices = list_devices()
    except _camera_error() as exc:
        raise ValueError(str(exc)) from None
    for d in devices:
        print(f"{d['serial']}  {d['name']}  firmware {d['firmware']}  USB {d['usb']}")
    print(f"{len(devices)} RealSense device(s)")
    return 0


def run_record(args: argparse.Namespace) -> int:
    from cease_camera.realsense import RealsenseSettings, record

    settings = RealsenseSettings(args.serial, args.width, args.height, args.rate)
    try:
        n = record(settings, args.seconds, args.out)
    except _camera_error() as exc:
        raise ValueError(str(exc)) from None
    print(f"{n} framesets → {args.out}")
    return 0


def load_image(spec: str) -> np.ndarray:
    if spec.startswith("skimage:"):
        try:
            from skimage import data
        except ImportError:
            raise ValueError("--image skimage:…: scikit-image is a dev dependency: pip install -e '.[dev]'") from None
        name = spec.removeprefix("skimage:")
        if not callable(getattr(data, name, None)):
            raise ValueError(f"--image: skimage.data has no image {name!r}")
        return getattr(data, name)()
    import cv2

    img = cv2.imread(spec, cv2.IMREAD_COLOR)
    if img is None:
        raise ValueError(f"--image {spec}: not a readable image")
    return img[..., ::-1]


def run_synth(args: argparse.Namespace) -> int:
    from cease_camera.synth import SynthSettings, as_rgb, letterbox, write_recording

    image = as_rgb(load_image(args.image))
    try:
        depth: np.ndarray | float = float(args.depth_m)
    except ValueError:
        depth = np.load(args.depth_m).astype(np.float64)
        if depth.shape != image.shape[:2]:
            raise ValueError(f"--depth-m: map {depth.shape}, image {image.shape[:2]}") from None
    if args.size:
        w, _, h = args.size.partition("x")
        image = letterbox(image, int(w), int(h))
        if isinstance(depth, np.ndarray):
            depth = letterbox(depth, int(w), int(h))
    try:
        n = write_recording(image, depth, args.out, SynthSettings(args.seconds, args.rate))
    except _camera_error() as exc:
        raise ValueError(str(exc)) from None
    print(f"{n} framesets of {image.shape[1]}×{image.shape[0]} → {args.out}")
    return 0


def run_detect(args: argparse.Namespace) -> int:
    from cease_camera.backend import EndOfStreamError
    from cease_camera.mediapipe_pose import MediapipeDetector
    from cease_camera.playback import PlaybackCamera, PlaybackSettings

    cam = PlaybackCamera(PlaybackSettings(args.recording, real_time=False))
    try:
        info = cam.open()
    except _camera_error() as exc:
        raise ValueError(str(exc)) from None
    det = MediapipeDetector()
    try:
        while True:
            try:
                frame = cam.read(2.0)
            except EndOfStreamError:
                break
            parts = det.detect(frame.color, frame.depth, info.intrinsics)
            if args.json:
                body = {p: {"xyz": m.position.tolist(), "cov": m.cov.tolist()} for p, m in parts.items()}
                print(json.dumps({"stamp_ns": frame.stamp_ns, "parts": body}))
                continue
            print(f"frame {frame.number}  t {frame.stamp_ns * 1e-9:.3f} s  {len(parts)} part(s)")
            for p, m in parts.items():
                sd = np.sqrt(np.diag(m.cov)) * 100
                xyz = ", ".join(f"{c:+.3f}" for c in m.position)
                print(f"  {p:4s} xyz ({xyz}) m  σ ({sd[0]:.1f}, {sd[1]:.1f}, {sd[2]:.1f}) cm  vis {m.visibility:.2f}")
    except _camera_error() as exc:
        raise ValueError(str(exc)) from None
    finally:
        det.close()
        cam.close()
    return 0


def run_study(args: argparse.Namespace) -> int:
    from cease_camera.study_photos import fetch_opencv_photos, missing_photos, opencv_photo_dir

    if args.fetch:
        try:
            where = opencv_photo_dir() or fetch_opencv_photos()
        except RuntimeError as exc:
            raise ValueError(str(exc)) from None
        print(f"the study's OpenCV photographs are in {where}")
        return 0
    if opencv_photo_dir() is None:
        raise ValueError(missing_photos())
    from cease_camera.detector_study import run_study as measure
    from cease_camera.detector_study import summary

    study = measure()
    if args.out:
        args.out.write_text(json.dumps(study))
    result = summary(study)
    if args.json:
        print(json.dumps(result))
        return 0
    print("detection rate by person size (px):")
    for size, rates in result["rate_by_person_px"].items():
        print(f"  {size:>9s}  " + "  ".join(f"{p} {'-' if r is None else f'{r:.2f}'}" for p, r in rates.items()))
    print("detection rate by visible fraction of the part (masking):")
    for vis, rates in result["rate_by_visible_fraction"].items():
        print(f"  {vis:>9s}  " + "  ".join(f"{p} {'-' if r is None else f'{r:.2f}'}" for p, r in rates.items()))
    print(f"false parts per frame (no person): {result['false_parts_per_frame']:.3f}; swaps {result['swaps']}")
    print("people not found at full size (not in the fit):", ", ".join(result["people_not_found"]) or "none")
    print(f"detector {result['detector_ms']['p50']:.1f} ms p50, {result['detector_ms']['p99']:.1f} ms p99")
    print("fitted DetectorModelParams:", json.dumps(result["fitted"]))
    return 0
