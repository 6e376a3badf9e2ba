"""User code named in a recipe: imported by path (``file.py:Name``, ``module:Name``), or
checked without running it.

Resolvers (:mod:`trep_pin.resolvers.registry`), metrics (:mod:`trep_pin.metrics`)
and paths can be named so.  Importing a file or a module runs its code; what
it raises, ``SystemExit`` included, becomes the caller's error naming the
file and the line.  :func:`inspect_user_code` reads a file with :mod:`ast`
instead (``trep-pin check``).
"""

from __future__ import annotations

import ast
import importlib
import importlib.machinery
import importlib.util
import sys
import traceback
from pathlib import Path

from .exceptions import TrepPinError

__all__ = [
    "failure",
    "find_module",
    "inspect_user_code",
    "is_user_code",
    "load_by_path",
    "spec_file",
    "split_spec",
    "top_level_definition",
]


def _parts(spec: str, what: str, error: type[TrepPinError]) -> tuple[str, str]:
    if spec.endswith(".py") and ":" not in spec:
        raise error(f"{what} {spec!r}: expected the file and the name in it, '{spec}:Name'")
    parts = split_spec(spec)
    if parts is None:
        raise error(
            f"unknown {what} {spec!r}; expected an import path 'package.module:Name' or "
            "'file.py:Name'"
        )
    return parts


def split_spec(spec: str) -> tuple[str, str] | None:
    """``(target, attribute)`` of ``module:Name``, ``file.py:Name`` or ``module.Name``, or
    None when ``spec`` is not such a path."""
    target, _, attr = spec.rpartition(":")
    if not target:
        target, _, attr = spec.rpartition(".")
    if not target or not attr:
        return None
    return target, attr


def spec_file(target: str, base_dir: Path | None) -> Path:
    """The file a ``file.py`` target names, relative to ``base_dir`` unless absolute."""
    file = Path(target)
    if not file.is_absolute() and base_dir is not None:
        file = base_dir / file
    return file


def failure(exc: BaseException, file: Path | None = None) -> str:
    """What an exception raised by user code says, its type and where it was raised.

    Where: the innermost line of ``file`` in the traceback (else the
    innermost line); ``sys.exit(code)`` is said as such.
    """
    frames = traceback.extract_tb(exc.__traceback__)
    mine = [f for f in frames if file is not None and Path(f.filename) == file]
    at = (mine or frames or [None])[-1]
    where = f" at {at.filename}:{at.lineno}" if at is not None else ""
    if isinstance(exc, SystemExit):
        return f"it called sys.exit({exc.code!r}){where}"
    return f"{exc} ({type(exc).__name__}{where})"


def load_by_path(spec: str, base_dir: Path | None, what: str, error: type[TrepPinError]):
    """Import what a ``file.py:Name`` or ``module:Name`` names (this runs its code).

    Anything the import raises, ``SystemExit`` included (not
    ``KeyboardInterrupt``), becomes an ``error`` naming the file; messages
    start with ``what`` (``resolver``, ``metric``, ``path``).
    """
    target, attr = _parts(spec, what, error)
    if target.endswith(".py"):
        file = spec_file(target, base_dir)
        if not file.is_file():
            raise error(f"{what} {spec!r}: file {file} not found")
        mod_name = f"trep_pin_user_{file.stem}_{abs(hash(str(file.resolve())))}"
        module = sys.modules.get(mod_name)
        if module is None:
            s = importlib.util.spec_from_file_location(mod_name, file)
            module = importlib.util.module_from_spec(s)
            sys.modules[mod_name] = module
            try:
                s.loader.exec_module(module)
            except KeyboardInterrupt:
                del sys.modules[mod_name]
                raise
            except BaseException as exc:  # noqa: BLE001 - user code: SystemExit too
                del sys.modules[mod_name]
                raise error(
                    f"{what} {spec!r}: importing {file} failed: {failure(exc, file)}"
                ) from None
    else:
        try:
            module = importlib.import_module(target)
        except ImportError as exc:
            raise error(f"{what} {spec!r}: cannot import module {target!r}: {exc}") from exc
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # noqa: BLE001 - user code: SystemExit too
            raise error(
                f"{what} {spec!r}: importing module {target!r} failed: {failure(exc)}"
            ) from None
    try:
        return getattr(module, attr)
    except AttributeError:
        raise error(f"{what} {spec!r}: module {target!r} has no {attr!r}") from None


def is_user_code(spec, known=()) -> bool:
    """Whether loading ``spec`` runs code from outside trep-pin.

    True for a ``file.py:Name`` and for a module path outside ``trep_pin``;
    False for the names in ``known`` (a registry's) and for objects.
    """
    if not isinstance(spec, str) or spec in known or not (":" in spec or "." in spec):
        return False
    parts = split_spec(spec)
    if parts is None:
        return False
    return parts[0].endswith(".py") or parts[0].split(".")[0] != "trep_pin"


