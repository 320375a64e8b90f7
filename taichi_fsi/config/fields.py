"""The building blocks of the scene schema: SceneError, the key declarations ``opt`` / ``req``
(meaning, unit, default, value rule and choices in each field's metadata) and the value rules."""
from __future__ import annotations

from dataclasses import field
from typing import Optional, Tuple


class SceneError(ValueError):
    """A scene file or override that cannot be run. The message names key path, value and rule."""


Vec2 = Tuple[float, float]


def _doc(text: str, unit: str = "", check=None, choices: Optional[Tuple[str, ...]] = None):
    return {"doc": text, "unit": unit, "check": check, "choices": choices}


def opt(default, text: str, unit: str = "", check=None, choices=None):
    """A key with a default."""
    if isinstance(default, (list, dict)):
        return field(default_factory=lambda d=default: type(d)(d), metadata=_doc(text, unit, check, choices))
    return field(default=default, metadata=_doc(text, unit, check, choices))


def req(text: str, unit: str = "", check=None, choices=None):
    """A required key."""
    return field(metadata=_doc(text, unit, check, choices))



# ---- value rules -------------------------------------------------------------------------------
def positive(v):
    return None if v > 0 else "must be > 0"


def nonnegative(v):
    return None if v >= 0 else "must be >= 0"


def cfl_range(v):
    return None if 0 < v <= 1 else "must be in (0, 1]"


def poisson_range(v):
    return None if -1 < v < 0.5 else "must be in (-1, 0.5)"


def jitter_range(v):
    return None if 0 <= v < 0.5 else "must be in [0, 0.5) (a fraction of dx: 0.5 or more lets neighbours swap or meet)"


def unit_interval_open(v):
    return None if 0 < v < 1 else "must be in (0, 1)"


def at_least_one(v):
    return None if v >= 1 else "must be >= 1"



def _fmt(v) -> str:
    """A value as an error message quotes it (strings in quotes, long values cut)."""
    s = repr(v) if isinstance(v, str) else str(v)
    return s if len(s) < 80 else s[:77] + "..."
