"""A validated recipe: parsed, checked, and copied with overrides."""

from __future__ import annotations

import copy
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from ..exceptions import RecipeError
from .checks import _check_values
from .schema import SCHEMA, _load_yaml, _validate


@dataclass
class Recipe:
    """A validated recipe.

    Attributes:
        data: The recipe with defaults filled in.
        source: The file it came from (or ``"<string>"``).
        text: The YAML text as written.
    """

    data: dict
    source: str
    text: str
    raw: dict

    @property
    def name(self) -> str:
        return self.data["name"]

    @property
    def base_dir(self) -> Path:
        return Path(self.source).parent if self.source != "<string>" else Path.cwd()

    def with_overrides(self, overrides: dict[str, object]) -> Recipe:
        """A copy with dotted keys replaced, e.g. ``{"gains.g_b": 5.0}``; re-validated.

        Each part of a key names an entry of a mapping, or, where the recipe
        has a list, an index into it: ``initial.q_deg.1`` is the second joint
        of ``q_deg: [139, -53, -60]`` and ``resolver.params.lam`` an entry of
        ``params``.  A key the recipe did not set is created (the schema must
        still know it, e.g. ``gains.b_b``); an index must exist in the list.
        """
        raw = copy.deepcopy(self.raw)
        for dotted, value in overrides.items():
            if isinstance(value, np.generic):
                value = value.item()
            parts = dotted.split(".")
            node = raw
            for i, part in enumerate(parts):
                last = i == len(parts) - 1
                where = ".".join(parts[:i]) or "recipe"
                if isinstance(node, list):
                    if not re.fullmatch(r"\d+", part):
                        raise RecipeError(
                            self.source,
                            dotted,
                            f"{where} is a list; expected an index, got {part!r}",
                        )
                    if int(part) >= len(node):
                        raise RecipeError(
                            self.source,
                            dotted,
                            f"index {part} out of range: {where} has {len(node)} entries",
                        )
                    part = int(part)
                elif isinstance(node, dict):
                    if not last and node.get(part) is None:
                        node[part] = {}
                else:
                    raise RecipeError(
                        self.source, dotted, f"{where} is {node!r}, not a mapping or a list"
                    )
                if last:
                    node[part] = value
                else:
                    node = node[part]
        return parse_recipe(yaml.safe_dump(raw, sort_keys=False), self.source)


def parse_recipe(text: str, source: str = "<string>") -> Recipe:
    """Parse and validate recipe text (``source`` is used in messages)."""
    try:
        raw = _load_yaml(text)
    except yaml.YAMLError as exc:
        raise RecipeError(source, "recipe", f"not valid YAML: {exc}") from None
    data = _validate(raw, SCHEMA, source)
    if data["name"] is None:
        data["name"] = Path(source).stem if source != "<string>" else "run"
    recipe = Recipe(data, source, text, raw)
    _check_values(recipe)
    return recipe


def load_recipe(path: str | Path) -> Recipe:
    """Read and validate a recipe file."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise RecipeError(str(path), "recipe", f"cannot read the file: {exc.strerror}") from None
    return parse_recipe(text, str(path))
