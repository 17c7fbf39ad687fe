"""Field checks shared by the model's validated dataclasses (one place for the rule)."""

from __future__ import annotations

import math

from ..errors import ConfigError


def number(path: str, value: object) -> float:
    """``value`` as a finite float, else a ConfigError naming ``path`` and the value."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(path, value, "must be a number")
    x = float(value)
    if not math.isfinite(x):
        raise ConfigError(path, value, "must be finite")
    return x
