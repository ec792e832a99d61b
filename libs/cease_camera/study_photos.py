"""The photographs ``cease camera study`` measures the detector on: scikit-image's CC0 ``camera`` and ``astronaut``,
and OpenCV's sample photographs as Debian ships them in ``opencv-doc`` (``messi5.jpg``, a footballer's whole body
mid-kick; ``basketball1.png`` / ``basketball2.png``, two consecutive frames of two people passing a ball indoors,
each person its own crop), so that four of the people show arms and hands in full; photographs without a person
for false detections. ``fetch_opencv_photos`` takes the three files out of the Debian package (no install)."""

from __future__ import annotations

import os
import shutil
import subprocess
import tarfile
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import IO

import numpy as np

from .synth import as_rgb

OPENCV_PACKAGE = "opencv-doc"
OPENCV_DATA = "usr/share/doc/opencv-doc/examples/data"  # inside the package, and where an install puts it
OPENCV_FILES = ("messi5.jpg", "basketball1.png", "basketball2.png")


@dataclass(frozen=True)
class Photo:
    """A person's photograph: ``source`` ``skimage:<name>`` or ``opencv:<file>``, ``box`` a crop ``(x0, y0, x1,
    y1)`` around one person (None: the whole photograph)."""

    name: str
    source: str
    box: tuple[int, int, int, int] | None = None


PEOPLE = (
    Photo("camera", "skimage:camera"),
    Photo("astronaut", "skimage:astronaut"),
    Photo("messi5", "opencv:messi5.jpg"),
    Photo("basketball1-left", "opencv:basketball1.png", (0, 0, 330, 480)),
    Photo("basketball1-right", "opencv:basketball1.png", (380, 0, 640, 480)),
    Photo("basketball2-left", "opencv:basketball2.png", (0, 0, 330, 480)),
    Photo("basketball2-right", "opencv:basketball2.png", (380, 0, 640, 480)),
)
EMPTY = ("coffee", "chelsea", "rocket", "coins", "brick", "grass", "hubble_deep_field", "immunohistochemistry")


def fetched_dir() -> Path:
    """Where :func:`fetch_opencv_photos` puts them: ``$XDG_DATA_HOME/cease/opencv-data``, else
    ``~/.local/share/cease/opencv-data``."""
    return Path(os.environ.get("XDG_DATA_HOME") or Path.home() / ".local" / "share") / "cease" / "opencv-data"


def opencv_dirs() -> list[Path]:
    """Where the OpenCV photographs are looked for: ``$CEASE_PHOTO_DIR`` (e.g. an OpenCV checkout's
    ``samples/data``), :func:`fetched_dir`, an installed ``opencv-doc``."""
    dirs = [Path(os.environ["CEASE_PHOTO_DIR"])] if os.environ.get("CEASE_PHOTO_DIR") else []
    return [*dirs, fetched_dir(), Path("/") / OPENCV_DATA]


def opencv_photo_dir() -> Path | None:
    """The first of :func:`opencv_dirs` that holds every one of ``OPENCV_FILES``."""
    return next((d for d in opencv_dirs() if all((d / f).is_file() for f in OPENCV_FILES)), None)


def missing_photos() -> str:
    """What to say when :func:`opencv_photo_dir` finds none: where it looked and how to fetch them."""
    where = ", ".join(str(d) for d in opencv_dirs())
    return f"no {', '.join(OPENCV_FILES)} in {where}: run `cease camera study --fetch`"


