"""The tracked body parts (paper §V: Body, right arm, right hand, left arm, left hand) and their label ids."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Part:
    """A tracked part: its SCE radius (m), how far its seen surface lies in front of its centre (m), its axis at
    rest and ``extent``: how far (m) the part reaches either way along that axis from the centre it is tracked by
    (SSM keeps that segment; the limbs between parts are :data:`LIMB_LINKS`); ``reach``: how far (m) the part's centre
    can be from its person's Body centre (0: no bound; the tracker refuses a measurement or a track beyond it);
    ``length``: the part tip to tip as a camera sees it (0: compact, a hand) — the centroid of a part seen in part
    lies off its centre by up to half of what is unseen (:func:`cease_model.depth_processing.partial_view_variance`)."""

    name: str
    radius: float
    surface_offset: float
    rest_axis: tuple[float, float, float] = (0.0, 0.0, -1.0)  # the limb's direction at rest (a hanging arm)
    extent: float = 0.0
    reach: float = 0.0
    length: float = 0.0


# the paper's five; radii of the SCEs, and the surface offset perception pushes a seen centroid back by; reach: a
# shoulder sits about 0.3 m from the torso's centre, an elbow up to 0.35 m and a hand 0.7 m beyond it for a tall
# adult (the simulated people: at most 0.25 m for an arm, 0.50 m for a hand from the torso's middle, training
# 2150–2249); length: a torso hips to neck with its ends (0.82 m), an arm shoulder to wrist with its ends (0.66 m) —
# the simulated person's capsules at 1.75 m (:mod:`cease_sim.human`), about an adult's
DEFAULT_PARTS = (
    Part("Body", 0.16, 0.12, (0.0, 0.0, 1.0), 0.4, length=0.82),  # the torso's middle; ± 0.4 m: about hips to crown
    Part("RA", 0.05, 0.035, reach=0.7, length=0.66),
    Part("RH", 0.05, 0.035, reach=1.0),
    Part("LA", 0.05, 0.035, reach=0.7, length=0.66),
    Part("LH", 0.05, 0.035, reach=1.0),
)
PARTS = tuple(p.name for p in DEFAULT_PARTS)
# the left/right counterparts a pose detector exchanges (a person's arms and hands together); the first pair decides
MIRROR_PAIRS = (("RH", "LH"), ("RA", "LA"))
MIRROR = {a: b for pair in MIRROR_PAIRS for a, b in (pair, pair[::-1])}


def part_label(person: int, part: int, n_parts: int = len(PARTS)) -> int:
    """Id of a person's part in messages and label images (1-based; 0 is background)."""
    return 1 + person * n_parts + part


# label images: a person's surface no tracked part stands for (the simulated people's head and legs) is labelled
# ``REST_LABEL + person``; it counts to the person's size and to the Body's visibility, to no part's measurement (a
# pose detector's Body is the torso: the middle of the shoulders and hips)
REST_LABEL = 1000  # fixed, like the sim world's box and arm labels: compiled (cached) kernels read it


def rest_label(person: int) -> int:
    """The label of person ``person``'s surface that is no tracked part (:data:`REST_LABEL`)."""
    return REST_LABEL + person


def label_part(label: np.ndarray | int, n_parts: int = len(PARTS)) -> tuple[np.ndarray, np.ndarray]:
    """The person and part indices of part ids ``label`` (:func:`part_label`'s inverse; ids ≥ 1, else
    ``ValueError``), as arrays of ``label``'s shape."""
    label = np.asarray(label)
    if label.size and label.min() < 1:
        raise ValueError(f"part id: must be ≥ 1 (0 is no part), got {label.min()}")
    person, part = np.divmod(label - 1, n_parts)
    return np.asarray(person), np.asarray(part)


def part_names(parts: tuple[Part, ...], people: int) -> dict[int, str]:
    """``{part id: "person N <part>"}`` for ``people`` people (counted from 1, as an operator would)."""
    n = len(parts)
    return {part_label(i, k, n): f"person {i + 1} {p.name}" for i in range(people) for k, p in enumerate(parts)}


def part_table(parts: tuple[Part, ...], people: int, attribute: str) -> dict[int, Any]:
    """``{part id: value}`` of ``attribute`` (a :class:`Part` field: ``radius``, ``surface_offset``, ``length``, …) for
    ``people`` people."""
    return {part_label(i, k, len(parts)): getattr(p, attribute) for i in range(people) for k, p in enumerate(parts)}


# the tracked parts a person's limbs join: a link between two tracked centres lies along the limb (a forearm
# between the arm's and the hand's centres, an upper arm near the body's and the arm's), so SSM keeps the links too
LIMB_LINKS = (("Body", "RA"), ("RA", "RH"), ("Body", "LA"), ("LA", "LH"))


def limb_links(parts: tuple[Part, ...], people: int) -> tuple[tuple[int, int], ...]:
    """The part id pairs of :data:`LIMB_LINKS` for ``people`` people (pairs of names ``parts`` lacks are left out)."""
    index = {p.name: k for k, p in enumerate(parts)}
    pairs = [(index[a], index[b]) for a, b in LIMB_LINKS if a in index and b in index]
    n = len(parts)
    return tuple((part_label(i, a, n), part_label(i, b, n)) for i in range(people) for a, b in pairs)


def part_extents(parts: tuple[Part, ...], people: int) -> dict[int, tuple[float, float, float]]:
    """``{part id: extent · rest axis}`` of the parts with an extent (the Body's torso and head above and below its
    tracked centre, upright), for ``people`` people."""
    ext, axis = part_table(parts, people, "extent"), part_table(parts, people, "rest_axis")
    return {i: tuple(float(e * a) for a in axis[i]) for i, e in ext.items() if e > 0}


def body_reach(parts: tuple[Part, ...], people: int) -> dict[int, tuple[int, float]]:
    """``{part id: (its person's Body id, reach)}`` of the parts with a reach (none when ``parts`` has no Body)."""
    names = [p.name for p in parts]
    if "Body" not in names:
        return {}
    body, n = names.index("Body"), len(parts)
    return {
        part_label(i, k, n): (part_label(i, body, n), p.reach)
        for i in range(people)
        for k, p in enumerate(parts)
        if p.reach > 0
    }


def mirror_groups(parts: tuple[Part, ...], people: int) -> tuple[tuple[tuple[int, int], ...], ...]:
    """Per person, the part id pairs of :data:`MIRROR_PAIRS` that ``parts`` has (none for a person without the
    deciding pair)."""
    index, n = {p.name: k for k, p in enumerate(parts)}, len(parts)
    if not set(MIRROR_PAIRS[0]) <= set(index):
        return ()
    pairs = [(index[a], index[b]) for a, b in MIRROR_PAIRS if a in index and b in index]
    return tuple(tuple((part_label(i, a, n), part_label(i, b, n)) for a, b in pairs) for i in range(people))
