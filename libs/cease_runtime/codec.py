"""The msgpack envelope ``{schema, seq, stamp_ns, src, body}``; arrays travel as ``{dtype, shape, data}``."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import msgpack
import numpy as np

ARRAY_KEYS = frozenset(("dtype", "shape", "data"))
ENVELOPE_KEYS = ("schema", "seq", "stamp_ns", "src", "body")


class DecodeError(ValueError):
    """A payload that is not a valid envelope (the message names what is wrong)."""


@dataclass(frozen=True)
class Envelope:
    schema: str
    seq: int
    stamp_ns: int
    src: str
    body: dict[str, Any]


def _default(obj: object) -> object:
    if isinstance(obj, np.ndarray):
        arr = np.ascontiguousarray(obj)
        return {"dtype": arr.dtype.str, "shape": list(arr.shape), "data": arr.tobytes()}
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"cannot encode {type(obj).__name__}")


def encode(env: Envelope) -> bytes:
    """Pack an envelope; numpy arrays become ``{dtype, shape, data}``, numpy scalars plain numbers."""
    return msgpack.packb(
        {"schema": env.schema, "seq": env.seq, "stamp_ns": env.stamp_ns, "src": env.src, "body": env.body},
        default=_default,
        use_bin_type=True,
    )


def decode(payload: bytes) -> Envelope:
    """Unpack an envelope (arrays stay as dicts until the schema check converts them)."""
    try:
        raw = msgpack.unpackb(payload, raw=False, strict_map_key=True)
    except Exception as exc:
        raise DecodeError(f"payload: not msgpack ({type(exc).__name__}: {exc})") from None
    if not isinstance(raw, dict):
        raise DecodeError(f"payload: envelope must be a map, got {type(raw).__name__}")
    missing = [k for k in ENVELOPE_KEYS if k not in raw]
    if missing:
        raise DecodeError(f"envelope: missing {', '.join(missing)}")
    types = {"schema": str, "seq": int, "stamp_ns": int, "src": str, "body": dict}
    for key, typ in types.items():
        if not isinstance(raw[key], typ) or isinstance(raw[key], bool):
            raise DecodeError(f"envelope.{key}: expected {typ.__name__}, got {type(raw[key]).__name__}")
    return Envelope(raw["schema"], raw["seq"], raw["stamp_ns"], raw["src"], raw["body"])


@functools.lru_cache(maxsize=256)
def _dtype(text: Any) -> np.dtype:
    return np.dtype(text)


_BYTES = (bytes, bytearray)


def as_array(value: dict[str, Any]) -> np.ndarray:
    """An ``{dtype, shape, data}`` map as a read-only numpy array (raises ValueError when inconsistent)."""
    text = value["dtype"]
    dtype = _dtype(text) if isinstance(text, str) else np.dtype(text)
    shape = tuple([int(s) for s in value["shape"]])
    data = value["data"]
    if not isinstance(data, _BYTES):
        raise ValueError(f"data: expected bytes, got {type(data).__name__}")
    if min(shape, default=0) < 0 or math.prod(shape) * dtype.itemsize != len(data):
        raise ValueError(f"shape {list(shape)} × {dtype.str} does not match {len(data)} bytes")
    return np.frombuffer(data, dtype=dtype).reshape(shape)


def arrays_to_numpy(value: Any) -> Any:
    """Replace every ``{dtype, shape, data}`` map in a decoded body by its array."""
    if isinstance(value, dict):
        if value.keys() == ARRAY_KEYS:
            return as_array(value)
        return {k: arrays_to_numpy(v) if isinstance(v, dict | list) else v for k, v in value.items()}
    if isinstance(value, list):
        return [arrays_to_numpy(v) if isinstance(v, dict | list) else v for v in value]
    return value
