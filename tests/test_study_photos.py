"""The detector study's photographs: OpenCV's three files taken from the package's file-system tar as it streams,
clear errors for a package without them, a machine without apt, an unknown source; crops padded square."""

import io
import tarfile
from pathlib import Path

import numpy as np
import pytest

from cease_camera import study_photos
from cease_camera.study_photos import OPENCV_DATA, OPENCV_FILES, Photo, extract_photos, load, person_photo, square


def package_tar(names: tuple[str, ...]) -> io.BytesIO:
    """A file-system tar as ``dpkg-deb --fsys-tarfile`` writes it: ``./``-prefixed paths, other files around."""
    out = io.BytesIO()
    with tarfile.open(fileobj=out, mode="w") as tar:
        for path in ("./usr/share/doc/opencv-doc/copyright", *(f"./{OPENCV_DATA}/{n}" for n in names)):
            data = path.encode()
            info = tarfile.TarInfo(path)
            info.size = len(data)
            tar.addfile(info, io.BytesIO(data))
    out.seek(0)
    return out


def test_the_three_files_are_extracted_from_the_stream(tmp_path: Path) -> None:
    extract_photos(package_tar(OPENCV_FILES), tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(OPENCV_FILES)
    assert (tmp_path / "messi5.jpg").read_bytes() == f"./{OPENCV_DATA}/messi5.jpg".encode()


def test_a_package_without_them_names_what_it_lacks(tmp_path: Path) -> None:
    with pytest.raises(RuntimeError, match="basketball2.png"):
        extract_photos(package_tar(OPENCV_FILES[:2]), tmp_path)
    with pytest.raises(RuntimeError, match="reading opencv-doc"):
        extract_photos(io.BytesIO(b"not a tar archive at all" * 40), tmp_path)


def test_fetching_without_apt_says_what_to_do(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(study_photos.shutil, "which", lambda name: None)
    with pytest.raises(RuntimeError, match="CEASE_PHOTO_DIR"):
        study_photos.fetch_opencv_photos()


def test_sources_and_crops(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="expected skimage"):
        load("flickr:someone.jpg")
    monkeypatch.setenv("CEASE_PHOTO_DIR", str(tmp_path / "nowhere"))
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path))
    monkeypatch.setattr(study_photos, "OPENCV_DATA", "nonexistent/opencv-data")
    with pytest.raises(FileNotFoundError, match="cease camera study --fetch"):
        load("opencv:messi5.jpg")
    img = np.arange(2 * 5 * 3, dtype=np.uint8).reshape(2, 5, 3)
    padded = square(img)
    assert padded.shape == (5, 5, 3) and (padded[1:3] == img).all()  # centred, the border repeated
    assert (padded[0] == img[0]).all() and (padded[4] == img[1]).all()
    astronaut = person_photo(Photo("astronaut", "skimage:astronaut", (0, 0, 200, 100)))
    assert astronaut.shape == (200, 200, 3)
