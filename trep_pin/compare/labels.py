"""Labels of the runs of a comparison: for legends, tables and entity paths."""

from __future__ import annotations

import re
from collections.abc import Sequence

from ..recipe import Recipe


def _resolver_label(recipe: Recipe) -> str:
    """``pinv_sc(mode=damped, lam=3e-05)``: registry name or class, and parameters."""
    res = recipe.data["resolver"]
    name = re.split(r"[:.]", res["name"])[-1] if ":" in res["name"] else res["name"]
    params = dict(res["params"] or {})
    if recipe.data["gains"]["b_b"] is not None:
        params["b_b"] = recipe.data["gains"]["b_b"]
    if not params:
        return name
    text = ", ".join(
        f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in params.items()
    )
    return f"{name}({text})"


def run_labels(recipes: Sequence[Recipe]) -> list[str]:
    """Distinct labels of runs, for legends and entity paths.

    The recipe name.  Where runs of one name have different resolvers, the
    resolver is added (or, when all runs have one name, used alone); labels
    still equal get ``(2)``, ``(3)``, ...
    """
    names = [r.name for r in recipes]
    resolvers = [_resolver_label(r) for r in recipes]
    told_apart = {  # names shared by runs whose resolvers differ
        n for n in names if len({res for m, res in zip(names, resolvers) if m == n}) > 1
    }
    if len(set(names)) == 1 and told_apart:
        labels = resolvers
    else:
        labels = [f"{n} · {res}" if n in told_apart else n for n, res in zip(names, resolvers)]
    return _numbered(labels, " ({})")


def _numbered(labels: list[str], suffix: str) -> list[str]:
    out, seen = [], set(labels)
    count: dict[str, int] = {}
    for label in labels:
        count[label] = count.get(label, 0) + 1
        new = label
        if count[label] > 1:
            n = count[label]
            while (new := label + suffix.format(n)) in seen:
                n += 1
            seen.add(new)
        out.append(new)
    return out


def entity_keys(labels: list[str]) -> list[str]:
    """Entity-path-safe names of the runs."""
    keys = [re.sub(r"[^A-Za-z0-9_.-]+", "_", label).strip("_") or "run" for label in labels]
    return _numbered(keys, "_{}")
