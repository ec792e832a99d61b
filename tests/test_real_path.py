"""The real camera path through the cell's services, no hardware: a CC0 photograph → a `synth` RealSense recording at
2.0 m → the `playback` camera service → perception with the `mediapipe` detector → observations of the person's parts
(with limb directions) → the tracker's SCEs with estimated orientations; when the recording ends (an unplugged
camera) the arm stops; a missing or corrupt recording is a clear error and the arm never moves."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pyrealsense2")
pytest.importorskip("mediapipe")
skdata = pytest.importorskip("skimage.data")

from cease_camera.synth import SynthSettings, write_recording  # noqa: E402
from cease_cell.assembly import Assembly  # noqa: E402
from cease_cell.loading import cell_description  # noqa: E402
from cease_runtime.bus import Node, QoS  # noqa: E402
from cease_runtime.lockstep import LockstepTransport  # noqa: E402

DEPTH = 2.0
SERVICES = [
    ("arm_driver", "main"),
    ("camera", "left"),
    ("servo_driver", "left"),
    ("perception", "left"),
    ("tracker", "main"),
    ("scheduler", "main"),
]
TASK = {"times": [0.0, 3.0], "waypoints": [[-0.8, 0.9, -1.5, 0.6, -1.57, 0.0], [0.8, 0.9, -1.5, 0.6, -1.57, 0.0]]}


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("person") / "camera.db3"
    write_recording(skdata.camera(), DEPTH, path, SynthSettings(seconds=1.6, rate_hz=30))
    return path


def _cell(path: Path):
    camera = {"backend": "playback", "path": str(path), "real_time": False, "width": 512, "height": 512}
    camera |= {"rate_hz": 30.0, "intrinsics": "device"}
    rig = {"name": "left", "position": [0.0, 0.45, 0.30], "camera": camera, "detector": {"backend": "mediapipe"}}
    raw = {"cell": "t", "arm": {"backend": "sim", "task": {**TASK, "loop": False}}, "rigs": [rig]}
    raw["services"] = {"arm_driver": {"params": {"watchdog": {"enabled": True}}}}
    return cell_description(raw, None)


class Run:
    def __init__(self, path: Path) -> None:
        self.bus = LockstepTransport()
        self.assembly = Assembly(_cell(path), tuple(SERVICES), base=path.parent)
        self.services = {f"{n}/{i}": self.assembly.build(n, i, Node(self.bus, "t", n, i)) for n, i in SERVICES}
        self.observations: list = []
        self.sces: list = []
        self.stops: list = []
        log = Node(self.bus, "t", "test", "log")
        log.subscribe("perception", "left", "observations", "cease/observations/v1", self.observations.append)
        log.subscribe("tracker", "main", "sces", "cease/sces/v1", self.sces.append)
        log.subscribe("arm_driver", "main", "watchdog", "cease/protective_stop/v1", self.stops.append, QoS.COMMAND)

    def close(self) -> None:
        for s in self.services.values():
            close = getattr(s, "close", None)
            if close is not None:
                close()


def test_a_photographed_person_is_observed_tracked_and_the_arm_stops_when_the_camera_goes(recording):
    run = Run(recording)
    try:
        run.bus.run_until(1.4)
        seen = [m for m in run.observations if len(m.body["ids"])]
        assert len(seen) >= 20
        counts = {i: sum(i in m.body["ids"].tolist() for m in seen) for i in range(1, 6)}
        assert min(counts.values()) >= 5, counts  # Body, RA, RH, LA, LH, each in several frames
        last = max(seen, key=lambda m: len(m.body["ids"])).body
        centre = last["camera_position"]
        dist = np.linalg.norm(last["positions"] - centre, axis=1)
        assert np.all(np.abs(dist - DEPTH) < 0.35)  # the plane at 2 m (+ surface offsets, off-axis rays)
        assert np.linalg.norm(last["directions"], axis=1).min() > 0.99  # every part's limb direction seen
        body = run.sces[-1].body
        assert np.linalg.norm(body["o"], axis=1).max() > 0.1  # orientations estimated from limbs, not zero
        driver = run.services["arm_driver/main"]
        assert "watchdog" not in driver.stopped_by  # every input fresh: released (the arm may move)
        assert [m.body["state"] for m in run.stops][-1] == "resume"
        run.bus.run_until(2.0)  # the recording ended at 1.6 s: no frames, no observations (it reopens ≥ 2.1 s)
        assert "watchdog" in driver.stopped_by
        assert any("perception/left/observations" in m.body["reason"] for m in run.stops)
        run.bus.run_until(2.6)
        cam = run.services["camera/left"]
        assert cam.errors >= 1 and cam.opens >= 2  # it ended (an unplugged camera), and was opened again
        assert run.services["camera/left"].node.status_dict()["camera"]["opens"] == cam.opens  # in @status
    finally:
        run.close()


@pytest.mark.parametrize("damage", ["missing", "corrupt"])
def test_a_missing_or_corrupt_recording_is_a_clear_error_and_the_arm_never_moves(tmp_path, recording, damage):
    path = tmp_path / "bad.db3"
    if damage == "corrupt":
        data = recording.read_bytes()
        path.write_bytes(data[: len(data) // 3] + b"\0" * 4096)
    run = Run(path)
    try:
        run.bus.run_until(1.0)
        cam = run.services["camera/left"]
        assert cam.state == "error" and "bad.db3" in cam.error, cam.error
        assert not run.observations and run.services["arm_driver/main"].stopped_by
    finally:
        run.close()
