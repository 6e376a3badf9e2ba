"""The package's import graph: no cycle between its modules, no import from a layer above.

A run flows one way: recipe -> robot -> experiment -> loop -> trajectory -> summary,
outputs, recording.  The graph is read from the source (``import`` statements
anywhere in a module, those under ``if TYPE_CHECKING:`` excepted), so an import
put inside a function to hide a cycle counts as well.
"""

from __future__ import annotations

import ast
from functools import cache
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "trep_pin"

#: Layers, lowest first: a module may import from its own layer and those below.
LAYERS = [
    # the model: errors, algebra, URDF, robot, paths, resolvers, the physics
    {
        "exceptions",
        "lazy",
        "linalg",
        "loading",
        "task",
        "packages",
        "collada",
        "meshes",
        "locked_joints",
        "native_stderr",
        "urdf_checks",
        "compliance",
        "urdf",
        "redundancy",
        "kinematics",
        "robot",
        "reach",
        "arm_urdf",
        "composition",
        "mount",
        "equilibrium",
        "paths",
        "references",
        "limits",
        "guard_solver",
        "contacts",
        "integrators",
        "servo",
        "step_rule",
        "step_sizes",
        "simulation",
        "modal",
        "resolvers",
        "units",
        "signals",
        "settings",
    },
    # one run: the experiment (with the criteria of its validity), its loop and what it leaves
    {"experiment", "trajectory", "validity", "run", "rollout", "batch"},
    # judging and writing a run
    {
        "metrics",
        "convergence",
        "csvtext",
        "outputs",
        "folders",
        "figures",
        "recording",
        "recording_process",
    },
    # recipes, and one recipe -> one run folder
    {"recipe", "job"},
    # what is built on runs: comparisons, reports, maps, sweeps
    {"compare", "report", "singularities", "sweep", "preview"},
    # the command line
    {"cli", "__main__", "view"},
]


@cache
def modules() -> dict[str, Path]:
    """Dotted names (``trep_pin.x.y``) of the package's modules and their files."""
    out = {}
    for file in sorted(PACKAGE.rglob("*.py")):
        parts = file.relative_to(PACKAGE.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = file
    return out


def _type_checking_imports(tree: ast.AST) -> set[ast.AST]:
    skip = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skip.update(n for n in ast.walk(node) if isinstance(n, (ast.Import, ast.ImportFrom)))
    return skip


@cache
def import_graph() -> dict[str, set[str]]:
    """Module -> the package's modules it imports (a package's ``__init__`` is the package)."""
    mods = modules()
    graph = {m: set() for m in mods}
    for name, file in mods.items():
        tree = ast.parse(file.read_text(encoding="utf-8"))
        package = name if file.name == "__init__.py" else name.rpartition(".")[0]
        skip = _type_checking_imports(tree)
        for node in ast.walk(tree):
            if node in skip or not isinstance(node, (ast.Import, ast.ImportFrom)):
                continue
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                base = package.split(".")
                if node.level:
                    base = base[: len(base) - node.level + 1]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                targets = [target] + [f"{target}.{a.name}" for a in node.names]
            for t in targets:
                # a module reaching its own package (``from . import x``) is not an edge
                if t in mods and t != name and not name.startswith(t + "."):
                    graph[name].add(t)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def layer(module: str) -> int:
    top = module.split(".")[1] if "." in module else ""
    for i, names in enumerate(LAYERS):
        if top in names:
            return i
    raise AssertionError(f"{module} is in no layer of tests/test_imports.py: add it")


def test_the_graph_is_read():
    """The reader finds known edges (else the tests below would pass on an empty graph)."""
    graph = import_graph()
    assert "trep_pin.robot" in graph["trep_pin.run"]
    assert "trep_pin.exceptions" in graph["trep_pin.robot"]
    assert "trep_pin.resolvers.base" in graph["trep_pin.resolvers.pseudoinverse"]
    assert len(graph) > 50


def test_no_import_cycle():
    assert cycles(import_graph()) == []


def test_the_cycle_finder_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_every_module_has_a_layer():
    for module in modules():
        if module != "trep_pin":
            layer(module)


@pytest.mark.parametrize("module", sorted(m for m in modules() if m != "trep_pin"))
def test_no_import_from_a_layer_above(module):
    above = {t for t in import_graph()[module] if t != "trep_pin" and layer(t) > layer(module)}
    assert not above, (
        f"{module} (layer {layer(module)}) imports from a layer above: {sorted(above)}"
    )


#: One concept per module, one step per function: the sizes the layout keeps to
#: (docstrings and comments included).
MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 60


def oversized(name: str, text: str) -> list[str]:
    """The module ``name`` and its functions that are over their size, as messages."""
    out = []
    if len(text.splitlines()) > MAX_MODULE_LINES:
        out.append(f"{name}: {len(text.splitlines())} lines")
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            size = node.end_lineno - node.lineno + 1
            if size > MAX_FUNCTION_LINES:
                out.append(f"{name}.{node.name}: {size} lines")
    return out


def test_modules_and_functions_keep_to_their_size():
    found = [m for name, f in modules().items() for m in oversized(name, f.read_text("utf-8"))]
    assert not found, (
        f"over {MAX_MODULE_LINES} lines a module or {MAX_FUNCTION_LINES} a function: {found} "
        "(split them into modules of one concept, functions of named steps)"
    )


def test_the_size_check_finds_a_long_function_and_a_long_module():
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_FUNCTION_LINES))
    assert oversized("m", f"def f():\n{body}\n") == ["m.f: 61 lines"]
    assert oversized("m", "x = 1\n" * (MAX_MODULE_LINES + 1)) == ["m: 401 lines"]
    assert oversized("m", f"def f():\n{body[: body.rindex(chr(10))]}\n") == []


def test_no_private_name_is_imported_from_another_module():
    """A name another module needs is public: ``from .x import _y`` across modules is
    refused (``__future__`` and dunder names aside)."""
    found = []
    for name, file in modules().items():
        for node in ast.walk(ast.parse(file.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and (
                node.level or "trep_pin" in (node.module or "")
            ):
                for alias in node.names:
                    if alias.name.startswith("_") and not alias.name.startswith("__"):
                        found.append(f"{name}: {alias.name} from {'.' * node.level}{node.module}")
    assert not found, f"private names imported across modules: {found}"
