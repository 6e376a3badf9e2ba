"""Public names of a package imported from their modules on first use (PEP 562).

A command imports what it uses and no more: ``trep-pin --help`` reads the
parser of every command without importing NumPy, Pinocchio or Rerun, and
``trep-pin run`` without the sweep's, the report's or the maps' modules.
A package lists where each of its names lives and hands the two functions
:func:`exports` makes to the module::

    __getattr__, __dir__ = exports(__name__, {"plan": ("SweepPlan", "plan_sweep")})

``from package import name``, ``package.name`` and ``import *`` (with the
package's ``__all__``) work as with the imports written out; a public name
that is also a module's (``trep_pin.mount``) keeps naming the public object
when that module is imported (:class:`LazyPackage`).
"""

from __future__ import annotations

import sys
import types
from collections.abc import Callable
from importlib import import_module

__all__ = ["LazyPackage", "exports"]


def exports(
    package: str, homes: dict[str, tuple[str, ...]]
) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """``__getattr__`` and ``__dir__`` for ``package`` whose names live in its ``homes``.

    Args:
        package: The package's ``__name__``.
        homes: Module (relative to the package) -> the public names it defines.
    """
    home = {name: module for module, names in homes.items() for name in names}
    module = sys.modules[package]
    module.__class__ = LazyPackage
    module._public_names = frozenset(home)

    def __getattr__(name: str):
        if name not in home:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(import_module(f".{home[name]}", package), name)
        setattr(sys.modules[package], name, value)  # found directly from now on
        return value

    def __dir__() -> list[str]:
        return sorted({*vars(sys.modules[package]), *home})

    return __getattr__, __dir__


class LazyPackage(types.ModuleType):
    """A package whose public names :func:`exports` imports: importing a submodule
    does not rebind a public name of the same spelling to that module (the module
    is ``sys.modules["<package>.<name>"]``)."""

    def __setattr__(self, name: str, value) -> None:
        if isinstance(value, types.ModuleType) and name in vars(self).get("_public_names", ()):
            return
        super().__setattr__(name, value)
