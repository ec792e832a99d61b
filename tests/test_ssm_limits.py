"""What limits SSM's speed scale (``cease_model.ssm_directed.directed_limit``, ``envelope_rows``) and the arm
driver's report of it in ``arm_status``: the envelope, its separation, the time lost by kind and the σ share."""

from dataclasses import replace

import numpy as np
import pytest
from ssm_scenes import ABOVE, BLOB, sces_message, sweep

from cease_model.parts import DEFAULT_PARTS, label_part, part_label, part_names
from cease_model.ssm import SsmParams, limb_envelopes, with_cloud_points
from cease_model.ssm_directed import LIMITS, directed_limit, directed_scale, directed_scales, envelope_rows
from services.arm_driver.service import ArmDriverParams

P = SsmParams(directed=True)
NAMES = part_names(DEFAULT_PARTS, 2)
LOST = ("part", "unmonitored", "sigma")


def test_part_names_count_people_from_one_and_labels_invert():
    assert NAMES[1] == "person 1 Body" and NAMES[3] == "person 1 RH" and NAMES[10] == "person 2 LH"
    assert len(NAMES) == 10
    person, part = label_part(np.arange(1, 11))
    np.testing.assert_array_equal(part_label(person, part), np.arange(1, 11))
    assert tuple(label_part(8)) == (1, 2)  # person 2's RH
    with pytest.raises(ValueError, match="part id: must be ≥ 1"):
        label_part(np.array([3, 0]))  # 0 is the background, no part


def test_the_limit_is_the_row_with_the_smallest_scale_and_its_sigma_share():
    d, zero = np.array([2.0, 0.6, 0.9]), np.zeros(3)
    v_r, sigma = np.ones(3), np.array([0.0, 0.1, 0.0])
    scales = directed_scales(d, zero, v_r, sigma, zero, 0.2, P)
    limit = directed_limit(d, zero, v_r, sigma, zero, 0.2, P)
    assert limit.row == 1 and limit.gap == 0.6
    assert limit.scale == scales.min() == directed_scale(d, zero, v_r, sigma, zero, 0.2, P) < 1.0
    assert limit.bare > limit.scale  # its 2σ = 0.2 m of room is what slows it
    assert limit.bare == directed_scale(d, zero, v_r, zero, zero, 0.2, P)
    free = directed_limit(np.array([5.0]), zero[:1], v_r[:1], zero[:1], zero[:1], 0.2, P)
    assert (free.row, free.scale, free.bare, free.gap) == (-1, 1.0, 1.0, np.inf)
    none = directed_limit(*[np.zeros(0)] * 5, 0.2, P)
    assert (none.row, none.scale) == (-1, 1.0)


def test_envelope_rows_name_every_row_in_the_order_of_the_envelopes():
    ids, links = np.array([1, 2, 3]), ((1, 2), (2, 3), (4, 5))  # 4 and 5 not tracked: no limb
    x, v = np.eye(3), np.zeros((3, 3))
    seg, vel, fields = limb_envelopes(ids, x, v, (np.full(3, 0.05), np.zeros(3), np.zeros(3)), links)
    owner = np.array([3, -1, 0, -1, -1])  # a point on the limb 1–2, one on part 1, three unmonitored
    points = np.arange(15.0).reshape(5, 3)
    cloud = with_cloud_points((seg, vel, *fields), points, np.zeros(5), owner, 1.6)
    kinds, parts = envelope_rows(ids, links, owner)
    assert len(kinds) == len(cloud.envelopes[0]) + len(cloud.unmonitored)
    assert [LIMITS[k] for k in kinds] == ["part"] * 3 + ["limb"] * 2 + ["points"] * 2 + ["unmonitored"] * 3
    np.testing.assert_array_equal(parts, [[1, -1], [2, -1], [3, -1], [1, 2], [2, 3], [1, 2], [1, -1], *[[-1, -1]] * 3])
    assert envelope_rows(ids[:0], links, np.zeros(0, int))[0].shape == (0,)


