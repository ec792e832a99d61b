"""Which track a labelled measurement belongs to, beyond its label: a pose detector exchanges a person's left and
right arms and hands in some frames (the detector model's ``swap_prob``, 11 % of frames on the ``mediapipe``
backend); fused under their labels, such frames drag both tracks towards each other."""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable

import numpy as np

from cease_model.tracking import mirror_swapped

Prior = tuple[np.ndarray, np.ndarray]


def unswapped(
    ids: list[int],
    z: np.ndarray,
    r: np.ndarray,
    groups: tuple[tuple[tuple[int, int], ...], ...],
    prior: Callable[[int], Prior | None],
) -> list[int]:
    """``ids`` with a person's left/right pairs (``groups``: per person, the hands' pair first) exchanged where the
    hands' measurements fit the hands' tracks better exchanged (:func:`cease_model.tracking.mirror_swapped`; the
    arms' measurements, centroids of long limbs, are too biased to decide). ``prior(pid)``: part ``pid``'s confirmed
    track predicted to the measurements' time, ``None`` when it has none (the person keeps its labels then). A label
    measured twice in one message (a false detection beside a real one) is left to the gate."""
    out, counts = list(ids), Counter(ids)
    once = {pid: k for k, pid in enumerate(ids) if counts[pid] == 1}
    for group in groups:
        a, b = group[0]
        if not counts[a] + counts[b] or max(counts[a], counts[b]) > 1:
            continue
        pa, pb = prior(a), prior(b)
        if pa is None or pb is None:
            continue
        measured = tuple((z[once[p]], r[once[p]]) if p in once else None for p in (a, b))
        if mirror_swapped((pa, pb), measured):  # type: ignore[arg-type]
            for pair in group:
                for p, q in (pair, pair[::-1]):
                    if p in once:
                        out[once[p]] = q
    return out
