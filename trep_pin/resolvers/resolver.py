r"""Base class and registry of redundancy resolvers.

A resolver turns the reference end-tip velocity :math:`v_{ref}` (eq. 23) and
the measured base deflection :math:`\Delta\xi` into a joint velocity command
:math:`\dot q`.  Write one by subclassing :class:`Resolver` and implementing
:meth:`Resolver.solve`; make it available by name with
:func:`register_resolver`, or name it in a recipe by import path
(``package.module:Class`` or ``path/to/file.py:Class``).
"""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import sys
import warnings
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..exceptions import ResolverError
from ..robot import Kinematics, Robot


@dataclass(frozen=True)
class Resolution:
    """What a resolver returns.

    Attributes:
        dq: Joint velocity command [rad/s or m/s], shape (n,).
        diagnostics: Named scalars worth recording (written to
            ``timeseries.csv`` as ``diag_<name>``). Keep the same keys at
            every step.
    """

    dq: np.ndarray
    diagnostics: dict[str, float] = field(default_factory=dict)


class Resolver(ABC):
    """Redundancy resolver: ``(kinematics, v_ref, Δξ, G_b) -> joint velocities``.

    Subclasses take their parameters as keyword arguments of ``__init__``
    (a recipe passes them by name) and implement :meth:`solve`.  The control
    loop calls :meth:`setup` once before the first step.
    """

    #: Registry name, set by :func:`register_resolver`.
    name: str = ""

    def setup(self, robot: Robot, control_period: float) -> None:  # noqa: B027
        """Check dimensions and cache robot data; raise ResolverError if unfit.

        Args:
            robot: The robot that will be controlled.
            control_period: Control period [s].
        """

    @abstractmethod
    def solve(
        self, kin: Kinematics, v_ref: np.ndarray, dxi: np.ndarray, G_b: np.ndarray
    ) -> Resolution:
        r"""Joint velocity command for one control step.

        Args:
            kin: Kinematic quantities at the measured configuration.
            v_ref: Reference end-tip velocity, eq. (23) [m/s], shape (m,).
            dxi: Measured base deflection :math:`\Delta\xi` [m or rad], (k,).
            G_b: Vibration suppression gain [N s/m], shape (k, k); the target
                of eq. (7) is :math:`H_{bm}\dot q = G_b\Delta\xi`.
        """

    def params(self) -> dict:
        """The constructor parameters of this resolver, for records."""
        sig = inspect.signature(type(self).__init__)
        return {p: getattr(self, p) for p in list(sig.parameters)[1:] if hasattr(self, p)}

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.params().items())
        return f"{type(self).__name__}({args})"


class PartialSuppressionWarning(UserWarning):
    """A setup where vibration suppression can only be partial, or only traded for tracking."""


def check_redundancy(robot: Robot, who: str, required: bool = True) -> None:
    r"""Check that redundancy is left for vibration suppression; for :meth:`Resolver.setup`.

    The null space of :math:`J` has dimension ``n - m``; the suppression
    constraint (7), :math:`H_{bm}\dot q = G_b\Delta\xi`, has ``k`` rows.

    * ``n <= m``: no null space.  Raises :class:`ResolverError` when
      ``required`` (a resolver that suppresses in the null space), else
      warns (a resolver that can still trade tracking for suppression).
    * ``k > n - m``: warns with :class:`PartialSuppressionWarning`: the
      null-space motion can act on only ``n - m`` of the ``k`` base
      directions, and eq. (7) is met in the least-squares sense.

    Args:
        robot: The robot to control.
        who: The resolver's name, for the messages.
        required: Whether the resolver needs a null space.
    """
    n, m, k = robot.n, robot.m, robot.k
    dims = f"n = {n} arm joints, m = {m} task coordinates, k = {k} base coordinates"
    if n <= m:
        msg = f"{who}: the arm has no redundancy left for vibration suppression ({dims})"
        if required:
            raise ResolverError(f"{msg}; it needs n > m")
        warnings.warn(
            f"{msg}; the vibration-suppression term can only trade tracking for suppression",
            PartialSuppressionWarning,
            stacklevel=3,
        )
    elif k > n - m:
        warnings.warn(
            f"{who}: vibration suppression can only be partial ({dims}): the n - m = {n - m} "
            f"redundant joint(s) act on at most {n - m} of the {k} base coordinates, and "
            "H_bm dq = G_b dxi is met in the least-squares sense only",
            PartialSuppressionWarning,
            stacklevel=3,
        )


_REGISTRY: dict[str, type[Resolver]] = {}


def register_resolver(name: str):
    """Class decorator that registers a resolver under ``name``.

    Example:
        >>> @register_resolver("my_resolver")
        ... class MyResolver(Resolver):
        ...     def solve(self, kin, v_ref, dxi, G_b): ...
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


def _load_by_path(spec: str, base_dir: Path | None) -> type:
    target, _, attr = spec.rpartition(":")
    if not target:
        target, _, attr = spec.rpartition(".")
    if not target or not attr:
        raise ResolverError(
            f"unknown resolver {spec!r}; expected one of {available_resolvers()} or an import "
            "path 'package.module:Class' or 'file.py:Class'"
        )
    if target.endswith(".py"):
        file = Path(target)
        if not file.is_absolute() and base_dir is not None:
            file = base_dir / file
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
            except Exception as exc:
                del sys.modules[mod_name]
                raise ResolverError(f"resolver {spec!r}: importing {file} failed: {exc}") from exc
    else:
        try:
            module = importlib.import_module(target)
        except ImportError as exc:
            raise ResolverError(
                f"resolver {spec!r}: cannot import module {target!r}: {exc}"
            ) from exc
    try:
        return getattr(module, attr)
    except AttributeError:
        raise ResolverError(f"resolver {spec!r}: module {target!r} has no {attr!r}") from None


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

    Raises:
        ResolverError: Unknown resolver, or a parameter it does not take.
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
                    f"parameter {key!r}; its parameters are {accepted}"
                )
    try:
        return cls(**params)
    except ResolverError:
        raise
    except (TypeError, ValueError) as exc:
        raise ResolverError(f"resolver {cls.__name__}: bad parameters {params}: {exc}") from exc