def extract_photos(stream: IO[bytes], dest: Path) -> None:
    """Write ``OPENCV_FILES`` from the package's file-system tar ``stream`` (read once, in order) into ``dest``;
    ``RuntimeError`` names the files it lacks or what could not be read."""
    wanted = {f"{OPENCV_DATA}/{name}": name for name in OPENCV_FILES}
    dest.mkdir(parents=True, exist_ok=True)
    try:
        with tarfile.open(fileobj=stream, mode="r|") as archive:
            for member in archive:
                path = member.name.removeprefix("./")
                data = archive.extractfile(member) if path in wanted and member.isfile() else None
                if data is not None:
                    (dest / wanted.pop(path)).write_bytes(data.read())
                if not wanted:
                    return
    except (tarfile.TarError, OSError) as exc:
        raise RuntimeError(f"reading {OPENCV_PACKAGE}'s files: {exc}") from None
    raise RuntimeError(f"{OPENCV_PACKAGE} has no {', '.join(wanted)}")


def fetch_opencv_photos() -> Path:
    """Download Debian's ``opencv-doc`` (≈ 96 MB) with ``apt-get download`` (no root, nothing installed) and extract
    ``OPENCV_FILES`` (340 kB) into :func:`fetched_dir`; returns it. ``RuntimeError`` names what failed."""
    if shutil.which("apt-get") is None or shutil.which("dpkg-deb") is None:
        raise RuntimeError("fetching the study's photographs needs apt-get and dpkg-deb (Debian); else set "
                           "$CEASE_PHOTO_DIR to OpenCV's samples/data")  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        got = subprocess.run(["apt-get", "download", OPENCV_PACKAGE], cwd=tmp, capture_output=True, text=True)
        debs = sorted(Path(tmp).glob(f"{OPENCV_PACKAGE}_*.deb"))
        if got.returncode != 0:
            raise RuntimeError(f"apt-get download {OPENCV_PACKAGE} failed ({got.stderr.strip()[-200:]}); with empty "
                               "or stale package lists run `apt-get update` first")  # fmt: skip
        if not debs:
            raise RuntimeError(f"apt-get download {OPENCV_PACKAGE} wrote no {OPENCV_PACKAGE}_*.deb in {tmp}")
        cmd = ["dpkg-deb", "--fsys-tarfile", str(debs[0])]
        with subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE) as proc:
            assert proc.stdout is not None
            try:
                extract_photos(proc.stdout, fetched_dir())
            except RuntimeError as exc:
                proc.kill()
                err = proc.communicate()[1].decode(errors="replace").strip()
                raise RuntimeError(f"{' '.join(cmd)}: {exc}{f' ({err[-200:]})' if err else ''}") from None
            proc.kill()  # every file found: the rest of the archive is not needed
    return fetched_dir()


def square(img: np.ndarray) -> np.ndarray:
    """The image padded to a square by repeating its border (the study scales photographs into a square)."""
    import cv2

    h, w = img.shape[:2]
    n = max(h, w)
    top, left = (n - h) // 2, (n - w) // 2
    return cv2.copyMakeBorder(img, top, n - h - top, left, n - w - left, cv2.BORDER_REPLICATE)


def load(source: str) -> np.ndarray:
    """A photograph as uint8 RGB: ``skimage:<name>`` (or a bare scikit-image name) or ``opencv:<file>``."""
    kind, _, name = source.rpartition(":")
    if kind in ("", "skimage"):
        from skimage import data

        return as_rgb(getattr(data, name)())
    if kind != "opencv":
        raise ValueError(f"photo source {source!r}: expected skimage:<name> or opencv:<file>")
    folder = opencv_photo_dir()
    if folder is None:
        raise FileNotFoundError(missing_photos())
    import cv2

    bgr = cv2.imread(str(folder / name), cv2.IMREAD_COLOR)
    if bgr is None:
        raise ValueError(f"{folder / name}: not an image")
    return np.ascontiguousarray(bgr[..., ::-1])


def person_photo(photo: Photo) -> np.ndarray:
    """``photo``'s person, cropped and padded square, uint8 RGB."""
    img = load(photo.source)
    if photo.box is not None:
        x0, y0, x1, y1 = photo.box
        img = img[y0:y1, x0:x1]
    return np.ascontiguousarray(square(img))
