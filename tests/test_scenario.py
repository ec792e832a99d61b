from dataclasses import replace

import numpy as np
import pytest

from cease_model.parts import REST_LABEL
from cease_runtime.resources import scenario_path
from cease_sim.scenario import load_scenario, part_centres


def _write(tmp_path, text):
    path = tmp_path / "s.toml"
    path.write_text(text)
    return str(path)


BASE = scenario_path("exp1").read_text()


@pytest.mark.parametrize("name", ["exp1", "exp2"])
def test_shipped_scenarios_load(name):
    sc = load_scenario(name)
    assert sc.name == name and len(sc.rigs) == 2 and len(sc.people) == 1
    caps, labels = sc.shapes(1.0)
    assert set(labels) == {1, 2, 3, 4, 5, REST_LABEL}  # the five parts and the head and legs
    assert np.isfinite(caps).all()


def test_exp2_sways_sideways_and_exp1_does_not():
    body1 = [load_scenario("exp1").shapes(t)[0][0, 1] for t in (0.0, 2.0, 4.0)]
    body2 = [load_scenario("exp2").shapes(t)[0][0, 1] for t in (0.0, 2.0, 4.0)]
    assert np.ptp(body1) == 0.0
    assert np.ptp(body2) > 0.4


def test_a_persons_capsules_hang_together_and_parts_are_their_ends_mean():
    sc = load_scenario("exp2")
    s = sc.people[0].height / 1.75
    for t in (0.0, 1.3, 2.7):
        caps, labels = sc.shapes(t)
        rest = REST_LABEL
        assert labels.tolist() == [1, rest, rest, rest, 2, 2, 3, 4, 4, 5] and not caps.flags.writeable
        hip, upper, fore = caps[0, :3], caps[[4, 7]], caps[[5, 8]]
        assert np.array_equal(caps[2, 3:6], hip) and np.array_equal(caps[3, 3:6], hip)
        assert np.isclose(np.linalg.norm(caps[0, 3:6] - hip), 0.5 * s)
        assert np.array_equal(upper[:, 3:6], fore[:, :3])  # the elbows
        assert np.allclose(np.linalg.norm(upper[:, 3:6] - upper[:, :3], axis=1), 0.30 * s)
        assert np.allclose(np.linalg.norm(fore[:, 3:6] - fore[:, :3], axis=1), 0.26 * s)
        hands = caps[[6, 9]]
        assert np.array_equal(hands[:, :3], hands[:, 3:6])
        assert np.allclose(np.linalg.norm(hands[:, :3] - fore[:, 3:6], axis=1), 0.06 * s)
        assert np.allclose(caps[:, 6], s * np.array([0.16, 0.11, 0.08, 0.08, 0.05, 0.045, 0.05, 0.05, 0.045, 0.05]))
        centres = part_centres(sc, t, 7)  # two ids past the person's: no capsules, no centre
        for k in range(5):
            assert np.array_equal(centres[k], caps[labels == k + 1, :6].reshape(-1, 3).mean(axis=0))
        assert np.isnan(centres[5:]).all()
        assert np.allclose(centres[0], (hip + caps[0, 3:6]) / 2)  # the Body: the torso's middle, as a pose detector's
    assert np.isnan(part_centres(replace(sc, people=()), 1.0, 2)).all()


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (("width = 160", "width = 64"), "camera.width"),
        (("rate_hz = 30.0", 'rate_hz = "fast"'), "camera.rate_hz"),
        (("yaw_deg = 180.0", "yaw_dog = 180.0"), "people.0"),
        (("period = 3.0, phase_deg = 0.0", "period = -3.0, phase_deg = 0.0"), "people.0.right_arm.shoulder"),
        (("times = [0.0, 2.0, 2.5, 4.5, 5.0]", "times = [0.0, 2.0, 1.5, 4.5, 5.0]"), "arm.times"),
        (("initial_deg = [0.0, 10.0]", "initial_deg = [0.0, 100.0]"), "rigs.0.initial_deg"),
        (("max = [0.80, 1.0, 0.0]", "max = [-0.80, 1.0, 0.0]"), "boxes.0.max"),
    ],
)
def test_bad_scenarios_name_the_field(tmp_path, edit, field):
    old, new = edit
    assert old in BASE
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        load_scenario(_write(tmp_path, BASE.replace(old, new, 1)))


def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(ValueError, match="scenario: no file"):
        load_scenario("no_such_scenario")
    with pytest.raises(ValueError, match="not TOML"):
        load_scenario(_write(tmp_path, "name = [unclosed"))
