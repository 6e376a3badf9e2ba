r"""The registry of redundancy resolvers, and the loading of a resolver by name.

Write a resolver by subclassing :class:`~trep_pin.resolvers.Resolver`; make
it available by name with :func:`register_resolver`, or name it in a recipe by
import path
(``package.module:Class`` or ``path/to/file.py:Class``).

Naming a file or a module runs its code when the resolver is loaded (a
recipe's ``run``, ``compare`` or ``sweep``).  :func:`inspect_resolver` checks
such a name without running anything (what ``trep-pin check`` does): the file
is parsed, not imported.
"""

from __future__ import annotations

import ast
import importlib
import importlib.machinery
import importlib.util
import inspect
import sys
import traceback
from pathlib import Path

from ..exceptions import ResolverError
from .base import Resolver

_REGISTRY: dict[str, type[Resolver]] = {}


def register_resolver(name: str):
    """Class decorator that registers a resolver under ``name``.

    Example:
        >>> @register_resolver("my_resolver")
        ... class MyResolver(Resolver):
        ...     def solve(self, kin, v_ref, ref): ...
    """

    def deco(cls):
        if not (isinstance(cls, type) and issubclass(cls, Resolver)):
            raise ResolverError(f"register_resolver({name!r}): {cls!r} is not a Resolver subclass")
        if name in _REGISTRY and _REGISTRY[name] is not cls:
            raise ResolverError(f"resolver name {name!r} is already registered")
        cls.name = name
        _REGISTRY[name] = cls
        return cls

    return deco


def available_resolvers() -> list[str]:
    """Names of the registered resolvers."""
    return sorted(_REGISTRY)


def _split_spec(spec: str) -> tuple[str, str]:
    """``(target, attribute)`` of ``module:Class``, ``file.py:Class`` or ``module.Class``."""
    target, _, attr = spec.rpartition(":")
    if not target:
        target, _, attr = spec.rpartition(".")
    if not target or not attr:
        raise ResolverError(
            f"unknown resolver {spec!r}; expected one of {available_resolvers()} or an import "
            "path 'package.module:Class' or 'file.py:Class'"
        )
    return target, attr


def _spec_file(target: str, base_dir: Path | None) -> Path:
    file = Path(target)
    if not file.is_absolute() and base_dir is not None:
        file = base_dir / file
    return file


def _failure(exc: BaseException, file: Path | None = None) -> str:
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


def _load_by_path(spec: str, base_dir: Path | None) -> type:
    """Import the class a ``file.py:Class`` or ``module:Class`` names (this runs its code).

    Anything the import raises, ``SystemExit`` included (not
    ``KeyboardInterrupt``), becomes a :class:`ResolverError` naming the file.
    """
    target, attr = _split_spec(spec)
    if target.endswith(".py"):
        file = _spec_file(target, base_dir)
        if not file.is_file():
            raise ResolverError(f"resolver {spec!r}: file {file} not found")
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
                raise ResolverError(
                    f"resolver {spec!r}: importing {file} failed: {_failure(exc, file)}"
                ) from None
    else:
        try:
            module = importlib.import_module(target)
        except ImportError as exc:
            raise ResolverError(
                f"resolver {spec!r}: cannot import module {target!r}: {exc}"
            ) from exc
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # noqa: BLE001 - user code: SystemExit too
            raise ResolverError(
                f"resolver {spec!r}: importing module {target!r} failed: {_failure(exc)}"
            ) from None
    try:
        return getattr(module, attr)
    except AttributeError:
        raise ResolverError(f"resolver {spec!r}: module {target!r} has no {attr!r}") from None


def is_user_code(spec) -> bool:
    """Whether loading the resolver ``spec`` runs code from outside trep-pin.

    True for a ``file.py:Class`` and for a module path outside ``trep_pin``;
    False for registry names and classes.
    """
    if not isinstance(spec, str) or spec in _REGISTRY or not (":" in spec or "." in spec):
        return False
    target, attr = _split_spec(spec)
    return target.endswith(".py") or target.split(".")[0] != "trep_pin"


