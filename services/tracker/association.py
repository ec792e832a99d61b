"""Which track a labelled measurement belongs to, beyond its label: a pose detector exchanges a person's left and
right arms and hands in some frames (the detector model's ``swap_prob``, 6 % of frames on the ``mediapipe``
backend); fused under their labels, such frames drag both tracks towards each other."""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field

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


@dataclass
class Relabelling:
    """Not in the paper: the tracks' own identities corrected when the detector insists. :func:`unswapped` fits each
    message's labels to the tracks, so once two mirror tracks have exchanged places (a swap that fitted, a hand
    crossing the other) every later, correctly labelled message is exchanged too and the tracks stay swapped until
    one is lost — a right hand tracked as the left for seconds (training scene 1358: 0.38 m from its own track, 2 cm
    from its mirror's). When a person's labels were exchanged in ``after`` messages in a row (a detector swap in each
    of them: ``swap_prob⁵`` ≈ 8·10⁻⁷ for the ``mediapipe`` model's 6 %), the tracks are exchanged instead and the
    measurements keep the detector's labels. ``after`` 0: off."""

    groups: tuple[tuple[tuple[int, int], ...], ...]  # per person: left/right pairs, hands first
    after: int = 5
    runs: dict[int, int] = field(default_factory=dict)  # per mirror group: messages in a row that exchanged it
    exchanged: int = 0  # groups whose tracks were exchanged

    def __post_init__(self) -> None:
        self.members = [{p for pair in group for p in pair} for group in self.groups]  # each group's part ids

    def __call__(
        self, labels: list[int], z: np.ndarray, r: np.ndarray, prior: Callable[[int], Prior | None], states: tuple
    ) -> list[int]:
        """The track each measurement belongs to: :func:`unswapped` of the detector's ``labels``, or those labels for
        a group whose tracks' entries in every dict of ``states`` (keyed by part id) were just exchanged."""
        ids = unswapped(labels, z, r, self.groups, prior)
        if self.after <= 0:
            return ids
        out = list(ids)
        for g, (group, members) in enumerate(zip(self.groups, self.members, strict=True)):
            rows = [k for k, pid in enumerate(labels) if pid in members]
            if not rows:
                continue
            self.runs[g] = self.runs.get(g, 0) + 1 if any(out[k] != labels[k] for k in rows) else 0
            if self.runs[g] >= self.after:
                for a, b in group:
                    for state in states:
                        _exchange(state, a, b)
                for k in rows:
                    out[k] = labels[k]
                self.runs[g], self.exchanged = 0, self.exchanged + 1
        return out


_NONE = object()  # a part with no entry in a state dict


def _exchange(state: dict, a: int, b: int) -> None:
    """Parts ``a`` and ``b`` exchange their entries in ``state`` (one without an entry gives the other none)."""
    va, vb = state.pop(a, _NONE), state.pop(b, _NONE)
    if vb is not _NONE:
        state[a] = vb
    if va is not _NONE:
        state[b] = va
