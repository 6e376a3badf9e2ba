"""Helpers shared by the recipe's checks: values shown in messages, numbers read.

Values shown in messages go through :func:`show`, which truncates them, and
keys through :func:`show_key`; :func:`join_key` spells a dotted key.
:func:`to_numbers` reads a number or a list of numbers at a recipe key.
"""

from __future__ import annotations

import reprlib

import numpy as np

from ..exceptions import RecipeError

_REPR = reprlib.Repr()
_REPR.maxlevel = 3
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = _REPR.maxset = 8
_REPR.maxstring = _REPR.maxother = 80
_REPR.maxlong = 40


def show(value) -> str:
    """``repr(value)`` for a message, truncated (``...``) past a few dozen characters or entries."""
    return _REPR.repr(value)


def show_key(key) -> str:
    """A key for a message: as written, truncated when long."""
    text = str(key) if isinstance(key, str) else show(key)
    return text if len(text) <= 80 else text[:77] + "..."


def join_key(where: str, key) -> str:
    """The dotted key of ``key`` inside ``where`` (``""`` at the top)."""
    return f"{where}.{key}" if where else str(key)


def is_number(value) -> bool:
    """Whether ``value`` is an integer or a float (``True`` and ``False`` are not)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def to_numbers(value, source: str, key: str, length: int | None = None) -> np.ndarray:
    """``value`` as a float array: a number (0-d), or a list of finite numbers.

    Args:
        value: The recipe's value.
        source: The recipe's file, for messages.
        key: The recipe key it is at, for messages.
        length: The number of entries expected, if any (then a list of them).

    Raises:
        RecipeError: Not numbers, not finite, or not ``length`` of them.
    """
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return np.asarray(float(value))
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise RecipeError(source, key, f"expected numbers, got {show(value)}") from None
    if not np.all(np.isfinite(a)):
        raise RecipeError(source, key, f"expected finite numbers, got {show(value)}")
    if length is not None and a.shape != (length,):
        raise RecipeError(source, key, f"expected a list of {length} numbers, got {show(value)}")
    return a
