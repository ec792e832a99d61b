"""Malformed payloads for a message schema: random bytes, broken envelopes, wrong schema ids, missing and extra
fields, wrong types, NaN/inf, huge arrays, wrong shapes and dtypes. Every one must be rejected by a receiver."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np

from cease_runtime.codec import Envelope, encode
from cease_runtime.schemas import SchemaRegistry


def _array(spec: dict, rows: int = 2) -> np.ndarray:
    """``rows`` along the first free dimension, 2 along any other."""
    dims = list(spec["shape"])
    free = [k for k, d in enumerate(dims) if d is None]
    shape = tuple((rows if k == free[0] else 2) if d is None else d for k, d in enumerate(dims))
    return np.full(shape, 0.1, dtype=np.dtype(spec["dtype"][0]))


def example(schema: dict) -> dict[str, Any]:
    """A body of the schema's shape with plain values (what is mutated)."""
    body: dict[str, Any] = {}
    for name, spec in schema["properties"].items():
        if "ndarray" in spec:
            body[name] = _array(spec["ndarray"])
        elif "enum" in spec:
            body[name] = spec["enum"][0]
        elif spec.get("type") == "integer":
            body[name] = max(spec.get("minimum", 0), 1)
        elif spec.get("type") == "number":
            body[name] = 0.5
        else:
            body[name] = "left"
    return body


def malformed(schema_id: str, registry: SchemaRegistry, rng: np.random.Generator) -> Iterator[tuple[str, bytes]]:
    """``(kind, payload)`` pairs, each invalid for ``schema_id``."""
    schema = registry.validators[schema_id].schema
    base = example(schema)

    def env(body: Any, sid: str = schema_id) -> bytes:
        return encode(Envelope(sid, 1, 0, "fuzz/main", body))

    for n in (0, 1, 7, 64, 300):
        yield "bytes", rng.integers(0, 256, n, dtype=np.uint8).tobytes()
    good = env(base)
    yield "truncated", good[: len(good) // 2]
    yield "schema", env(base, "cease/joint_state/v1" if schema_id != "cease/joint_state/v1" else "cease/sces/v1")
    yield "unknown schema", env(base, "cease/nope/v9")
    yield "not a map", env([1, 2, 3])
    yield "extra", env({**base, "surprise": 1})
    for name, spec in schema["properties"].items():
        if name in schema.get("required", []):
            yield f"missing {name}", env({k: v for k, v in base.items() if k != name})
        for wrong in ("text", None, [1.0, 2.0], {"a": 1}, True):
            if "ndarray" in spec or not isinstance(wrong, type(base[name])):
                yield f"type {name}", env({**base, name: wrong})
        if "ndarray" in spec:
            a = spec["ndarray"]
            if a.get("finite"):
                for bad in (np.nan, np.inf, -np.inf):
                    arr = _array(a)
                    arr.flat[rng.integers(arr.size)] = bad
                    yield f"nan {name}", env({**base, name: arr})
            if "max_elements" in a:
                free = [k for k, d in enumerate(a["shape"]) if d is None]
                row = int(np.prod([d if d is not None else 2 for k, d in enumerate(a["shape"]) if k != free[0]]))
                yield f"huge {name}", env({**base, name: _array(a, a["max_elements"] // row + 2)})
            yield f"shape {name}", env({**base, name: np.zeros((2,) * (len(a["shape"]) + 1), a["dtype"][0])})
            yield f"dtype {name}", env({**base, name: _array(a).astype(np.int8)})
            raw = encode(Envelope(schema_id, 1, 0, "fuzz/main", {**base, name: _array(a)}))
            yield f"bytes {name}", raw.replace(_array(a).tobytes(), b"\x00" * 3, 1)
        elif spec.get("type") == "number" and spec.get("finite"):
            for bad in (float("nan"), float("inf")):
                yield f"nan {name}", env({**base, name: bad})
        elif spec.get("type") == "string" and "maxLength" in spec:
            yield f"long {name}", env({**base, name: "x" * (spec["maxLength"] + 1)})
