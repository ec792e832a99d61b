"""A compiled checker for the flat JSON Schemas messages use, ~20× faster than generic validation.

Supported: an ``object`` of ``properties`` (``required``, ``additionalProperties: false``) whose values are
``ndarray`` maps, ``integer`` (``minimum``), ``number`` (``finite``, ``exclusiveMinimum``, ``maximum``) or
``string`` (``enum``, ``pattern``, ``maxLength``); annotations (``description``, ``title``, ``$comment``) are ignored,
as jsonschema ignores them. Anything else returns ``None`` from :func:`compile_schema` and the
registry validates with jsonschema; a test cross-checks both on the same bad inputs.
"""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Callable
from typing import Any

import numpy as np

from .codec import ARRAY_KEYS

Check = Callable[[Any], Any]
ANNOTATIONS = frozenset({"description", "title", "$comment"})  # keywords that validate nothing
_BYTES = (bytes, bytearray)


class FieldError(ValueError):
    def __init__(self, field: str, reason: str) -> None:
        super().__init__(f"{field}: {reason}")
        self.field, self.reason = field, reason


@functools.lru_cache(maxsize=256)
def _dtype(text: str) -> tuple[np.dtype, str, bool]:
    """A dtype, its ``str`` and whether it is a float (what an array check asks of it, worked out once)."""
    dtype = np.dtype(text)
    return dtype, dtype.str, dtype.kind == "f"


def _array_check(name: str, spec: dict[str, Any]) -> Check:
    dtypes = {np.dtype(d).str for d in spec.get("dtype", [])}
    shape = spec.get("shape")
    fits = _shape_test(shape)
    max_elements = spec.get("max_elements")
    finite = spec.get("finite", False)

    def check(value: Any) -> np.ndarray:
        if not isinstance(value, dict) or value.keys() != ARRAY_KEYS:
            raise FieldError(name, "expected an array map {dtype, shape, data}")
        try:
            dtype, text, floating = _dtype(value["dtype"])
            dims = tuple([int(s) for s in value["shape"]])
        except (TypeError, ValueError) as exc:
            raise FieldError(name, f"bad array: {exc}") from None
        data = value["data"]
        if not isinstance(data, _BYTES):
            raise FieldError(name, f"bad array: data must be bytes, got {type(data).__name__}")
        if dtypes and text not in dtypes:
            raise FieldError(name, f"dtype {dtype.name} not in {spec['dtype']}")
        size = math.prod(dims)
        if size * dtype.itemsize != len(data) or min(dims, default=0) < 0:
            raise FieldError(name, f"bad array: shape {list(dims)} × {text} does not match {len(data)} bytes")
        if not fits(dims):
            raise FieldError(name, f"shape {list(dims)} does not match {shape}")
        if max_elements is not None and size > max_elements:
            raise FieldError(name, f"{size} elements, more than {max_elements}")
        arr = np.frombuffer(data, dtype).reshape(dims)
        if finite and floating and np.count_nonzero(np.isfinite(arr)) != size:
            raise FieldError(name, "contains NaN or inf")
        return arr

    return check


def _shape_test(shape: list[int | None] | None) -> Callable[[tuple[int, ...]], bool]:
    """Whether dimensions match ``shape`` (``None``: any length there; no shape: anything)."""
    if shape is None:
        return lambda dims: True
    if None not in shape:
        fixed = tuple(shape)
        return lambda dims: dims == fixed
    ndim, known = len(shape), [(i, s) for i, s in enumerate(shape) if s is not None]
    if len(known) == 1:
        ((at, size),) = known
        return lambda dims: len(dims) == ndim and dims[at] == size
    return lambda dims: len(dims) == ndim and all(dims[i] == s for i, s in known)


def _scalar_check(name: str, spec: dict[str, Any]) -> Check | None:
    kind = spec.get("type")
    if kind == "integer" and set(spec) <= {"type", "minimum"}:
        lo = spec.get("minimum")

        def check_int(value: Any) -> int:
            if not isinstance(value, int) or isinstance(value, bool):
                raise FieldError(name, f"{value!r} is not of type 'integer'")
            if lo is not None and value < lo:
                raise FieldError(name, f"{value} is less than the minimum of {lo}")
            return value

        return check_int
    if kind == "number" and set(spec) <= {"type", "finite", "exclusiveMinimum", "maximum"}:
        finite, lo, hi = spec.get("finite", False), spec.get("exclusiveMinimum"), spec.get("maximum")

        def check_num(value: Any) -> float:
            if not isinstance(value, int | float) or isinstance(value, bool):
                raise FieldError(name, f"{value!r} is not of type 'number'")
            if finite and not math.isfinite(value):
                raise FieldError(name, f"non-finite number {value}")
            if lo is not None and not value > lo:
                raise FieldError(name, f"{value} is less than or equal to the minimum of {lo}")
            if hi is not None and value > hi:
                raise FieldError(name, f"{value} is greater than the maximum of {hi}")
            return value

        return check_num
    if kind == "string" and set(spec) <= {"type", "enum", "pattern", "maxLength"}:
        enum, max_len = spec.get("enum"), spec.get("maxLength")
        pattern = re.compile(spec["pattern"]) if "pattern" in spec else None

        def check_str(value: Any) -> str:
            if not isinstance(value, str):
                raise FieldError(name, f"{value!r} is not of type 'string'")
            if enum is not None and value not in enum:
                raise FieldError(name, f"{value!r} is not one of {enum}")
            if max_len is not None and len(value) > max_len:
                raise FieldError(name, f"{value!r} is too long")
            if pattern is not None and not pattern.search(value):
                raise FieldError(name, f"{value!r} does not match {pattern.pattern!r}")
            return value

        return check_str
    return None


def compile_schema(schema: dict[str, Any]) -> Check | None:
    """A checker returning the body with arrays as numpy, raising :class:`FieldError`; ``None`` if unsupported."""
    if schema.get("type") != "object" or schema.get("additionalProperties") is not False:
        return None
    fields: dict[str, Check] = {}
    for name, annotated in schema.get("properties", {}).items():
        spec = {k: v for k, v in annotated.items() if k not in ANNOTATIONS}
        check = _array_check(name, spec["ndarray"]) if set(spec) == {"ndarray"} else _scalar_check(name, spec)
        if check is None:
            return None
        fields[name] = check
    required = list(schema.get("required", []))
    names = frozenset(fields)

    def check_body(body: Any) -> dict[str, Any]:
        if not isinstance(body, dict):
            raise FieldError("(root)", f"{type(body).__name__} is not of type 'object'")
        for name in required:
            if name not in body:
                raise FieldError("(root)", f"{name!r} is a required property")
        if not body.keys() <= names:
            extra = body.keys() - names
            raise FieldError("(root)", f"additional properties are not allowed ({', '.join(sorted(map(str, extra)))})")
        return {name: fields[name](value) for name, value in body.items()}

    return check_body
