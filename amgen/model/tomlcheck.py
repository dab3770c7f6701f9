"""Validation helpers shared by the TOML readers (robot descriptions, scenarios).

Every problem raises a :class:`~amgen.errors.FileError` naming the file and the key. Nothing is
evaluated: numbers and multiples of pi are recognised by regular expressions.
"""

from __future__ import annotations

import math
import re
from fractions import Fraction

from amgen.errors import FileError

NUMBER = r"(?:\d+\.?\d*(?:[eE][+-]?\d+)?|\.\d+(?:[eE][+-]?\d+)?)"
_PI_MULTIPLE = re.compile(
    rf"\s*(?P<sign>[+-]?)\s*(?:(?P<num>{NUMBER})\s*\*?\s*)?pi\s*(?:/\s*(?P<den>{NUMBER}))?\s*\Z"
)
ANGLE_HELP = 'a number in rad, or a string like "pi/4", "-pi/6", "3*pi/4", "0.5*pi"'


def show(value) -> str:
    text = repr(value)
    return text if len(text) < 60 else text[:57] + "..."


class TomlChecker:
    """Checks of parsed TOML values; subclasses set ``error`` to their own FileError type."""

    error = FileError

    def __init__(self, path):
        self.path = path

    def fail(self, key, problem):
        raise self.error(self.path, key, problem)

    def table(self, value, key, required=(), optional=(), closed=True):
        if not isinstance(value, dict):
            self.fail(key, f"must be a table, got {show(value)}")
        for k in required:
            if k not in value:
                self.fail(f"{key}.{k}" if key else k, "missing required key")
        if closed:
            allowed = set(required) | set(optional)
            for k in value:
                if k not in allowed:
                    self.fail(
                        f"{key}.{k}" if key else k,
                        f"unknown key (allowed: {', '.join(sorted(allowed))})",
                    )
        return value

    def string(self, value, key):
        if not isinstance(value, str):
            self.fail(key, f"must be a string, got {show(value)}")
        return value

    def number(self, value, key):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(key, f"must be a number, got {show(value)}")
        if not math.isfinite(value):
            self.fail(key, f"must be finite, got {value}")
        return float(value)

    def pi_multiple(self, value: str, key) -> Fraction:
        """The coefficient c of an angle written ``"c*pi"``, ``"pi/4"``, ``"-3*pi/4"``..."""
        m = _PI_MULTIPLE.match(value)
        if not m:
            self.fail(key, f"{value!r} is not an angle ({ANGLE_HELP})")
        if Fraction(m["den"] or 1) == 0:
            self.fail(key, f"{value!r}: division by zero")
        coefficient = Fraction(m["num"] or 1) / Fraction(m["den"] or 1)
        return -coefficient if m["sign"] == "-" else coefficient
