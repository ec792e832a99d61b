"""``cease camera study`` on the real ``mediapipe`` detector and its photographs (scikit-image's and OpenCV's, which
``.ci/run`` fetches with ``cease camera study --fetch``): the error model's noise and swap samples compare scaled and
shifted frames with the full-size reference, never the reference with itself, and the shipped
``DetectorModelParams`` are the study's fit."""

import pytest

pytest.importorskip("mediapipe")
pytest.importorskip("skimage.data")

from cease_camera.detector_study import SCALES, SHIFTS, fit, run_study
from cease_camera.study_photos import PEOPLE, missing_photos, opencv_photo_dir
from cease_model.detector_model import DetectorModelParams

if opencv_photo_dir() is None:
    pytest.skip(missing_photos(), allow_module_level=True)


@pytest.fixture(scope="module")
def study() -> dict:
    return run_study()


def test_noise_and_swaps_come_only_from_scaled_frames(study: dict) -> None:
    scaled = (len(SCALES) - 1) * len(SHIFTS)  # the full-size frame is the reference itself
    assert set(study["people_not_found"]) <= {"basketball1-right", "basketball2-right"}  # seen from behind
    found = len(PEOPLE) - len(study["people_not_found"])
    assert len(study["scaling"]) == found * (scaled + 1)
    assert 0 < len(study["swaps"]) <= found * scaled
    assert len(study["pixel_noise_frac"]) <= len(study["swaps"])
    assert min(study["pixel_noise_frac"]) > 0.0  # a re-detection of the reference would add an exact 0


def test_the_shipped_error_model_is_the_studys_fit(study: dict) -> None:
    got, shipped = fit(study), DetectorModelParams()
    assert got.size50_px == pytest.approx(shipped.size50_px, rel=0.02)
    assert got.visible50 == pytest.approx(shipped.visible50, abs=0.01)
    assert got.pixel_sigma_frac == pytest.approx(shipped.pixel_sigma_frac, abs=0.003)
    assert got.swap_prob == pytest.approx(shipped.swap_prob, abs=0.006)
    assert got.false_rate == pytest.approx(shipped.false_rate, abs=0.02)
