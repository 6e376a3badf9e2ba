"""The recipe's YAML loader: YAML 1.2 numbers, bounded in size, no key given twice.

The loader (:func:`load_yaml`) is bounded: a recipe has at most
:data:`MAX_RECIPE_CHARS` characters and, aliases expanded each time they are
used, :data:`MAX_RECIPE_VALUES` YAML values, nested at most
:data:`MAX_RECIPE_DEPTH` deep; a key given twice in one mapping is refused
with both lines.
"""

from __future__ import annotations

import re

import yaml

from ..exceptions import RecipeError
from .values import join_key, show_key


class RecipeLoader(yaml.SafeLoader):
    """YAML loader with YAML 1.2's numbers: ``1e4`` and ``3.0e-5`` are numbers, ``-053``
    is -53 and ``10:00`` a string.

    PyYAML follows YAML 1.1, where a float needs a dot and a signed exponent
    (``3.0e+4``; ``3.0e4`` silently became a string), an integer with a leading
    zero is octal (a start angle of ``-053`` deg ran at -43) and ``10:00`` is
    base 60 (a gain of 600).  YAML 1.2's core schema: decimal integers, leading
    zeros and all, ``0o`` octal and ``0x`` hexadecimal.
    """


class WrittenLoader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):
    """:class:`RecipeLoader`'s values on libyaml's parser, where PyYAML has it: for text the
    package wrote itself (:meth:`Recipe.with_overrides
    <trep_pin.recipe.Recipe.with_overrides>`), several times faster; its messages
    for text that is not YAML are libyaml's."""


_FLOAT = re.compile(
    r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
    |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""",
    re.X,
)


class WrittenDumper(getattr(yaml, "CSafeDumper", yaml.SafeDumper)):
    """The dumper of the text :class:`WrittenLoader` reads: libyaml's emitter where PyYAML
    has it (``yaml.safe_dump``'s text but for where it wraps long strings), and the
    loaders' numbers, so that a string such as ``"1e4"`` is written quoted and read back
    as a string."""


_INT = re.compile(r"^(?:[-+]?[0-9][0-9_]*|0o[0-7]+|0x[0-9a-fA-F]+)$")
_NUMBER_TAGS = ("tag:yaml.org,2002:float", "tag:yaml.org,2002:int")


def _construct_int(loader, node) -> int:
    """A YAML 1.2 core integer (:data:`_INT`): decimal, ``0o`` octal, ``0x`` hexadecimal."""
    text = loader.construct_scalar(node)
    if text.startswith(("0o", "0x")):
        return int(text[2:], 8 if text[1] == "o" else 16)
    return int(text, 10)


for _cls in (RecipeLoader, WrittenLoader, WrittenDumper):
    # YAML 1.1's number resolvers (octal, base 60, floats with a signed exponent) out
    _cls.yaml_implicit_resolvers = {
        first: [(tag, regexp) for tag, regexp in resolvers if tag not in _NUMBER_TAGS]
        for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }
    _cls.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT, list("-+0123456789."))
    _cls.add_implicit_resolver("tag:yaml.org,2002:int", _INT, list("-+0123456789"))
for _cls in (RecipeLoader, WrittenLoader):
    _cls.add_constructor("tag:yaml.org,2002:int", _construct_int)


#: Largest recipe text [characters].
MAX_RECIPE_CHARS = 1_000_000
#: Largest parsed recipe: YAML values (scalars, lists, mappings), an alias counted
#: each time it is used.
MAX_RECIPE_VALUES = 100_000
#: Deepest nesting of lists and mappings in a recipe.
MAX_RECIPE_DEPTH = 50
_MERGE_TAG = "tag:yaml.org,2002:merge"


def load_yaml(text: str, source: str = "<string>", loader: type = RecipeLoader):
    """Parse recipe YAML (YAML 1.2 numbers), bounded in size, without duplicate keys
    (``loader``: :class:`RecipeLoader`, or :class:`WrittenLoader` for text the package wrote).

    Raises:
        yaml.YAMLError: Text that is not YAML.
        RecipeError: A document over the bounds of this module (the text's
            length, its values with aliases expanded, its depth) or a key
            given twice in one mapping (``key`` names it, the message gives
            both lines).
    """
    if len(text) > MAX_RECIPE_CHARS:
        raise RecipeError(
            source,
            "recipe",
            f"{len(text)} characters; a recipe has at most {MAX_RECIPE_CHARS}",
        )
    loader = loader(text)
    try:
        try:
            node = loader.get_single_node()
        except RecursionError:
            raise RecipeError(
                source, "recipe", f"nested too deeply; expected at most {MAX_RECIPE_DEPTH} levels"
            ) from None
        if node is None:
            return None
        _check_nodes(node, source)
        try:
            return loader.construct_document(node)
        except (ValueError, OverflowError) as exc:  # e.g. an integer of over 4300 digits
            raise yaml.YAMLError(f"cannot read a value: {exc}") from None
    finally:
        loader.dispose()


def _check_nodes(root: yaml.Node, source: str) -> None:
    """Bound a composed YAML document and refuse duplicate keys (see :func:`load_yaml`).

    An alias is the node it names, so the size is counted over the node
    graph once per node (memoised): the cost is that of the text, whatever
    the aliases expand to.
    """
    sizes: dict[int, int] = {}
    active: set[int] = set()

    def size(node: yaml.Node, where: str, depth: int) -> int:
        ident = id(node)
        if ident in sizes:
            return sizes[ident]
        key = where or "recipe"
        if ident in active:
            raise RecipeError(source, key, "an alias inside the value it names; expected a tree")
        if depth > MAX_RECIPE_DEPTH:
            raise RecipeError(
                source, key, f"nested too deeply; expected at most {MAX_RECIPE_DEPTH} levels"
            )
        active.add(ident)
        total = 1
        if isinstance(node, yaml.SequenceNode):
            for i, child in enumerate(node.value):
                total += size(child, f"{key}[{i}]", depth + 1)
        elif isinstance(node, yaml.MappingNode):
            lines: dict[tuple[str, str], int] = {}  # (tag, text) of a key -> its line
            for k, v in node.value:
                name = show_key(k.value) if isinstance(k, yaml.ScalarNode) else "?"
                if isinstance(k, yaml.ScalarNode) and k.tag != _MERGE_TAG:
                    line = k.start_mark.line + 1
                    first = lines.get((k.tag, k.value))
                    if first is not None:
                        at = f"lines {first} and {line}" if first != line else f"line {line}"
                        raise RecipeError(
                            source, join_key(where, name), f"given twice, on {at}; keep one"
                        )
                    lines[(k.tag, k.value)] = line
                total += size(k, join_key(where, name), depth + 1)
                total += size(v, join_key(where, name), depth + 1)
        active.discard(ident)
        sizes[ident] = total
        if total > MAX_RECIPE_VALUES:
            raise RecipeError(
                source,
                key,
                f"holds more than {MAX_RECIPE_VALUES} YAML values (an alias counted each time "
                "it is used); a recipe is limited to that",
            )
        return total

    size(root, "", 0)
