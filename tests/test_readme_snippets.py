"""Every Python block of the README runs on its own, as a reader would paste it: in a fresh
interpreter, in a folder that is not the repository's (trep-pin importable, as installed)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def python_blocks() -> list[tuple[int, str]]:
    """``(line, code)`` of every fenced ``python`` block, indented ones (in lists) too."""
    blocks = []
    for m in re.finditer(r"^( *)```python\n(.*?)^\1```", README, flags=re.S | re.M):
        indent = len(m.group(1))
        code = "".join(line[indent:] for line in m.group(2).splitlines(keepends=True))
        blocks.append((README.count("\n", 0, m.start()) + 1, code))
    return blocks


BLOCKS = python_blocks()


def test_the_readme_has_its_python_blocks():
    assert len(BLOCKS) >= 2  # the resolver, and its use from Python


@pytest.mark.parametrize(("line", "code"), BLOCKS, ids=[f"README.md:{n}" for n, _ in BLOCKS])
def test_a_python_block_runs_on_its_own(line, code, tmp_path):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p)}  # fmt: skip
    script = tmp_path / "snippet.py"
    script.write_text(code)
    proc = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert proc.returncode == 0, f"README.md line {line}:\n{proc.stderr}"
    assert "Warning" not in proc.stderr, proc.stderr