def inspect_user_code(
    spec: str,
    params: dict | None,
    base_dir: Path | None,
    what: str,
    error: type[TrepPinError],
    base: str | None = None,
) -> str:
    """Check user code without running it; returns how it was checked.

    * ``file.py:Name``: the file must exist and parse (:mod:`ast`), and
      define ``Name`` at its top level (a class, a function, an assignment
      or an import); where a class defines ``__init__``, ``params`` must be
      among its arguments; with ``base`` (a class expected, ``"Resolver"``),
      a function, or a class with no base but ``object``, is refused.  Nothing
      in the file runs.
    * ``package.module:Name``: the module must be found by the import
      system's finders (``importlib.machinery.PathFinder``), which import
      nothing.

    Raises:
        error: A missing file or module, a file that does not parse, no
            ``Name`` in it, or a parameter its ``__init__`` does not take
            (``field="params"``); messages start with ``what``.
    """
    target, attr = _parts(spec, what, error)
    if not target.endswith(".py"):
        if find_module(target) is None:
            raise error(f"{what} {spec!r}: cannot find module {target!r}")
        return f"module {target} found, not imported"
    file = spec_file(target, base_dir)
    if not file.is_file():
        raise error(f"{what} {spec!r}: file {file} not found")
    try:
        tree = ast.parse(file.read_bytes(), filename=str(file))
    except (SyntaxError, ValueError) as exc:
        line = getattr(exc, "lineno", None)
        raise error(
            f"{what} {spec!r}: {file}{f':{line}' if line else ''} does not parse: "
            f"{getattr(exc, 'msg', exc)}"
        ) from None
    except OSError as exc:
        raise error(f"{what} {spec!r}: cannot read {file}: {exc.strerror}") from None
    found, star = top_level_definition(tree.body, attr)
    if found is None and not star:
        raise error(
            f"{what} {spec!r}: {file} defines no {attr!r} at its top level "
            "(read without running it)"
        )
    if base is not None and isinstance(found, (ast.FunctionDef, ast.AsyncFunctionDef)):
        raise error(f"{what} {spec!r}: {file} defines {attr!r} as a function; expected a class")
    if base is not None and isinstance(found, ast.ClassDef) and _no_base(found):
        raise error(
            f"{what} {spec!r}: class {attr!r} of {file} has no base class; expected a "
            f"subclass of trep_pin.{base} (read without running it)"
        )
    _check_params(found, params, spec, what, error)
    return f"{file} read without running it"


def _check_params(
    found: ast.AST | None,
    params: dict | None,
    spec: str,
    what: str,
    error: type[TrepPinError],
) -> None:
    """Where ``found`` is a class, refuse ``params`` that leave out an argument of its
    ``__init__`` without a default, and, where it takes no ``**kwargs``, ``params`` it
    does not take (``field="params"``); a class with no ``__init__`` of its own on
    ``Resolver`` (or no base) takes none."""
    init = None
    if isinstance(found, ast.ClassDef):
        init = next(
            (f for f in found.body if isinstance(f, ast.FunctionDef) and f.name == "__init__"),
            None,
        )
        if init is None and params and _plain_bases(found):
            raise error(
                f"{what} {spec!r} has no parameter {next(iter(params))!r}: it defines no "
                "__init__ and its base's takes none",
                field="params",
            )
    if init is None:
        return
    a = init.args
    positional = a.posonlyargs + a.args
    required = [x.arg for x in positional[1 : len(positional) - len(a.defaults)]]
    required += [x.arg for x, d in zip(a.kwonlyargs, a.kw_defaults) if d is None]
    missing = [name for name in required if name not in (params or {})]
    if missing and params is not None:  # None: not given as keywords (a metric's arguments)
        raise error(
            f"{what} {spec!r}: its __init__ needs {', '.join(map(repr, missing))} (no "
            "default), not given in params",
            field="params",
        )
    if a.kwarg is None:
        accepted = [x.arg for x in (a.posonlyargs + a.args)[1:] + a.kwonlyargs]
        for key in params or {}:
            if key not in accepted:
                raise error(
                    f"{what} {spec!r} has no parameter {key!r}; its parameters are {accepted}",
                    field="params",
                )


def _no_base(cls: ast.ClassDef) -> bool:
    """Whether ``cls`` is written with no base (or ``object`` alone) and no metaclass."""
    names = [b.id if isinstance(b, ast.Name) else None for b in cls.bases]
    return not cls.keywords and all(n == "object" for n in names)


def _plain_bases(cls: ast.ClassDef) -> bool:
    """Whether ``cls``'s bases are only ``Resolver`` and ``object`` (by name, as written),
    whose ``__init__`` takes no parameters: no other base, keyword or metaclass."""
    names = [b.id if isinstance(b, ast.Name) else getattr(b, "attr", None) for b in cls.bases]
    return not cls.keywords and all(n in ("Resolver", "object") for n in names)


def top_level_definition(body: list, name: str) -> tuple[ast.AST | None, bool]:
    """The statement of ``body`` that binds ``name`` at module level, and whether a
    ``from ... import *`` may bind it (``if``, ``try`` and ``with`` blocks searched too)."""
    star = False
    for node in body:
        if isinstance(node, (ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            if node.name == name:
                return node, star
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            if any(isinstance(n, ast.Name) and n.id == name for t in targets for n in ast.walk(t)):
                return node, star
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            for alias in node.names:
                star = star or alias.name == "*"
                if (alias.asname or alias.name.split(".")[0]) == name:
                    return node, star
        elif isinstance(node, (ast.If, ast.Try, ast.With)):
            inner = node.body + getattr(node, "orelse", []) + getattr(node, "finalbody", [])
            inner += [s for h in getattr(node, "handlers", []) for s in h.body]
            found, more = top_level_definition(inner, name)
            star = star or more
            if found is not None:
                return found, star
    return None, star


def find_module(name: str):
    """The module spec of a dotted module name, found without importing anything."""
    parts = name.split(".")
    if any(not p.isidentifier() for p in parts):
        return None
    if parts[0] in sys.modules:
        spec = getattr(sys.modules[parts[0]], "__spec__", None)
    else:
        spec = importlib.machinery.PathFinder.find_spec(parts[0])
        if spec is None and parts[0] in sys.builtin_module_names:
            return importlib.machinery.BuiltinImporter.find_spec(parts[0])
    for part in parts[1:]:
        locations = getattr(spec, "submodule_search_locations", None)
        if not locations:
            return None
        spec = importlib.machinery.PathFinder.find_spec(part, list(locations))
    return spec
