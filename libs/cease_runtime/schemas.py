"""Message and file schemas (JSON Schema in ``schemas/``) with two keywords of our own:

- ``ndarray: {dtype: [...], shape: [n | null, ...], finite: bool}`` — an ``{dtype, shape, data}`` map;
- ``finite: true`` — a number that is not NaN or inf.

:meth:`SchemaRegistry.check` validates a decoded body and returns it with arrays as numpy; an error names the field.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
from jsonschema import Draft202012Validator, validators
from jsonschema.exceptions import ValidationError

from .codec import ARRAY_KEYS, arrays_to_numpy, as_array
from .fastcheck import FieldError, compile_schema
from .resources import data_dir


class SchemaError(ValueError):
    """A body or file that does not match its schema; ``field`` is the dotted path of the offending value."""

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(f"{field}: {reason}")
        self.field, self.reason = field, reason


def _ndarray(validator: Any, spec: dict[str, Any], instance: Any, schema: dict[str, Any]) -> Iterator[ValidationError]:
    if not isinstance(instance, dict) or instance.keys() != ARRAY_KEYS:
        yield ValidationError("expected an array map {dtype, shape, data}")
        return
    try:
        arr = as_array(instance)
    except (TypeError, ValueError) as exc:
        yield ValidationError(f"bad array: {exc}")
        return
    if "dtype" in spec and arr.dtype.str not in spec["dtype"] and arr.dtype.name not in spec["dtype"]:
        yield ValidationError(f"dtype {arr.dtype.name} not in {spec['dtype']}")
    shape = spec.get("shape")
    if shape is not None and (
        len(shape) != arr.ndim or any(s is not None and s != a for s, a in zip(shape, arr.shape, strict=True))
    ):
        yield ValidationError(f"shape {list(arr.shape)} does not match {shape}")
    if "max_elements" in spec and arr.size > spec["max_elements"]:
        yield ValidationError(f"{arr.size} elements, more than {spec['max_elements']}")
    if spec.get("finite") and arr.dtype.kind == "f" and not np.isfinite(arr).all():
        yield ValidationError("contains NaN or inf")


def _finite(validator: Any, finite: bool, instance: Any, schema: dict[str, Any]) -> Iterator[ValidationError]:
    if finite and isinstance(instance, float) and not math.isfinite(instance):
        yield ValidationError(f"non-finite number {instance}")


_Validator = validators.extend(Draft202012Validator, {"ndarray": _ndarray, "finite": _finite})


def _field(error: ValidationError) -> str:
    path = ".".join(str(p) for p in error.absolute_path)
    return path or "(root)"


class _Validators(dict[str, Any]):
    """jsonschema validators by ``$id``, each made (its schema checked against the meta-schema) on first use: most
    messages only ever meet the compiled checker, and checking every schema costs a start-up ~0.4 s."""

    def __init__(self, schemas: dict[str, dict[str, Any]]) -> None:
        super().__init__()
        self.schemas = schemas

    def __missing__(self, schema_id: str) -> Any:
        schema = self.schemas[schema_id]
        _Validator.check_schema(schema)
        self[schema_id] = validator = _Validator(schema)
        return validator


class SchemaRegistry:
    """All schemas found in a folder, by their ``$id``. Flat message schemas run through a compiled checker
    (:mod:`cease_runtime.fastcheck`); the rest (scenario and deploy files) through jsonschema."""

    def __init__(self, folder: Path | None = None) -> None:
        folder = data_dir("schemas") if folder is None else folder
        self.schemas: dict[str, dict[str, Any]] = {}
        self.compiled: dict[str, Any] = {}
        for path in sorted(folder.glob("*.json")):
            schema = json.loads(path.read_text())
            self.schemas[schema["$id"]] = schema
            compiled = compile_schema(schema)
            if compiled is not None:
                self.compiled[schema["$id"]] = compiled
        self.validators = _Validators(self.schemas)

    def check(self, schema_id: str, body: Any) -> Any:
        """Validate ``body`` against ``schema_id``; return it with arrays converted. Raises :class:`SchemaError`."""
        compiled = self.compiled.get(schema_id)
        if compiled is not None:
            try:
                return compiled(body)
            except FieldError as exc:
                raise SchemaError(exc.field, exc.reason) from None
        return self.check_generic(schema_id, body)

    def check_generic(self, schema_id: str, body: Any) -> Any:
        """Validate with jsonschema (every keyword) and convert arrays."""
        if schema_id not in self.schemas:
            raise SchemaError("schema", f"unknown schema {schema_id!r}")
        validator = self.validators[schema_id]
        error = next(iter(sorted(validator.iter_errors(body), key=lambda e: list(e.absolute_path))), None)
        if error is not None:
            raise SchemaError(_field(error), error.message)
        return arrays_to_numpy(body)


@cache
def default_registry() -> SchemaRegistry:
    return SchemaRegistry()
