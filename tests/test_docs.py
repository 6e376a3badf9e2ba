"""Every citation in the repository points to a file, and a section, that a user has.

The README, the Markdown pages and recipes, and the docstrings and comments of
every Python file name files of the repository (``trep_pin/limits.py``,
``tests/test_closed_loop.py``, ``recipes/trep_r_*.yaml``) and sections of the
method page ("docs/method.md, §3.6").  These tests fail when one of them does
not exist: a path that names no file or folder, a Markdown page that is neither
in the repository nor written by trep-pin, a section number that
``docs/method.md`` does not have, or a bare "§" that names no page.  They also
check a claim of the method page that no other test covers
(docs/method.md, §1.6 and §3.5).
"""

from __future__ import annotations

import ast
import io
import re
import tokenize
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from trep_pin import Gains, Robot, Task, make_resolver

ROOT = Path(__file__).resolve().parents[1]
METHOD = ROOT / "docs" / "method.md"
#: The repository's folders whose files cite, and are cited.
REPO_DIRS = ("benchmarks", "docs", "examples", "recipes", "robots", "tests", "trep_pin")
#: Paths the README shows as a user's own files (in examples of error messages).
USER_FILES = {"recipes/x.yaml"}

#: A path into the repository: a repository folder, then a file or folder name
#: (``*`` globs; ``<...>`` and ``{...}`` placeholders are skipped), optionally
#: behind ``../``.  Not inside a longer path (``package://.../robots/...``,
#: Rerun entity paths such as ``/docs/status``).
_DIRS = "|".join(REPO_DIRS)
PATH = re.compile(rf"(?<![\w/.:~-])((?:\.\./)*(?:{_DIRS})/[\w./*<>{{}}-]*[\w*>}}])")
#: A Markdown page named without a folder.
PAGE = re.compile(r"(?<![\w/.-])([\w-]+\.md)\b")
#: A citation of the method page and the sections it names: "docs/method.md, §3.6",
#: "``docs/method.md`` (§3.6)", "docs/method.md, §3.5 and §3.6", across the line break
#: of a comment too.
CITATION = re.compile(
    r"method\.md[`'\")\]]*,?[\s#(]*((?:§\s*\d+(?:\.\d+)*(?:\s*(?:,|and|or|–|-)\s*)?)+)"
)
SECTION = re.compile(r"§\s*(\d+(?:\.\d+)*)")
HEADING = re.compile(r"^(#{2,3}) (\d+(?:\.\d+)?)\.? ", re.M)


def python_prose(source: str) -> str:
    """The docstrings (module, classes, functions) and comments of a Python source."""
    parts = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            doc = ast.get_docstring(node, clean=False)
            if doc:
                parts.append(doc)
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.COMMENT:
            parts.append(tok.string)
    return "\n".join(parts)


@cache
def sources() -> tuple[tuple[Path, str], ...]:
    """``(file, text)`` of everything that cites: the README, the Markdown pages and
    recipes, and the prose of every Python file."""
    files = [ROOT / "README.md"]
    for d in REPO_DIRS:
        files += sorted(
            p
            for p in (ROOT / d).rglob("*")
            if p.suffix in (".md", ".yaml", ".yml", ".py") and "__pycache__" not in p.parts
        )
    out = []
    for f in files:
        text = f.read_text(encoding="utf-8")
        out.append((f, python_prose(text) if f.suffix == ".py" else text))
    return tuple(out)


