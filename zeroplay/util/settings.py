"""Settings with their allowed ranges: ``setting`` declares a dataclass field and its range,
``check_ranges`` enforces them (``SettingError`` names the key and the range)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any


@dataclass(frozen=True)
class Range:
    """The values a numeric setting allows: ``low``/``high`` (None: unbounded), each bound
    inclusive unless ``open_low``/``open_high``."""

    low: float | None = None
    high: float | None = None
    open_low: bool = False
    open_high: bool = False

    def allows(self, value: float) -> bool:
        if isinstance(value, float) and not math.isfinite(value):
            return False
        if self.low is not None and (value <= self.low if self.open_low else value < self.low):
            return False
        return not (self.high is not None
                    and (value >= self.high if self.open_high else value > self.high))

    def describe(self, whole: bool) -> str:
        kind = "a whole number" if whole else "a number"
        low = None if self.low is None else f"{'>' if self.open_low else '>='} {self.low:g}"
        high = None if self.high is None else f"{'<' if self.open_high else '<='} {self.high:g}"
        return f"{kind} {' and '.join(b for b in (low, high) if b)}".strip()


def setting(default: Any, low: float | None = None, high: float | None = None, *,
            open_low: bool = False, open_high: bool = False) -> Any:
    """A dataclass field with its allowed range, which ``check_ranges`` enforces."""
    return field(default=default,
                 metadata={"range": Range(low, high, open_low, open_high)})


class SettingError(ValueError):
    """A setting outside its allowed range (the message names the key and the range)."""


def check_ranges(config: Any, where: str) -> None:
    """Raise ``SettingError`` for the first field of ``config`` outside its declared range."""
    for f in fields(config):
        allowed = f.metadata.get("range")
        value = getattr(config, f.name)
        if allowed is None or isinstance(value, bool) or allowed.allows(value):
            continue
        whole = isinstance(value, int)
        raise SettingError(f"{where}{f.name} = {value!r}: expected {allowed.describe(whole)}")