def inspect_resolver(spec: str, params: dict | None = None, base_dir: Path | None = None) -> str:
    """Check a resolver of user code without running it; returns how it was checked.

    * ``file.py:Class``: the file must exist and parse (:mod:`ast`), and
      define ``Class`` at its top level (a class, an assignment or an
      import); where the class defines ``__init__``, ``params`` must be
      among its arguments.  Nothing in the file runs.
    * ``package.module:Class``: the module must be found by the import
      system's finders (``importlib.machinery.PathFinder``), which import
      nothing.

    Whether the class is a :class:`Resolver` that works is known when it is
    imported (:func:`make_resolver`).

    Raises:
        ResolverError: A missing file or module, a file that does not parse,
            no ``Class`` in it, or a parameter its ``__init__`` does not take.
    """
    target, attr = _split_spec(spec)
    if not target.endswith(".py"):
        if _find_module(target) is None:
            raise ResolverError(f"resolver {spec!r}: cannot find module {target!r}")
        return f"module {target} found, not imported"
    file = _spec_file(target, base_dir)
    if not file.is_file():
        raise ResolverError(f"resolver {spec!r}: file {file} not found")
    try:
        tree = ast.parse(file.read_bytes(), filename=str(file))
    except (SyntaxError, ValueError) as exc:
        line = getattr(exc, "lineno", None)
        raise ResolverError(
            f"resolver {spec!r}: {file}{f':{line}' if line else ''} does not parse: "
            f"{getattr(exc, 'msg', exc)}"
        ) from None
    except OSError as exc:
        raise ResolverError(f"resolver {spec!r}: cannot read {file}: {exc.strerror}") from None
    found, star = _top_level_definition(tree.body, attr)
    if found is None and not star:
        raise ResolverError(
            f"resolver {spec!r}: {file} defines no {attr!r} at its top level "
            "(read without running it)"
        )
    init = None
    if isinstance(found, ast.ClassDef):
        init = next(
            (f for f in found.body if isinstance(f, ast.FunctionDef) and f.name == "__init__"),
            None,
        )
    if init is not None and init.args.kwarg is None:
        a = init.args
        accepted = [x.arg for x in (a.posonlyargs + a.args)[1:] + a.kwonlyargs]
        for key in params or {}:
            if key not in accepted:
                raise ResolverError(
                    f"resolver {spec!r} has no parameter {key!r}; its parameters are {accepted}",
                    field="params",
                )
    return f"{file} read without running it"


def _top_level_definition(body: list, name: str) -> tuple[ast.AST | None, bool]:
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
            found, more = _top_level_definition(inner, name)
            star = star or more
            if found is not None:
                return found, star
    return None, star


def _find_module(name: str):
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


def resolver_class(spec: str | type, base_dir: Path | None = None) -> type[Resolver]:
    """Resolver class from a registry name, an import path or a class."""
    if isinstance(spec, type):
        cls = spec
    elif spec in _REGISTRY:
        cls = _REGISTRY[spec]
    elif isinstance(spec, str) and (":" in spec or "." in spec):
        cls = _load_by_path(spec, base_dir)
    else:
        raise ResolverError(
            f"unknown resolver {spec!r}; expected one of {available_resolvers()} or an import "
            "path 'package.module:Class' or 'file.py:Class'"
        )
    if not (isinstance(cls, type) and issubclass(cls, Resolver)):
        raise ResolverError(f"resolver {spec!r} is not a subclass of trep_pin.Resolver")
    if inspect.isabstract(cls):
        raise ResolverError(f"resolver {spec!r} does not implement solve()")
    return cls


def make_resolver(spec: str | type, params: dict | None = None, base_dir: Path | None = None):
    """Build a resolver from its name (or import path) and parameters.

    Loading a ``file.py:Class`` or a module runs its code (see
    :func:`inspect_resolver` for a check that does not).

    Raises:
        ResolverError: Unknown resolver, a parameter it does not take, or
            user code that fails (or exits) at import or construction.
    """
    cls = resolver_class(spec, base_dir)
    params = dict(params or {})
    sig = inspect.signature(cls.__init__)
    accepted = [p for p in list(sig.parameters)[1:]]
    takes_kwargs = any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values())
    if not takes_kwargs:
        for key in params:
            if key not in accepted:
                raise ResolverError(
                    f"resolver {spec if isinstance(spec, str) else cls.__name__!r} has no "
                    f"parameter {key!r}; its parameters are {accepted}",
                    field="params",
                )
    try:
        return cls(**params)
    except ResolverError as exc:
        exc.field = "params"  # the constructor refuses its parameters
        raise
    except (TypeError, ValueError) as exc:
        raise ResolverError(
            f"resolver {cls.__name__}: bad parameters {params}: {exc}", field="params"
        ) from exc
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # noqa: BLE001 - user code: SystemExit too
        try:
            file = inspect.getsourcefile(cls)
        except TypeError:  # a class without a source file
            file = None
        where = f" ({file})" if file else ""
        raise ResolverError(
            f"resolver {cls.__name__}{where}: constructing it with {params} failed: "
            f"{_failure(exc, Path(file) if file else None)}"
        ) from None