@cache
def written_names() -> frozenset[str]:
    """The string constants of trep-pin's code (not its docstrings): the names of the
    files it writes (``report.md``, ``comparison.md``) are among them."""
    names = set()
    for f in (ROOT / "trep_pin").rglob("*.py"):
        tree = ast.parse(f.read_text(encoding="utf-8"))
        docs = {
            id(n.body[0].value)
            for n in ast.walk(tree)
            if isinstance(n, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
            and n.body
            and isinstance(n.body[0], ast.Expr)
            and isinstance(n.body[0].value, ast.Constant)
        }
        for n in ast.walk(tree):
            if isinstance(n, ast.Constant) and isinstance(n.value, str) and id(n) not in docs:
                names.add(n.value)
    return frozenset(names)


def method_sections(text: str) -> list[str]:
    """The section numbers of the method page, in order: ``1``, ``1.1``, ..."""
    return [m.group(2) for m in HEADING.finditer(text)]


def missing_paths(where: Path, text: str) -> list[str]:
    """The repository paths ``text`` names that do not exist."""
    out = []
    for m in PATH.finditer(text):
        path = m.group(1)
        if any(c in path for c in "<>{}") or path in USER_FILES:
            continue
        if path.startswith("../"):  # the README's recipe examples are recipes in recipes/
            base = ROOT / "recipes" if where == ROOT / "README.md" else where.parent
        else:
            base = ROOT
        found = any(base.glob(path)) if "*" in path else (base / path).exists()
        if not found:
            out.append(path)
    return out


def missing_pages(where: Path, text: str) -> list[str]:
    """The Markdown pages named without a folder that are neither beside the citing
    file, nor at the top of the repository, nor written by trep-pin."""
    return [
        name
        for name in PAGE.findall(text)
        if not ((where.parent / name).exists() or (ROOT / name).exists())
        and name not in written_names()
    ]


def missing_sections(text: str, sections: set[str], own: bool = False) -> list[str]:
    """The sections of the method page that ``text`` cites and it does not have.

    ``own``: ``text`` is the method page itself, whose bare "§" are its own sections;
    elsewhere a "§" must follow a citation of the page, else it is reported as
    ``"§ without docs/method.md"``.
    """
    if own:
        return [s for s in SECTION.findall(text) if s not in sections]
    out, cited = [], 0
    for m in CITATION.finditer(text):
        found = SECTION.findall(m.group(1))
        cited += len(found)
        out += [s for s in found if s not in sections]
    if len(SECTION.findall(text)) > cited:
        out.append("§ without docs/method.md")
    return out


# ------------------------------------------------------------------------- tests
def test_the_method_page_exists_and_its_sections_are_numbered_in_order():
    sections = method_sections(METHOD.read_text(encoding="utf-8"))
    tops = [s for s in sections if "." not in s]
    assert tops == [str(i) for i in range(1, len(tops) + 1)] and len(tops) >= 7
    for top in tops:
        subs = [s for s in sections if s.startswith(f"{top}.")]
        assert subs == [f"{top}.{i}" for i in range(1, len(subs) + 1)], top
    # each subsection sits under its own section
    parent = None
    for s in sections:
        if "." not in s:
            parent = s
        else:
            assert s.split(".")[0] == parent, s


def test_every_path_cited_exists():
    bad = {
        str(f.relative_to(ROOT)): miss for f, text in sources() if (miss := missing_paths(f, text))
    }
    assert not bad, f"paths that name no file or folder of the repository: {bad}"


def test_every_markdown_page_cited_exists():
    bad = {
        str(f.relative_to(ROOT)): miss for f, text in sources() if (miss := missing_pages(f, text))
    }
    assert not bad, f"Markdown pages that are not in the repository: {bad}"


def test_no_file_names_the_restored_equations_page():
    """The paper's restored equations are not in the repository: docs/method.md states them."""
    name = "equations" + ".md"
    found = []
    for d in REPO_DIRS:
        for f in (ROOT / d).rglob("*"):
            if f.is_file() and f.suffix in (".md", ".yaml", ".yml", ".py", ".sh", ".toml"):
                if name in f.read_text(encoding="utf-8", errors="replace"):
                    found.append(str(f.relative_to(ROOT)))
    for f in ("README.md", "pyproject.toml"):
        if name in (ROOT / f).read_text(encoding="utf-8"):
            found.append(f)
    assert not found, f"{found} name {name}, which the repository does not have"


def test_every_section_cited_exists():
    sections = set(method_sections(METHOD.read_text(encoding="utf-8")))
    bad = {}
    for f, text in sources():
        miss = missing_sections(text, sections, own=f == METHOD)
        if miss:
            bad[str(f.relative_to(ROOT))] = miss
    assert not bad, f"sections of docs/method.md that do not exist: {bad}"


def test_the_code_cites_the_method_page():
    """The modules that state the general case cite where it is derived."""
    cites = {str(f.relative_to(ROOT)) for f, text in sources() if CITATION.search(text)}
    assert {
        "README.md",
        "recipes/ur5_pinv_sc.yaml",
        "trep_pin/resolvers/pseudoinverse.py",
        "trep_pin/resolvers/exact.py",
    } <= cites


def test_the_checks_find_what_is_missing():
    """The checks above report a missing file, page and section, and pass what exists."""
    where = ROOT / "trep_pin" / "robot.py"
    text = (
        "see trep_pin/limits.py, tests/test_<module>.py, recipes/trep_r_*.yaml, "
        "trep_pin/singularities/ and /docs/status; not trep_pin/nowhere.py nor "
        "docs/none_*.md"
    )
    assert missing_paths(where, text) == ["trep_pin/nowhere.py", "docs/none_*.md"]
    assert missing_paths(ROOT / "README.md", "urdf: ../robots/trep_r.urdf") == []
    deeper = ROOT / "trep_pin" / "resolvers" / "exact.py"
    assert missing_paths(deeper, "urdf: ../robots/trep_r.urdf") == ["../robots/trep_r.urdf"]
    name = "equations" + ".md"
    assert missing_pages(where, f"README.md, report.md, {name}") == [name]
    sections = {"3", "3.6"}
    assert missing_sections("(``docs/method.md``, §3.6)", sections) == []
    assert missing_sections("docs/method.md, §3.6 and §3.9", sections) == ["3.9"]
    assert missing_sections("`docs/method.md` (§3.6)", sections) == []
    assert missing_sections("(docs/method.md,\n# §3.6)", sections) == []
    assert missing_sections("as in §3.6", sections) == ["§ without docs/method.md"]
    assert missing_sections("§3 and §4", sections, own=True) == ["4"]


# --------------------------------------------------- a claim of docs/method.md
def test_the_sign_of_det_Jvs_is_a_convention_that_only_constant_b_b_sees(rng):
    """docs/method.md, §1.6 and §3.5: swapping the task axes flips det J_vs and n_b; the
    null-space motion of ``constant`` flips with them, those of the sign-consistent modes
    do not."""
    urdf = ROOT / "robots" / "trep_r.urdf"
    xy = Robot.from_urdf(urdf, ["base_x"], Task("tip", ("x", "y")))
    yx = Robot.from_urdf(urdf, ["base_x"], Task("tip", ("y", "x")))
    G_b = np.array([[10.0]])
    modes = {
        "constant": {"b_b": 1.0e4},
        "exact": {},
        "damped": {"lam": 3.0e-5},
        "proportional": {"b_b": 1.0e8},
    }
    for _ in range(5):
        q = rng.uniform(-np.pi, np.pi, 3)
        a, b = xy.kinematics(np.array([1e-3]), q), yx.kinematics(np.array([1e-3]), q)
        assert b.det_Jvs == pytest.approx(-a.det_Jvs, rel=1e-12)
        np.testing.assert_allclose(b.n_b, -a.n_b, rtol=1e-12, atol=1e-15)
        for mode, params in modes.items():
            res = make_resolver("pinv_sc", {"mode": mode, **params})
            res.setup(xy, 1e-3, Gains(np.eye(2), G_b))
            dq_a = res.null_motion(a, a.dxi, G_b)[0]
            dq_b = res.null_motion(b, b.dxi, G_b)[0]
            sign = -1.0 if mode == "constant" else 1.0
            np.testing.assert_allclose(dq_b, sign * dq_a, rtol=1e-9, atol=1e-12)
