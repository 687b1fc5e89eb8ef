"""Reading camera/rig JSON with errors that name the offending field.

Every message starts with a prefix locating the object (e.g. "rig.json: left.") and the
key, so "rig.json: left.fx: expected a finite number, got 'abc'" tells the user what to fix.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")


class FieldReader:
    """Typed access to the keys of one JSON object."""

    def __init__(self, data: Any, prefix: str = ""):
        if not isinstance(data, Mapping):
            where = prefix.rstrip(". ").rstrip(":") or "camera"
            raise ValueError(f"{where}: expected a JSON object, got {type(data).__name__}")
        self.data = data
        self.prefix = prefix

    def error(self, key: str, message: str) -> ValueError:
        return ValueError(f"{self.prefix}{key}: {message}")

    def raw(self, key: str) -> Any:
        if key not in self.data:
            raise self.error(key, "missing")
        return self.data[key]

    def number(self, key: str) -> float:
        return self.as_number(key, self.raw(key))

    def optional_number(self, key: str) -> float | None:
        """A number, or None when the key is absent or null."""
        value = self.data.get(key)
        return None if value is None else self.as_number(key, value)

    def integer(self, key: str) -> int:
        value = self.raw(key)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, f"expected an integer, got {value!r}")
        return value

    def numbers(self, key: str, length: int | None = None) -> tuple[float, ...]:
        value = self.raw(key)
        if not isinstance(value, list) or not value or (length is not None and len(value) != length):
            size = f"{length} numbers" if length is not None else "a non-empty list of numbers"
            raise self.error(key, f"expected {size}, got {value!r}")
        return tuple(self.as_number(key, v) for v in value)

    def matrix(self, key: str, rows: int, cols: int) -> tuple[tuple[float, ...], ...]:
        value = self.raw(key)
        if not isinstance(value, list) or len(value) != rows or any(
            not isinstance(row, list) or len(row) != cols for row in value
        ):
            raise self.error(key, f"expected a {rows}x{cols} matrix (list of rows), got {value!r}")
        return tuple(tuple(self.as_number(key, v) for v in row) for row in value)

    def as_number(self, key: str, value: Any) -> float:
        """`value` (found under `key`) as a float, or the field-naming ValueError."""
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise self.error(key, f"expected a finite number, got {value!r}")
        return float(value)


def build(factory: Callable[..., T], prefix: str, **kwargs: Any) -> T:
    """Call a constructor, prefixing its ValueErrors (which name a key) with `prefix`."""
    try:
        return factory(**kwargs)
    except ValueError as exc:
        raise ValueError(f"{prefix}{exc}") from None


def read_json(path: str | Path) -> Any:
    """A JSON file's content; invalid JSON is a ValueError naming the file."""
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path.name}: not valid JSON: {exc}") from None
