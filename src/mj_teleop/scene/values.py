"""A key's value, coerced to its type: what a scene file and a ``Scene`` built in Python
are both held to (``read``, ``validate.typed_section``)."""

from __future__ import annotations

import math
from typing import Any

from mj_teleop.errors import SceneError

__all__ = ["coerce", "coerce_pair"]


def coerce(raw: Any, kind: type, src: str, where: str) -> Any:
    """``raw`` as a ``kind`` (bool, int, float, str, or tuple: a list of numbers as floats);
    a whole number becomes a float where a number goes, nothing else is converted.  Raises
    SceneError naming ``src``, ``where`` and the value otherwise (a bool as a number, a
    non-finite float)."""
    if kind is bool:
        if isinstance(raw, bool):
            return raw
        raise SceneError(f"{src}: {where} = {raw!r}: expected true or false")
    if kind is int:
        if isinstance(raw, int) and not isinstance(raw, bool):
            return raw
        raise SceneError(f"{src}: {where} = {raw!r}: expected a whole number")
    if kind is float:
        if isinstance(raw, (int, float)) and not isinstance(raw, bool):
            value = float(raw)
            if not math.isfinite(value):
                raise SceneError(f"{src}: {where} = {raw!r}: expected a finite number")
            return value
        raise SceneError(f"{src}: {where} = {raw!r}: expected a number")
    if kind is str:
        if isinstance(raw, str):
            return raw
        raise SceneError(f"{src}: {where} = {raw!r}: expected a string")
    if kind is tuple:
        if isinstance(raw, list) and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                         for v in raw):
            return tuple(float(v) for v in raw)
        raise SceneError(f"{src}: {where} = {raw!r}: expected a list of numbers")
    raise TypeError(kind)  # pragma: no cover - schema bug

def coerce_pair(raw: Any, default: Any, src: str, where: str) -> Any:
    """A [channel] key's value: one of the default's type, or a pair of them."""
    kind = type(default)
    names = {float: "a number", int: "a whole number", str: "a string"}

    def one(v: Any) -> Any:
        if kind is float and isinstance(v, (int, float)) and not isinstance(v, bool):
            if not math.isfinite(v):
                raise SceneError(f"{src}: {where} = {raw!r}: expected a finite number")
            return float(v)
        if kind is int and isinstance(v, int) and not isinstance(v, bool):
            return v
        if kind is str and isinstance(v, str):
            return v
        raise SceneError(f"{src}: {where} = {raw!r}: expected {names[kind]}, or a pair "
                         f"[master→slave, slave→master] of them")

    if isinstance(raw, (list, tuple)):
        if len(raw) != 2:
            raise SceneError(f"{src}: {where} = {raw!r}: a list must be a pair "
                             "[master→slave, slave→master]")
        return (one(raw[0]), one(raw[1]))
    return one(raw)
