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

import inspect
import re
from pathlib import Path

from .. import loading
from ..exceptions import ResolverError
from ..loading import split_spec
from .base import Resolver

_REGISTRY: dict[str, type[Resolver]] = {}


def register_resolver(name: str):
    """Class decorator that registers a resolver under ``name``.

    Example:
        >>> @register_resolver("my_resolver")
        ... class MyResolver(Resolver):
        ...     def solve(self, kin, v_ref, ref): ...

    Raises:
        ResolverError: ``name`` is not a name like ``my_resolver`` (a recipe's
            ``resolver.name`` could not tell it from an import path, a sorted list of
            names would fail), or the class is not a :class:`Resolver`.
    """
    if not (isinstance(name, str) and name.isidentifier()):
        raise ResolverError(f"register_resolver: expected a name like my_resolver, got {name!r}")

    def deco(cls):
        if not (isinstance(cls, type) and issubclass(cls, Resolver)):
            raise ResolverError(f"register_resolver({name!r}): {cls!r} is not a Resolver subclass")
        old = _REGISTRY.get(name)
        if old is not None and old is not cls and (where := _origin(old)) != _origin(cls):
            raise ResolverError(
                f"resolver name {name!r} is already registered, by {where[1]} in {where[0]}"
            )
        cls.name = name  # the same class defined again (its module imported again): the new one
        _REGISTRY[name] = cls
        return cls

    return deco


def _origin(cls: type) -> tuple[str, str]:
    """Where a class is defined: its file (resolved) and qualified name.  A module imported
    by name and again by path (a recipe's ``my_resolvers.py:Class``), or re-run in a
    notebook, defines the same class twice."""
    try:
        where = str(Path(inspect.getfile(cls)).resolve())
    except (TypeError, OSError):
        where = cls.__module__
    return where, cls.__qualname__


def available_resolvers() -> list[str]:
    """Names of the registered resolvers."""
    return sorted(_REGISTRY)


def _check_spec(spec: str) -> None:
    if split_spec(spec) is None:
        raise ResolverError(
            f"unknown resolver {spec!r}; expected one of {available_resolvers()} or an import "
            "path 'package.module:Class' or 'file.py:Class'"
        )


def is_user_code(spec) -> bool:
    """Whether loading the resolver ``spec`` runs code from outside trep-pin.

    True for a ``file.py:Class`` and for a module path outside ``trep_pin``;
    False for registry names and classes.
    """
    if isinstance(spec, str) and spec not in _REGISTRY and (":" in spec or "." in spec):
        _check_spec(spec)
    return loading.is_user_code(spec, _REGISTRY)


def inspect_resolver(spec: str, params: dict | None = None, base_dir: Path | None = None) -> str:
    """Check a resolver of user code without running it; returns how it was checked
    (:func:`trep_pin.loading.inspect_user_code`: the file parsed, not imported; a
    module found, not imported).

    Whether the class is a :class:`Resolver` that works is known when it is
    imported (:func:`make_resolver`).

    Raises:
        ResolverError: A missing file or module, a file that does not parse,
            no ``Class`` in it, a parameter its ``__init__`` does not take, or one
            without a default it is not given.
    """
    _check_spec(spec)
    params = {} if params is None else params  # a resolver is made as Class(**params)
    return loading.inspect_user_code(spec, params, base_dir, "resolver", ResolverError, "Resolver")


def resolver_class(spec: str | type, base_dir: Path | None = None) -> type[Resolver]:
    """Resolver class from a registry name, an import path or a class."""
    if isinstance(spec, type):
        cls = spec
    elif spec in _REGISTRY:
        cls = _REGISTRY[spec]
    elif isinstance(spec, str) and (":" in spec or "." in spec):
        _check_spec(spec)
        cls = loading.load_by_path(spec, base_dir, "resolver", ResolverError)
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


def _check_numbers(cls: type, sig: inspect.Signature, params: dict) -> None:
    """A built-in resolver's number parameters (annotated ``float`` or ``int``, maybe
    ``None``) given a number: ``lam: abc`` was 'lam must be positive, got abc', and
    ``b_b: abc`` a TypeError that named no parameter."""
    for key, value in params.items():
        kind = str(sig.parameters[key].annotation) if key in sig.parameters else ""
        words = set(re.findall(r"\w+", kind))  # 'float | None': {'float', 'None'}
        numeric = bool(words & {"float", "int"}) and "str" not in words
        if not numeric or (value is None and "None" in words):
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ResolverError(
                f"{cls.__name__}: {key}: expected a number, got {value!r}",
                field=f"params.{key}",
            )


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
    if cls.__module__.startswith("trep_pin."):  # a built-in's numbers: numbers, named
        _check_numbers(cls, sig, params)
    try:
        return cls(**params)
    except ResolverError as exc:
        exc.field = exc.field if (exc.field or "").startswith("params.") else "params"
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
            f"{loading.failure(exc, Path(file) if file else None)}"
        ) from None
