"""The README's recipe keys exist, and its test command is the one CI runs (its Python
blocks: tests/test_readme_snippets.py)."""

from __future__ import annotations

import re
from pathlib import Path

import yaml

from trep_pin.recipe import SCHEMA

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def blocks(lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", README, flags=re.S)


def test_recipe_reference_lists_only_real_keys():
    ref = next(b for b in blocks("yaml") if b.startswith("name:"))
    data = yaml.safe_load(ref.replace("[x, y]", "[0.0, 0.0]"))

    def check(node, schema, where):
        for key, value in node.items():
            assert key in schema, f"README names {where}{key}, which recipes do not know"
            if isinstance(schema[key], dict) and isinstance(value, dict):
                check(value, schema[key], f"{where}{key}.")

    check(data, SCHEMA, "")


def test_ci_runs_the_readme_test_command():
    """``.ci/run`` calls the README's test command verbatim (and the README has two commands)."""
    quick = README.split("## Quick start", 1)[1]
    commands = [line for line in blocks("bash")[0].splitlines() if line.startswith("python3 ")]
    assert len(commands) == 2 and commands[0] in quick
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert commands[1] in ci, "the README's test command is not in .ci/run"
