"""Left/right swaps of a pose detector undone before fusion: the likelihood test and the per-person relabelling (the
tracker keeping two hands apart through swapped frames is in ``test_services_alone.py``)."""

import numpy as np

from cease_model.parts import DEFAULT_PARTS, Part, mirror_groups, part_label
from cease_model.tracking import mirror_swapped
from services.tracker.association import Relabelling, unswapped

RA, RH, LA, LH = (part_label(0, k) for k in (1, 2, 3, 4))
R_HAND, L_HAND = np.array([0.6, -0.2, 0.3]), np.array([0.6, 0.2, 0.3])


def _prior(x, var=1e-3):
    cov = np.eye(6) * var
    return np.r_[x, 0.0, 0.0, 0.0], cov


def _r(var=1e-3):
    return np.eye(3) * var


def test_mirror_groups_pair_each_persons_hands_first_then_arms():
    assert mirror_groups(DEFAULT_PARTS, 2) == (((RH, LH), (RA, LA)), ((part_label(1, 2), part_label(1, 4)),
                                               (part_label(1, 1), part_label(1, 3))))  # fmt: skip
    assert mirror_groups((Part("Body", 0.16, 0.12),), 1) == ()  # no hands: nothing to decide by
    assert mirror_groups(DEFAULT_PARTS[:4], 1) == ()  # one hand only
    assert mirror_groups(DEFAULT_PARTS[:3] + DEFAULT_PARTS[4:], 1) == (((3, 4),),)  # hands without the left arm


def test_exchanged_measurements_fit_exchanged_tracks_and_a_single_one_its_nearer_track():
    priors = (_prior(R_HAND), _prior(L_HAND))
    assert not mirror_swapped(priors, ((R_HAND, _r()), (L_HAND, _r())))
    assert mirror_swapped(priors, ((L_HAND, _r()), (R_HAND, _r())))
    assert mirror_swapped(priors, ((L_HAND + 0.01, _r()), None))  # "RH" seen where the left hand is
    assert not mirror_swapped(priors, (None, (L_HAND - 0.02, _r())))


def test_an_uncertain_track_does_not_take_its_counterparts_measurement():
    """The left hand unseen for long (σ 1 m): a right-hand measurement 15 cm from the right track stays right, though
    its Mahalanobis distance to the vague left track is smaller."""
    priors = (_prior(R_HAND, 0.01**2), _prior(L_HAND, 1.0))
    z = R_HAND + np.array([0.0, 0.15, 0.0])
    assert not mirror_swapped(priors, ((z, _r(0.05**2)), None))


def test_a_swapped_frame_is_relabelled_with_the_arms_and_a_doubled_label_is_left_alone():
    groups = mirror_groups(DEFAULT_PARTS, 1)
    priors = {RH: _prior(R_HAND), LH: _prior(L_HAND)}
    z = np.array([L_HAND, R_HAND, [0.5, 0.2, 0.4]])
    r = np.array([_r()] * 3)
    assert unswapped([RH, LH, RA], z, r, groups, priors.get) == [LH, RH, LA]
    assert unswapped([RH, LH, RA], z[[1, 0, 2]], r, groups, priors.get) == [RH, LH, RA]
    assert unswapped([RH, RH, RA], z, r, groups, priors.get) == [RH, RH, RA]  # a false detection beside it
    assert unswapped([RH, LH], z[:2], r[:2], groups, {RH: _prior(R_HAND)}.get) == [RH, LH]  # no left track yet


def test_tracks_that_exchanged_places_are_relabelled_once_the_detector_insists():
    """The hands' tracks sit on each other's hands: correctly labelled frames are exchanged to fit them, until the
    fifth in a row, when the tracks (and their bookkeeping) are exchanged and the labels kept; a lone swapped frame
    among correct ones changes nothing."""
    groups = mirror_groups(DEFAULT_PARTS, 1)
    tracks = {RH: _prior(L_HAND), LH: _prior(R_HAND)}  # swapped identities
    gated_run = {RH: 2}
    relabel = Relabelling(groups, after=5)
    z, r = np.array([R_HAND, L_HAND]), np.array([_r()] * 2)
    got = [relabel([RH, LH], z, r, tracks.get, (tracks, gated_run)) for _ in range(5)]
    assert got[:4] == [[LH, RH]] * 4 and got[4] == [RH, LH]
    assert np.allclose(tracks[RH][0][:3], R_HAND) and np.allclose(tracks[LH][0][:3], L_HAND)
    assert gated_run == {LH: 2} and relabel.exchanged == 1
    assert relabel([RH, LH], z, r, tracks.get, (tracks,)) == [RH, LH]  # now they fit as labelled

    right = {RH: _prior(R_HAND), LH: _prior(L_HAND)}
    frames = [z, z[[1, 0]], z, z[[1, 0]], z[[1, 0]], z]  # the detector's swaps, never five in a row
    runs = [relabel([RH, LH], f, r, right.get, (right,)) for f in frames]
    assert runs == [[RH, LH], [LH, RH], [RH, LH], [LH, RH], [LH, RH], [RH, LH]]
    assert np.allclose(right[RH][0][:3], R_HAND) and relabel.exchanged == 1
    swapped, off = {RH: _prior(L_HAND), LH: _prior(R_HAND)}, Relabelling(groups, after=0)  # the earlier tracker
    assert all(off([RH, LH], z, r, swapped.get, (swapped,)) == [LH, RH] for _ in range(8)) and not off.exchanged
