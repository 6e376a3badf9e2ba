"""A parsed recipe checked against :data:`~.schema.SCHEMA`, defaults filled in.

:func:`validate` refuses unknown keys, missing keys and wrong types, and
fills in the defaults; :func:`check_finite` refuses nan and inf anywhere in
a recipe, except ``.inf`` for the keys of :data:`~.schema.NO_LIMIT_KEYS`.
"""

from __future__ import annotations

import copy
import math
import sys

from ..exceptions import RecipeError
from .schema import (
    ABSENT_SECTIONS,
    NO_LIMIT_KEYS,
    NUMERIC_KEYS,
    OPTIONAL_SECTIONS,
    RENAMED_KEYS,
    REQUIRED,
)
from .values import is_number, join_key, show, show_key


def _type_name(types) -> str:
    """'a number', 'a list or a mapping', ... for messages."""
    types = types if isinstance(types, tuple) else (types,)
    if float in types:
        types = tuple(t for t in types if t is not int)
    names = {
        int: "an integer",
        float: "a number",
        str: "a string",
        list: "a list",
        dict: "a mapping",
        bool: "true or false",
    }
    return " or ".join(names.get(t, t.__name__) for t in types)


def validate(data, schema: dict, source: str, prefix: str = "") -> dict:
    """Check ``data`` against ``schema``; return it with defaults filled in."""
    where = prefix.rstrip(".") or "recipe"
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise RecipeError(
            source, where, f"expected a mapping, got {show(data)} ({type(data).__name__})"
        )
    for key in data:
        if f"{prefix}{key}" in RENAMED_KEYS:
            raise RecipeError(
                source,
                f"{prefix}{show_key(key)}",
                f'renamed {RENAMED_KEYS[prefix + key]!r} (see the README, "Renamed")',
            )
        if key not in schema:
            raise RecipeError(
                source,
                f"{prefix}{show_key(key)}",
                f"unknown key; expected one of {sorted(schema)}",
            )
    out = {}
    for key, spec in schema.items():
        full = f"{prefix}{key}"
        if isinstance(spec, dict):
            if data.get(key) is None and full in ABSENT_SECTIONS:
                out[key] = None
                continue
            if key not in data and full not in OPTIONAL_SECTIONS:
                raise RecipeError(source, full, f"missing section; expected keys {sorted(spec)}")
            out[key] = validate(data.get(key), spec, source, f"{full}.")
            continue
        types, default = spec
        if key not in data or data[key] is None:
            if default is REQUIRED:
                raise RecipeError(source, full, f"missing; expected {_type_name(types)}")
            out[key] = copy.deepcopy(default)
            continue
        value = data[key]
        tt = types if isinstance(types, tuple) else (types,)
        if isinstance(value, bool) and bool not in tt:
            ok = False
        elif float in tt and isinstance(value, int) and not isinstance(value, bool):
            ok = True
        else:
            ok = isinstance(value, tt)
        if not ok:
            raise RecipeError(
                source,
                full,
                f"expected {_type_name(types)}, got {show(value)} ({type(value).__name__})",
            )
        if full in NUMERIC_KEYS:
            _check_numbers(value, source, full)
        out[key] = value
    return out


def _check_numbers(value, source: str, where: str) -> None:
    """Refuse anything but numbers in the lists and mappings of ``value`` (a key of
    :data:`NUMERIC_KEYS`): ``[true, 10]`` or ``['139', '-53']`` were read as numbers."""
    if isinstance(value, dict):
        for key, item in value.items():
            _check_numbers(item, source, join_key(where, show_key(key)))
    elif isinstance(value, list):
        for i, item in enumerate(value):
            _check_numbers(item, source, f"{where}[{i}]")
    elif not is_number(value):
        raise RecipeError(
            source, where, f"expected a number, got {show(value)} ({type(value).__name__})"
        )


def check_finite(value, source: str, where: str = "") -> None:
    """Refuse nan, inf and integers beyond the float range anywhere in ``value``.

    ``.inf`` is taken where the key is one of :data:`NO_LIMIT_KEYS` (also as
    a value swept over such a key, ``sweep.parameters.<key>.values``).
    """
    if isinstance(value, bool):
        return
    if isinstance(value, float):
        if math.isfinite(value):
            return
        key = where.split("[")[0]
        swept = key.removeprefix("sweep.parameters.").removesuffix(".values")
        if value == math.inf and (key in NO_LIMIT_KEYS or swept in NO_LIMIT_KEYS):
            return
        hint = "; .inf means no limit here" if key in NO_LIMIT_KEYS else ""
        raise RecipeError(source, where or "recipe", f"expected a finite number, got {value}{hint}")
    if isinstance(value, int):
        if abs(value) > sys.float_info.max:
            raise RecipeError(
                source,
                where or "recipe",
                f"expected a number below 1.8e308, got an integer of {value.bit_length()} bits",
            )
    elif isinstance(value, dict):
        for key, item in value.items():
            check_finite(item, source, join_key(where, show_key(key)))
    elif isinstance(value, (list, tuple)):
        for i, item in enumerate(value):
            check_finite(item, source, f"{where or 'recipe'}[{i}]")