def _status(p: SsmParams, sigma: float = 0.01, cloud: np.ndarray | None = None, tracked: bool = True) -> dict:
    """The driver's last ``arm_status`` after the sweep under a right hand (id 3) coming down at 1.5 m/s from
    0.75 m above the path (or a cloud), with ``limits``: the ``ssm_limit`` it reported meanwhile and the smallest
    ``ssm_gap_m``."""
    n = int(tracked)
    sces = sces_message(ABOVE[None][:n], np.array([[0.0, 0.0, -1.5]])[:n], sigma, [3][:n])
    statuses = sweep(ArmDriverParams(ssm=p, names=NAMES), sces, cloud)[2]
    assert len(statuses) >= 20  # 10 Hz, and at every change of mode
    gaps = [s["ssm_gap_m"] for s in statuses if "ssm_gap_m" in s]
    return statuses[-1] | {"limits": {s["ssm_limit"] for s in statuses} - {""}, "gap": min(gaps, default=np.inf)}


def test_the_driver_names_the_part_that_slows_it_and_the_time_it_took():
    status = _status(P)
    assert status["limits"] == {"person 1 RH"}
    assert 0.0 < status["gap"] < 0.8
    assert status["ssm_lost_part_s"] > 0.2  # the arm slowed to below half its speed for part of 2 s
    assert status["ssm_lost_limb_s"] == status["ssm_lost_points_s"] == status["ssm_lost_unmonitored_s"] == 0.0
    assert 0.0 < status["ssm_lost_sigma_s"] <= status["ssm_lost_part_s"]  # here: the 2σ of 1 cm decide it


def test_the_sigma_share_grows_with_the_tracks_uncertainty():
    sure, unsure = _status(P), _status(P, sigma=0.15)
    assert unsure["ssm_lost_sigma_s"] > sure["ssm_lost_sigma_s"] + 0.1
    assert unsure["ssm_lost_part_s"] > sure["ssm_lost_part_s"]


def test_an_untracked_object_in_the_cloud_is_an_unmonitored_point():
    status = _status(replace(P, clouds=True), cloud=ABOVE + BLOB, tracked=False)
    assert status["limits"] == {"unmonitored point"}
    assert status["ssm_lost_unmonitored_s"] > 0.2 and status["ssm_lost_part_s"] == 0.0
    assert status["ssm_lost_sigma_s"] == 0.0  # a point has no deviation


@pytest.mark.parametrize("tracked", [True, False])
def test_the_standard_form_names_the_track_or_the_point(tracked):
    p = SsmParams(clouds=True)  # one v_h for all: the arm slows for anything within its protective separation
    status = _status(p, cloud=None if tracked else ABOVE + BLOB, tracked=tracked)
    assert status["limits"] == {"person 1 RH" if tracked else "unmonitored point"}
    assert status["ssm_lost_sigma_s"] == 0.0
    assert status[f"ssm_lost_{'part' if tracked else 'unmonitored'}_s"] > 0.0


def test_without_ssm_the_status_has_no_ssm_fields():
    status = sweep(ArmDriverParams(), sces_message(ABOVE[None]))[2][-1]
    assert not [k for k in status if k.startswith("ssm_")]


def test_the_campaign_pools_the_drivers_account_per_scene():
    from cease_sim.campaign.metrics import pooled_seconds, seconds_text

    runs = [{"ssm_lost_s": {"part": 1.0, "unmonitored": 0.5, "sigma": 0.4}}, {"ssm_lost_s": dict.fromkeys(LOST, 0.0)}]
    assert pooled_seconds(runs, "ssm_lost_s") == {"part": 0.5, "unmonitored": 0.25, "sigma": 0.2}
    assert pooled_seconds([*runs, {}], "ssm_lost_s") is None and pooled_seconds([], "ssm_lost_s") is None
    modes = [{"mode_s": {"follow": 8.0, "held": 2.0}}, {"mode_s": {"follow": 6.0, "waiting": 1.0}}]
    assert pooled_seconds(modes, "mode_s") == {"follow": 7.0, "held": 1.0, "waiting": 0.5}  # a mode not seen: 0
    text = seconds_text("cease", "SSM took", {"part": 0.5, "sigma": 0.2}, skip="sigma")
    assert text.endswith("SSM took (s / scene): part 0.50")
