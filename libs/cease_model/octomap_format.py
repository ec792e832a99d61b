"""octomap's binary tree format (``writeBinary``, ``.bt``): Morton codes of octree keys and the pruned,
maximum-likelihood tree of a set of depth-16 leaves, byte for byte what the octomap library writes
(``tests/test_octree.py``), which ``fcl.OcTree`` reads."""

from __future__ import annotations

import numpy as np

TREE_DEPTH = 16
KEY_OFFSET = 1 << (TREE_DEPTH - 1)  # octomap's tree_max_val: key = floor(coord / resolution) + 32768
FREE, OCCUPIED, INNER = 1, 2, 3  # a child's 2-bit code in octomap's binary stream


def _spread_bits(v: np.ndarray) -> np.ndarray:
    """Insert two zero bits between the 16 low bits of ``v`` (for a 3-D Morton code)."""
    v = v.astype(np.uint64) & np.uint64(0xFFFF)
    for shift, mask in ((16, 0x0000FF0000FF), (8, 0x00F00F00F00F), (4, 0x0C30C30C30C3), (2, 0x249249249249)):
        v = (v | (v << np.uint64(shift))) & np.uint64(mask)
    return v


def morton_keys(keys: np.ndarray) -> np.ndarray:
    """Octomap child order: bit 0 of each 3-bit group is x, bit 1 y, bit 2 z (``keys``: ``(N, 3)`` octree keys)."""
    return _spread_bits(keys[:, 0]) | (_spread_bits(keys[:, 1]) << np.uint64(1)) | (_spread_bits(keys[:, 2]) << 2)


def octomap_binary_data(codes: np.ndarray, states: np.ndarray) -> tuple[bytes, int]:
    """octomap's ``writeBinaryData`` of a maximum-likelihood tree whose depth-16 leaves are ``codes`` (Morton codes of
    the keys, unique) with ``states`` FREE or OCCUPIED, after octomap's ``prune`` (8 equal leaf siblings collapse).

    Pre-order over inner nodes, children in index order; each inner node writes two bytes, children 0–3 then 4–7,
    2 bits per child: 00 unknown, 01 free, 10 occupied, 11 inner. Empty map: no bytes. Also returns the tree's
    node count (octomap's ``size()``, the ``.bt`` header's ``size``).
    """
    if len(codes) == 0:
        return b"", 0
    order = np.argsort(codes)
    codes, states = codes[order].astype(np.uint64), states[order].astype(np.uint8)
    inner_codes, inner_levels, inner_bytes = [], [], []
    for level in range(1, TREE_DEPTH + 1):
        parents = codes >> np.uint64(3)
        start = np.flatnonzero(np.r_[True, parents[1:] != parents[:-1]])
        count = np.diff(np.r_[start, len(codes)])
        first = states[start]
        same = np.minimum.reduceat(states, start) == np.maximum.reduceat(states, start)
        collapse = (count == 8) & same & (first != INNER)
        child = (codes & np.uint64(7)).astype(np.int64)
        bits = states.astype(np.uint16) << (2 * child).astype(np.uint16)
        packed = np.add.reduceat(bits, start)  # distinct children: their bit fields never overlap
        keep = ~collapse
        inner_codes.append(parents[start][keep])
        inner_levels.append(np.full(int(keep.sum()), level))
        inner_bytes.append(np.stack([packed[keep] & 0xFF, packed[keep] >> 8], axis=-1).astype(np.uint8))
        codes = parents[start]
        states = np.where(collapse, first, INNER).astype(np.uint8)
    all_codes = np.concatenate(inner_codes)
    all_levels = np.concatenate(inner_levels)
    padded = all_codes << (np.uint64(3) * all_levels.astype(np.uint64))
    pre_order = np.lexsort((-all_levels, padded))
    data = np.concatenate(inner_bytes)[pre_order]
    fields = np.unpackbits(data.reshape(-1)).reshape(-1, 4, 2).any(axis=-1)
    return data.tobytes(), 1 + int(fields.sum())


def octomap_file(data: bytes, resolution: float, size: int) -> bytes:
    """The ``.bt`` file around :func:`octomap_binary_data` (octomap's ``writeBinary`` header)."""
    header = (
        "# Octomap OcTree binary file\n# (feel free to add / change comments, but leave the first line as it is!)\n#\n"
        f"id OcTree\nsize {size}\nres {resolution:g}\ndata\n"
    )
    return header.encode() + data
