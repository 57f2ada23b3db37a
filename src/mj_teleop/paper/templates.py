"""How the report writes a number, and the templates its claims and captions are in.

A template is a ``str.format`` string whose fields name numbers (``measure.numbers``)
or constants (``claim_table.CONSTANTS``); ``fill`` formats each field by its spec:

* ``{name}``: ``number(value)``, 3 significant digits (``-`` for ``None``, ``a+bj``
  for a complex);
* ``{name:sig4}``: ``number(value, 4)``, any count of digits;
* ``{name:yes/no}``: ``yes`` if the value is true, else ``no``;
* ``{name:plain}``: the value as a bare f-string field writes it (``format(value, "")``);
* any other spec is Python's own (``{THETA_CHECKED:g}``, ``{TOL_TRACK:.0%}``,
  ``{ident_min_coh:.4f}``), and ``{PAPER_BAND[0]:g}`` indexes.

Pure standard library.
"""

from __future__ import annotations

import string
from collections import ChainMap
from collections.abc import Mapping
from typing import Any

__all__ = ["fill", "number"]


def number(x: Any, digits: int = 3) -> str:
    """``x`` to ``digits`` significant digits; ``-`` for ``None``; ``a+bj`` for a complex."""
    if x is None:
        return "-"
    if isinstance(x, complex):
        return f"{x.real:.{digits}g}{x.imag:+.{digits}g}j"
    return f"{x:.{digits}g}"


class _Formatter(string.Formatter):
    """``str.format`` with the report's specs (module docstring)."""

    def format_field(self, value: Any, format_spec: str) -> str:
        if format_spec == "":
            return number(value)
        if format_spec.startswith("sig") and format_spec[3:].isdigit():
            return number(value, int(format_spec[3:]))
        if format_spec == "yes/no":
            return "yes" if value else "no"
        if format_spec == "plain":
            return format(value, "")
        return format(value, format_spec)


_FORMATTER = _Formatter()


def fill(template: str, *values: Mapping[str, Any]) -> str:
    """``template`` with its fields looked up in ``values`` (the first that has the name)."""
    return _FORMATTER.vformat(template, (), ChainMap(*values))
