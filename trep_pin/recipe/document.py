"""A validated recipe: parsed, checked, and copied with overrides."""

from __future__ import annotations

import copy
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from ..exceptions import RecipeError
from .checks import check_values
from .schema import SCHEMA
from .validation import check_finite, validate
from .values import show
from .yaml_loader import MAX_RECIPE_CHARS, RecipeLoader, WrittenDumper, WrittenLoader, load_yaml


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
                        self.source, dotted, f"{where} is {show(node)}, not a mapping or a list"
                    )
                if last:
                    node[part] = value
                else:
                    node = node[part]
        text = yaml.dump(raw, Dumper=WrittenDumper, sort_keys=False)
        return parse_recipe(text, self.source, WrittenLoader)


def _yaml_problem(exc: yaml.YAMLError) -> str:
    """The parser's error in one line, at its line and column (its own text names the
    string it read, ``<unicode string>``, and quotes the line over several)."""
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None)
    if mark is None or problem is None:
        return " ".join(str(exc).split())
    context = getattr(exc, "context", None)
    where = f"line {mark.line + 1}, column {mark.column + 1}"
    return f"{where}: {problem}" + (f" ({context})" if context else "")


def parse_recipe(text: str, source: str = "<string>", loader: type = RecipeLoader) -> Recipe:
    """Parse and validate recipe text (``source`` is used in messages; ``loader``: see
    :func:`~trep_pin.recipe.yaml_loader.load_yaml`)."""
    try:
        raw = load_yaml(text, source, loader)
    except yaml.YAMLError as exc:
        raise RecipeError(source, "recipe", f"not valid YAML: {_yaml_problem(exc)}") from None
    data = validate(raw, SCHEMA, source)
    check_finite(raw, source)
    if data["name"] is None:
        data["name"] = Path(source).stem if source != "<string>" else "run"
    recipe = Recipe(data, source, text, raw)
    check_values(recipe)
    return recipe


def load_recipe(path: str | Path) -> Recipe:
    """Read and validate a recipe file (UTF-8 text, at most ``MAX_RECIPE_CHARS`` bytes)."""
    path = Path(path)
    try:
        with path.open("rb") as f:
            data = f.read(MAX_RECIPE_CHARS + 1)
    except OSError as exc:
        raise RecipeError(str(path), "recipe", f"cannot read the file: {exc.strerror}") from None
    if len(data) > MAX_RECIPE_CHARS:
        raise RecipeError(
            str(path), "recipe", f"larger than {MAX_RECIPE_CHARS} bytes; is it a recipe?"
        )
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        column = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        raise RecipeError(
            str(path),
            "recipe",
            f"not UTF-8 text: byte 0x{data[exc.start]:02x} at line {line}, column {column}; "
            "save the file as UTF-8",
        ) from None
    return parse_recipe(text, str(path))
