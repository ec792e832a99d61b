import numpy as np
import pytest

from cease_model.checks import as_finite, check_positive, check_range, check_spd


def test_as_finite_names_field_and_index():
    with pytest.raises(ValueError, match=r"pose: non-finite value nan at index \(1,\)"):
        as_finite("pose", [0.0, np.nan, 1.0])
    with pytest.raises(ValueError, match="pose: non-finite value inf"):
        as_finite("pose", [np.inf])


def test_as_finite_shape():
    assert as_finite("x", np.zeros((4, 3)), (None, 3)).shape == (4, 3)
    with pytest.raises(ValueError, match=r"x: expected shape \(None, 3\), got \(4, 2\)"):
        as_finite("x", np.zeros((4, 2)), (None, 3))


def test_check_spd_rejects_asymmetric_and_indefinite():
    good = np.diag([1.0, 2.0, 3.0])
    assert check_spd("cov", good) is not None
    asym = good.copy()
    asym[0, 1] = 0.5
    with pytest.raises(ValueError, match="cov: not symmetric"):
        check_spd("cov", asym)
    with pytest.raises(ValueError, match="cov: not positive definite"):
        check_spd("cov", np.diag([1.0, 0.0, 1.0]))
    with pytest.raises(ValueError, match="cov: not positive definite"):
        check_spd("cov", np.diag([1.0, -1.0, 1.0]))


def test_check_range_and_positive():
    with pytest.raises(ValueError, match=r"u: value 1.5 at index \(0,\) outside \[0.0, 1.0\]"):
        check_range("u", [1.5], 0.0, 1.0)
    with pytest.raises(ValueError, match="dt: must be finite and > 0"):
        check_positive("dt", 0.0)
    with pytest.raises(ValueError, match="dt: must be finite and > 0"):
        check_positive("dt", float("nan"))
