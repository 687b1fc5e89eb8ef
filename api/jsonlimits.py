"""Strict JSON for untrusted bytes, checked before parsing: a length cap, a nesting-depth
cap (so no parser recursion is ever at risk), and no NaN or Infinity, neither as
literals nor as numbers too large for a float. The checks scan the bytes once with
regular expressions and numpy, far faster than the parse they guard."""

from __future__ import annotations

import json
import math
import re
from typing import Any

import numpy as np

MAX_DEPTH = 32  # the deepest of the service's formats is 5
_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"', re.DOTALL)
# the only numbers that can overflow: three-digit positive exponents, or 309 digits
_BIG_EXPONENT = re.compile(rb"[eE]\+?\d{3,}")
_NUMBER_CHARS = frozenset(b"+-.0123456789eE")
_STEP = np.zeros(256, np.int8)
_STEP[list(b"[{")], _STEP[list(b"]}")] = 1, -1
_DIGIT = np.zeros(256, bool)
_DIGIT[list(b"0123456789")] = True
_CHUNK = 1 << 20


class JsonRefused(ValueError):
    """Bytes that are not acceptable JSON; the message says why (never the content)."""


def _scan(skeleton: np.ndarray) -> tuple[int, int]:
    """The deepest nesting of arrays and objects, and the longest run of digits, in JSON
    with its strings blanked."""
    deepest = level = longest = run = 0
    for start in range(0, len(skeleton), _CHUNK):  # chunks: no 8-byte counter per input byte
        part = skeleton[start:start + _CHUNK]
        levels = np.cumsum(_STEP[part], dtype=np.int64) + level
        deepest, level = max(deepest, int(levels.max())), int(levels[-1])
        digit = _DIGIT[part]
        count = np.cumsum(digit, dtype=np.int64)
        runs = count - np.maximum.accumulate(np.where(digit, 0, count))
        runs[:np.argmin(digit) if not digit.all() else len(digit)] += run  # a run from the chunk before
        longest, run = max(longest, int(runs.max())), int(runs[-1])
    return deepest, longest


def check(data: bytes, max_bytes: int, max_depth: int = MAX_DEPTH) -> None:
    """JsonRefused when `data` is longer than `max_bytes`, nested deeper than `max_depth`
    or holds a number that is not finite (whether or not it is valid JSON at all)."""
    if len(data) > max_bytes:
        raise JsonRefused(f"{len(data)} bytes: at most {max_bytes}")
    skeleton = _STRING.sub(b'""', data)
    deepest, longest = _scan(np.frombuffer(skeleton, np.uint8)) if skeleton else (0, 0)
    if deepest > max_depth:
        raise JsonRefused(f"nested deeper than {max_depth} levels")
    if b"NaN" in skeleton or b"Infinity" in skeleton:
        raise JsonRefused("NaN and Infinity are not allowed: numbers must be finite")
    if longest >= 309:
        raise JsonRefused("a number of 309 digits or more: too large")
    for exponent in _BIG_EXPONENT.finditer(skeleton) if b"e" in skeleton or b"E" in skeleton else ():
        start = exponent.start()
        while start > 0 and skeleton[start - 1] in _NUMBER_CHARS:
            start -= 1
        number = skeleton[start:exponent.end()]
        try:
            finite = math.isfinite(float(number))
        except ValueError:  # not a number after all: the parser will say so
            continue
        if not finite:
            raise JsonRefused(f"{number[:24].decode()}: too large for a number")


def loads(data: bytes, max_bytes: int, max_depth: int = MAX_DEPTH) -> Any:
    """`data` parsed after `check`; JsonRefused when it fails or is not JSON."""
    check(data, max_bytes, max_depth)
    try:
        return json.loads(data)
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise JsonRefused(f"not valid JSON ({e})") from None
